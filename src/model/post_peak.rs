//! Figures of the test after its peak: how the load falls (the post-peak curve a laboratory
//! reads for IDEAL-CT) and where the crack runs (the crack map a laboratory looks at).

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::model::links::{BondStatus, Link};
use crate::model::measure::HistoryRow;

/// How the averaged load falls after its peak.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PostPeak {
    /// Top-strip travel at which the load is first down to 85 % of the peak after it, over
    /// the travel at the peak (`None` if the run stopped before).
    pub ratio_85: Option<f64>,
    /// The same at 75 % of the peak.
    pub ratio_75: Option<f64>,
    /// The same at 65 % of the peak.
    pub ratio_65: Option<f64>,
    /// Largest climb of the load above its lowest value since the peak, as a fraction of the
    /// peak (0 for a curve that only falls).
    pub largest_recovery: f64,
    /// Work of the top strip from the peak to the last row, `∫ P du` (trapezoidal), over the
    /// ligament area `D t` (J/m²).
    pub work_per_ligament_area_j_m2: f64,
}

impl PostPeak {
    /// Reads the figures off a history whose peak is the row at `peak_step`; `ligament_m2` is
    /// `D t` (m²).
    pub fn from_history(history: &[HistoryRow], peak_step: u64, ligament_m2: f64) -> Self {
        let Some(start) = history.iter().position(|r| r.step == peak_step) else {
            return PostPeak::default();
        };
        let rows = &history[start..];
        let (peak, at_peak) = (rows[0].load_top_n, rows[0].top_displacement_mm);
        if peak <= 0.0 || at_peak <= 0.0 {
            return PostPeak::default();
        }
        let ratio_at = |fraction: f64| {
            let level = fraction * peak;
            rows.windows(2).find_map(|w| {
                let (a, b) = (&w[0], &w[1]);
                (b.load_top_n <= level).then(|| {
                    let s = (a.load_top_n - level) / (a.load_top_n - b.load_top_n);
                    let travel =
                        a.top_displacement_mm + s * (b.top_displacement_mm - a.top_displacement_mm);
                    travel / at_peak
                })
            })
        };
        let mut lowest = peak;
        let mut largest_recovery: f64 = 0.0;
        for r in rows {
            lowest = lowest.min(r.load_top_n);
            largest_recovery = largest_recovery.max((r.load_top_n - lowest) / peak);
        }
        let work_j: f64 = rows
            .windows(2)
            .map(|w| {
                0.5 * (w[0].load_top_n + w[1].load_top_n)
                    * (w[1].top_displacement_mm - w[0].top_displacement_mm)
                    * 1e-3
            })
            .sum();
        PostPeak {
            ratio_85: ratio_at(0.85),
            ratio_75: ratio_at(0.75),
            ratio_65: ratio_at(0.65),
            largest_recovery,
            work_per_ligament_area_j_m2: work_j / ligament_m2,
        }
    }
}

/// Where the broken links lie against the loaded (vertical) diameter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CrackFigures {
    pub broken_links: u32,
    /// Of the ten equal parts of the loaded diameter, from the bottom strip to the top
    /// strip, how many hold the midpoint of a broken link within `D/4` of the diameter.
    pub tenths_crossed: u32,
    /// Which tenths, bottom first.
    pub tenths: [bool; 10],
    /// Share of the broken links whose midpoint lies within `D/4` of the loaded diameter.
    pub share_within_quarter_diameter: f64,
}

impl CrackFigures {
    /// Figures of the links broken so far, with the discs at `positions` in a specimen of
    /// diameter `diameter` (m) centred at `centre`, loaded along the vertical.
    pub fn from_links(links: &[Link], positions: &[DVec2], centre: DVec2, diameter: f64) -> Self {
        let quarter = 0.25 * diameter;
        let mut figures = CrackFigures::default();
        let mut near = 0u32;
        for link in links.iter().filter(|l| l.status != BondStatus::Intact) {
            figures.broken_links += 1;
            let mid = 0.5 * (positions[link.i as usize] + positions[link.j as usize]) - centre;
            if mid.x.abs() > quarter {
                continue;
            }
            near += 1;
            let tenth = ((mid.y / diameter + 0.5) * 10.0).floor().clamp(0.0, 9.0) as usize;
            figures.tenths[tenth] = true;
        }
        figures.tenths_crossed = figures.tenths.iter().filter(|&&t| t).count() as u32;
        if figures.broken_links > 0 {
            figures.share_within_quarter_diameter =
                f64::from(near) / f64::from(figures.broken_links);
        }
        figures
    }

