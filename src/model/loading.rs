//! Displacement control of the top strip: a smooth start, then a constant rate.
//!
//! Over the ramp time `T = 2 s_r / V` (travel `s_r` at rate `V`) the speed rises as
//! `v(t) = V sin²(π t / (2T))`, whose travel over the ramp is exactly `s_r`; after it the
//! speed is `V`. A press accelerates its platen in the same way: a sudden start would send
//! a stress wave ringing through the specimen.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StripDrive {
    /// Final rate (m/s).
    pub rate: f64,
    /// Ramp duration (s); zero for an instant start.
    pub ramp_time: f64,
}

impl StripDrive {
    pub fn new(rate: f64, ramp_travel: f64) -> Self {
        StripDrive {
            rate,
            ramp_time: 2.0 * ramp_travel / rate,
        }
    }

    /// Strip speed at time `t` (m/s).
    pub fn speed(&self, t: f64) -> f64 {
        if t >= self.ramp_time {
            self.rate
        } else {
            let s = (std::f64::consts::FRAC_PI_2 * t / self.ramp_time).sin();
            self.rate * s * s
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_covers_its_travel_and_ends_at_the_rate() {
        let drive = StripDrive::new(4.58e-3, 0.1e-3);
        let n = 100_000;
        let dt = drive.ramp_time / n as f64;
        let travel: f64 = (0..n)
            .map(|k| drive.speed((k as f64 + 0.5) * dt) * dt)
            .sum();
        assert!((travel - 0.1e-3).abs() < 1e-12);
        assert_eq!(drive.speed(drive.ramp_time), 4.58e-3);
        assert!(drive.speed(0.0) == 0.0);
    }
}
