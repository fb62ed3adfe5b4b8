//! Where an ITS specimen carries the strips' load, before and after it splits: one run to its
//! stop on one thread, printing every `STEP_MM` of travel the forces that cross the loaded
//! diameter (x = 0) and the horizontal mid-plane (y = 0).
//!
//!     cargo run --release --example split_anatomy -- CONFIG SEED [DISC_MM] [STEP_MM] [DUMP_DIR]
//!
//! Each line: travel (mm), the history's averaged load (N), broken links, the horizontal
//! tension and compression (N) across x = 0, and the net vertical force (N, negative in
//! compression) across y = 0 in eight bands of x, each D/8 wide, from left to right, then the
//! part of that vertical force carried by unbonded (Hertz) contacts and the specimen's width
//! (mm) at mid-height, from its leftmost to its rightmost disc centre within 3 mm of y = 0. A pair
//! crosses a cut when its two bodies lie on either side of it (an aggregate particle by its
//! centroid: a rigid particle carries its share of the cut inside itself), so the bands add up
//! to the load. With DUMP_DIR, every line also writes DUMP_DIR/state-TRAVEL.csv: each link's
//! two disc centres (mm), damage, whether it is broken, and its normal force (N, tension
//! positive).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use glam::DVec2;
use itsdem::config::Config;
use itsdem::model::material::Material;
use itsdem::model::Simulation;

const BANDS: usize = 8;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, seed, rest @ ..] = args.as_slice() else {
        bail!("usage: split_anatomy CONFIG SEED [DISC_MM] [STEP_MM] [DUMP_DIR]");
    };
    let mut config = Config::load(&PathBuf::from(path))?;
    config.seed = seed.parse().context("SEED")?;
    if let Some(d) = rest.first() {
        config.specimen.disc_diameter_mm = d.parse().context("DISC_MM")?;
    }
    let step_mm: f64 = match rest.get(1) {
        Some(s) => s.parse().context("STEP_MM")?,
        None => 0.02,
    };
    let dump = rest.get(2).map(PathBuf::from);
    let radius = config.specimen.diameter_mm * 0.5e-3;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut sim = Simulation::new(&config.to_params(), config.seed)?;
    let mut next_mm = step_mm;
    println!(
        "travel_mm load_n broken tension_x_n compression_x_n vertical_bands_n contacts_y_n width_mm"
    );
    pool.install(|| -> Result<()> {
        while !sim.is_finished() {
            sim.advance(1);
            let travel = sim.top_displacement() * 1e3;
            if travel < next_mm {
                continue;
            }
            next_mm += step_mm;
            let (mut tension, mut compression) = (0.0, 0.0);
            let mut bands = [0.0; BANDS];
            let mut by_contacts = 0.0;
            let sides = body_sides(&sim);
            // (first disc, second disc, is an unbonded contact), in pair_forces' order.
            let pairs = sim.links().iter().map(|l| (l.i, l.j, false));
            let pairs = pairs.chain(sim.contacts().iter().map(|c| (c.i, c.j, true)));
            for ((i, j, is_contact), (pi, pj, on_j)) in pairs.zip(sim.pair_forces()) {
                let (xi, xj) = (sides[i as usize], sides[j as usize]);
                if xi.x.signum() != xj.x.signum() {
                    let across = -(xj.x - xi.x).signum() * on_j.x;
                    if across > 0.0 {
                        tension += across;
                    } else {
                        compression += across;
                    }
                }
                if xi.y.signum() != xj.y.signum() {
                    let x = 0.5 * (pi.x + pj.x);
                    let band = (((x + radius) / (2.0 * radius)) * BANDS as f64).floor();
                    let band = band.clamp(0.0, (BANDS - 1) as f64) as usize;
                    let vertical = -(xj.y - xi.y).signum() * on_j.y;
                    bands[band] += vertical;
                    if is_contact {
                        by_contacts += vertical;
                    }
                }
            }
            if let Some(dir) = &dump {
                dump_state(&sim, &dir.join(format!("state-{travel:.3}.csv")))?;
            }
            let load = sim.history().last().map_or(0.0, |r| r.load_top_n);
            let bands: Vec<String> = bands.iter().map(|f| format!("{f:.1}")).collect();
            println!(
                "{travel:.3} {load:.2} {} {tension:.1} {compression:.1} {} {by_contacts:.1} {:.3}",
                sim.broken().total(),
                bands.join(" "),
                mid_height_width(&sim) * 1e3
            );
        }
        Ok(())
    })
}

/// The point that says on which side of a cut a disc lies: its aggregate particle's centroid
/// for an aggregate disc (a rigid particle carries its share of the cut inside itself), else
/// its own centre.
fn body_sides(sim: &Simulation) -> Vec<DVec2> {
    let particles = sim.engine().particle_of();
    let count = particles.iter().flatten().map(|&p| p as usize + 1).max();
    let mut sums = vec![(DVec2::ZERO, 0.0); count.unwrap_or(0)];
    for (x, p) in sim.positions().iter().zip(particles) {
        if let Some(p) = p {
            sums[*p as usize].0 += *x;
            sums[*p as usize].1 += 1.0;
        }
    }
    sim.positions()
        .iter()
        .zip(particles)
        .map(|(x, p)| match p {
            Some(p) => sums[*p as usize].0 / sums[*p as usize].1,
            None => *x,
        })
        .collect()
}

/// The specimen's width at mid-height (m): from its leftmost to its rightmost disc centre
/// within 3 mm of y = 0.
fn mid_height_width(sim: &Simulation) -> f64 {
    let specimen = sim.positions().iter().zip(sim.materials());
    let mid = specimen.filter(|(x, m)| **m != Material::Steel && x.y.abs() < 3e-3);
    let (left, right) = mid.fold((f64::MAX, f64::MIN), |(l, r), (x, _)| {
        (l.min(x.x), r.max(x.x))
    });
    right - left
}

/// Every link's two disc centres (mm), damage and normal force (N, tension positive).
fn dump_state(sim: &Simulation, path: &std::path::Path) -> Result<()> {
    use std::fmt::Write;
    let mut out = String::from("xi,yi,xj,yj,damage,broken,normal_n\n");
    for (link, (a, b, on_j)) in sim.links().iter().zip(sim.pair_forces()) {
        let normal = -on_j.dot((b - a).normalize());
        let broken = u8::from(link.status != itsdem::model::links::BondStatus::Intact);
        writeln!(
            out,
            "{:.4},{:.4},{:.4},{:.4},{:.4},{broken},{normal:.4}",
            a.x * 1e3,
            a.y * 1e3,
            b.x * 1e3,
            b.y * 1e3,
            link.damage.damage()
        )?;
    }
    std::fs::write(path, out).with_context(|| format!("cannot write {}", path.display()))
}
