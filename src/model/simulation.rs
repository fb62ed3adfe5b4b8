//! The run state: the engine, the lab test on it, and the run's own controls, in one serde
//! value that holds everything a run needs to go on (nothing is drawn at random after
//! generation), so that it can be stepped, snapshot and restored bit for bit.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::model::contacts::Contact;
use crate::model::engine::laws::Laws;
use crate::model::engine::Engine;
use crate::model::health::{self, Divergence, Vitals};
use crate::model::lab::rig::{StripRig, SummaryInputs};
use crate::model::lab::LabTest;
use crate::model::links::{BondStatus, Link};
use crate::model::material::Material;
use crate::model::measure::{BrokenCounts, EnergyReport, HistoryRow, Peak, StopReason};
use crate::model::params::ModelParams;
use crate::model::specimen::{generate, GenerationError, Specimen, SpecimenStats};
use crate::model::summary::Summary;
use crate::model::team::Team;
use crate::model::view::{Frame, Geometry, Telemetry};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Simulation {
    pub params: ModelParams,
    pub seed: u64,
    pub stats: SpecimenStats,
    pub(crate) engine: Engine,
    test: LabTest,
    max_steps: Option<u64>,
    stop: Option<StopReason>,
}

/// Why a simulation could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BuildError {
    #[error(transparent)]
    Generation(#[from] GenerationError),
}

impl Simulation {
    /// Generates the specimen for `seed` and sets up the test at rest.
    pub fn new(params: &ModelParams, seed: u64) -> Result<Self, BuildError> {
        let specimen = generate(params, seed)?;
        Ok(Self::from_specimen(params, seed, specimen))
    }

    /// Sets up the test on a given specimen (tests build special ones).
    pub fn from_specimen(params: &ModelParams, seed: u64, specimen: Specimen) -> Self {
        let (engine, test) = LabTest::assemble(params, &specimen, seed);
        Simulation {
            params: params.clone(),
            seed,
            stats: specimen.stats,
            engine,
            test,
            max_steps: None,
            stop: None,
        }
    }

    /// The indirect-tension rig of the run's test.
    fn rig(&self) -> &StripRig {
        self.test.rig()
    }

    /// The lab test of the run.
    pub fn test(&self) -> &LabTest {
        &self.test
    }

    /// Checks what stepping relies on and a decoded snapshot could break (see
    /// [`Engine::check_consistency`]), and that the test's fixtures and gauges name existing
    /// discs and bodies. Returns what is wrong.
    pub fn check_consistency(&self) -> Result<(), String> {
        self.engine.check_consistency()?;
        let n = self.engine.positions().len();
        let (top, bottom) = self.rig().strips();
        let (left, right) = self.rig().gauges();
        let lists_ok = [top, bottom, left, right]
            .iter()
            .all(|list| list.iter().all(|&i| (i as usize) < n));
        if !lists_ok {
            return Err("a strip or gauge names a disc that does not exist".into());
        }
        let bodies = self.engine.body_count() as u32;
        if self.test.fixture_bodies().iter().any(|&b| b >= bodies) {
            return Err("a strip body does not exist".into());
        }
        Ok(())
    }

    /// Ends the run with `max_steps` once that many steps are done.
    pub fn set_max_steps(&mut self, max_steps: Option<u64>) {
        self.max_steps = max_steps;
    }

    /// Asks the run to end now (`user_stop`).
    pub fn request_stop(&mut self) {
        if self.stop.is_none() {
            self.stop = Some(StopReason::UserStop);
        }
    }

    pub fn stop_reason(&self) -> Option<StopReason> {
        self.stop
    }

    pub fn is_finished(&self) -> bool {
        self.stop.is_some()
    }

