//! Interval arithmetic for the tape: every operation of the language on closed intervals
//! `[lo, hi]`, rounded outwards, so that the interval a tape gives over a box contains every
//! value its point evaluation can give inside that box (with either math library).
//!
//! Outward rounding without switching the FPU's rounding mode: each result of a basic operation
//! (correctly rounded, half an ulp from the exact value) is widened by one ulp on each side; each
//! result of `exp`, `ln`, `sin`, `cos`, `tan`, `tanh` and `powf` (within 1 ulp in glibc and in
//! musl's libm, 2 for `tanh`) by [`TRANSCENDENTAL_ULPS`]. A result that is NaN anywhere (a
//! division by an interval holding 0, the logarithm of a negative interval, ...) is the entire
//! line `[-inf, inf]`: an honest "no bound" rather than a wrong one.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// How many ulps each side a transcendental function's result is widened by.
pub const TRANSCENDENTAL_ULPS: u32 = 4;

/// A closed interval `[lo, hi]` (either end may be infinite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The lower end.
    pub lo: f64,
    /// The upper end.
    pub hi: f64,
}

fn down(mut v: f64, ulps: u32) -> f64 {
    for _ in 0..ulps {
        v = v.next_down();
    }
    v
}

fn up(mut v: f64, ulps: u32) -> f64 {
    for _ in 0..ulps {
        v = v.next_up();
    }
    v
}

impl Interval {
    /// `[-inf, inf]`: nothing is known.
    pub const ENTIRE: Self = Self { lo: f64::NEG_INFINITY, hi: f64::INFINITY };

    /// `[lo, hi]`, or [`Interval::ENTIRE`] for a NaN end or `lo > hi`.
    pub fn new(lo: f64, hi: f64) -> Self {
        if lo <= hi {
            Self { lo, hi }
        } else {
            Self::ENTIRE
        }
    }

    /// `[v, v]`.
    pub fn point(v: f64) -> Self {
        Self::new(v, v)
    }

