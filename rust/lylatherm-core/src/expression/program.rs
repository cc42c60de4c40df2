//! The stepper's evaluator: expressions compiled once into a straight-line register program
//! (issue 47's speed). Where the [`Tape`](super::tape::Tape) pushes every leaf on a stack and
//! pops it again, a [`Program`] reads states, parameters and literals from registers, so only
//! the operations are instructions; and at construction it
//! - shares common subexpressions across all its outputs (the `n` drift components, or the
//!   reference and its derivative together: `sin(t)` in both is evaluated once);
//! - folds operations on literals whose value does not depend on the math library (`+ - * /`,
//!   negation, integer powers, `sqrt`, `abs`, `min`, `max`);
//! - fuses a product read only by a sum, a difference or another product into it (`a b + c`
//!   is one instruction, still two roundings);
//! - reuses a register once its last reader has run, so the register file stays small.
//!
//! Every operation is the one the tape performs on the same operands, in IEEE arithmetic
//! without fused operations, so a program's outputs are the tape's to the bit (tested in
//! `expression/tests.rs`), and the tape stays the oracle, the certificate's interval evaluator
//! and the locator of non-finite values. The register file lives on the caller's stack
//! (at most [`MAX_REGISTERS`]); a larger program is not built, and the tape runs instead.

use super::parse::{Kind, Node};
use super::tape::power;
use super::Function;
use crate::math::MathLibrary;
use std::collections::HashMap;

/// The most registers a program may use (the register file is an array of this many on the
/// stack at most).
pub const MAX_REGISTERS: usize = 256;

/// An operation, as interned for common subexpressions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Code {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    PowInt(i32),
    Pow,
    Call(Function),
}

/// A value of the program before registers are assigned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Value {
    Input(u32),
    Parameter(u32),
    /// A literal, by its bits.
    Literal(u64),
    Operation(Code, [u32; 4]),
}

/// One instruction: the destination register first, then the operands' registers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Instruction {
    Add(u8, u8, u8),
    Sub(u8, u8, u8),
    Mul(u8, u8, u8),
    Div(u8, u8, u8),
    Neg(u8, u8),
    PowInt(u8, u8, i32),
    Pow(u8, u8, u8),
    Sqrt(u8, u8),
    Exp(u8, u8),
    Log(u8, u8),
    Sin(u8, u8),
    Cos(u8, u8),
    Tan(u8, u8),
    Tanh(u8, u8),
    Abs(u8, u8),
    Min(u8, u8, u8),
    Max(u8, u8, u8),
    AbsSlope(u8, u8, u8),
    MinSlope(u8, [u8; 4]),
    MaxSlope(u8, [u8; 4]),
    /// `a b + c`.
    MulAdd(u8, [u8; 3]),
    /// `c + a b` (operands `[c, a, b]`).
    AddMul(u8, [u8; 3]),
    /// `a b - c`.
    MulSub(u8, [u8; 3]),
    /// `c - a b` (operands `[c, a, b]`).
    SubMul(u8, [u8; 3]),
    /// `(a b) c`.
    MulMul(u8, [u8; 3]),
}

/// Several expressions compiled into one register program.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    code: Vec<Instruction>,
    /// Registers `0..inputs` hold the inputs (the state, or `t`).
    inputs: usize,
    /// `(parameter, register)` for each parameter read.
    parameters: Vec<(u32, u8)>,
    /// The literals, in registers `first_literal..first_literal + literals.len()`.
    literals: Vec<f64>,
    first_literal: usize,
    /// `(output slot, register)`.
    outputs: Vec<(u32, u8)>,
    /// The register file's size: a power of two of at least 16, at most [`MAX_REGISTERS`].
    size: usize,
}

/// The value of `code` on literal operands, when it does not depend on the math library.
fn fold(code: Code, a: &[f64]) -> Option<f64> {
    Some(match code {
        Code::Add => a[0] + a[1],
        Code::Sub => a[0] - a[1],
        Code::Mul => a[0] * a[1],
        Code::Div => a[0] / a[1],
        Code::Neg => -a[0],
        Code::PowInt(n) => power(a[0], n),
        Code::Call(
            f @ (Function::Sqrt
            | Function::Abs
            | Function::Min
            | Function::Max
            | Function::AbsSlope
            | Function::MinSlope
            | Function::MaxSlope),
        ) => f.apply(MathLibrary::System, a),
        Code::Pow | Code::Call(_) => return None,
    })
}

