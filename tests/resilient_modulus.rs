//! The resilient-modulus test: the formula's constant from the Hondros solution, the modulus
//! of an elastic lattice against its closed-form stiffness, the load servo, snapshot and
//! restore, and bad test configs.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use itsdem::config::{Config, ResilientModulusConfig, TestConfig, TestKind};
use itsdem::model::links::LinkKind;
use itsdem::model::measure::StopReason;
use itsdem::model::Simulation;

/// `E t ΔH / P` of a plane-stress disc under strips of half-angle `alpha`, from the Hondros
/// stresses along the horizontal diameter, split as `(I1, I2)` with `E t ΔH / P = I1 + ν I2`.
fn hondros_horizontal_expansion(alpha: f64) -> (f64, f64) {
    let n = 100_000;
    let (mut i1, mut i2) = (0.0, 0.0);
    for k in 0..n {
        let q = (k as f64 + 0.5) / n as f64;
        let q2 = q * q;
        let a = (1.0 - q2) * (2.0 * alpha).sin() / (1.0 + 2.0 * q2 * (2.0 * alpha).cos() + q2 * q2);
        let b = ((1.0 - q2) / (1.0 + q2) * alpha.tan()).atan();
        // σ_x and −σ_y per unit strip pressure p.
        i1 += 2.0 / PI * (a - b) / n as f64;
        i2 += 2.0 / PI * (a + b) / n as f64;
    }
    // ΔH = (2R/E) ∫₀¹ (σ_x − ν σ_y) dq and P = 2 p R t sin α.
    (i1 / alpha.sin(), i2 / alpha.sin())
}

#[test]
fn the_formula_constant_is_the_hondros_horizontal_expansion_of_eighth_diameter_strips() {
    let alpha = (12.7f64 / 101.6).asin();
    let (i1, i2) = hondros_horizontal_expansion(alpha);
    assert!((i2 - 1.0).abs() < 1e-6, "the Poisson term has weight {i2}");
    assert!((i1 - 0.27).abs() < 0.001, "the constant is {i1}");
}

fn pulses(
    pulse_ms: f64,
    period_ms: f64,
    conditioning: u32,
    measured: u32,
) -> ResilientModulusConfig {
    ResilientModulusConfig {
        reference_its_kpa: 1000.0,
        peak_load_fraction: 0.15,
        contact_load_fraction: 0.04,
        pulse_ms,
        period_ms,
        conditioning_pulses: conditioning,
        measured_pulses: measured,
        poisson_ratio: 0.35,
        servo_time_ms: 1.0,
    }
}

/// The elastic lattice of tests/common under `settings`, and its closed-form plane-stress
/// modulus (Pa) and Poisson's ratio.
fn elastic_pulsed(settings: ResilientModulusConfig) -> (Config, f64, f64) {
    let mut config = common::elastic_config(50.8, 6.35);
    config.model.contact_damping_ratio = 0.3;
    let probe = Simulation::new(&config.to_params(), 3).unwrap();
    let law = &probe.laws().link[LinkKind::MasticMastic as usize];
    let k_n = law.bond.k_n + law.burgers_normal.k_m;
    let k_s = law.bond.k_s + law.burgers_shear.k_m;
    let t = config.specimen.thickness_mm * 1e-3;
    let modulus = 2.0 * 3f64.sqrt() * k_n * (k_n + k_s) / (3.0 * k_n + k_s) / t;
    let poisson = (k_n - k_s) / (3.0 * k_n + k_s);
    config.test = TestConfig {
        kind: TestKind::ResilientModulus,
        resilient_modulus: Some(ResilientModulusConfig {
            poisson_ratio: poisson,
            ..settings
        }),
        scb: None,
    };
    (config, modulus, poisson)
}

fn run_to_end(config: &Config) -> Simulation {
    let mut sim = Simulation::new(&config.to_params(), 3).unwrap();
    while !sim.is_finished() {
        sim.advance(5_000);
    }
    sim
}

