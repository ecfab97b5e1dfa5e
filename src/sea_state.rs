//! Sea state in observable terms: the slope scale σ of the slope PDF (eq 4) from the wind speed.
//!
//! Cox & Munk (1954, "Measurement of the roughness of the sea surface from photographs of the
//! sun's glitter", J. Opt. Soc. Am. 44, 838-850) measured the mean-square slope of a clean sea
//! surface as `mss = 0.003 + 5.12e-3 U` (U the wind speed in m/s at 12.5 m above the sea), for
//! winds of about 1 to 14 m/s over the open ocean. The paper's slope PDF is isotropic, so each of
//! the two slope components carries half of it, `mss / 2`. How σ relates to that component
//! variance is a named choice ([`WindSlopeRelation`]) because the paper calls σ the "standard
//! deviation" while in Liu's PDF the component variance is σ²(n−1)/(n−2) (model.md A16).
//! `docs/sea-state.md` derives both readings.

use serde::{Deserialize, Serialize};

/// Constant term of Cox & Munk's clean-surface mean-square slope (dimensionless).
pub const COX_MUNK_MSS_INTERCEPT: f64 = 0.003;
/// Slope of Cox & Munk's clean-surface mean-square slope against wind speed (s/m).
pub const COX_MUNK_MSS_PER_MPS: f64 = 5.12e-3;
/// Height above the sea of the wind speed in Cox & Munk's law (m).
pub const COX_MUNK_WIND_HEIGHT_M: f64 = 12.5;
/// Lowest wind speed of Cox & Munk's data (m/s): below it the law is not supported.
pub const WIND_SPEED_MIN_MPS: f64 = 1.0;
/// Highest wind speed of Cox & Munk's data (m/s): above it the law is not supported.
pub const WIND_SPEED_MAX_MPS: f64 = 14.0;

/// How the slope scale σ of eq 4 is read against the per-component slope variance mss/2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WindSlopeRelation {
    /// σ is the r.m.s. slope of one component: σ² = mss/2 (the paper's own wording, "standard
    /// deviation"; exact for Liu's PDF as n → ∞).
    #[default]
    RmsComponent,
    /// σ is Liu's scale parameter: the component variance σ²(n−1)/(n−2) equals mss/2, so
    /// σ² = (mss/2)(n−2)/(n−1). Defined only for n > 2 (the variance is infinite for n ≤ 2).
    LiuVariance,
}

impl WindSlopeRelation {
    /// The name as written in a pipeline file.
    pub fn as_str(self) -> &'static str {
        match self {
            WindSlopeRelation::RmsComponent => "rms-component",
            WindSlopeRelation::LiuVariance => "liu-variance",
        }
    }
}

/// A wind speed that the relation cannot turn into a slope scale.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SeaStateError {
    #[error(
        "wind speed {0} m/s is outside Cox & Munk's data: allowed {WIND_SPEED_MIN_MPS} to {WIND_SPEED_MAX_MPS} m/s (at 12.5 m height, open ocean)"
    )]
    WindOutOfRange(f64),
    #[error(
        "wind_slope_relation = \"liu-variance\" needs peakedness n > 2 (Liu's component slope variance σ²(n−1)/(n−2) is infinite for n ≤ 2), got n = {0}; use \"rms-component\" or n > 2"
    )]
    LiuVarianceUndefined(f64),
}

/// Cox & Munk's clean-surface mean-square slope (both components together) at wind speed `U`.
pub fn mean_square_slope(wind_speed_mps: f64) -> Result<f64, SeaStateError> {
    if !(WIND_SPEED_MIN_MPS..=WIND_SPEED_MAX_MPS).contains(&wind_speed_mps) {
        return Err(SeaStateError::WindOutOfRange(wind_speed_mps));
    }
    Ok(COX_MUNK_MSS_INTERCEPT + COX_MUNK_MSS_PER_MPS * wind_speed_mps)
}

/// A slope scale resolved from the wind, kept for the record in every output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindSeaState {
    /// Wind speed at 12.5 m (m/s), as given.
    pub wind_speed_mps: f64,
    /// Which reading of σ turned mss into σ.
    pub wind_slope_relation: WindSlopeRelation,
    /// Cox & Munk's mean-square slope at that wind (both components).
    pub mean_square_slope: f64,
    /// The resolved σ of eq 4.
    pub slope_sigma: f64,
}