    /// The DEM engine under the test.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    pub fn steps(&self) -> u64 {
        self.engine.steps()
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.engine.time()
    }

    /// Time step (s).
    pub fn dt(&self) -> f64 {
        self.engine.dt
    }

    /// Disc radius (m).
    pub fn radius(&self) -> f64 {
        self.engine.radius
    }

    pub fn laws(&self) -> &Laws {
        &self.engine.laws
    }

    pub fn history(&self) -> &[HistoryRow] {
        self.rig().history()
    }

    /// The largest recorded load.
    pub fn peak(&self) -> &Peak {
        self.test.peak()
    }

    pub fn broken(&self) -> &BrokenCounts {
        self.engine.broken()
    }

    pub fn links(&self) -> &[Link] {
        self.engine.links()
    }

    pub fn contacts(&self) -> &[Contact] {
        self.engine.contacts()
    }

    pub fn positions(&self) -> &[DVec2] {
        self.engine.positions()
    }

    pub fn velocities(&self) -> &[DVec2] {
        self.engine.velocities()
    }

    pub fn spins(&self) -> &[f64] {
        self.engine.spins()
    }

    pub fn materials(&self) -> &[Material] {
        self.engine.materials()
    }

    /// Number of discs, strips included.
    pub fn disc_count(&self) -> usize {
        self.engine.positions().len()
    }

    /// Frames recorded since the last call.
    pub fn take_frames(&mut self) -> Vec<Frame> {
        self.test.rig_mut().take_frames()
    }

    /// Top strip travel (m).
    pub fn top_displacement(&self) -> f64 {
        self.rig().top_displacement()
    }

    /// The force (N) the specimen exerts on each fixture at the last step, in the order of the
    /// test's fixtures (the driven one first): the strips, or the head and the two supports.
    pub fn fixture_forces(&self) -> Vec<DVec2> {
        self.test
            .fixture_bodies()
            .into_iter()
            .map(|b| self.engine.body_force(b))
            .collect()
    }

    /// Present loads on the top and bottom strips (N).
    pub fn loads(&self) -> (f64, f64) {
        self.rig().loads()
    }

    /// Runs up to `n` steps; stops early when the test ends. Returns the steps taken.
    ///
    /// The steps run on the calling thread with a team of the current rayon pool's threads
    /// (src/model/team/), which stays together for all `n` steps.
    pub fn advance(&mut self, n: u64) -> u64 {
        self.engine.prepare();
        let start = self.steps();
        Team::with_pool_threads(|team| {
            for _ in 0..n {
                if self.stop.is_some() {
                    break;
                }
                self.step_once(team);
            }
        });
        self.steps() - start
    }

    /// One step of the engine under the test's fixtures, then the test's records and stop
    /// rule, then the run's step limit.
    fn step_once(&mut self, team: &Team) {
        self.stop = self.test.step(&mut self.engine, team, &self.params);
        if self.stop.is_none() && self.max_steps.is_some_and(|m| self.steps() >= m) {
            self.stop = Some(StopReason::MaxSteps);
        }
    }

    /// Kinetic energy of the specimen (J, with the scaled masses).
    pub fn kinetic_energy(&self) -> f64 {
        self.engine.kinetic_energy()
    }

    /// Elastic energy stored in links and contacts (J).
    pub fn strain_energy(&self) -> f64 {
        self.engine.strain_energy()
    }

    pub fn energy_report(&self) -> EnergyReport {
        EnergyReport::new(
            self.engine.ledger(),
            self.engine.strain_energy(),
            self.engine.kinetic_energy(),
        )
    }

    /// The forces of the last evaluation: every linked or touching pair as (x_i, x_j, force on j).
    pub fn pair_forces(&self) -> impl Iterator<Item = (DVec2, DVec2, DVec2)> + '_ {
        self.engine.pair_forces()
    }

    /// The run's figures now.
    pub fn telemetry(&self) -> Telemetry {
        self.test.telemetry(&self.engine, &self.params, self.stop)
    }

    pub fn geometry(&self) -> Geometry {
        let (top, bottom) = self.rig().strips();
        Geometry {
            specimen_diameter_m: self.params.specimen.diameter_m,
            thickness_m: self.params.specimen.specimen_thickness_m(),
            disc_radius_m: self.engine.radius,
            materials: self.engine.materials().to_vec(),
            particle_of: self.engine.particle_of().to_vec(),
            bonds: self.bonds(),
            bond_kinds: self.engine.links().iter().map(|l| l.kind).collect(),
            top_strip: top.to_vec(),
            bottom_strip: bottom.to_vec(),
        }
    }

    /// The bonded pairs, in link order.
    pub fn bonds(&self) -> Vec<(u32, u32)> {
        self.engine.bonds()
    }

    /// Disc centres (m) in single precision, for pictures.
    pub fn picture_positions(&self) -> Vec<[f32; 2]> {
        self.engine.picture_positions()
    }

    /// Each bond's damage, 1 once it has broken.
    pub fn bond_damage(&self) -> Vec<f32> {
        self.engine.bond_damage()
    }

    pub fn bond_status(&self) -> Vec<BondStatus> {
        self.engine.bond_status()
    }

    /// The present positions and bond states.
    pub fn frame(&self) -> Frame {
        self.rig().frame(&self.engine)
    }

    /// The summary of the run so far (normally called once it has ended).
    pub fn summary(&self, wall_s: f64, config_hash: &str) -> Summary {
        self.test.summary(SummaryInputs {
            engine: &self.engine,
            params: &self.params,
            seed: self.seed,
            stats: &self.stats,
            stop_reason: self.stop,
            wall_s,
            config_hash,
        })
    }
}

/// The run's health (src/model/health.rs): read once per batch of steps, never inside one.
impl Simulation {
    /// [`Simulation::advance`], then the health checks on the state it reached: the steps
    /// taken, or how the state diverged.
    pub fn advance_checked(&mut self, n: u64) -> Result<u64, Divergence> {
        let taken = self.advance(n);
        health::check(&self.vitals())?;
        Ok(taken)
    }

    /// What the health checks read: the energy ledger, whether every number is finite and how
    /// many discs have left the specimen.
    pub fn vitals(&self) -> Vitals {
        let report = self.energy_report();
        let spec = &self.params.specimen;
        let reach = health::ESCAPE_DISTANCE * spec.diameter_m;
        let mut finite = true;
        let mut escaped = 0;
        for (x, v) in self.positions().iter().zip(self.velocities()) {
            finite &= x.is_finite() && v.is_finite();
            let distance = x.length();
            escaped += usize::from(distance.is_nan() || distance > reach);
        }
        Vitals {
            step: self.steps(),
            work_in_j: report.work_in_j,
            stored_j: report.strain_energy_j + report.kinetic_j,
            dissipated_j: report.fracture_j
                + report.viscous_j
                + report.damping_j
                + report.friction_j,
            discs: self.positions().len(),
            escaped,
            finite,
            split_energy_j: self.params.fracture.gn_j_per_m2
                * spec.diameter_m
                * spec.specimen_thickness_m(),
        }
    }
}
