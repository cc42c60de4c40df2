//! The projection operators that keep `theta` bounded (eq. projection definition, Lemma 1) and
//! the post-step safeguard.
//!
//! Both operators here have the form `proj(m) = m - beta theta` for a scalar `beta` that depends
//! on `theta`, `|theta|^2` and `theta . m`; the stepper applies them fused with the update, so
//! this module only computes `beta`.

/// Which projection the update law uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ProjectionKind {
    /// Krstic et al. (E.4) with the boundary layer `eps`: for `P(theta) = |theta|^2 - theta_bar^2`,
    /// `proj(m) = m` when `P < 0` or `grad P . m <= 0`, else
    /// `m - h (grad P . m) grad P / |grad P|^2`, `h = min(1, P / eps)` (the paper).
    Krstic,
    /// The published code: `m` when `|theta| <= theta_bar`, else
    /// `m - (1 - theta_bar / |theta|) (m . theta / |theta|^2) theta` (`docs/model.md`, section 2,
    /// item 7).
    RadialShrink,
}

crate::fields::named_enum!(ProjectionKind, "projection", {
    ProjectionKind::Krstic => "krstic",
    ProjectionKind::RadialShrink => "radial-shrink" | "radial_shrink",
});

impl ProjectionKind {
    /// Whether the operator can differ from the identity at `|theta|^2 = theta_sq`. Where it
    /// cannot, the stepper skips the dot products.
    #[inline(always)]
    pub fn may_act(self, theta_sq: f64, theta_bar: f64) -> bool {
        theta_sq > theta_bar * theta_bar
    }

    /// The `beta` of `proj(m) = m - beta theta` given `theta . m` and `|theta|^2`.
    /// `eps` is the boundary-layer width `eps_rel theta_bar^2`.
    #[inline(always)]
    pub fn beta(self, theta_dot_m: f64, theta_sq: f64, theta_bar: f64, eps: f64) -> f64 {
        match self {
            Self::Krstic => {
                let p = theta_sq - theta_bar * theta_bar;
                if p < 0.0 || theta_dot_m <= 0.0 {
                    0.0
                } else {
                    (p / eps).min(1.0) * theta_dot_m / theta_sq
                }
            }
            Self::RadialShrink => {
                let norm = theta_sq.sqrt();
                if norm <= theta_bar {
                    0.0
                } else {
                    (1.0 - theta_bar / norm) * theta_dot_m / theta_sq
                }
            }
        }
    }
}

/// Applies `proj(m) = m - beta theta` to an explicit vector (tests and users; the stepper fuses it).
pub fn project(kind: ProjectionKind, theta: &[f64], m: &[f64], theta_bar: f64, eps: f64, out: &mut [f64]) {
    let theta_sq = crate::network::dot(theta, theta);
    let beta = if kind.may_act(theta_sq, theta_bar) {
        kind.beta(crate::network::dot(theta, m), theta_sq, theta_bar, eps)
    } else {
        0.0
    };
    for ((o, mi), ti) in out.iter_mut().zip(m).zip(theta) {
        *o = mi - beta * ti;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::dot;

    fn radial(norm: f64, n: usize) -> Vec<f64> {
        let v: Vec<f64> = (0..n).map(|i| ((i as f64) * 1.3).sin() + 0.1).collect();
        let s = norm / dot(&v, &v).sqrt();
        v.iter().map(|x| x * s).collect()
    }

    #[test]
    fn identity_inside_the_ball() {
        let theta = radial(99.0, 20);
        let m: Vec<f64> = theta.iter().map(|t| 3.0 * t + 1.0).collect();
        let mut out = vec![0.0; 20];
        for kind in [ProjectionKind::Krstic, ProjectionKind::RadialShrink] {
            project(kind, &theta, &m, 100.0, 1000.0, &mut out);
            assert_eq!(out, m);
        }
    }

    #[test]
    fn krstic_removes_the_outward_component_on_the_outer_edge() {
        // |theta|^2 = theta_bar^2 + eps: h = 1, so the outward component is removed entirely.
        let (theta_bar, eps): (f64, f64) = (100.0, 1000.0);
        let theta = radial((theta_bar * theta_bar + eps).sqrt(), 20);
        let m: Vec<f64> = (0..20).map(|i| (i as f64).cos() + 0.5).collect();
        assert!(dot(&theta, &m) > 0.0);
        let mut out = vec![0.0; 20];
        project(ProjectionKind::Krstic, &theta, &m, theta_bar, eps, &mut out);
        assert!(dot(&theta, &out).abs() < 1e-9 * dot(&theta, &m));
        // Halfway through the layer, half of it is removed.
        let mid = radial((theta_bar * theta_bar + 0.5 * eps).sqrt(), 20);
        project(ProjectionKind::Krstic, &mid, &m, theta_bar, eps, &mut out);
        assert!((dot(&mid, &out) - 0.5 * dot(&mid, &m)).abs() < 1e-9 * dot(&mid, &m).abs());
        // An inward direction passes unchanged.
        let inward: Vec<f64> = m.iter().map(|v| -v).collect();
        let inward = if dot(&theta, &inward) <= 0.0 { inward } else { m.clone() };
        project(ProjectionKind::Krstic, &theta, &inward, theta_bar, eps, &mut out);
        assert_eq!(out, inward);
    }

    #[test]
    fn radial_shrink_matches_its_formula() {
        let theta = radial(150.0, 10);
        let m: Vec<f64> = (0..10).map(|i| i as f64 - 3.0).collect();
        let mut out = vec![0.0; 10];
        project(ProjectionKind::RadialShrink, &theta, &m, 100.0, 1000.0, &mut out);
        let k = (1.0 - 100.0 / 150.0) * dot(&m, &theta) / (150.0 * 150.0);
        for i in 0..10 {
            assert!((out[i] - (m[i] - k * theta[i])).abs() < 1e-12);
        }
    }
}
