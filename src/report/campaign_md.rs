//! campaign.md: the campaign's tables, laid out as the paper's Table III (each specimen's ITS,
//! mean, standard deviation, coefficient of variation per mixture) and Table IV (simulation
//! against the laboratory), with the agreement over the mixtures whose laboratory ITS is known.

use std::fmt::Write;

use crate::report::campaign::CampaignRow;
use crate::report::lab::{paper_simulated, LabValue};
use crate::report::stats::{relative_error_pct, Agreement, SampleStats};

/// The specimens of one config.
struct Group<'a> {
    label: String,
    mixture: &'a str,
    rows: Vec<&'a CampaignRow>,
}

impl Group<'_> {
    fn stats(&self) -> Option<SampleStats> {
        let values: Vec<f64> = self.rows.iter().map(|r| r.its_kpa).collect();
        SampleStats::of(&values)
    }
}

/// Groups rows by config, in order of first appearance; a mixture shared by several configs
/// is labelled with the config too.
fn groups(rows: &[CampaignRow]) -> Vec<Group<'_>> {
    let mut groups: Vec<(&str, Group)> = Vec::new();
    for row in rows {
        match groups.iter_mut().find(|(config, _)| *config == row.config) {
            Some((_, g)) => g.rows.push(row),
            None => groups.push((
                &row.config,
                Group {
                    label: row.mixture.clone(),
                    mixture: &row.mixture,
                    rows: vec![row],
                },
            )),
        }
    }
    let shared: Vec<bool> = groups
        .iter()
        .map(|(_, g)| {
            groups
                .iter()
                .filter(|(_, h)| h.mixture == g.mixture)
                .count()
                > 1
        })
        .collect();
    groups
        .into_iter()
        .zip(shared)
        .map(|((config, mut g), shared)| {
            if shared {
                g.label = format!("{} ({config})", g.mixture);
            }
            g
        })
        .collect()
}

fn opt(value: Option<f64>, decimals: usize) -> String {
    value.map_or("n/a".to_string(), |v| format!("{v:.decimals$}"))
}

