//! A specimen whose thickness holds several slices of independent mesostructure
//! (`specimen.slices`): each slice is the one-slice specimen of its own seed, no slice touches
//! another, identical slices carry identical loads, and one slice is the plain specimen.

mod common;

use itsdem::config::Config;
use itsdem::model::material::Material;
use itsdem::model::specimen::{generate, slice_seed};
use itsdem::model::Simulation;

fn with_slices(mut config: Config, slices: u32) -> Config {
    config.specimen.slices = Some(slices);
    config
}

#[test]
fn each_slice_is_the_one_slice_specimen_of_its_own_seed() {
    let plain = common::smoke_config().to_params();
    let stacked = with_slices(common::smoke_config(), 3).to_params();
    let seed = 9;
    let specimen = generate(&stacked, seed).unwrap();
    let steel = |s: &itsdem::model::specimen::Specimen| -> usize {
        s.fixtures.iter().map(|f| f.discs.len()).sum()
    };
    let mut base = 0;
    for k in 0..3u32 {
        let alone = generate(&plain, slice_seed(seed, k)).unwrap();
        let discs = alone.positions.len() - steel(&alone);
        let range = base..base + discs;
        assert_eq!(
            &specimen.positions[range.clone()],
            &alone.positions[..discs]
        );
        assert_eq!(
            &specimen.materials[range.clone()],
            &alone.materials[..discs]
        );
        assert!(specimen.slice_of[range.clone()]
            .iter()
            .all(|&s| s == k as u16));
        assert_eq!(alone.left_gauge.len(), 3);
        for (stacked, own) in specimen.left_gauge[3 * k as usize..3 * k as usize + 3]
            .iter()
            .zip(&alone.left_gauge)
        {
            assert_eq!(*stacked as usize, base + *own as usize);
        }
        base += discs;
    }
    assert_eq!(slice_seed(seed, 0), seed);
    assert_ne!(slice_seed(seed, 1), slice_seed(seed + 1, 0));
    // One pair of strips presses on every slice.
    assert_eq!(specimen.fixtures.len(), 2);
    assert_eq!(specimen.positions.len(), base + steel(&specimen));
    let stats = &specimen.stats;
    assert_eq!(stats.aggregate_discs + stats.mastic_discs, base);
}

#[test]
fn no_link_or_contact_joins_two_slices() {
    let params = with_slices(common::smoke_config(), 2).to_params();
    let mut sim = Simulation::new(&params, 3).unwrap();
    let specimen = generate(&params, 3).unwrap();
    let slice = |i: u32| specimen.slice_of[i as usize];
    let steel = |i: u32| specimen.materials[i as usize] == Material::Steel;
    assert!(sim.links().iter().all(|l| slice(l.i) == slice(l.j)));
    let mut met_steel = [false; 2];
    for _ in 0..10 {
        sim.advance(5_000);
        for c in sim.contacts() {
            match (steel(c.i), steel(c.j)) {
                (false, false) => assert_eq!(slice(c.i), slice(c.j), "{}-{}", c.i, c.j),
                (true, false) => met_steel[slice(c.j) as usize] = true,
                (false, true) => met_steel[slice(c.i) as usize] = true,
                (true, true) => panic!("two steel discs make a contact"),
            }
        }
    }
    assert_eq!(
        met_steel,
        [true, true],
        "the strips must press on both slices"
    );
}

