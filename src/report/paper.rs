//! The paper's Tables 1-3 (Chu & Fan), embedded from `data/paper-tables.csv`, and the matching of a
//! run's cases and depths to them.
//!
//! A run's case matches a paper case when its (impact speed, n, σ) equal the paper's, and a depth
//! matches when it equals one of the paper's depths, so any pipeline gets comparisons for the cells
//! it shares with the paper and only its own numbers elsewhere.

use std::sync::OnceLock;

/// The CSV as shipped (a copy of the reference table; `inconsistent` marks model.md A19's rows).
pub const PAPER_TABLES_CSV: &str = include_str!("../../data/paper-tables.csv");

/// The paper's clearance criterion r ≤ 2.1 m (findings 2, 3 of its conclusions).
pub const PAPER_CLEARANCE_M: f64 = 2.1;

/// One (case, depth) row of the paper's tables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperCell {
    /// The paper's case number (1-4).
    pub case: u32,
    pub impact_speed_mps: f64,
    pub peakedness_n: f64,
    pub slope_sigma: f64,
    pub depth_m: f64,
    pub q05_m: f64,
    pub q50_m: f64,
    pub q95_m: f64,
    /// The row is internally inconsistent (model.md A19): none of its three values is compared.
    pub inconsistent: bool,
}

impl PaperCell {
    /// The value of quantile `q`.
    pub fn value(&self, q: Quantile) -> f64 {
        match q {
            Quantile::Q05 => self.q05_m,
            Quantile::Q50 => self.q50_m,
            Quantile::Q95 => self.q95_m,
        }
    }
}

/// The three quantiles of the paper's tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantile {
    Q05,
    Q50,
    Q95,
}

impl Quantile {
    /// In the order of the paper's tables: Table 1 = q0.5, Table 2 = q0.95, Table 3 = q0.05.
    pub const TABLE_ORDER: [Quantile; 3] = [Quantile::Q50, Quantile::Q95, Quantile::Q05];
    /// In increasing level.
    pub const ALL: [Quantile; 3] = [Quantile::Q05, Quantile::Q50, Quantile::Q95];

    /// The probability level p of q_p.
    pub fn level(self) -> f64 {
        match self {
            Quantile::Q05 => 0.05,
            Quantile::Q50 => 0.5,
            Quantile::Q95 => 0.95,
        }
    }

    /// q_p of a set of drift statistics.
    pub fn of(self, s: &crate::stats::DriftStatistics) -> Option<f64> {
        match self {
            Quantile::Q05 => s.q05_m,
            Quantile::Q50 => s.q50_m,
            Quantile::Q95 => s.q95_m,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Quantile::Q05 => "q0.05",
            Quantile::Q50 => "q0.5",
            Quantile::Q95 => "q0.95",
        }
    }
    pub fn table_number(self) -> u32 {
        match self {
            Quantile::Q50 => 1,
            Quantile::Q95 => 2,
            Quantile::Q05 => 3,
        }
    }
}

/// Error in the embedded table (a build defect; tests parse it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("data/paper-tables.csv line {line}: {message}")]
pub struct PaperTableError {
    pub line: usize,
    pub message: String,
}

/// Header of the table format (`data/paper-tables.csv`, and a user's own drop-test tables).
pub const TABLE_HEADER: &str =
    "case,impact_speed_mps,peakedness_n,slope_sigma,depth_m,q05_m,q50_m,q95_m,inconsistent";

/// One row of a table in the paper-tables format, its case a free label.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// 1-based line number in the text.
    pub line: usize,
    pub case: String,
    pub impact_speed_mps: f64,
    pub peakedness_n: f64,
    pub slope_sigma: f64,
    pub depth_m: f64,
    pub q05_m: f64,
    pub q50_m: f64,
    pub q95_m: f64,
    pub inconsistent: bool,
}

impl TableRow {
    /// The value of quantile `q`.
    pub fn value(&self, q: Quantile) -> f64 {
        match q {
            Quantile::Q05 => self.q05_m,
            Quantile::Q50 => self.q50_m,
            Quantile::Q95 => self.q95_m,
        }
    }
}

/// Parse a table in the paper-tables format: the header, then nine comma-separated fields a row
/// (numbers finite, `inconsistent` true or false). Shared by the report and `wavestrike calibrate`.
pub fn parse_table_rows(text: &str) -> Result<Vec<TableRow>, PaperTableError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, h)) if h.trim() == TABLE_HEADER => {}
        Some((i, h)) => {
            return Err(PaperTableError {
                line: i + 1,
                message: format!("header `{}` is not `{TABLE_HEADER}`", h.trim()),
            })
        }
        None => {
            return Err(PaperTableError {
                line: 1,
                message: format!("empty table; expected header `{TABLE_HEADER}`"),
            })
        }
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        let err = |message: String| PaperTableError {
            line: i + 1,
            message,
        };
        let f: Vec<&str> = line.trim().split(',').map(str::trim).collect();
        if f.len() != 9 {
            return Err(err(format!("expected 9 fields, found {}", f.len())));
        }
        let num = |k: usize| -> Result<f64, PaperTableError> {
            f[k].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    err(format!(
                        "field {} = `{}` is not a finite number",
                        k + 1,
                        f[k]
                    ))
                })
        };
        rows.push(TableRow {
            line: i + 1,
            case: f[0].to_string(),
            impact_speed_mps: num(1)?,
            peakedness_n: num(2)?,
            slope_sigma: num(3)?,
            depth_m: num(4)?,
            q05_m: num(5)?,
            q50_m: num(6)?,
            q95_m: num(7)?,
            inconsistent: match f[8] {
                "true" => true,
                "false" => false,
                other => {
                    return Err(err(format!(
                        "inconsistent = `{other}`, expected true/false"
                    )))
                }
            },
        });
    }
    Ok(rows)
}