impl WindSeaState {
    /// Resolve σ from the wind for a case of peakedness `n`.
    pub fn resolve(
        wind_speed_mps: f64,
        relation: WindSlopeRelation,
        peakedness_n: f64,
    ) -> Result<WindSeaState, SeaStateError> {
        let mss = mean_square_slope(wind_speed_mps)?;
        let component_variance = mss / 2.0;
        let sigma_squared = match relation {
            WindSlopeRelation::RmsComponent => component_variance,
            WindSlopeRelation::LiuVariance => {
                if peakedness_n.is_nan() || peakedness_n <= 2.0 {
                    return Err(SeaStateError::LiuVarianceUndefined(peakedness_n));
                }
                component_variance * (peakedness_n - 2.0) / (peakedness_n - 1.0)
            }
        };
        Ok(WindSeaState {
            wind_speed_mps,
            wind_slope_relation: relation,
            mean_square_slope: mss,
            slope_sigma: sigma_squared.sqrt(),
        })
    }
}

/// Parquet key-value metadata key of the sea states resolved from the wind (written only when a
/// case gives `wind_speed_mps`).
pub const META_SEA_STATES: &str = "wavestrike.sea_states";

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs()
    }

    /// Worked by hand: mss = 0.003 + 0.00512 U, σ = √(mss/2).
    /// U = 1: mss = 0.00812, σ² = 0.00406, σ = 0.0637181293...;
    /// U = 5: mss = 0.0286, σ² = 0.0143, σ = 0.1195826074...;
    /// U = 10: mss = 0.0542, σ² = 0.0271, σ = 0.1646207763...;
    /// U = 14: mss = 0.07468, σ² = 0.03734, σ = 0.1932356074...
    #[test]
    fn sigma_from_wind_matches_hand_computed_values() {
        for (u, mss, sigma) in [
            (1.0, 0.00812, 0.063_718_129_288_295_97),
            (5.0, 0.0286, 0.119_582_607_431_013_98),
            (10.0, 0.0542, 0.164_620_776_331_543_3),
            (14.0, 0.07468, 0.193_235_607_484_749_05),
        ] {
            let s = WindSeaState::resolve(u, WindSlopeRelation::RmsComponent, 2.0).unwrap();
            assert!(
                close(s.mean_square_slope, mss),
                "U {u}: {}",
                s.mean_square_slope
            );
            assert!(close(s.slope_sigma, sigma), "U {u}: {}", s.slope_sigma);
        }
    }

    /// Liu's reading at U = 10, n = 4: σ² = 0.0271 · 2/3 = 0.0180666..., σ = 0.1344123...;
    /// n = 100: σ² = 0.0271 · 98/99 = 0.026826..., σ = 0.1637872...
    #[test]
    fn liu_variance_reading_scales_by_n_minus_2_over_n_minus_1() {
        let s = WindSeaState::resolve(10.0, WindSlopeRelation::LiuVariance, 4.0).unwrap();
        assert!(close(s.slope_sigma, (0.0271_f64 * 2.0 / 3.0).sqrt()));
        assert!(
            close(s.slope_sigma, 0.134_412_301_024_373_1),
            "{}",
            s.slope_sigma
        );
        let s = WindSeaState::resolve(10.0, WindSlopeRelation::LiuVariance, 100.0).unwrap();
        assert!(
            close(s.slope_sigma, 0.163_787_248_057_541_47),
            "{}",
            s.slope_sigma
        );
        // Its component variance σ²(n−1)/(n−2) gives back mss/2.
        assert!(close(s.slope_sigma.powi(2) * 99.0 / 98.0, 0.0271));
    }

    #[test]
    fn liu_variance_refuses_n_up_to_2() {
        for n in [1.5, 2.0] {
            let e = WindSeaState::resolve(10.0, WindSlopeRelation::LiuVariance, n).unwrap_err();
            assert_eq!(e, SeaStateError::LiuVarianceUndefined(n));
            assert!(e.to_string().contains("n > 2"), "{e}");
        }
    }

    #[test]
    fn winds_outside_cox_and_munk_are_refused() {
        for u in [-1.0, 0.0, 0.99, 14.01, 30.0, f64::NAN] {
            let e = mean_square_slope(u).unwrap_err();
            assert!(matches!(e, SeaStateError::WindOutOfRange(_)), "{u}");
            assert!(e.to_string().contains("allowed 1 to 14 m/s"), "{e}");
        }
        assert!(mean_square_slope(1.0).is_ok() && mean_square_slope(14.0).is_ok());
    }
}