/// campaign.md for the rows of a campaign of seeds 1..=`seeds`; `lab` gives the laboratory
/// value of a mixture.
pub fn campaign_md(
    rows: &[CampaignRow],
    seeds: u64,
    command_line: &str,
    lab: &dyn Fn(&str) -> LabValue,
) -> String {
    let groups = groups(rows);
    let mut md = String::new();
    let _ = writeln!(md, "# ITS validation campaign\n");
    let _ = writeln!(
        md,
        "Command: `{command_line}` (itsdem {}). {} specimens: seeds 1 to {seeds} of each config.\n",
        env!("CARGO_PKG_VERSION"),
        rows.len()
    );

    let _ = writeln!(
        md,
        "## Simulated ITS per specimen (kPa), as the paper's Table III\n"
    );
    let _ = write!(md, "| Specimen (seed) |");
    for g in &groups {
        let _ = write!(md, " {} |", g.label);
    }
    let _ = write!(md, "\n|---|");
    md.push_str(&"---:|".repeat(groups.len()));
    md.push('\n');
    for seed in 1..=seeds {
        let _ = write!(md, "| {seed} |");
        for g in &groups {
            let cell = g
                .rows
                .iter()
                .find(|r| r.seed == seed)
                .map_or("missing".to_string(), |r| format!("{:.2}", r.its_kpa));
            let _ = write!(md, " {cell} |");
        }
        md.push('\n');
    }
    let stats: Vec<Option<SampleStats>> = groups.iter().map(Group::stats).collect();
    type StatCell = fn(&SampleStats) -> Option<f64>;
    let stat_rows: [(&str, StatCell); 3] = [
        ("Average (kPa)", |s| Some(s.mean)),
        ("Standard deviation (kPa)", |s| s.sd),
        ("Coefficient of variation (%)", |s| s.cv_pct()),
    ];
    for (name, cell) in stat_rows {
        let _ = write!(md, "| {name} |");
        for s in &stats {
            let _ = write!(md, " {} |", opt(s.as_ref().and_then(cell), 2));
        }
        md.push('\n');
    }
    let _ = writeln!(
        md,
        "\nStandard deviation is the sample one (divisor n − 1), as in the paper; \
         coefficient of variation = SD / mean × 100.\n"
    );

    let _ = writeln!(
        md,
        "## Simulation against the laboratory, as the paper's Table IV\n"
    );
    let _ = writeln!(
        md,
        "| Mixture | Simulated ITS (kPa) | Simulated CV (%) | Laboratory ITS (kPa) | Laboratory CV (%) | Relative error (%) | Paper's simulated ITS (kPa) |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|");
    let mut pairs = Vec::new();
    let mut known_labels = Vec::new();
    for (g, s) in groups.iter().zip(&stats) {
        let mean = s.as_ref().map(|s| s.mean);
        let (lab_its, lab_cv, error) = match lab(g.mixture) {
            LabValue::Known { its_kpa, cv_pct } => {
                if let Some(m) = mean {
                    pairs.push((m, its_kpa));
                    known_labels.push(g.label.as_str());
                }
                (
                    format!("{its_kpa:.2}"),
                    format!("{cv_pct:.2}"),
                    mean.map_or("n/a".into(), |m| {
                        format!("{:+.2}", relative_error_pct(m, its_kpa))
                    }),
                )
            }
            LabValue::Withheld => ("withheld".into(), "withheld".into(), "n/a".into()),
            LabValue::NotInPaper => (
                "not in the paper".into(),
                "not in the paper".into(),
                "n/a".into(),
            ),
        };
        let paper = paper_simulated(g.mixture).map_or_else(
            || match lab(g.mixture) {
                LabValue::NotInPaper => "not in the paper".to_string(),
                _ => "withheld".to_string(),
            },
            |(its, cv)| format!("{its:.2} (CV {cv:.2} %)"),
        );
        let _ = writeln!(
            md,
            "| {} | {} | {} | {lab_its} | {lab_cv} | {error} | {paper} |",
            g.label,
            opt(mean, 2),
            opt(s.as_ref().and_then(SampleStats::cv_pct), 2)
        );
    }
    let _ = writeln!(
        md,
        "\nRelative error = (simulated mean − laboratory) / laboratory × 100.\n"
    );

    let _ = writeln!(
        md,
        "## Agreement over the mixtures with a known laboratory ITS\n"
    );
    match Agreement::of(&pairs) {
        None => {
            let _ = writeln!(
                md,
                "No mixture of this campaign has a known laboratory ITS: no R² and no MAPE."
            );
        }
        Some(a) => {
            let r2 = match a.r_squared_1to1 {
                Some(r2) => format!("{r2:.4}"),
                None if a.n == 1 => "n/a (one mixture)".to_string(),
                None => "n/a (all laboratory values equal)".to_string(),
            };
            let _ = writeln!(md, "Mixtures: {} (n = {}).\n", known_labels.join(", "), a.n);
            let _ = writeln!(
                md,
                "- R² against the 1:1 line, R² = 1 − Σ(sim − lab)² / Σ(lab − mean(lab))² over the mixtures' mean ITS: {r2}"
            );
            let _ = writeln!(
                md,
                "- Mean absolute percentage error, MAPE = mean of |sim − lab| / lab × 100: {:.2} %",
                a.mape_pct
            );
        }
    }

    let _ = writeln!(md, "\n## Specimens\n");
    let _ = writeln!(
        md,
        "| Mixture | Config | Seed | ITS (kPa) | Peak load (N) | Deformation at peak (mm) | Stop | Steps | Wall (s) |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---|---:|---:|");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.2} | {:.2} | {:.4} | {} | {} | {:.1} |",
            r.mixture,
            r.config,
            r.seed,
            r.its_kpa,
            r.peak_load_n,
            r.top_displacement_at_peak_mm,
            r.stop_reason,
            r.steps,
            r.wall_s
        );
    }
    md
}