    /// `max(|lo|, |hi|)`: a bound of `|v|` for every `v` inside.
    pub fn magnitude(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// `min(|v|)` over the interval.
    pub fn mignitude(self) -> f64 {
        if self.lo <= 0.0 && self.hi >= 0.0 {
            0.0
        } else {
            self.lo.abs().min(self.hi.abs())
        }
    }

    /// Whether `v` lies inside.
    pub fn contains(self, v: f64) -> bool {
        self.lo <= v && v <= self.hi
    }

    /// The smallest interval holding both.
    pub fn hull(self, other: Self) -> Self {
        Self::new(self.lo.min(other.lo), self.hi.max(other.hi))
    }

    /// Widened by `ulps` each side (infinite ends stay).
    fn widened(self, ulps: u32) -> Self {
        Self::new(down(self.lo, ulps), up(self.hi, ulps))
    }

    /// Clamped into `[low, high]` (a function's range).
    fn clamped(self, low: f64, high: f64) -> Self {
        Self::new(self.lo.max(low), self.hi.min(high))
    }

    /// `-a`, exact.
    pub fn negated(self) -> Self {
        Self::new(-self.hi, -self.lo)
    }

    /// `a + b`.
    pub fn plus(self, b: Self) -> Self {
        Self::new(self.lo + b.lo, self.hi + b.hi).widened(1)
    }

    /// `a - b`.
    pub fn minus(self, b: Self) -> Self {
        Self::new(self.lo - b.hi, self.hi - b.lo).widened(1)
    }

    /// `a * b`.
    pub fn times(self, b: Self) -> Self {
        let products = [self.lo * b.lo, self.lo * b.hi, self.hi * b.lo, self.hi * b.hi];
        if products.iter().any(|p| p.is_nan()) {
            return Self::ENTIRE;
        }
        let lo = products.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = products.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self::new(lo, hi).widened(1)
    }

    /// `a / b`: the entire line when `b` holds 0.
    pub fn over(self, b: Self) -> Self {
        if b.contains(0.0) {
            return Self::ENTIRE;
        }
        let quotients = [self.lo / b.lo, self.lo / b.hi, self.hi / b.lo, self.hi / b.hi];
        if quotients.iter().any(|q| q.is_nan()) {
            return Self::ENTIRE;
        }
        let lo = quotients.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = quotients.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self::new(lo, hi).widened(1)
    }

    /// `a^n` for an integer `n` (the point evaluation's `n - 1` rounded products, or `powi`,
    /// are within `|n| + 1` ulps of the exact power, hence the widening).
    pub fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Self::point(1.0);
        }
        if n < 0 {
            let positive = self.powi(-n);
            return Self::point(1.0).over(positive);
        }
        let ulps = n.unsigned_abs() + 1;
        let (lo_n, hi_n) = (self.lo.powi(n), self.hi.powi(n));
        let exact = if n % 2 == 1 || self.lo >= 0.0 {
            Self::new(lo_n, hi_n)
        } else if self.hi <= 0.0 {
            Self::new(hi_n, lo_n)
        } else {
            Self::new(0.0, lo_n.max(hi_n))
        };
        let widened = exact.widened(ulps);
        if n % 2 == 0 {
            widened.clamped(0.0, f64::INFINITY)
        } else {
            widened
        }
    }

    /// `a^b` for real `b`: `exp(b ln a)`, defined for `a >= 0` (the entire line otherwise).
    pub fn pow(self, b: Self) -> Self {
        if self.lo < 0.0 {
            return Self::ENTIRE;
        }
        b.times(self.ln()).exp().widened(TRANSCENDENTAL_ULPS)
    }

    /// `sqrt a` (correctly rounded); the entire line when `a` holds negative numbers.
    pub fn sqrt(self) -> Self {
        if self.lo < 0.0 {
            return Self::ENTIRE;
        }
        Self::new(self.lo.sqrt(), self.hi.sqrt()).widened(1).clamped(0.0, f64::INFINITY)
    }

    /// `e^a`.
    pub fn exp(self) -> Self {
        Self::new(self.lo.exp(), self.hi.exp()).widened(TRANSCENDENTAL_ULPS).clamped(0.0, f64::INFINITY)
    }

    /// `ln a`; the entire line when `a` holds negative numbers.
    pub fn ln(self) -> Self {
        if self.lo < 0.0 {
            return Self::ENTIRE;
        }
        Self::new(self.lo.ln(), self.hi.ln()).widened(TRANSCENDENTAL_ULPS)
    }

    /// Whether `[lo, hi]` (widened by a margin that covers the rounding of `offset + k period`)
    /// holds a point `offset + k period` for an integer `k`: conservative, it may say yes for a
    /// point just outside.
    fn holds_periodic(self, offset: f64, period: f64) -> bool {
        let margin = 1e-9 * (1.0 + self.lo.abs().max(self.hi.abs()));
        let k = ((self.lo - margin - offset) / period).ceil();
        offset + k * period <= self.hi + margin
    }

    /// `sin a`.
    pub fn sin(self) -> Self {
        if !(self.lo.is_finite() && self.hi.is_finite()) || self.hi - self.lo >= TAU {
            return Self::new(-1.0, 1.0);
        }
        let (a, b) = (self.lo.sin(), self.hi.sin());
        let mut result = Self::new(a.min(b), a.max(b)).widened(TRANSCENDENTAL_ULPS);
        if self.holds_periodic(FRAC_PI_2, TAU) {
            result.hi = 1.0;
        }
        if self.holds_periodic(-FRAC_PI_2, TAU) {
            result.lo = -1.0;
        }
        result.clamped(-1.0, 1.0)
    }

    /// `cos a`.
    pub fn cos(self) -> Self {
        if !(self.lo.is_finite() && self.hi.is_finite()) || self.hi - self.lo >= TAU {
            return Self::new(-1.0, 1.0);
        }
        let (a, b) = (self.lo.cos(), self.hi.cos());
        let mut result = Self::new(a.min(b), a.max(b)).widened(TRANSCENDENTAL_ULPS);
        if self.holds_periodic(0.0, TAU) {
            result.hi = 1.0;
        }
        if self.holds_periodic(PI, TAU) {
            result.lo = -1.0;
        }
        result.clamped(-1.0, 1.0)
    }

    /// `tan a`: the entire line when `a` holds a pole `pi/2 + k pi`.
    pub fn tan(self) -> Self {
        if !(self.lo.is_finite() && self.hi.is_finite())
            || self.hi - self.lo >= PI
            || self.holds_periodic(FRAC_PI_2, PI)
        {
            return Self::ENTIRE;
        }
        Self::new(self.lo.tan(), self.hi.tan()).widened(TRANSCENDENTAL_ULPS)
    }

    /// `tanh a`.
    pub fn tanh(self) -> Self {
        Self::new(self.lo.tanh(), self.hi.tanh()).widened(TRANSCENDENTAL_ULPS).clamped(-1.0, 1.0)
    }

    /// `|a|`, exact.
    pub fn abs(self) -> Self {
        Self::new(self.mignitude(), self.magnitude())
    }

    /// `min(a, b)`, exact.
    pub fn min(self, b: Self) -> Self {
        Self::new(self.lo.min(b.lo), self.hi.min(b.hi))
    }

    /// `max(a, b)`, exact.
    pub fn max(self, b: Self) -> Self {
        Self::new(self.lo.max(b.lo), self.hi.max(b.hi))
    }

    /// The slope of `|u|` given `u` and `du`: `du` where `u > 0`, `-du` where `u < 0`, either
    /// where `u` may be 0 (the one-sided derivatives).
    pub fn abs_slope(u: Self, du: Self) -> Self {
        if u.lo > 0.0 {
            du
        } else if u.hi < 0.0 {
            du.negated()
        } else {
            du.hull(du.negated())
        }
    }

    /// The slope of `min(a, b)` (`less = true`) or `max(a, b)`: `da` where `a` is the one taken,
    /// `db` where `b` is, either where they may tie.
    pub fn select_slope(less: bool, a: Self, b: Self, da: Self, db: Self) -> Self {
        let a_below = a.hi < b.lo;
        let b_below = b.hi < a.lo;
        match (less, a_below, b_below) {
            (true, true, _) | (false, _, true) => da,
            (true, _, true) | (false, true, _) => db,
            _ => da.hull(db),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Interval;

    /// Every function's interval over random intervals holds the point values inside them.
    #[test]
    fn each_function_holds_its_values_on_random_intervals() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        type Unary = (&'static str, fn(Interval) -> Interval, fn(f64) -> f64, f64);
        let unary: [Unary; 9] = [
            ("sin", Interval::sin, f64::sin, 40.0),
            ("cos", Interval::cos, f64::cos, 40.0),
            ("tan", Interval::tan, f64::tan, 4.0),
            ("tanh", Interval::tanh, f64::tanh, 5.0),
            ("exp", Interval::exp, f64::exp, 30.0),
            ("ln", Interval::ln, f64::ln, 30.0),
            ("sqrt", Interval::sqrt, f64::sqrt, 30.0),
            ("abs", Interval::abs, f64::abs, 30.0),
            ("cube", |a| a.powi(3), |v| v * v * v, 30.0),
        ];
        for (name, interval, point, scale) in unary {
            for _ in 0..5000 {
                let centre = scale * (2.0 * uniform() - 1.0);
                let half_width = scale * uniform() * uniform() * 0.5;
                let (lo, hi) = (centre - half_width, centre + half_width);
                let (lo, hi) =
                    if name == "ln" || name == "sqrt" { (lo.abs(), hi.abs().max(lo.abs())) } else { (lo, hi) };
                let box_ = Interval::new(lo, hi);
                let result = interval(box_);
                for i in 0..=16 {
                    let v = (lo + (hi - lo) * i as f64 / 16.0).clamp(lo, hi);
                    let value = point(v);
                    assert!(result.contains(value), "{name}({v}) = {value} outside {result:?} of {box_:?}");
                }
            }
        }
    }

    #[test]
    fn a_division_by_an_interval_holding_zero_knows_nothing() {
        assert_eq!(Interval::point(1.0).over(Interval::new(-1.0, 1.0)), Interval::ENTIRE);
        assert_eq!(Interval::new(-1.0, 2.0).ln(), Interval::ENTIRE);
        assert_eq!(Interval::new(0.0, 2.0).tan(), Interval::ENTIRE);
        assert_eq!(Interval::new(-3.0, 2.0).powi(2).lo, 0.0);
    }
}
