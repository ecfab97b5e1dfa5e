//! Drift statistics per (case, depth): the paper's r-PDF (Chu & Fan eqs
//! 15–17, model.md §2.8, A14/A15) for quadrature ensembles, and sample
//! statistics with bootstrap confidence intervals for Monte Carlo ensembles.
//!
//! Input per (case, depth) is the drift `r̂_i` (metres) of every member as
//! `Option<f64>`; `None` or a non-finite value means the member did not reach
//! the depth.
//!
//! This module holds what both modes share: the options, the errors and the
//! [`DriftStatistics`] they both return. The two estimators live apart because
//! they share no arithmetic: `quadrature` builds the r-PDF from the slope
//! intervals, `monte_carlo` works on the samples themselves.

mod monte_carlo;
mod quadrature;

pub use monte_carlo::{bootstrap_within_clearance_ci, monte_carlo_statistics};
pub use quadrature::{quadrature_rpdf, quadrature_statistics, RPdf};

/// The quantile levels reported in [`DriftStatistics`] (`q05`, `q50`, `q95`).
pub const QUANTILE_LEVELS: [f64; 3] = [0.05, 0.5, 0.95];

/// Options of the statistics stage (a `[statistics]` table in the pipeline
/// TOML; every field is optional and unknown fields are rejected).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StatsOptions {
    /// Divide by the total included probability (default `true`). With
    /// `false` the CDF tops out at the included mass and a quantile above it
    /// is `None`. Moments are always those of the included (conditional)
    /// distribution.
    pub renormalise: bool,
    /// Radius for `P(r ≤ radius)` (default 2.1 m, the Navy criterion).
    pub clearance_radius_m: f64,
    /// Bootstrap resamples for the Monte Carlo quantile intervals (default
    /// 1000; 0 disables the intervals).
    pub bootstrap_resamples: u32,
    /// Two-sided confidence level of the bootstrap intervals (default 0.95).
    pub confidence_level: f64,
}

impl Default for StatsOptions {
    fn default() -> Self {
        StatsOptions {
            renormalise: true,
            clearance_radius_m: 2.1,
            bootstrap_resamples: 1000,
            confidence_level: 0.95,
        }
    }
}

impl StatsOptions {
    /// Check the option values (call this when loading a configuration).
    pub fn validate(&self) -> Result<(), StatsError> {
        if !(self.confidence_level > 0.0 && self.confidence_level < 1.0) {
            return Err(StatsError::InvalidConfidenceLevel(self.confidence_level));
        }
        if !self.clearance_radius_m.is_finite() || self.clearance_radius_m < 0.0 {
            return Err(StatsError::InvalidClearanceRadius(self.clearance_radius_m));
        }
        Ok(())
    }
}

/// Errors of the statistics stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// `drift_m` must have one entry more than `interval_probabilities`.
    #[error(
        "drift has {drift} entries but {probabilities} interval probabilities were given \
         (expected drift entries = probabilities + 1)"
    )]
    LengthMismatch { drift: usize, probabilities: usize },
    /// An interval probability is negative or not finite.
    #[error("interval probability {index} is {value}; it must be finite and >= 0")]
    InvalidProbability { index: usize, value: f64 },
    /// `confidence_level` outside `(0, 1)`.
    #[error("confidence_level must lie in (0, 1), got {0}")]
    InvalidConfidenceLevel(f64),
    /// `clearance_radius_m` negative or not finite.
    #[error("clearance_radius_m must be finite and >= 0, got {0}")]
    InvalidClearanceRadius(f64),
}

