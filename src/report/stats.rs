//! The statistics of a validation campaign: mean, sample standard deviation and coefficient of
//! variation of a set of specimens (as the paper's Table III), and the agreement between
//! simulated and laboratory means over several mixtures (R² against the 1:1 line, MAPE).

/// Mean, sample standard deviation (n − 1) and coefficient of variation of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleStats {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (divisor n − 1); `None` for fewer than two values.
    pub sd: Option<f64>,
}

impl SampleStats {
    /// `None` for an empty sample.
    pub fn of(values: &[f64]) -> Option<SampleStats> {
        if values.is_empty() {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (n >= 2).then(|| {
            let squares: f64 = values.iter().map(|v| (v - mean).powi(2)).sum();
            (squares / (n - 1) as f64).sqrt()
        });
        Some(SampleStats { n, mean, sd })
    }

    /// Coefficient of variation in percent (SD / mean × 100).
    pub fn cv_pct(&self) -> Option<f64> {
        self.sd
            .filter(|_| self.mean != 0.0)
            .map(|sd| 100.0 * sd / self.mean.abs())
    }
}

/// Signed relative error of a simulated value against a reference, in percent.
pub fn relative_error_pct(simulated: f64, reference: f64) -> f64 {
    100.0 * (simulated - reference) / reference
}

/// Agreement of simulated with laboratory values over several mixtures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agreement {
    pub n: usize,
    /// R² = 1 − Σ(sim − lab)² / Σ(lab − mean(lab))²; `None` when every laboratory value is the
    /// same (in particular with a single mixture), where it is undefined.
    pub r_squared_1to1: Option<f64>,
    /// Mean absolute percentage error: mean of |sim − lab| / lab × 100.
    pub mape_pct: f64,
}

impl Agreement {
    /// From (simulated, laboratory) pairs; `None` when there are none.
    pub fn of(pairs: &[(f64, f64)]) -> Option<Agreement> {
        if pairs.is_empty() {
            return None;
        }
        let n = pairs.len();
        let lab_mean = pairs.iter().map(|&(_, lab)| lab).sum::<f64>() / n as f64;
        let residual: f64 = pairs.iter().map(|&(sim, lab)| (sim - lab).powi(2)).sum();
        let spread: f64 = pairs.iter().map(|&(_, lab)| (lab - lab_mean).powi(2)).sum();
        let r_squared_1to1 = (spread > 0.0).then(|| 1.0 - residual / spread);
        let mape_pct = pairs
            .iter()
            .map(|&(sim, lab)| relative_error_pct(sim, lab).abs())
            .sum::<f64>()
            / n as f64;
        Some(Agreement {
            n,
            r_squared_1to1,
            mape_pct,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_iii_of_the_paper() {
        // The paper's simulated MDC-19 specimens and its reported mean, SD and CV.
        let s = SampleStats::of(&[504.65, 570.00, 660.47]).unwrap();
        assert_eq!(s.n, 3);
        assert!((s.mean - 578.37).abs() < 0.005, "mean {}", s.mean);
        assert!((s.sd.unwrap() - 78.25).abs() < 0.005, "sd {:?}", s.sd);
        assert!((s.cv_pct().unwrap() - 13.53).abs() < 0.005);
    }

    #[test]
    fn hand_computed_sample() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, Σ(x − 5)² = 32, sample SD √(32/7).
        let s = SampleStats::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert_eq!(s.mean, 5.0);
        assert!((s.sd.unwrap() - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert!((s.cv_pct().unwrap() - 100.0 * (32.0f64 / 7.0).sqrt() / 5.0).abs() < 1e-12);
    }

    #[test]
    fn one_value_has_no_spread_and_no_value_no_stats() {
        let s = SampleStats::of(&[3.0]).unwrap();
        assert_eq!(s.mean, 3.0);
        assert_eq!(s.sd, None);
        assert_eq!(s.cv_pct(), None);
        assert_eq!(SampleStats::of(&[]), None);
    }

    #[test]
    fn agreement_of_three_mixtures() {
        // lab 100, 200, 300 (mean 200, Σ(lab − mean)² = 20000);
        // sim 110, 190, 330: Σ(sim − lab)² = 100 + 100 + 900 = 1100, R² = 1 − 1100/20000.
        // |errors| 10 %, 5 %, 10 %: MAPE 25/3 %.
        let a = Agreement::of(&[(110.0, 100.0), (190.0, 200.0), (330.0, 300.0)]).unwrap();
        assert_eq!(a.n, 3);
        assert!((a.r_squared_1to1.unwrap() - 0.945).abs() < 1e-12);
        assert!((a.mape_pct - 25.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn agreement_of_one_mixture_has_no_r_squared() {
        // The paper's MDC-19: simulated 578.37 against 554.57 in the laboratory.
        let a = Agreement::of(&[(578.37, 554.57)]).unwrap();
        assert_eq!(a.r_squared_1to1, None);
        assert!((a.mape_pct - 100.0 * 23.8 / 554.57).abs() < 1e-9);
        assert!((relative_error_pct(578.37, 554.57) - 4.2916).abs() < 1e-3);
        assert_eq!(Agreement::of(&[]), None);
    }

    #[test]
    fn a_perfect_fit_has_r_squared_one_and_zero_mape() {
        let a = Agreement::of(&[(1.0, 1.0), (2.0, 2.0)]).unwrap();
        assert_eq!(a.r_squared_1to1, Some(1.0));
        assert_eq!(a.mape_pct, 0.0);
    }
}