#[test]
fn an_elastic_lattice_gives_back_its_closed_form_modulus() {
    // Pulses slow enough for the mass-scaled specimen to follow them quasi-statically: at
    // 20 ms pulses the dynamic overshoot gives 13 % less.
    let (config, modulus, poisson) = elastic_pulsed(pulses(50.0, 100.0, 0, 2));
    let sim = run_to_end(&config);
    assert_eq!(sim.stop_reason(), Some(StopReason::PulsesDone));
    let summary = sim.summary(0.0, "");
    let report = summary.resilient_modulus.expect("a modulus report");
    assert_eq!(report.pulses.len(), 2, "{:?}", report.pulses);
    let measured = report.modulus_mpa.unwrap() * 1e6;
    // What status and attach show is the same mean.
    let shown = sim
        .telemetry()
        .test
        .pulses()
        .cloned()
        .expect("pulse figures");
    assert_eq!(shown.modulus_mpa, report.modulus_mpa);
    assert_eq!(shown.pulses, report.pulses);
    assert_eq!(shown.planned, 2);
    eprintln!(
        "lattice E = {:.1} MPa, nu = {poisson:.3}; M_R = {:.1} MPa; pulses {:?}",
        modulus / 1e6,
        measured / 1e6,
        report.pulses
    );
    assert!(
        (measured / modulus - 1.0).abs() < 0.05,
        "M_R {:.1} MPa against the lattice's {:.1} MPa",
        measured / 1e6,
        modulus / 1e6
    );
    // The servo puts the cyclic load the pulses ask for on the specimen.
    let target = report.peak_load_target_n - report.contact_load_target_n;
    for pulse in &report.pulses {
        assert!(
            (pulse.cyclic_load_n / target - 1.0).abs() < 0.1,
            "pulse {}: cyclic load {:.2} N, target {target:.2} N",
            pulse.pulse,
            pulse.cyclic_load_n
        );
    }
    // Elastic: every pulse gives the same modulus.
    let spread = report
        .pulses
        .iter()
        .map(|p| p.modulus_mpa)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| {
            (lo.min(m), hi.max(m))
        });
    assert!(spread.1 - spread.0 < 0.03 * spread.1, "moduli {spread:?}");
}

#[test]
fn a_pulsed_run_restored_from_a_snapshot_steps_exactly_like_the_uninterrupted_one() {
    let (config, _, _) = elastic_pulsed(pulses(20.0, 40.0, 0, 1));
    let mut straight = Simulation::new(&config.to_params(), 3).unwrap();
    // Into the first pulse: past the seating.
    straight.advance(4_000);
    let bytes = bincode::serde::encode_to_vec(&straight, bincode::config::standard()).unwrap();
    let (mut restored, _): (Simulation, usize) =
        bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).unwrap();
    straight.advance(3_000);
    restored.advance(3_000);
    let a = bincode::serde::encode_to_vec(&straight, bincode::config::standard()).unwrap();
    let b = bincode::serde::encode_to_vec(&restored, bincode::config::standard()).unwrap();
    assert!(a == b, "the restored run went another way");
}

