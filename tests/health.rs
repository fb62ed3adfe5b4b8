//! The divergence checks judge the specimen, not a stray disc: a split specimen may shed a few
//! loose discs that drift far away (a MAM-25 study run failed on such discs, 14.7 mm into the
//! test, after 17 s of drift), and the run must go on; a crowd of discs far out is a blow-up.

mod common;

use glam::DVec2;
use itsdem::model::health::{ESCAPED_LIMIT, ESCAPE_DISTANCE};
use itsdem::model::specimen::generate;
use itsdem::model::Simulation;

/// The smoke specimen with its first `loose` specimen discs moved far outside it, each
/// alone, at rest: loose discs with no link to anything.
fn with_loose_discs(loose: usize) -> Simulation {
    let params = common::smoke_config().to_params();
    let mut specimen = generate(&params, 1).expect("the smoke specimen generates");
    assert!(loose <= specimen.specimen_discs());
    let far = 2.0 * ESCAPE_DISTANCE * params.specimen.diameter_m;
    let spacing = 4.0 * specimen.disc_radius;
    for (k, x) in specimen.positions.iter_mut().take(loose).enumerate() {
        *x = DVec2::new(far + spacing * k as f64, far);
    }
    Simulation::from_specimen(&params, 1, specimen)
}

#[test]
fn a_few_loose_discs_far_away_are_fragments_and_the_run_goes_on() {
    let probe = with_loose_discs(0);
    let allowed = (ESCAPED_LIMIT * probe.disc_count() as f64).floor() as usize;
    assert!(
        allowed >= 2,
        "the smoke specimen is too small for this test"
    );
    let mut sim = with_loose_discs(allowed);
    assert_eq!(
        sim.vitals().escaped,
        allowed,
        "the discs moved out are counted"
    );
    assert_eq!(sim.advance_checked(400), Ok(400));
}

#[test]
fn a_crowd_of_discs_far_away_is_a_divergence_that_names_how_many() {
    let probe = with_loose_discs(0);
    let crowd = (ESCAPED_LIMIT * probe.disc_count() as f64).floor() as usize + 1;
    let mut sim = with_loose_discs(crowd);
    let err = sim.advance_checked(400).unwrap_err().to_string();
    assert!(
        err.contains(&format!("{crowd} of its {} discs", sim.disc_count())),
        "{err}"
    );
    assert!(err.contains("left the specimen"), "{err}");
}
