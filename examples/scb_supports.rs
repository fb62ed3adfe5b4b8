//! The measurements of docs/model.md §13 on a semi-circular bending config: one run to its
//! stop, on one thread, with the supports mounted as asked, and the figures that tell a
//! quasi-static bending test from one that slips.
//!
//!     cargo run --release --example scb_supports -- CONFIG SEED turning|fixed [DISC_MM]
//!
//! prints one line: the peak (N) and the travel at it (mm), G_f (J/m²), |m| (N/mm) and FI, and
//! before the peak, over the history rows whose load is above a fifth of the peak: the largest
//! load imbalance between the two supports |L − R| / (L + R) (their reactions averaged over
//! each row's steps, as the rig averages the load), the largest kinetic / strain energy
//! ratio, the largest fall of the load below an earlier row's as a fraction of the peak (a
//! shoulder), and the largest crack-mouth opening between two rows (mm).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use itsdem::config::{Config, ScbSupports};
use itsdem::model::Simulation;

/// Rows before the peak below this fraction of the peak load are left out of the ratios.
const FROM_LOAD_FRACTION: f64 = 0.2;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, seed, supports, rest @ ..] = args.as_slice() else {
        bail!("usage: scb_supports CONFIG SEED turning|fixed [DISC_MM]");
    };
    let mut config = Config::load(&PathBuf::from(path))?;
    config.seed = seed.parse().context("SEED")?;
    let scb = config
        .test
        .scb
        .as_mut()
        .context("the config is not a semi-circular bending test")?;
    scb.supports = match supports.as_str() {
        "turning" => ScbSupports::Turning,
        "fixed" => ScbSupports::Fixed,
        other => bail!("supports must be turning or fixed, not {other:?}"),
    };
    if let Some(d) = rest.first() {
        config.specimen.disc_diameter_mm = d.parse().context("DISC_MM")?;
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut sim = Simulation::new(&config.to_params(), config.seed)?;
    // Per history row: the two supports' reactions averaged over the row's steps (N).
    let mut supports_per_row: Vec<(f64, f64)> = Vec::new();
    let (mut left, mut right, mut samples) = (0.0, 0.0, 0u32);
    pool.install(|| {
        while !sim.is_finished() {
            sim.advance(1);
            let forces = sim.fixture_forces();
            left -= forces[1].y;
            right -= forces[2].y;
            samples += 1;
            if sim.history().len() > supports_per_row.len() {
                let n = f64::from(samples);
                supports_per_row.push((left / n, right / n));
                (left, right, samples) = (0.0, 0.0, 0);
            }
        }
    });
    let history = sim.history();
    let peak = sim.peak();
    let at_peak = history
        .iter()
        .position(|r| r.step == peak.step)
        .context("no history row at the peak")?;
    let rising = || {
        history[..=at_peak]
            .iter()
            .zip(&supports_per_row)
            .filter(|(r, _)| r.load_top_n > FROM_LOAD_FRACTION * peak.load_n)
    };
    let imbalance = rising()
        .map(|(_, (l, r))| (l - r).abs() / (l + r))
        .fold(0.0, f64::max);
    let kinetic = rising()
        .map(|(r, _)| r.kinetic_j / r.strain_energy_j)
        .fold(0.0, f64::max);
    let (mut highest, mut fall) = (0.0f64, 0.0f64);
    for row in &history[..=at_peak] {
        highest = highest.max(row.load_top_n);
        fall = fall.max(highest - row.load_top_n);
    }
    let jump = history[..=at_peak]
        .windows(2)
        .map(|w| w[1].horizontal_deformation_mm - w[0].horizontal_deformation_mm)
        .fold(0.0, f64::max);
    let summary = sim.summary(0.0, "");
    let figures = summary
        .scb
        .and_then(|s| s.figures)
        .context("the load did not fall after the peak")?;
    println!(
        "{supports} seed {seed}: peak {:.2} N at {:.3} mm, G_f {:.0} J/m2, |m| {:.1} N/mm, FI {:.2}, \
         imbalance {:.1} %, kinetic/strain {:.2} %, fall {:.2} % of the peak, CMOD jump {:.4} mm, \
         {} steps",
        figures.peak_load_n,
        peak.top_displacement_m * 1e3,
        figures.gf_j_m2,
        figures.slope_n_per_mm,
        figures.flexibility_index,
        100.0 * imbalance,
        100.0 * kinetic,
        100.0 * fall / peak.load_n,
        jump,
        sim.steps()
    );
    Ok(())
}
