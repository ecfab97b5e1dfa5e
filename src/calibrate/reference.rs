//! The reference table (`data/paper-tables.csv` format), its cells located in a pipeline, the
//! objective (per-cell |ln(model/reference)|, median, mean, max, J), and the bound the data itself
//! sets on any model whose drift rises with slope.

use crate::config::Pipeline;
use crate::slope::SlopePdf;

use super::{CalibrationError, Quantile};

/// Error of a cell whose model quantile does not exist (depth not reached): as if ×100 off.
pub const UNREACHED_ERROR: f64 = 4.605_170_185_988_091; // ln 100

/// One reference value.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceCell {
    /// The table's case label.
    pub case: String,
    pub impact_speed_mps: f64,
    pub peakedness_n: f64,
    pub slope_sigma: f64,
    pub depth_m: f64,
    pub quantile: Quantile,
    pub value_m: f64,
}

/// A reference table: the consistent cells, and how many flagged cells were skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTable {
    pub cells: Vec<ReferenceCell>,
    pub skipped_inconsistent: usize,
}

impl ReferenceTable {
    /// Parse the `data/paper-tables.csv` format; rows flagged inconsistent are skipped.
    pub fn from_csv(text: &str, file: &str) -> Result<ReferenceTable, CalibrationError> {
        let err = |line: usize, message: String| CalibrationError::Reference {
            file: file.to_string(),
            line,
            message,
        };
        let rows =
            crate::report::paper::parse_table_rows(text).map_err(|e| err(e.line, e.message))?;
        let mut cells = Vec::new();
        let mut skipped = 0;
        for r in rows {
            let numbers = [
                r.impact_speed_mps,
                r.peakedness_n,
                r.slope_sigma,
                r.depth_m,
                r.q05_m,
                r.q50_m,
                r.q95_m,
            ];
            if let Some((j, v)) = numbers.iter().enumerate().find(|(_, v)| **v <= 0.0) {
                return Err(err(
                    r.line,
                    format!("column {}: {v} must be a finite number > 0", j + 2),
                ));
            }
            if r.inconsistent {
                skipped += 3;
                continue;
            }
            for q in Quantile::ALL {
                cells.push(ReferenceCell {
                    case: r.case.clone(),
                    impact_speed_mps: r.impact_speed_mps,
                    peakedness_n: r.peakedness_n,
                    slope_sigma: r.slope_sigma,
                    depth_m: r.depth_m,
                    quantile: q,
                    value_m: r.value(q),
                });
            }
        }
        if cells.is_empty() {
            return Err(err(1, "no consistent cells".into()));
        }
        Ok(ReferenceTable {
            cells,
            skipped_inconsistent: skipped,
        })
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300)
}

/// A reference cell located in a pipeline's results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSlot {
    pub case_index: usize,
    pub depth_index: usize,
}

/// Locate every cell's case (by (V, n, σ)) and depth in a pipeline.
pub fn match_cells(
    p: &Pipeline,
    table: &ReferenceTable,
    file: &str,
) -> Result<Vec<CellSlot>, CalibrationError> {
    table
        .cells
        .iter()
        .map(|c| {
            let case_index = p
                .cases
                .iter()
                .position(|k| close(k.impact_speed_mps, c.impact_speed_mps) && close(k.peakedness_n, c.peakedness_n) && close(k.slope_sigma, c.slope_sigma))
                .ok_or_else(|| CalibrationError::Setup {
                    file: file.to_string(),
                    message: format!(
                        "reference case {} (V = {}, n = {}, σ = {}) matches no case of the pipeline",
                        c.case, c.impact_speed_mps, c.peakedness_n, c.slope_sigma
                    ),
                })?;
            let depth_index = p.depths_m().iter().position(|&d| (d - c.depth_m).abs() <= 1e-6).ok_or_else(|| CalibrationError::Setup {
                file: file.to_string(),
                message: format!("reference depth {} m (case {}) is not a depth of the pipeline", c.depth_m, c.case),
            })?;
            Ok(CellSlot { case_index, depth_index })
        })
        .collect()
}

/// Per-cell errors e_c = |ln(model/reference)| (UNREACHED_ERROR when the model has no value).
pub fn cell_errors(model: &[Option<f64>], reference: &[f64]) -> Vec<f64> {
    model
        .iter()
        .zip(reference)
        .map(|(m, r)| match m {
            Some(m) if *m > 0.0 && m.is_finite() => (m / r).ln().abs(),
            _ => UNREACHED_ERROR,
        })
        .collect()
}

/// Median, mean and maximum of a non-empty list.
pub fn summarise(errors: &[f64]) -> (f64, f64, f64) {
    let mut s = errors.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let median = if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    };
    let mean = s.iter().sum::<f64>() / n as f64;
    (median, mean, s[n - 1])
}

