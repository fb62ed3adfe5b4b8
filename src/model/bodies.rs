//! Rigid bodies and their velocity-Verlet integration (paper eqs. 4–11).
//!
//! Every free mastic disc is a body of its own; each coarse aggregate particle is one rigid
//! body made of the discs it covers (a clump), so the aggregate's stiffness never limits the
//! time step; each loading strip is a kinematic body moving at a prescribed velocity.
//!
//! One step: `v ← v + ½ a Δt`, `x ← x + v Δt` (the same for spin and angle), forces at the new
//! positions, then `v ← v + ½ a Δt` with the new accelerations. The force gather ends each
//! step with that second half kick and at once takes the next step's first half kick and
//! drift, which saves a pass over the bodies per step. Between steps a body therefore holds
//! its position and angle at the start of the next step, and its velocity, spin and
//! accelerations at the end of the last one; [`BodyState::half_kicked`] gives the half-step
//! velocity and spin that the next step's forces see.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// The moving state of one body (see the module notes for the time each field refers to).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyState {
    pub position: DVec2,
    pub velocity: DVec2,
    pub angle: f64,
    pub spin: f64,
    pub acceleration: DVec2,
    pub angular_acceleration: f64,
    /// (cos θ, sin θ) of the present angle.
    pub rotation: DVec2,
}

impl BodyState {
    /// Velocity and spin half a step on: `v + ½ a Δt`, `ω + ½ α Δt`.
    #[inline]
    pub fn half_kicked(&self, dt: f64) -> (DVec2, f64) {
        (
            self.velocity + 0.5 * dt * self.acceleration,
            self.spin + 0.5 * dt * self.angular_acceleration,
        )
    }

    /// The next step's first half kick and drift: `x ← x + (v + ½ a Δt) Δt`, the same for the
    /// angle; the stored velocity stays that at the end of the step.
    #[inline]
    pub fn drift(&mut self, dt: f64, rotates: bool) {
        let (velocity, spin) = self.half_kicked(dt);
        self.position += dt * velocity;
        self.angle += dt * spin;
        if rotates {
            self.rotation = DVec2::from_angle(self.angle);
        }
    }
}

/// The constant properties of one body.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyProperties {
    /// Scaled mass and moment of inertia (kg, kg·m²).
    pub mass: f64,
    pub inertia: f64,
    /// Zero for kinematic bodies (the fixtures), whose motion their lab test prescribes; the
    /// inverse inertia is not zero for a fixture that turns freely on its axle.
    pub inv_mass: f64,
    pub inv_inertia: f64,
    /// More than one disc: member positions depend on the angle.
    pub is_clump: bool,
}

impl BodyProperties {
    /// Whether the body's translation is prescribed (a fixture).
    pub fn is_kinematic(&self) -> bool {
        self.inv_mass == 0.0
    }

    /// Whether forces move the body at all: a free body, or a fixture turning on its axle.
    pub fn responds(&self) -> bool {
        self.inv_mass != 0.0 || self.inv_inertia != 0.0
    }
}

/// Kinetic energy (J) of the bodies that forces move: translation plus rotation of the free
/// bodies, and rotation of the fixtures that turn on their axles.
pub fn kinetic_energy(states: &[BodyState], props: &[BodyProperties]) -> f64 {
    states
        .iter()
        .zip(props)
        .filter(|(_, p)| p.responds())
        .map(|(s, p)| {
            let translation = if p.is_kinematic() {
                0.0
            } else {
                0.5 * p.mass * s.velocity.length_squared()
            };
            translation + 0.5 * p.inertia * s.spin * s.spin
        })
        .sum()
}

/// Cundall's local damping: each component of the resultant is reduced by `α |F|` against
/// the velocity.
#[inline]
pub fn local_damping(force: DVec2, velocity: DVec2, alpha: f64) -> DVec2 {
    let damp = |f: f64, v: f64| {
        if v == 0.0 {
            f
        } else {
            f - alpha * f.abs() * v.signum()
        }
    };
    DVec2::new(damp(force.x, velocity.x), damp(force.y, velocity.y))
}
