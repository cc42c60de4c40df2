//! The elementary functions of the closed loop (`sin`, `cos`, `exp`, `ln`, `log2`, `tanh`, and for
//! plants declared as expressions `tan` and `pow`): from the
//! platform's libm, or from a portable one written in Rust (the configuration field
//! `math_library`).
//!
//! The engine's own arithmetic is IEEE basic operations without fused multiply-add, the same
//! bits everywhere. What is left to the platform is its libm, which the plants, the
//! references, the scenario ingredients, the tanh activation and the normals' rare slow paths
//! call. A libm may round a few arguments differently from another (glibc even chooses its code
//! by the CPU: with its AVX2/FMA variants masked, 3 of `check_fingerprint.py`'s 13 runs move), and
//! a stochastic run amplifies one last-bit difference into other numbers. So:
//!
//! - [`MathLibrary::System`] (the default): `f64::sin` and the rest, the platform's libm. Every
//!   recorded figure was measured with it, on this project's machine (glibc, x86-64 with FMA).
//! - [`MathLibrary::Portable`]: the `libm` crate, a Rust port of musl's libm made of IEEE basic
//!   operations, compiled into the engine, so that a seed gives the same bits on every platform
//!   and CPU. Its results differ from glibc's in the last bit for some arguments, so its runs
//!   are other numbers of the same model.

use crate::fields::named_enum;

/// Where the elementary functions come from (the configuration field `math_library`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum MathLibrary {
    /// The platform's libm (`f64::sin`, ...): the default, and every recorded figure.
    #[default]
    System,
    /// The `libm` crate, compiled into the engine: the same bits on every platform.
    Portable,
}

named_enum!(MathLibrary, "math_library", {
    MathLibrary::System => "system",
    MathLibrary::Portable => "portable",
});

impl MathLibrary {
    /// `sin x`.
    #[inline(always)]
    pub fn sin(self, x: f64) -> f64 {
        match self {
            Self::System => x.sin(),
            Self::Portable => libm::sin(x),
        }
    }

    /// `cos x`.
    #[inline(always)]
    pub fn cos(self, x: f64) -> f64 {
        match self {
            Self::System => x.cos(),
            Self::Portable => libm::cos(x),
        }
    }

    /// `e^x`.
    #[inline(always)]
    pub fn exp(self, x: f64) -> f64 {
        match self {
            Self::System => x.exp(),
            Self::Portable => libm::exp(x),
        }
    }

    /// `ln x`.
    #[inline(always)]
    pub fn ln(self, x: f64) -> f64 {
        match self {
            Self::System => x.ln(),
            Self::Portable => libm::log(x),
        }
    }

    /// `tanh x`.
    #[inline(always)]
    pub fn tanh(self, x: f64) -> f64 {
        match self {
            Self::System => x.tanh(),
            Self::Portable => libm::tanh(x),
        }
    }

    /// `tan x`.
    #[inline(always)]
    pub fn tan(self, x: f64) -> f64 {
        match self {
            Self::System => x.tan(),
            Self::Portable => libm::tan(x),
        }
    }

    /// `x^y` for real `y`.
    #[inline(always)]
    pub fn pow(self, x: f64, y: f64) -> f64 {
        match self {
            Self::System => x.powf(y),
            Self::Portable => libm::pow(x, y),
        }
    }

    /// `log2 x`.
    #[inline(always)]
    pub fn log2(self, x: f64) -> f64 {
        match self {
            Self::System => x.log2(),
            Self::Portable => libm::log2(x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::MathLibrary::{Portable, System};

    /// Distance in units in the last place between two finite doubles of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "{a} and {b}");
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// The portable functions agree with the platform's libm (an independent implementation)
    /// within one unit in the last place (two for tanh) over the arguments the engine meets,
    /// and exactly on most of them.
    #[test]
    fn portable_functions_agree_with_the_system_libm() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        type Function = (&'static str, fn(super::MathLibrary, f64) -> f64, f64, f64, u64);
        let functions: [Function; 8] = [
            ("sin", |m, x| m.sin(x), -200.0, 200.0, 1),
            ("cos", |m, x| m.cos(x), -200.0, 200.0, 1),
            ("exp", |m, x| m.exp(x), -700.0, 700.0, 1),
            ("ln", |m, x| m.ln(x.exp()), -700.0, 700.0, 1),
            ("log2", |m, x| m.log2(x.exp()), -700.0, 700.0, 1),
            ("tanh", |m, x| m.tanh(x), -25.0, 25.0, 2),
            ("tan", |m, x| m.tan(x), -1.5, 1.5, 1),
            ("pow", |m, x| m.pow(x.abs() + 0.01, 1.7), -100.0, 100.0, 1),
        ];
        for (name, f, low, high, tolerance) in functions {
            let mut exact = 0;
            let count = 20_000;
            for _ in 0..count {
                let x = low + (high - low) * uniform();
                let (a, b) = (f(System, x), f(Portable, x));
                assert!(ulps(a, b) <= tolerance, "{name}({x}): system {a:e}, portable {b:e}");
                exact += (a == b) as usize;
            }
            // Measured: exp 91%, sin and cos 97%, tanh 98%, ln and log2 almost all.
            assert!(exact * 100 > 85 * count, "{name}: only {exact} of {count} equal");
        }
    }

    #[test]
    fn names() {
        assert_eq!(super::MathLibrary::from_name("portable").unwrap(), Portable);
        assert_eq!(System.name(), "system");
        assert!(super::MathLibrary::from_name("musl").is_err());
    }
}