/// Parse the paper's tables (the format above with whole-number case labels).
pub fn parse_paper_tables(text: &str) -> Result<Vec<PaperCell>, PaperTableError> {
    parse_table_rows(text)?
        .into_iter()
        .map(|r| {
            Ok(PaperCell {
                case: r.case.parse().map_err(|_| PaperTableError {
                    line: r.line,
                    message: format!("case `{}` is not a whole number", r.case),
                })?,
                impact_speed_mps: r.impact_speed_mps,
                peakedness_n: r.peakedness_n,
                slope_sigma: r.slope_sigma,
                depth_m: r.depth_m,
                q05_m: r.q05_m,
                q50_m: r.q50_m,
                q95_m: r.q95_m,
                inconsistent: r.inconsistent,
            })
        })
        .collect()
}

/// The embedded tables (parsed once).
pub fn paper_cells() -> &'static [PaperCell] {
    static CELLS: OnceLock<Vec<PaperCell>> = OnceLock::new();
    CELLS.get_or_init(|| {
        parse_paper_tables(PAPER_TABLES_CSV).expect("embedded data/paper-tables.csv is valid")
    })
}

/// Equality of configuration numbers written in a TOML file and in the CSV (decimal literals).
pub fn same_parameter(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// The paper's case number with these parameters, if any.
pub fn matching_case(impact_speed_mps: f64, peakedness_n: f64, slope_sigma: f64) -> Option<u32> {
    paper_cells()
        .iter()
        .find(|c| {
            same_parameter(c.impact_speed_mps, impact_speed_mps)
                && same_parameter(c.peakedness_n, peakedness_n)
                && same_parameter(c.slope_sigma, slope_sigma)
        })
        .map(|c| c.case)
}

/// The paper's row for a case at a depth, if the paper tabulates that depth.
pub fn cell(case: u32, depth_m: f64) -> Option<&'static PaperCell> {
    paper_cells()
        .iter()
        .find(|c| c.case == case && same_parameter(c.depth_m, depth_m))
}

/// The paper's (V, n, σ) of a case number.
pub fn case_parameters(case: u32) -> Option<(f64, f64, f64)> {
    paper_cells()
        .iter()
        .find(|c| c.case == case)
        .map(|c| (c.impact_speed_mps, c.peakedness_n, c.slope_sigma))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_tables_hold_four_cases_six_depths_and_the_a19_rows() {
        let cells = paper_cells();
        assert_eq!(cells.len(), 24);
        let flagged: Vec<(u32, f64)> = cells
            .iter()
            .filter(|c| c.inconsistent)
            .map(|c| (c.case, c.depth_m))
            .collect();
        assert_eq!(flagged, vec![(1, 91.4), (2, 91.4), (4, 12.2)]);
        // Spot values from the paper's text.
        let c1 = cell(1, 150.0).unwrap();
        assert_eq!((c1.q05_m, c1.q50_m, c1.q95_m), (10.5, 18.0, 22.5));
        assert_eq!(cell(3, 12.2).unwrap().q95_m, 0.54);
        assert!(cell(1, 100.0).is_none());
    }

    #[test]
    fn cases_match_by_speed_peakedness_and_sigma() {
        assert_eq!(matching_case(300.0, 2.0, 0.2), Some(1));
        assert_eq!(matching_case(300.0, 100.0, 0.2), Some(2));
        assert_eq!(matching_case(300.0, 2.0, 1.0), Some(3));
        assert_eq!(matching_case(200.0, 2.0, 0.2), Some(4));
        assert_eq!(matching_case(250.0, 10.0, 0.2), None);
        assert_eq!(matching_case(300.0, 2.0, 0.2000001), None);
        assert_eq!(case_parameters(4), Some((200.0, 2.0, 0.2)));
    }

    #[test]
    fn malformed_tables_are_rejected_with_the_line() {
        let bad = "case,impact_speed_mps,peakedness_n,slope_sigma,depth_m,q05_m,q50_m,q95_m,inconsistent\n1,300,2,0.2,12.2,x,0.16,0.32,false\n";
        assert_eq!(parse_paper_tables(bad).unwrap_err().line, 2);
        assert!(parse_paper_tables("a,b\n").is_err());
        let flag = "case,impact_speed_mps,peakedness_n,slope_sigma,depth_m,q05_m,q50_m,q95_m,inconsistent\n1,300,2,0.2,12.2,0.1,0.16,0.32,maybe\n";
        assert!(parse_paper_tables(flag).is_err());
    }
}
