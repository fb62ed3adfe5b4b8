//! `itsdem bench`: stepping speed of the full contact model on a generated specimen.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::Serialize;

use crate::config::Config;
use crate::model::Simulation;

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Config file (default: configs/mdc19.toml).
    #[arg(default_value = "configs/mdc19.toml")]
    pub config: PathBuf,
    /// Override the disc diameter (mm) to bench finer or coarser discretisations.
    #[arg(long)]
    pub disc_diameter_mm: Option<f64>,
    /// Timed steps.
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
pub struct BenchReport {
    pub config: String,
    pub discs: usize,
    pub bonds: usize,
    pub threads: usize,
    pub steps: u64,
    pub seconds: f64,
    pub steps_per_s: f64,
    pub disc_steps_per_s: f64,
    pub ns_per_disc_step: f64,
    pub bytes_per_disc: f64,
}

/// Peak resident memory of this process (bytes), from /proc/self/status.
fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

pub fn bench(args: BenchArgs) -> Result<()> {
    let mut config = Config::load(&args.config)?;
    if let Some(d) = args.disc_diameter_mm {
        config.specimen.disc_diameter_mm = d;
        config = Config::from_toml(&config.to_toml(), &args.config)
            .context("--disc-diameter-mm makes the config invalid")?;
    }
    let before = peak_rss_bytes().unwrap_or(0);
    let mut sim = Simulation::new(&config.to_params(), config.seed)?;
    // Warm-up: load the specimen so that every contact law is active.
    let warm_up = (args.steps / 4).max(200);
    sim.advance(warm_up);
    let start = Instant::now();
    let done = sim.advance(args.steps);
    let seconds = start.elapsed().as_secs_f64();
    let after = peak_rss_bytes().unwrap_or(0);
    let discs = sim.disc_count();
    let report = BenchReport {
        config: args.config.display().to_string(),
        discs,
        bonds: sim.links().len(),
        threads: rayon::current_num_threads(),
        steps: done,
        seconds,
        steps_per_s: done as f64 / seconds,
        disc_steps_per_s: (discs as u64 * done) as f64 / seconds,
        ns_per_disc_step: seconds * 1e9 / (discs as u64 * done) as f64,
        bytes_per_disc: after.saturating_sub(before) as f64 / discs as f64,
    };
    if args.json {
        say!("{}", serde_json::to_string(&report)?);
    } else {
        say!(
            "{}: {} discs, {} bonds, {} threads: {:.0} steps/s, {:.3e} disc-steps/s, {:.1} ns/disc-step, {:.0} B/disc",
            report.config,
            report.discs,
            report.bonds,
            report.threads,
            report.steps_per_s,
            report.disc_steps_per_s,
            report.ns_per_disc_step,
            report.bytes_per_disc
        );
    }
    Ok(())
}
