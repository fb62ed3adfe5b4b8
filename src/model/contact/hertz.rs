//! Hertzian elastic contact with viscous damping, for contacts between discs that are not
//! bonded: aggregate–aggregate, aggregate–steel and mastic–steel, and discs that meet after
//! a crack opened.
//!
//! Normal force (N), compression positive, for an overlap `δ > 0` (m):
//! `F_n = k_h δ^{3/2}` with `k_h = (4/3) E* √R*`, `1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂` (Pa)
//! and `R* = r₁ r₂ / (r₁ + r₂)` (m): the sphere formula, as PFC2D applies it to discs.
//! Stored energy `(2/5) k_h δ^{5/2}` (J); tangent stiffness `(3/2) k_h √δ` (N/m).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HertzLaw {
    /// `k_h` (N/m^{3/2}).
    pub k_h: f64,
}

impl HertzLaw {
    pub fn new(e1: f64, nu1: f64, e2: f64, nu2: f64, r1: f64, r2: f64) -> Self {
        let e_star = 1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2);
        let r_star = r1 * r2 / (r1 + r2);
        HertzLaw {
            k_h: 4.0 / 3.0 * e_star * r_star.sqrt(),
        }
    }

    /// Normal force (N) at overlap `delta` (m); zero when the discs do not touch.
    #[inline]
    pub fn force(&self, delta: f64) -> f64 {
        if delta > 0.0 {
            self.k_h * delta * delta.sqrt()
        } else {
            0.0
        }
    }

    #[inline]
    pub fn stored_energy(&self, delta: f64) -> f64 {
        if delta > 0.0 {
            0.4 * self.k_h * delta * delta * delta.sqrt()
        } else {
            0.0
        }
    }

    /// Tangent stiffness (N/m) at the overlap that carries `force` (N).
    pub fn stiffness_at_force(&self, force: f64) -> f64 {
        let delta = (force / self.k_h).powf(2.0 / 3.0);
        1.5 * self.k_h * delta.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_the_derivative_of_the_stored_energy() {
        let law = HertzLaw::new(30e9, 0.25, 200e9, 0.3, 0.75e-3, 0.75e-3);
        let delta = 2e-6;
        let h = 1e-10;
        let numeric = (law.stored_energy(delta + h) - law.stored_energy(delta - h)) / (2.0 * h);
        assert!((numeric - law.force(delta)).abs() < 1e-6 * law.force(delta));
        let f = law.force(delta);
        let k_numeric = (law.force(delta + h) - law.force(delta - h)) / (2.0 * h);
        assert!((law.stiffness_at_force(f) - k_numeric).abs() < 1e-6 * k_numeric);
    }
}