/// Each pulse's cyclic load (N), recoverable horizontal deformation (mm) and modulus (MPa),
/// computed again from the run folder's history.csv and summary.json: the rows grouped by
/// period (of `period_s`, from the summary's first_period_s), each read as D7369 reads one.
fn pulses_from_history(run: &Path, config: &Config, period_s: f64) -> Vec<(f64, f64, f64)> {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let first = summary["resilient_modulus"]["first_period_s"]
        .as_f64()
        .unwrap();
    let text = std::fs::read_to_string(run.join("history.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let thickness = config.specimen.thickness_mm * 1e-3;
    let nu = config
        .test
        .resilient_modulus
        .as_ref()
        .unwrap()
        .poisson_ratio;
    let periods = summary["resilient_modulus"]["pulses"]
        .as_array()
        .unwrap()
        .len();
    (0..periods)
        .map(|k| {
            let of_period: Vec<&Vec<f64>> = rows
                .iter()
                .filter(|r| r[1] >= first && ((r[1] - first) / period_s).floor() as i64 == k as i64)
                .collect();
            let last = of_period.last().unwrap();
            let max_load = of_period.iter().map(|r| r[5]).fold(f64::MIN, f64::max);
            let max_h = of_period.iter().map(|r| r[4]).fold(f64::MIN, f64::max);
            let cyclic = max_load - last[5];
            let recoverable_mm = max_h - last[4];
            let modulus = cyclic * (nu + 0.27) / (thickness * recoverable_mm * 1e-3) / 1e6;
            (cyclic, recoverable_mm, modulus)
        })
        .collect()
}

#[test]
fn status_ls_and_attach_show_a_modulus_run_by_its_pulses() {
    use itsdem::daemon::runfolder::RunFolder;
    use itsdem::tui::app::Look;
    use itsdem::tui::crackmap::Glyphs;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    let (config, _, _) = elastic_pulsed(pulses(20.0, 40.0, 1, 2));
    let dir = tempfile::tempdir().unwrap();
    let root = common::run_to_end_in(dir.path(), &config, "mr");
    let root_arg = root.as_os_str();
    let os = |s: &'static str| std::ffi::OsStr::new(s);
    let run = root.join("mr");
    let summary = itsdem::output::read_summary(&run.join(itsdem::output::SUMMARY_FILE)).unwrap();
    assert_eq!(summary.test, TestKind::ResilientModulus);
    let report = summary.resilient_modulus.clone().unwrap();
    let mean = report.modulus_mpa.unwrap();

    let json: serde_json::Value = serde_json::from_str(&common::itsdem_ok(&[
        os("status"),
        os("mr"),
        os("--json"),
        os("--dir"),
        root_arg,
    ]))
    .unwrap();
    assert_eq!(json["test"], "resilient_modulus");
    assert_eq!(json["resilient_modulus_mpa"].as_f64(), Some(mean));
    assert_eq!(json["pulses_done"], 3);
    assert_eq!(json["pulses_planned"], 3);
    let text = common::itsdem_ok(&[os("status"), os("mr"), os("--dir"), root_arg]);
    assert!(
        text.contains(&format!(
            "  M_R           {mean:.0} MPa (the mean of the measured pulses)"
        )) && text.contains("  pulses        3/3 ended")
            && !text.contains("  ITS "),
        "{text}"
    );
    let follow = common::itsdem_ok(&[
        os("status"),
        os("mr"),
        os("--follow"),
        os("--dir"),
        root_arg,
    ]);
    assert!(
        follow.contains(&format!(" M_R {mean:.0} MPa pulses 3/3")) && !follow.contains("ITS"),
        "{follow}"
    );
    let listed = common::itsdem_ok(&[os("ls"), os("--dir"), root_arg]);
    let header = listed.lines().next().unwrap();
    assert!(header.contains("ITS_KPA   M_R_MPA  PULSES"), "{listed}");
    let line = listed.lines().find(|l| l.starts_with("mr ")).unwrap();
    assert!(
        line.contains(&format!(" - {:>9} {:>7} ", format!("{mean:.0}"), "3/3")),
        "{listed}"
    );

    // The attach screen of the finished run: its pulse table against history.csv.
    let folder = RunFolder::open(&root, "mr").unwrap();
    let look = Look {
        glyphs: Glyphs::Unicode,
        color: false,
    };
    let (app, _) = itsdem::tui::open::app_from_files(&folder, look).unwrap();
    let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
    terminal
        .draw(|frame| itsdem::tui::render::render(frame, &app))
        .unwrap();
    let buffer = terminal.backend().buffer().clone();
    let screen: Vec<String> = (0..buffer.area.height)
        .map(|y| {
            (0..buffer.area.width)
                .map(|x| buffer[(x, y)].symbol().to_string())
                .collect()
        })
        .collect();
    assert!(screen[0].contains("resilient modulus"), "{}", screen[0]);
    assert!(
        screen[2].contains(&format!("M_R {mean:.0} MPa")) && screen[2].contains("pulses 3/3"),
        "{}",
        screen[2]
    );
    let header_row = screen
        .iter()
        .position(|l| l.contains("pulse P_cyc (N)   dH (mm) M_R (MPa)"))
        .unwrap_or_else(|| panic!("no pulse table in\n{}", screen.join("\n")));
    let expected = pulses_from_history(&run, &config, 0.040);
    let mut bars = Vec::new();
    for (k, (cyclic, recoverable_mm, modulus)) in expected.iter().enumerate() {
        let row = &screen[header_row + 1 + k];
        let cells: Vec<&str> = row
            .trim_matches(|c: char| c == '│' || c.is_whitespace())
            .split_whitespace()
            .collect();
        let mark = if k == 0 { "c" } else { "" };
        assert_eq!(cells[0], format!("{}{mark}", k + 1), "{row}");
        assert_eq!(cells[1], format!("{cyclic:.2}"), "{row}");
        assert_eq!(cells[2], format!("{recoverable_mm:.6}"), "{row}");
        assert_eq!(cells[3], format!("{modulus:.0}"), "{row}");
        bars.push(cells[4].chars().filter(|&c| c == '#').count());
    }
    // The bars follow the moduli: the largest is the longest.
    let largest = (0..3)
        .max_by(|&a, &b| expected[a].2.total_cmp(&expected[b].2))
        .unwrap();
    assert_eq!(bars[largest], *bars.iter().max().unwrap(), "{bars:?}");
}

const SECTION: &str = "[test]\nkind = \"resilient_modulus\"\n[test.resilient_modulus]\n\
    reference_its_kpa = 554.4\npeak_load_fraction = 0.15\ncontact_load_fraction = 0.04\n\
    conditioning_pulses = 2\nmeasured_pulses = 5\npoisson_ratio = 0.35\nservo_time_ms = 5.0\n";

#[test]
fn bad_resilient_modulus_settings_are_named() {
    let longer = common::config_error(&format!("{SECTION}pulse_ms = 200.0\nperiod_ms = 100.0\n"));
    assert!(
        longer.contains("test.resilient_modulus.pulse_ms")
            && longer.contains("longer than its period"),
        "{longer}"
    );
    let missing = common::config_error("[test]\nkind = \"resilient_modulus\"\n");
    assert!(
        missing.contains("test.resilient_modulus") && missing.contains("required"),
        "{missing}"
    );
    let stray = common::config_error(
        &format!("{SECTION}pulse_ms = 100.0\nperiod_ms = 1000.0\n")
            .replace("resilient_modulus\"", "its\""),
    );
    assert!(stray.contains("only read when"), "{stray}");
    let fraction = common::config_error(
        &format!("{SECTION}pulse_ms = 100.0\nperiod_ms = 1000.0\n")
            .replace("peak_load_fraction = 0.15", "peak_load_fraction = 1.5"),
    );
    assert!(
        fraction.contains("peak_load_fraction") && fraction.contains("(0, 1)"),
        "{fraction}"
    );
}

#[test]
fn the_pulse_figures_follow_from_history_csv_and_report_states_the_modulus() {
    let (config, _, _) = elastic_pulsed(pulses(20.0, 40.0, 1, 2));
    let dir = std::env::temp_dir().join(format!("itsdem-rm-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config_path = dir.join("pulsed.toml");
    std::fs::write(&config_path, config.to_toml()).unwrap();
    let run = dir.join("run");
    let itsdem = |args: &[&std::ffi::OsStr]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_itsdem"))
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let said = itsdem(&[
        "simulate".as_ref(),
        config_path.as_os_str(),
        "--out".as_ref(),
        run.as_os_str(),
        "--seed".as_ref(),
        "3".as_ref(),
    ]);
    itsdem(&["report".as_ref(), run.as_os_str()]);

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let rm = &summary["resilient_modulus"];
    assert_eq!(summary["stop_reason"], "pulses_done");
    let pulses = rm["pulses"].as_array().unwrap();
    assert_eq!(pulses.len(), 3);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    for (k, (pulse, (cyclic, recoverable_mm, modulus))) in pulses
        .iter()
        .zip(pulses_from_history(&run, &config, 0.040))
        .enumerate()
    {
        assert!(
            close(pulse["cyclic_load_n"].as_f64().unwrap(), cyclic),
            "pulse {k}"
        );
        assert!(
            close(
                pulse["recoverable_deformation_mm"].as_f64().unwrap(),
                recoverable_mm
            ),
            "pulse {k}"
        );
        assert!(
            close(pulse["modulus_mpa"].as_f64().unwrap(), modulus),
            "pulse {k}"
        );
    }
    let mean = rm["modulus_mpa"].as_f64().unwrap();
    let md = std::fs::read_to_string(run.join("report/summary.md")).unwrap();
    assert!(md.contains("resilient modulus test"), "{md}");
    assert!(md.contains(&format!("**{mean:.0} MPa**")), "{md}");
    assert!(
        said.contains(&format!("M_R {mean:.0} MPa (3 pulses)")),
        "{said}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