    /// Whether the broken links join the two strips: every tenth of the loaded diameter is
    /// crossed and most broken links lie within `D/4` of it.
    pub fn joins_the_strips(&self) -> bool {
        self.tenths_crossed == 10 && self.share_within_quarter_diameter > 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::links::LinkKind;

    fn row(step: u64, travel_mm: f64, load: f64) -> HistoryRow {
        HistoryRow {
            step,
            top_displacement_mm: travel_mm,
            load_top_n: load,
            load_bottom_n: load,
            ..HistoryRow::default()
        }
    }

    /// A load rising linearly to 100 N at 1 mm, then falling linearly to 0 at 3 mm, sampled
    /// every 0.01 mm: it is at a fraction `f` of the peak at `1 + 2 (1 − f)` mm.
    fn triangle() -> Vec<HistoryRow> {
        (0..=300)
            .map(|k| {
                let u = k as f64 * 0.01;
                let p = if u <= 1.0 {
                    100.0 * u
                } else {
                    50.0 * (3.0 - u)
                };
                row(k, u, p)
            })
            .collect()
    }

    #[test]
    fn a_falling_line_gives_its_ratios_its_work_and_no_recovery() {
        let pp = PostPeak::from_history(&triangle(), 100, 1e-4);
        for (ratio, f) in [
            (pp.ratio_85, 0.85),
            (pp.ratio_75, 0.75),
            (pp.ratio_65, 0.65),
        ] {
            let expected = 1.0 + 2.0 * (1.0 - f);
            assert!((ratio.unwrap() - expected).abs() < 1e-9, "{f}: {ratio:?}");
        }
        assert_eq!(pp.largest_recovery, 0.0);
        // Triangle from the peak: ½ × 100 N × 2 mm = 0.1 J over 1e-4 m².
        assert!((pp.work_per_ligament_area_j_m2 - 1000.0).abs() < 1e-6);
    }

    #[test]
    fn a_load_that_climbs_back_reports_the_climb_and_an_unreached_level_is_none() {
        let mut history = triangle();
        history.truncate(181);
        // From 1.8 mm (60 N) the load climbs back to 90 N at 2.1 mm, then stops.
        for k in 1..=30 {
            let u = 1.8 + k as f64 * 0.01;
            history.push(row(180 + k, u, 60.0 + k as f64));
        }
        let pp = PostPeak::from_history(&history, 100, 1e-4);
        assert!((pp.largest_recovery - 0.30).abs() < 1e-12);
        assert!(pp.ratio_65.is_some() && pp.ratio_85.is_some());
        let shallow: Vec<_> = triangle().into_iter().take(111).collect();
        assert_eq!(PostPeak::from_history(&shallow, 100, 1e-4).ratio_75, None);
    }

    #[test]
    fn a_crack_along_the_loaded_diameter_crosses_every_tenth() {
        let d = 0.1;
        // Pairs of discs straddling x = 0 every 2 mm from bottom to top, and one pair far
        // off the diameter.
        let mut positions = Vec::new();
        let mut links = Vec::new();
        for k in 0..50 {
            let y = -0.049 + k as f64 * 0.002;
            positions.push(DVec2::new(-0.0007, y));
            positions.push(DVec2::new(0.0007, y));
            let mut link = Link::new(2 * k, 2 * k + 1, LinkKind::MasticMastic);
            link.status = BondStatus::BrokenTension;
            links.push(link);
        }
        positions.push(DVec2::new(0.04, 0.0));
        positions.push(DVec2::new(0.0414, 0.0));
        let mut off = Link::new(100, 101, LinkKind::MasticMastic);
        off.status = BondStatus::BrokenShear;
        links.push(off);
        links.push(Link::new(0, 2, LinkKind::MasticMastic));
        let crack = CrackFigures::from_links(&links, &positions, DVec2::ZERO, d);
        assert_eq!(crack.broken_links, 51);
        assert_eq!(crack.tenths_crossed, 10);
        assert!((crack.share_within_quarter_diameter - 50.0 / 51.0).abs() < 1e-12);
        assert!(crack.joins_the_strips());
        // Only the lower half broken: five tenths.
        let lower: Vec<_> = links[..25].to_vec();
        let half = CrackFigures::from_links(&lower, &positions, DVec2::ZERO, d);
        assert_eq!(half.tenths_crossed, 5);
        assert!(!half.joins_the_strips());
    }
}
