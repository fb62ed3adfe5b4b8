//! Criterion benchmarks: a whole step of the smoke and the MDC-19 specimens, and the two pair
//! kernels (links and Hertz contacts) on a loaded MDC-19 specimen.

use criterion::{criterion_group, criterion_main, Criterion};
use itsdem::config::Config;
use itsdem::model::links::Kinematics;
use itsdem::model::measure::StepDissipation;
use itsdem::model::Simulation;

fn loaded(config: &str, steps: u64) -> Simulation {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(config);
    let config = Config::load(&path).expect("shipped config");
    let mut sim = Simulation::new(&config.to_params(), 1).expect("specimen");
    sim.advance(steps);
    sim
}

fn step(c: &mut Criterion) {
    for (name, config) in [
        ("smoke", "configs/smoke.toml"),
        ("mdc19", "configs/mdc19.toml"),
    ] {
        let mut sim = loaded(config, 2000);
        c.bench_function(&format!("step/{name}"), |b| b.iter(|| sim.advance(1)));
    }
}

fn kernels(c: &mut Criterion) {
    let sim = loaded("configs/mdc19.toml", 20_000);
    let kin = Kinematics {
        positions: sim.positions(),
        velocities: sim.velocities(),
        spins: sim.spins(),
        radius: sim.radius,
        dt: sim.dt,
    };
    let mut links = sim.links().to_vec();
    let laws = sim.laws.clone();
    c.bench_function("kernel/links", |b| {
        b.iter(|| {
            let mut ledger = StepDissipation::default();
            for link in links.iter_mut() {
                std::hint::black_box(link.advance(
                    &laws.link[link.kind as usize],
                    &kin,
                    &mut ledger,
                ));
            }
            ledger.viscous
        })
    });
    let mut contacts = sim.contacts().to_vec();
    c.bench_function("kernel/contacts", |b| {
        b.iter(|| {
            let mut ledger = StepDissipation::default();
            for contact in contacts.iter_mut() {
                std::hint::black_box(contact.advance(
                    &laws.contact[contact.law as usize],
                    &kin,
                    &mut ledger,
                ));
            }
            ledger.damping
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = step, kernels
}
criterion_main!(benches);