#[test]
fn identical_slices_carry_the_load_of_one_slice_each() {
    // A homogeneous elastic mastic disc has no stones and no pores: its slices are the same
    // lattice whatever their seeds, so three of them carry three times the load of one, and the
    // stress and the strain the run reports are the one slice's.
    let one = common::elastic_config(30.0, 3.75);
    let three = with_slices(one.clone(), 3);
    let run = |config: &Config| {
        let mut sim = Simulation::new(&config.to_params(), 5).unwrap();
        sim.advance(20_000);
        sim
    };
    let (a, b) = (run(&one), run(&three));
    assert_eq!(b.stats.mastic_discs, 3 * a.stats.mastic_discs);
    assert_eq!(b.stats.steel_discs, a.stats.steel_discs);
    let (top_a, bottom_a) = a.loads();
    let (top_b, bottom_b) = b.loads();
    assert!(
        top_a > 1.0,
        "the strip must be loading the specimen ({top_a} N)"
    );
    for (single, stacked) in [(top_a, top_b), (bottom_a, bottom_b)] {
        assert!(
            (stacked - 3.0 * single).abs() <= 1e-9 * stacked.abs(),
            "three slices {stacked} N, one slice {single} N"
        );
    }
    let (ta, tb) = (a.telemetry(), b.telemetry());
    assert_eq!(ta.top_displacement_mm, tb.top_displacement_mm);
    assert!(
        (ta.horizontal_deformation_mm - tb.horizontal_deformation_mm).abs()
            <= 1e-9 * ta.horizontal_deformation_mm.abs()
    );
    let history_b = b.history().last().unwrap();
    let history_a = a.history().last().unwrap();
    assert!(
        (history_b.load_top_n - 3.0 * history_a.load_top_n).abs() <= 1e-9 * history_b.load_top_n
    );
    let its = |s: &Simulation| s.summary(0.0, "x").its_kpa;
    assert!(
        (its(&a) - its(&b)).abs() <= 1e-9 * its(&a),
        "{} {}",
        its(&a),
        its(&b)
    );
}

#[test]
fn one_slice_is_the_plain_specimen() {
    let plain = common::smoke_config();
    let one = with_slices(common::smoke_config(), 1);
    let mut a = Simulation::new(&plain.to_params(), 2).unwrap();
    let mut b = Simulation::new(&one.to_params(), 2).unwrap();
    a.advance(20_000);
    b.advance(20_000);
    assert_eq!(a, b);
}

#[test]
fn a_disordered_two_slice_run_is_the_same_on_any_thread_count_and_across_a_snapshot() {
    let mut config = with_slices(common::smoke_config(), 2);
    config.specimen.lattice_disorder = Some(0.3);
    let params = config.to_params();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = Simulation::new(&params, 7).unwrap();
            sim.advance(30_000);
            sim
        })
    };
    let (mut one, two) = (run(1), run(2));
    assert_eq!(one, two);
    let encode =
        |s: &Simulation| bincode::serde::encode_to_vec(s, bincode::config::standard()).unwrap();
    let (mut restored, _): (Simulation, usize) =
        bincode::serde::decode_from_slice(&encode(&one), bincode::config::standard()).unwrap();
    // Go on past the first broken bonds, which the snapshot must not change either.
    let mut steps = 0;
    while one.broken().total() == 0 && steps < 400_000 {
        steps += one.advance(20_000);
    }
    assert!(one.broken().total() > 0, "no bond broke in {steps} steps");
    restored.advance(steps);
    assert_eq!(encode(&one), encode(&restored));
}

#[test]
fn the_specimen_command_says_how_many_slices_it_drew() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(common::repo_path("configs/smoke.toml")).unwrap();
    let text = text.replace("aggregate_min_size_mm", "slices = 3\naggregate_min_size_mm");
    let config = dir.path().join("three.toml");
    std::fs::write(&config, text).unwrap();
    let picture = dir.path().join("pic");
    let args = |json: bool| {
        let mut args = vec![
            std::ffi::OsStr::new("specimen"),
            config.as_os_str(),
            std::ffi::OsStr::new("--out"),
            picture.as_os_str(),
        ];
        if json {
            args.push(std::ffi::OsStr::new("--json"));
        }
        args
    };
    let stdout = common::itsdem_ok(&args(false));
    assert!(
        stdout.contains("3 slices of independent mesostructure"),
        "{stdout}"
    );
    let report: serde_json::Value = serde_json::from_str(&common::itsdem_ok(&args(true))).unwrap();
    assert_eq!(report["slices"], 3);
    let plain = common::smoke_config().to_params();
    let mastic: usize = (0..3)
        .map(|k| {
            generate(&plain, slice_seed(1, k))
                .unwrap()
                .stats
                .mastic_discs
        })
        .sum();
    assert_eq!(report["mastic_discs"].as_u64(), Some(mastic as u64));
}