/// J = mean(e) + w · max(e).
pub fn objective(errors: &[f64], max_weight: f64) -> f64 {
    let (_, mean, max) = summarise(errors);
    mean + max_weight * max
}

// ---------------------------------------------------------------------------------------------
// Optimisers (unit cube [0, 1]^d).

/// A pair of reference cells that no drift rising with slope can match exactly.
#[derive(Debug, Clone)]
pub struct DataConflict {
    pub low_slope: (String, f64, Quantile, f64, f64),
    pub high_slope: (String, f64, Quantile, f64, f64),
    /// sqrt(ref_low / ref_high): at least one of the two cells is off by this factor.
    pub factor: f64,
}

/// The slope tan μ at quantile level p of a case's (truncated, renormalised) slope distribution.
pub fn slope_at_level(n: f64, sigma: f64, s_max: f64, p: f64) -> f64 {
    let pdf = SlopePdf::new(n).expect("n > 1");
    sigma * pdf.quantile(p * pdf.cdf(s_max))
}

/// Conflicts in a reference table. The entry depends only on (V, tan μ), so cells of equal V and
/// depth sample one drift-versus-slope function r(tan μ); with q_p ≈ r(slope_p) (r rising), a
/// cell at a smaller slope with a larger drift than another cannot both be matched: the best split
/// leaves both off by sqrt(ratio).
pub fn data_conflicts(table: &ReferenceTable, s_max: f64) -> Vec<DataConflict> {
    let mut out = Vec::new();
    let slope = |c: &ReferenceCell| {
        slope_at_level(c.peakedness_n, c.slope_sigma, s_max, c.quantile.level())
    };
    for a in &table.cells {
        for b in &table.cells {
            if !(close(a.impact_speed_mps, b.impact_speed_mps)
                && (a.depth_m - b.depth_m).abs() < 1e-6)
            {
                continue;
            }
            let (sa, sb) = (slope(a), slope(b));
            if sa < sb && a.value_m > b.value_m {
                out.push(DataConflict {
                    low_slope: (a.case.clone(), a.depth_m, a.quantile, sa, a.value_m),
                    high_slope: (b.case.clone(), b.depth_m, b.quantile, sb, b.value_m),
                    factor: (a.value_m / b.value_m).sqrt(),
                });
            }
        }
    }
    out.sort_by(|x, y| y.factor.total_cmp(&x.factor));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objective_of_identical_tables_is_zero() {
        let r = [0.1, 2.0, 30.0];
        let m: Vec<Option<f64>> = r.iter().map(|&v| Some(v)).collect();
        let e = cell_errors(&m, &r);
        assert_eq!(summarise(&e), (0.0, 0.0, 0.0));
        assert_eq!(objective(&e, 0.5), 0.0);
    }

    #[test]
    fn one_cell_off_by_two_gives_ln2_max() {
        let r = [0.1, 2.0, 30.0, 4.0, 5.0];
        let mut m: Vec<Option<f64>> = r.iter().map(|&v| Some(v)).collect();
        m[2] = Some(60.0);
        let e = cell_errors(&m, &r);
        let (median, mean, max) = summarise(&e);
        assert!((max - 2f64.ln()).abs() < 1e-15);
        assert_eq!(median, 0.0);
        assert!((mean - 2f64.ln() / 5.0).abs() < 1e-15);
        // ×½ is the same error as ×2.
        m[2] = Some(15.0);
        assert!((summarise(&cell_errors(&m, &r)).2 - 2f64.ln()).abs() < 1e-15);
        m[2] = None;
        assert_eq!(summarise(&cell_errors(&m, &r)).2, UNREACHED_ERROR);
    }

    #[test]
    fn reference_table_parses_and_skips_inconsistent_rows() {
        let t =
            ReferenceTable::from_csv(include_str!("../../data/paper-tables.csv"), "paper").unwrap();
        assert_eq!(t.cells.len(), 63);
        assert_eq!(t.skipped_inconsistent, 9);
        let bad = format!(
            "{}\n1,300,2,0.2,12.2,0.13,x,0.32,false\n",
            crate::report::paper::TABLE_HEADER
        );
        let e = ReferenceTable::from_csv(&bad, "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.csv: line 2") && e.contains("`x`"), "{e}");
    }

    #[test]
    fn the_paper_table_has_the_161_bound() {
        let t =
            ReferenceTable::from_csv(include_str!("../../data/paper-tables.csv"), "paper").unwrap();
        let c = data_conflicts(&t, 5.0);
        let top = &c[0];
        assert!(
            (top.factor - (0.13f64 / 0.05).sqrt()).abs() < 1e-12,
            "{top:?}"
        );
        assert!(
            (top.low_slope.3 - 0.045).abs() < 5e-4 && (top.high_slope.3 - 0.064).abs() < 5e-4,
            "{top:?}"
        );
        assert_eq!(top.low_slope.1, 12.2);
    }
}
