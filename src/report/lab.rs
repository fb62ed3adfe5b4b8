//! The laboratory ITS of the paper's mixtures (its Table I) and its own simulated means (its
//! Table IV), looked up by a config's `mixture` field.

/// What the paper reports for a mixture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LabValue {
    /// Laboratory mean ITS (kPa) and its coefficient of variation (%).
    Known { its_kpa: f64, cv_pct: f64 },
    /// A mixture of the paper whose results are withheld from the project.
    Withheld,
    /// Not one of the paper's mixtures.
    NotInPaper,
}

/// The paper's laboratory value for `mixture` (case and spacing do not matter).
pub fn lab_value(mixture: &str) -> LabValue {
    match normalise(mixture).as_str() {
        "MDC-19" => LabValue::Known {
            its_kpa: 554.57,
            cv_pct: 5.58,
        },
        "MAM-25" | "MSC-19" => LabValue::Withheld,
        _ => LabValue::NotInPaper,
    }
}

/// The paper's own simulated mean ITS (kPa) and CV (%) for `mixture`, where it is given.
pub fn paper_simulated(mixture: &str) -> Option<(f64, f64)> {
    (normalise(mixture) == "MDC-19").then_some((578.37, 13.53))
}

/// Upper case, first word only ("MSC-19 modified" → "MSC-19"), underscores as hyphens.
fn normalise(mixture: &str) -> String {
    mixture
        .split_whitespace()
        .next()
        .unwrap_or("")
        .replace('_', "-")
        .to_uppercase()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookup_ignores_case_and_qualifiers() {
        assert_eq!(
            lab_value("mdc-19 conventional"),
            LabValue::Known {
                its_kpa: 554.57,
                cv_pct: 5.58
            }
        );
        assert_eq!(lab_value("MSC-19 modified"), LabValue::Withheld);
        assert_eq!(lab_value("MAM_25"), LabValue::Withheld);
        assert_eq!(lab_value("SMOKE"), LabValue::NotInPaper);
        assert_eq!(paper_simulated("MDC-19"), Some((578.37, 13.53)));
        assert_eq!(paper_simulated("MAM-25"), None);
    }
}