/// Drift statistics of one (case, depth).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DriftStatistics {
    /// Number of ensemble members.
    pub members: u32,
    /// Members that reached the depth (finite drift).
    pub reached: u32,
    /// Quadrature: Σ P_i of intervals with an unreached endpoint. Monte
    /// Carlo: fraction of members that did not reach the depth.
    pub excluded_probability: f64,
    /// Quadrature: Σ P_i of the included intervals (before renormalisation;
    /// included + excluded = F(s_max)). Monte Carlo: `reached / members`.
    pub included_probability: f64,
    pub q05_m: Option<f64>,
    pub q50_m: Option<f64>,
    pub q95_m: Option<f64>,
    /// Mean of the included (conditional) distribution.
    pub mean_m: Option<f64>,
    /// Population standard deviation of the included distribution.
    pub std_m: Option<f64>,
    /// `E[(r−μ)³]/σ³`; `None` also when `σ = 0`.
    pub skewness: Option<f64>,
    /// `P(r ≤ clearance_radius_m)` under the chosen normalisation.
    pub p_within_clearance: Option<f64>,
    /// Monte Carlo only: bootstrap percentile intervals `(lower, upper)` of
    /// the three quantiles; `None` in quadrature mode, without resamples, or
    /// when a quantile is undefined.
    pub quantile_ci_m: Option<[(f64, f64); 3]>,
}

impl DriftStatistics {
    fn empty(members: u32, reached: u32, excluded: f64, included: f64) -> Self {
        DriftStatistics {
            members,
            reached,
            excluded_probability: excluded,
            included_probability: included,
            q05_m: None,
            q50_m: None,
            q95_m: None,
            mean_m: None,
            std_m: None,
            skewness: None,
            p_within_clearance: None,
            quantile_ci_m: None,
        }
    }
}

fn finite(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

fn count_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Helpers shared with the tests of the submodules.
    pub(super) fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    pub(super) fn opts(renormalise: bool) -> StatsOptions {
        StatsOptions {
            renormalise,
            ..StatsOptions::default()
        }
    }

    pub(super) fn somes(v: &[f64]) -> Vec<Option<f64>> {
        v.iter().map(|&x| Some(x)).collect()
    }

    /// Raw-moment reference (the formulas of the brief), independent of the
    /// centred implementation.
    pub(super) fn raw_moments(comps: &[(f64, f64, f64)]) -> (f64, f64, f64) {
        let w: f64 = comps.iter().map(|c| c.2).sum();
        let e1 = comps
            .iter()
            .map(|&(a, b, p)| p * (a + b) / 2.0)
            .sum::<f64>()
            / w;
        let e2 = comps
            .iter()
            .map(|&(a, b, p)| p * (a * a + a * b + b * b) / 3.0)
            .sum::<f64>()
            / w;
        let e3 = comps
            .iter()
            .map(|&(a, b, p)| p * (a + b) * (a * a + b * b) / 4.0)
            .sum::<f64>()
            / w;
        let var = e2 - e1 * e1;
        let m3 = e3 - 3.0 * e1 * e2 + 2.0 * e1 * e1 * e1;
        (e1, var.sqrt(), m3 / var.powf(1.5))
    }

    #[test]
    fn options_defaults_and_toml() {
        let d = StatsOptions::default();
        assert!(d.renormalise);
        assert_eq!(d.clearance_radius_m, 2.1);
        assert_eq!(d.bootstrap_resamples, 1000);
        assert_eq!(d.confidence_level, 0.95);
        assert!(d.validate().is_ok());
        let o: StatsOptions =
            toml::from_str("renormalise = false\nclearance_radius_m = 3.0").unwrap();
        assert!(!o.renormalise);
        assert_eq!(o.clearance_radius_m, 3.0);
        assert_eq!(o.bootstrap_resamples, 1000);
        let e: StatsOptions = toml::from_str("").unwrap();
        assert_eq!(e, d);
        assert!(toml::from_str::<StatsOptions>("renormalize = false").is_err());
        let bad = StatsOptions {
            confidence_level: 1.0,
            ..d
        };
        assert!(matches!(
            bad.validate(),
            Err(StatsError::InvalidConfidenceLevel(_))
        ));
        let bad = StatsOptions {
            clearance_radius_m: f64::NAN,
            ..d
        };
        assert!(bad.validate().is_err());
        assert!(quadrature_statistics(&somes(&[0.0, 1.0]), &[1.0], &bad).is_err());
    }
}
