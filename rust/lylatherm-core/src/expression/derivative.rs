//! The symbolic derivative of a reference expression with respect to `t`, so the user writes
//! `x_d(t)` only. Each node of the derivative points at the node of the source it comes from,
//! so a non-finite derivative (the slope of `sqrt` at 0, a kink of `abs`, `min`, `max`) is
//! reported at that place in the user's text.
//!
//! Where a function has no derivative (`|u|` at `u = 0` with `u' != 0`, `min`/`max` at a tie
//! with different slopes) the derivative's tape gives NaN: the one-sided slopes disagree.

use super::parse::{Kind, Node};
use super::Function;

fn number(v: f64, at: usize) -> Node {
    Node::new(Kind::Number(v), at)
}

fn is_number(node: &Node, v: f64) -> bool {
    matches!(node.kind, Kind::Number(w) if w == v)
}

fn add(a: Node, b: Node, at: usize) -> Node {
    if is_number(&a, 0.0) {
        b
    } else if is_number(&b, 0.0) {
        a
    } else {
        Node::new(Kind::Add(Box::new(a), Box::new(b)), at)
    }
}

fn sub(a: Node, b: Node, at: usize) -> Node {
    if is_number(&b, 0.0) {
        a
    } else if is_number(&a, 0.0) {
        neg(b, at)
    } else {
        Node::new(Kind::Sub(Box::new(a), Box::new(b)), at)
    }
}

fn neg(a: Node, at: usize) -> Node {
    match a.kind {
        Kind::Number(v) => number(-v, at),
        Kind::Neg(inner) => *inner,
        _ => Node::new(Kind::Neg(Box::new(a)), at),
    }
}

fn mul(a: Node, b: Node, at: usize) -> Node {
    if is_number(&a, 0.0) || is_number(&b, 0.0) {
        number(0.0, at)
    } else if is_number(&a, 1.0) {
        b
    } else if is_number(&b, 1.0) {
        a
    } else {
        Node::new(Kind::Mul(Box::new(a), Box::new(b)), at)
    }
}

fn div(a: Node, b: Node, at: usize) -> Node {
    if is_number(&a, 0.0) {
        number(0.0, at)
    } else if is_number(&b, 1.0) {
        a
    } else {
        Node::new(Kind::Div(Box::new(a), Box::new(b)), at)
    }
}

fn call(function: Function, arguments: Vec<Node>, at: usize) -> Node {
    Node::new(Kind::Call(function, arguments), at)
}

/// Whether `node` depends on `t`.
pub fn depends_on_time(node: &Node) -> bool {
    match &node.kind {
        Kind::Time => true,
        Kind::Number(_) | Kind::State(_) | Kind::Parameter(_) => false,
        Kind::Neg(a) | Kind::PowInt(a, _) => depends_on_time(a),
        Kind::Add(a, b) | Kind::Sub(a, b) | Kind::Mul(a, b) | Kind::Div(a, b) | Kind::Pow(a, b) => {
            depends_on_time(a) || depends_on_time(b)
        }
        Kind::Call(_, arguments) => arguments.iter().any(depends_on_time),
    }
}

/// `d node / dt` (states and parameters are constants: a reference names `t` and parameters).
pub fn time_derivative(node: &Node) -> Node {
    let at = node.at;
    if !depends_on_time(node) {
        return number(0.0, at);
    }
    match &node.kind {
        Kind::Time => number(1.0, at),
        Kind::Number(_) | Kind::State(_) | Kind::Parameter(_) => number(0.0, at),
        Kind::Neg(a) => neg(time_derivative(a), at),
        Kind::Add(a, b) => add(time_derivative(a), time_derivative(b), at),
        Kind::Sub(a, b) => sub(time_derivative(a), time_derivative(b), at),
        Kind::Mul(a, b) => {
            add(mul(time_derivative(a), (**b).clone(), at), mul((**a).clone(), time_derivative(b), at), at)
        }
        // (a/b)' = (a' b - a b') / b^2
        Kind::Div(a, b) => div(
            sub(mul(time_derivative(a), (**b).clone(), at), mul((**a).clone(), time_derivative(b), at), at),
            Node::new(Kind::PowInt(b.clone(), 2), at),
            at,
        ),
        // (u^n)' = n u^(n-1) u'
        Kind::PowInt(u, n) => {
            let lowered = if *n == 1 { number(1.0, at) } else { Node::new(Kind::PowInt(u.clone(), n - 1), at) };
            mul(mul(number(*n as f64, at), lowered, at), time_derivative(u), at)
        }
        Kind::Pow(u, v) => {
            if !depends_on_time(v) {
                // (u^v)' = v u^(v-1) u'
                let lowered = Node::new(Kind::Pow(u.clone(), Box::new(sub((**v).clone(), number(1.0, at), at))), at);
                mul(mul((**v).clone(), lowered, at), time_derivative(u), at)
            } else {
                // (u^v)' = u^v (v' ln u + v u' / u)
                let log = call(Function::Log, vec![(**u).clone()], at);
                let inner = add(
                    mul(time_derivative(v), log, at),
                    div(mul((**v).clone(), time_derivative(u), at), (**u).clone(), at),
                    at,
                );
                mul(node.clone(), inner, at)
            }
        }
        Kind::Call(function, arguments) => {
            let u = &arguments[0];
            let du = || time_derivative(u);
            let one = |f: Function| call(f, vec![u.clone()], at);
            match function {
                Function::Sqrt => div(du(), mul(number(2.0, at), one(Function::Sqrt), at), at),
                Function::Exp => mul(one(Function::Exp), du(), at),
                Function::Log => div(du(), u.clone(), at),
                Function::Sin => mul(one(Function::Cos), du(), at),
                Function::Cos => neg(mul(one(Function::Sin), du(), at), at),
                // tan' = 1 + tan^2, tanh' = 1 - tanh^2
                Function::Tan => mul(
                    add(number(1.0, at), Node::new(Kind::PowInt(Box::new(one(Function::Tan)), 2), at), at),
                    du(),
                    at,
                ),
                Function::Tanh => mul(
                    sub(number(1.0, at), Node::new(Kind::PowInt(Box::new(one(Function::Tanh)), 2), at), at),
                    du(),
                    at,
                ),
                Function::Abs => call(Function::AbsSlope, vec![u.clone(), du()], at),
                Function::Min | Function::Max => {
                    let slope = if *function == Function::Min { Function::MinSlope } else { Function::MaxSlope };
                    let v = &arguments[1];
                    call(slope, vec![u.clone(), v.clone(), du(), time_derivative(v)], at)
                }
                // The slopes' own slopes are never asked for (x_d'' is not needed).
                Function::AbsSlope | Function::MinSlope | Function::MaxSlope => number(f64::NAN, at),
            }
        }
    }
}