/// The values of a program, interned.
#[derive(Default)]
struct Builder {
    values: Vec<Value>,
    index: HashMap<Value, u32>,
}

impl Builder {
    fn intern(&mut self, value: Value) -> u32 {
        if let Some(&id) = self.index.get(&value) {
            return id;
        }
        let id = self.values.len() as u32;
        self.values.push(value);
        self.index.insert(value, id);
        id
    }

    fn literal_of(&self, id: u32) -> Option<f64> {
        match self.values[id as usize] {
            Value::Literal(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    fn operation(&mut self, code: Code, operands: &[u32]) -> u32 {
        let literals: Option<Vec<f64>> = operands.iter().map(|&id| self.literal_of(id)).collect();
        if let Some(value) = literals.and_then(|a| fold(code, &a)) {
            return self.intern(Value::Literal(value.to_bits()));
        }
        let mut slots = [u32::MAX; 4];
        slots[..operands.len()].copy_from_slice(operands);
        self.intern(Value::Operation(code, slots))
    }

    fn value(&mut self, node: &Node) -> u32 {
        let binary = |code| (code, 2);
        let (code, arity) = match &node.kind {
            Kind::Number(v) => return self.intern(Value::Literal(v.to_bits())),
            Kind::State(i) => return self.intern(Value::Input(*i as u32)),
            Kind::Time => return self.intern(Value::Input(0)),
            Kind::Parameter(i) => return self.intern(Value::Parameter(*i as u32)),
            Kind::Neg(_) => (Code::Neg, 1),
            Kind::PowInt(_, n) => (Code::PowInt(*n), 1),
            Kind::Add(..) => binary(Code::Add),
            Kind::Sub(..) => binary(Code::Sub),
            Kind::Mul(..) => binary(Code::Mul),
            Kind::Div(..) => binary(Code::Div),
            Kind::Pow(..) => binary(Code::Pow),
            Kind::Call(function, arguments) => (Code::Call(*function), arguments.len()),
        };
        let mut operands = [0u32; 4];
        match &node.kind {
            Kind::Neg(a) | Kind::PowInt(a, _) => operands[0] = self.value(a),
            Kind::Add(a, b) | Kind::Sub(a, b) | Kind::Mul(a, b) | Kind::Div(a, b) | Kind::Pow(a, b) => {
                operands[0] = self.value(a);
                operands[1] = self.value(b);
            }
            Kind::Call(_, arguments) => {
                for (slot, argument) in operands.iter_mut().zip(arguments) {
                    *slot = self.value(argument);
                }
            }
            _ => unreachable!("leaves returned above"),
        }
        self.operation(code, &operands[..arity])
    }
}

impl Program {
    /// Compiles `expressions` (expression `i` into output slot `i`) over `inputs` inputs;
    /// `None` when the program would need more than [`MAX_REGISTERS`] registers.
    pub fn compile(expressions: &[&Node], inputs: usize) -> Option<Self> {
        let mut builder = Builder::default();
        let roots: Vec<u32> = expressions.iter().map(|node| builder.value(node)).collect();
        let values = builder.values;
        let (forms, absorbed) = fuse(&values, &roots);
        // The last operation (by position among the values) that reads each value; an output
        // is read at the end, and a value nobody reads gets no register.
        let mut last_read = vec![None::<usize>; values.len()];
        for (id, form) in forms.iter().enumerate() {
            if let Some((_, operands)) = form {
                for &operand in operands {
                    last_read[operand as usize] = Some(id);
                }
            }
        }
        for &root in &roots {
            last_read[root as usize] = Some(usize::MAX);
        }
        if inputs > MAX_REGISTERS {
            return None;
        }
        let mut register = vec![u8::MAX; values.len()];
        let (mut parameters, mut literals) = (Vec::new(), Vec::new());
        let mut next = inputs;
        for (id, value) in values.iter().enumerate() {
            match value {
                Value::Input(i) if (*i as usize) < inputs => register[id] = *i as u8,
                Value::Input(_) => return None,
                Value::Parameter(p) => {
                    register[id] = take(&mut next)?;
                    parameters.push((*p, register[id]));
                }
                _ => {}
            }
        }
        let first_literal = next;
        for (id, value) in values.iter().enumerate() {
            if let (Value::Literal(bits), Some(_)) = (value, last_read[id]) {
                register[id] = take(&mut next)?;
                literals.push(f64::from_bits(*bits));
            }
        }
        // The operations' registers: a register is free again once its value's last reader
        // has read it (the reader may write its result there).
        let mut free: Vec<u8> = Vec::new();
        let mut code = Vec::new();
        for (id, form) in forms.iter().enumerate() {
            let Some((form, operands)) = form else { continue };
            let read: Vec<u8> = operands.iter().map(|&o| register[o as usize]).collect();
            for &o in operands {
                let temporary = matches!(values[o as usize], Value::Operation(..)) && !absorbed[o as usize];
                if temporary && last_read[o as usize] == Some(id) && !free.contains(&register[o as usize]) {
                    free.push(register[o as usize]);
                }
            }
            let destination = match free.pop() {
                Some(r) => r,
                None => take(&mut next)?,
            };
            register[id] = destination;
            code.push(instruction(*form, destination, &read));
        }
        let outputs = roots.iter().enumerate().map(|(slot, &root)| (slot as u32, register[root as usize])).collect();
        let size = next.next_power_of_two().max(16);
        (size <= MAX_REGISTERS).then_some(Self { code, inputs, parameters, literals, first_literal, outputs, size })
    }

    /// The number of instructions.
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// Whether the program has no instruction (its outputs are inputs, parameters or literals).
    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// The register file's size.
    pub fn registers(&self) -> usize {
        self.size
    }

    /// Evaluates every output at `inputs` and the parameters `p`, writing output slot `i` to
    /// `out(i)`. Allocates nothing: the register file is an array on the stack.
    #[inline]
    pub fn evaluate(&self, math: MathLibrary, inputs: &[f64], p: &[f64], out: impl FnMut(usize, f64)) {
        // The math library and the size are matched once here, not in every instruction.
        match (math, self.size) {
            (MathLibrary::System, 16) => self.run::<16>(MathLibrary::System, inputs, p, out),
            (MathLibrary::System, 32) => self.run::<32>(MathLibrary::System, inputs, p, out),
            (MathLibrary::System, 64) => self.run::<64>(MathLibrary::System, inputs, p, out),
            (MathLibrary::System, _) => self.run::<256>(MathLibrary::System, inputs, p, out),
            (MathLibrary::Portable, 16) => self.run::<16>(MathLibrary::Portable, inputs, p, out),
            (MathLibrary::Portable, 32) => self.run::<32>(MathLibrary::Portable, inputs, p, out),
            (MathLibrary::Portable, 64) => self.run::<64>(MathLibrary::Portable, inputs, p, out),
            (MathLibrary::Portable, _) => self.run::<256>(MathLibrary::Portable, inputs, p, out),
        }
    }

    /// The program on a register file of `S` registers (`S` a power of two: every index is
    /// masked into it, so no access is checked again).
    #[inline(always)]
    fn run<const S: usize>(&self, math: MathLibrary, inputs: &[f64], p: &[f64], mut out: impl FnMut(usize, f64)) {
        let mut r = [0.0f64; S];
        let at = |i: u8| i as usize & (S - 1);
        r[..self.inputs].copy_from_slice(&inputs[..self.inputs]);
        for &(parameter, register) in &self.parameters {
            r[at(register)] = p[parameter as usize];
        }
        r[self.first_literal..self.first_literal + self.literals.len()].copy_from_slice(&self.literals);
        for instruction in &self.code {
            match *instruction {
                Instruction::Add(d, a, b) => r[at(d)] = r[at(a)] + r[at(b)],
                Instruction::MulAdd(d, [a, b, c]) => r[at(d)] = r[at(a)] * r[at(b)] + r[at(c)],
                Instruction::AddMul(d, [c, a, b]) => r[at(d)] = r[at(c)] + r[at(a)] * r[at(b)],
                Instruction::MulSub(d, [a, b, c]) => r[at(d)] = r[at(a)] * r[at(b)] - r[at(c)],
                Instruction::SubMul(d, [c, a, b]) => r[at(d)] = r[at(c)] - r[at(a)] * r[at(b)],
                Instruction::MulMul(d, [a, b, c]) => r[at(d)] = r[at(a)] * r[at(b)] * r[at(c)],
                Instruction::Sub(d, a, b) => r[at(d)] = r[at(a)] - r[at(b)],
                Instruction::Mul(d, a, b) => r[at(d)] = r[at(a)] * r[at(b)],
                Instruction::Div(d, a, b) => r[at(d)] = r[at(a)] / r[at(b)],
                Instruction::Neg(d, a) => r[at(d)] = -r[at(a)],
                Instruction::PowInt(d, a, n) => r[at(d)] = power(r[at(a)], n),
                Instruction::Pow(d, a, b) => r[at(d)] = math.pow(r[at(a)], r[at(b)]),
                Instruction::Sqrt(d, a) => r[at(d)] = Function::Sqrt.apply(math, &[r[at(a)]]),
                Instruction::Exp(d, a) => r[at(d)] = Function::Exp.apply(math, &[r[at(a)]]),
                Instruction::Log(d, a) => r[at(d)] = Function::Log.apply(math, &[r[at(a)]]),
                Instruction::Sin(d, a) => r[at(d)] = Function::Sin.apply(math, &[r[at(a)]]),
                Instruction::Cos(d, a) => r[at(d)] = Function::Cos.apply(math, &[r[at(a)]]),
                Instruction::Tan(d, a) => r[at(d)] = Function::Tan.apply(math, &[r[at(a)]]),
                Instruction::Tanh(d, a) => r[at(d)] = Function::Tanh.apply(math, &[r[at(a)]]),
                Instruction::Abs(d, a) => r[at(d)] = Function::Abs.apply(math, &[r[at(a)]]),
                Instruction::Min(d, a, b) => r[at(d)] = Function::Min.apply(math, &[r[at(a)], r[at(b)]]),
                Instruction::Max(d, a, b) => r[at(d)] = Function::Max.apply(math, &[r[at(a)], r[at(b)]]),
                Instruction::AbsSlope(d, a, b) => r[at(d)] = Function::AbsSlope.apply(math, &[r[at(a)], r[at(b)]]),
                Instruction::MinSlope(d, [a, b, c, e]) => {
                    r[at(d)] = Function::MinSlope.apply(math, &[r[at(a)], r[at(b)], r[at(c)], r[at(e)]])
                }
                Instruction::MaxSlope(d, [a, b, c, e]) => {
                    r[at(d)] = Function::MaxSlope.apply(math, &[r[at(a)], r[at(b)], r[at(c)], r[at(e)]])
                }
            }
        }
        for &(slot, register) in &self.outputs {
            out(slot as usize, r[at(register)]);
        }
    }
}

/// What an operation is emitted as: its own code, or a multiplication fused into it (a
/// product read by that operation only): `a b + c`, `c + a b`, `a b - c`, `c - a b`, `(a b) c`,
/// each still rounded after the product and after the sum (no fused multiply-add), so the
/// bits are the two operations'.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Form {
    Plain(Code),
    MulAdd,
    AddMul,
    MulSub,
    SubMul,
    MulMul,
}

/// Each value's form and the values it reads (`None` for a leaf or a fused product), and
/// which products are fused into their reader.
#[allow(clippy::type_complexity)]
fn fuse(values: &[Value], roots: &[u32]) -> (Vec<Option<(Form, Vec<u32>)>>, Vec<bool>) {
    let mut readers = vec![0usize; values.len()];
    for value in values {
        if let Value::Operation(code, operands) = value {
            for &o in &operands[..arity(*code)] {
                readers[o as usize] += 1;
            }
        }
    }
    for &root in roots {
        readers[root as usize] += 2;
    }
    let mut forms: Vec<Option<(Form, Vec<u32>)>> = vec![None; values.len()];
    let mut absorbed = vec![false; values.len()];
    for (id, value) in values.iter().enumerate() {
        let Value::Operation(code, operands) = *value else { continue };
        // A product of two values read by this operation only, itself not fused.
        let product = |o: u32, forms: &[Option<(Form, Vec<u32>)>]| match (&values[o as usize], &forms[o as usize]) {
            (Value::Operation(Code::Mul, m), Some((Form::Plain(Code::Mul), _))) if readers[o as usize] == 1 => {
                Some([m[0], m[1]])
            }
            _ => None,
        };
        let (x, y) = (operands[0], operands[1]);
        let fused = match code {
            Code::Add | Code::Sub => match (product(x, &forms), product(y, &forms)) {
                (Some([a, b]), _) => {
                    Some((if code == Code::Add { Form::MulAdd } else { Form::MulSub }, x, vec![a, b, y]))
                }
                (None, Some([a, b])) => {
                    Some((if code == Code::Add { Form::AddMul } else { Form::SubMul }, y, vec![x, a, b]))
                }
                _ => None,
            },
            Code::Mul => product(x, &forms).map(|[a, b]| (Form::MulMul, x, vec![a, b, y])),
            _ => None,
        };
        forms[id] = Some(match fused {
            Some((form, inner, reads)) => {
                absorbed[inner as usize] = true;
                forms[inner as usize] = None;
                (form, reads)
            }
            None => (Form::Plain(code), operands[..arity(code)].to_vec()),
        });
    }
    (forms, absorbed)
}

/// The next free register, `None` past [`MAX_REGISTERS`].
fn take(next: &mut usize) -> Option<u8> {
    let r = *next;
    *next += 1;
    (r < MAX_REGISTERS).then_some(r as u8)
}

fn arity(code: Code) -> usize {
    match code {
        Code::Neg | Code::PowInt(_) => 1,
        Code::Add | Code::Sub | Code::Mul | Code::Div | Code::Pow => 2,
        Code::Call(function) => function.arity(),
    }
}

fn instruction(form: Form, d: u8, a: &[u8]) -> Instruction {
    let code = match form {
        Form::Plain(code) => code,
        Form::MulAdd => return Instruction::MulAdd(d, [a[0], a[1], a[2]]),
        Form::AddMul => return Instruction::AddMul(d, [a[0], a[1], a[2]]),
        Form::MulSub => return Instruction::MulSub(d, [a[0], a[1], a[2]]),
        Form::SubMul => return Instruction::SubMul(d, [a[0], a[1], a[2]]),
        Form::MulMul => return Instruction::MulMul(d, [a[0], a[1], a[2]]),
    };
    match code {
        Code::Add => Instruction::Add(d, a[0], a[1]),
        Code::Sub => Instruction::Sub(d, a[0], a[1]),
        Code::Mul => Instruction::Mul(d, a[0], a[1]),
        Code::Div => Instruction::Div(d, a[0], a[1]),
        Code::Neg => Instruction::Neg(d, a[0]),
        Code::PowInt(n) => Instruction::PowInt(d, a[0], n),
        Code::Pow => Instruction::Pow(d, a[0], a[1]),
        Code::Call(function) => match function {
            Function::Sqrt => Instruction::Sqrt(d, a[0]),
            Function::Exp => Instruction::Exp(d, a[0]),
            Function::Log => Instruction::Log(d, a[0]),
            Function::Sin => Instruction::Sin(d, a[0]),
            Function::Cos => Instruction::Cos(d, a[0]),
            Function::Tan => Instruction::Tan(d, a[0]),
            Function::Tanh => Instruction::Tanh(d, a[0]),
            Function::Abs => Instruction::Abs(d, a[0]),
            Function::Min => Instruction::Min(d, a[0], a[1]),
            Function::Max => Instruction::Max(d, a[0], a[1]),
            Function::AbsSlope => Instruction::AbsSlope(d, a[0], a[1]),
            Function::MinSlope => Instruction::MinSlope(d, [a[0], a[1], a[2], a[3]]),
            Function::MaxSlope => Instruction::MaxSlope(d, [a[0], a[1], a[2], a[3]]),
        },
    }
}
