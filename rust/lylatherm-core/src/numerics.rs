//! The run's numerics: the step `dt`, the run's length, the Wiener increments' generator, the
//! math library and the divergence bound (`docs/model.md`, sections 3 to 5), the `numerics`
//! block of the configuration table.

use crate::fields::define_blocks;

/// The numerics' rows of the configuration table, the `numerics` block (see [`crate::run_fields!`]).
#[macro_export]
#[doc(hidden)]
macro_rules! numerics_fields {
    ($callback:ident { $($rows:tt)* } $($rest:ident)*) => {
        $crate::chain_fields! { $callback { $($rows)*
            // -- the numerics: the step, the run's length, the generators, the math library, divergence (docs/model.md sections 3-5)
            @block numerics: NumericsConfig {
                dt: f64 = 1e-4, $crate::fields::Check::Positive(1.0), "Euler-Maruyama step dt (s).";
                t_f: f64 = 30.0, $crate::fields::Check::Positive(1e7), "Final time t_f (s).";
                published_step_count: bool = false, $crate::fields::Check::Any, "Run round(t_f / dt) - 1 updates instead of round(t_f / dt) (the published loop).";
                adaptive_substeps: usize = 0, $crate::fields::Check::Count(0, 20),
                    "Adaptive step: a step whose local stiffness test fails is split into up to 2^adaptive_substeps equal sub-steps, the Wiener increment refined by a Brownian bridge from its own stream (0: the fixed step dt; docs/model.md section 4).";
                noise_stream: $crate::randomness::NoiseStream = $crate::randomness::NoiseStream::Sequential, $crate::fields::Check::Any,
                    "The Wiener increments' generator: \"sequential\" (one normal after another: the default, and every figure recorded before the lanes stream) or \"lanes\" (eight lanes drawn several at a time: the same distribution, other numbers, the normals 1.8 to 2.6 times as fast; docs/model.md section 5).";
                math_library: $crate::math::MathLibrary = $crate::math::MathLibrary::System, $crate::fields::Check::Any,
                    "Where sin, cos, exp, ln and tanh come from: \"system\" (the platform's libm: the default, and every recorded figure) or \"portable\" (the libm crate compiled into the engine: the same bits on every platform and CPU, other numbers than the system's; docs/model.md section 5).";
                state_bound: f64 = 1e3, $crate::fields::Check::Positive(1e150), "A run diverges when |x| exceeds this bound (or anything stops being finite).";
            }
        } $($rest)* }
    };
}

crate::numerics_fields! { define_blocks {} }
