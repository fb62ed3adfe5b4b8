//! Whether a run's state is still a solution of its test or has diverged: a few aggregates
//! of the state, checked once per batch of steps (never per disc per step). An unstable
//! explicit integration shows itself in three ways, any of which ends the run:
//!
//! - a number that is no longer finite (a position, a velocity, an energy);
//! - discs flung out of the specimen: more than [`ESCAPED_LIMIT`] of them lie farther than
//!   [`ESCAPE_DISTANCE`] specimen diameters from its centre. A split specimen may shed a few
//!   loose discs that drift away on the velocity they had when their last link broke (the
//!   fragments that fall off a laboratory's specimen); that is not a divergence, and those
//!   discs fly on harmlessly. A blow-up sends a crowd;
//! - energy out of nothing: what the specimen holds and has dissipated exceeds
//!   [`ENERGY_LIMIT`] times the work the strips did on it (plus a floor of
//!   [`ENERGY_FLOOR`] of the energy that would split the specimen along a diameter, so
//!   that rounding at rest is never taken for growth). The ledger balances to a fraction
//!   of a per cent in a sound run (tests/energy_ledger.rs).
//!
//! Pure: it reads what it is given and says what is wrong.

use std::fmt;

/// The distance from the specimen's centre (the origin), in specimen diameters, beyond which
/// a disc has left the specimen.
pub const ESCAPE_DISTANCE: f64 = 1.5;
/// The fraction of the discs that may have left the specimen before the run is diverged.
pub const ESCAPED_LIMIT: f64 = 0.01;
/// How far the energy accounted for may exceed the work in.
pub const ENERGY_LIMIT: f64 = 2.0;
/// The energy floor, as a fraction of the fracture energy of one diameter.
pub const ENERGY_FLOOR: f64 = 1e-3;

/// The aggregates the checks read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vitals {
    pub step: u64,
    /// Work the fixtures did on the specimen (J).
    pub work_in_j: f64,
    /// Kinetic and strain energy now (J).
    pub stored_j: f64,
    /// Energy dissipated so far: fracture, viscous, damping, friction (J).
    pub dissipated_j: f64,
    /// Every disc of the run, the fixtures' included.
    pub discs: usize,
    /// The discs farther than [`ESCAPE_DISTANCE`] specimen diameters from the specimen's
    /// centre, or at a distance that is not a number.
    pub escaped: usize,
    /// Whether every position and velocity is finite.
    pub finite: bool,
    /// Normal fracture energy of a bond times the diameter and thickness of the specimen (J).
    pub split_energy_j: f64,
}

/// What diverged, and at which step.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    pub step: u64,
    pub what: String,
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "diverged at step {}: {}", self.step, self.what)
    }
}

impl std::error::Error for Divergence {}

/// Checks the vitals of a state; the first problem found, if any.
pub fn check(v: &Vitals) -> Result<(), Divergence> {
    let diverged = |what: String| Err(Divergence { step: v.step, what });
    let energies = [v.work_in_j, v.stored_j, v.dissipated_j];
    if !v.finite || energies.iter().any(|e| !e.is_finite()) {
        return diverged(
            "a position, velocity or energy is no longer a finite number: the integration \
             is unstable"
                .to_string(),
        );
    }
    if v.escaped as f64 > ESCAPED_LIMIT * v.discs as f64 {
        return diverged(format!(
            "discs have left the specimen: {} of its {} discs lie farther than \
             {ESCAPE_DISTANCE} specimen diameters from its centre (at most {} % may, as loose \
             fragments)",
            v.escaped,
            v.discs,
            ESCAPED_LIMIT * 100.0
        ));
    }
    let accounted = v.stored_j + v.dissipated_j;
    let allowed = ENERGY_LIMIT * v.work_in_j.max(0.0) + ENERGY_FLOOR * v.split_energy_j;
    if accounted > allowed {
        return diverged(format!(
            "energy grows without work: the specimen holds and has dissipated {accounted:.3e} J, \
             but the strips did only {:.3e} J of work on it",
            v.work_in_j
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sound() -> Vitals {
        Vitals {
            step: 1200,
            work_in_j: 1e-3,
            stored_j: 4e-4,
            dissipated_j: 5e-4,
            discs: 1000,
            escaped: 0,
            finite: true,
            split_energy_j: 0.0132,
        }
    }

    #[test]
    fn a_sound_state_passes_and_each_sign_of_divergence_is_named() {
        assert_eq!(check(&sound()), Ok(()));
        let at_rest = Vitals {
            work_in_j: 0.0,
            stored_j: 1e-12,
            dissipated_j: 0.0,
            ..sound()
        };
        assert_eq!(check(&at_rest), Ok(()), "rounding at rest is not growth");
        let what = |v: Vitals| check(&v).unwrap_err().to_string();
        let nan = what(Vitals {
            finite: false,
            ..sound()
        });
        assert!(
            nan.starts_with("diverged at step 1200: a position"),
            "{nan}"
        );
        let inf = what(Vitals {
            stored_j: f64::INFINITY,
            ..sound()
        });
        assert!(inf.contains("finite"), "{inf}");
        let shed = Vitals {
            escaped: 10,
            ..sound()
        };
        assert_eq!(
            check(&shed),
            Ok(()),
            "a few loose fragments are not a divergence"
        );
        let flown = what(Vitals {
            escaped: 11,
            ..sound()
        });
        assert!(flown.contains("11 of its 1000 discs"), "{flown}");
        let created = what(Vitals {
            stored_j: 0.29,
            ..sound()
        });
        assert!(created.contains("energy grows without work"), "{created}");
    }
}
