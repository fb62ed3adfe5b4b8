//! Checkpoint size and the time to encode, write (atomically, with fsync) and verify one, for
//! the default 101.6 mm specimen (configs/mdc19.toml). Run with `cargo bench --bench checkpoint`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use itsdem::config::Config;
use itsdem::daemon::checkpoint;
use itsdem::model::Simulation;

fn mdc19() -> (Simulation, String) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/mdc19.toml");
    let config = Config::load(&path).expect("configs/mdc19.toml loads");
    let mut sim = Simulation::new(&config.to_params(), config.seed).expect("the specimen builds");
    sim.advance(200);
    (sim, config.hash())
}

fn checkpoints(c: &mut Criterion) {
    let (sim, hash) = mdc19();
    let bytes = checkpoint::encode(&sim, &hash, 0.0).unwrap();
    println!(
        "mdc19 checkpoint: {} discs, {} bonds, {} contacts: {} bytes ({:.2} MB)",
        sim.disc_count(),
        sim.links().len(),
        sim.contacts().len(),
        bytes.len(),
        bytes.len() as f64 / 1e6
    );
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("checkpoint_mdc19");
    group.sample_size(20);
    group.bench_function("encode", |b| {
        b.iter(|| checkpoint::encode(&sim, &hash, 0.0).unwrap())
    });
    group.bench_function("encode_and_write_atomically", |b| {
        b.iter(|| {
            let bytes = checkpoint::encode(&sim, &hash, 0.0).unwrap();
            checkpoint::write(dir.path(), &bytes).unwrap()
        })
    });
    let path = checkpoint::list(dir.path()).unwrap().pop().unwrap().1;
    group.bench_function("read_and_verify", |b| {
        b.iter(|| checkpoint::load(&path, &hash, sim.seed).unwrap())
    });
    group.finish();
}

criterion_group!(benches, checkpoints);
criterion_main!(benches);
