//! `[integrator]` and `[stopping]` of a pipeline: which method, its tolerances and step limits,
//! and when a member stops.

use serde::{Deserialize, Serialize};

use crate::lanes::{Avx2, AVX2_WIDTH};

/// Which integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Adaptive Dormand-Prince 5(4) with its 4th-order dense output. Default.
    #[default]
    Dp54,
    /// Classical fixed-step Runge-Kutta 4 with cubic Hermite interpolation between steps.
    Rk4,
}

fn d_rk4_dt() -> f64 {
    1e-4
}
fn d_rtol() -> f64 {
    1e-8
}
fn d_atol() -> f64 {
    1e-8
}
fn d_h0() -> f64 {
    1e-5
}
fn d_hmax() -> f64 {
    0.05
}
fn d_hmin() -> f64 {
    1e-12
}
fn d_kink_step() -> f64 {
    1e-5
}
fn d_max_steps() -> u64 {
    20_000_000
}
fn d_true() -> bool {
    true
}
fn d_safety() -> f64 {
    0.9
}
fn d_pi_beta() -> f64 {
    0.04
}
fn d_min_speed() -> f64 {
    0.5
}
fn d_max_time() -> f64 {
    20.0
}

/// Integrator settings (`[integrator]` in a pipeline).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSettings {
    #[serde(default)]
    pub method: Method,
    /// RK4 time step (s). model.md §2.9: 1e-4 s (2e-4 s converged to < 0.1 %).
    #[serde(default = "d_rk4_dt")]
    pub rk4_dt_s: f64,
    /// DP5(4) relative tolerance.
    #[serde(default = "d_rtol")]
    pub rtol: f64,
    /// DP5(4) absolute tolerance (state units: m, m/s, 1, rad/s).
    #[serde(default = "d_atol")]
    pub atol: f64,
    /// DP5(4) first trial step (s).
    #[serde(default = "d_h0")]
    pub initial_step_s: f64,
    /// DP5(4) largest step (s).
    #[serde(default = "d_hmax")]
    pub max_step_s: f64,
    /// DP5(4) smallest step before giving up with `step-size-underflow` (s).
    #[serde(default = "d_hmin")]
    pub min_step_s: f64,
    /// Step-size controller safety factor.
    #[serde(default = "d_safety")]
    pub safety_factor: f64,
    /// β of the PI step-size controller (Hairer's DOPRI5 default 0.04; 0 = plain I-controller).
    #[serde(default = "d_pi_beta")]
    pub pi_beta: f64,
    /// DP5(4): cross kinks of the right-hand side (the coefficient law switches branch at
    /// broadside, α = π/2, where C_l grows like (α − π/2)^0.7) with a step of `kink_step_s`
    /// centred on the kink (to a tenth of that step), located on the dense output of each trial
    /// that crosses it, and let the steps after it grow to at most twice the time since the kink.
    /// A step straddling such a kink fools the embedded error estimate (both orders err alike),
    /// and the error let through does not shrink with the tolerance. `false` = plain error
    /// control everywhere.
    #[serde(default = "d_true")]
    pub land_on_kinks: bool,
    /// DP5(4): size of the step that crosses a kink (s); see `land_on_kinks`.
    #[serde(default = "d_kink_step")]
    pub kink_step_s: f64,
    /// Accepted steps before giving up with `step-limit`.
    #[serde(default = "d_max_steps")]
    pub max_steps: u64,
    /// Rescale the quaternion to unit length after every accepted step: the system's projection
    /// ([`super::OdeSystem::project`]), applied to every accepted state when set.
    #[serde(default = "d_true")]
    pub renormalise_quaternion: bool,
    /// DP5(4): members one stepper advances at once: `"auto"` (4 where the CPU has AVX2, else 1),
    /// 1 (the scalar stepper) or 4 (the lane stepper). No result depends on it, bit for bit, so
    /// like the thread count it stays out of the outputs' recorded settings; the manifests
    /// record the width a run used (`lanes`).
    #[serde(default, skip_serializing)]
    pub lanes: LaneSetting,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        toml::from_str("").expect("empty integrator table takes every default")
    }
}

/// When a member stops (model.md §2.9) (`[stopping]`); the deepest requested depth also stops it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSettings {
    /// Stop when the speed through the water falls below this (m/s).
    #[serde(default = "d_min_speed")]
    pub min_speed_mps: f64,
    /// Stop at this simulated time (s).
    #[serde(default = "d_max_time")]
    pub max_time_s: f64,
}

impl Default for StopSettings {
    fn default() -> Self {
        toml::from_str("").expect("empty stopping table takes every default")
    }
}

/// `[integrator] lanes`: how many members one stepper advances at once. Written `"auto"`, `1` or
/// `4` in a pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LaneSetting {
    /// 4 where the CPU has AVX2, else 1 (the default).
    #[default]
    Auto,
    /// Exactly this many: 1 (the scalar stepper) or 4 (the lane stepper, with AVX2 where the
    /// CPU has it and the same arithmetic without it where it does not).
    Width(u8),
}

impl Serialize for LaneSetting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            LaneSetting::Auto => s.serialize_str("auto"),
            LaneSetting::Width(w) => s.serialize_u8(*w),
        }
    }
}

impl<'de> Deserialize<'de> for LaneSetting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = LaneSetting;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"auto\", 1 or 4")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<LaneSetting, E> {
                if v == "auto" {
                    Ok(LaneSetting::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<LaneSetting, E> {
                u8::try_from(v)
                    .ok()
                    .map(LaneSetting::Width)
                    .filter(|s| s.is_valid())
                    .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<LaneSetting, E> {
                self.visit_i64(i64::try_from(v).unwrap_or(i64::MAX))
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// The widths `lanes` may force.
pub const ALLOWED_WIDTHS: [u8; 2] = [1, AVX2_WIDTH as u8];

impl LaneSetting {
    /// The number of members per stepper this setting gives on this CPU.
    pub fn resolve(self) -> usize {
        match self {
            LaneSetting::Auto => {
                if Avx2::detect().is_some() {
                    AVX2_WIDTH
                } else {
                    1
                }
            }
            LaneSetting::Width(w) => w as usize,
        }
    }
    /// Whether the width is one the steppers have.
    pub fn is_valid(self) -> bool {
        match self {
            LaneSetting::Auto => true,
            LaneSetting::Width(w) => ALLOWED_WIDTHS.contains(&w),
        }
    }
}

impl std::fmt::Display for LaneSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LaneSetting::Auto => f.write_str("auto"),
            LaneSetting::Width(w) => write!(f, "{w}"),
        }
    }
}

impl std::str::FromStr for LaneSetting {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let setting = match s {
            "auto" => LaneSetting::Auto,
            _ => LaneSetting::Width(
                s.parse()
                    .map_err(|_| format!("expected auto, 1 or 4, got {s:?}"))?,
            ),
        };
        if setting.is_valid() {
            Ok(setting)
        } else {
            Err(format!("expected auto, 1 or 4, got {s}"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_settings_parse_and_resolve() {
        assert_eq!("auto".parse::<LaneSetting>(), Ok(LaneSetting::Auto));
        assert_eq!("1".parse::<LaneSetting>(), Ok(LaneSetting::Width(1)));
        assert_eq!("4".parse::<LaneSetting>(), Ok(LaneSetting::Width(4)));
        assert!("2".parse::<LaneSetting>().is_err());
        assert!("eight".parse::<LaneSetting>().is_err());
        assert_eq!(LaneSetting::Width(1).resolve(), 1);
        assert_eq!(LaneSetting::Width(4).resolve(), 4);
        let auto = LaneSetting::Auto.resolve();
        assert_eq!(auto == 4, Avx2::detect().is_some());
        #[derive(Deserialize, Serialize)]
        struct T {
            lanes: LaneSetting,
        }
        let t: T = toml::from_str("lanes = \"auto\"").unwrap();
        assert_eq!(t.lanes, LaneSetting::Auto);
        let t: T = toml::from_str("lanes = 4").unwrap();
        assert_eq!(t.lanes, LaneSetting::Width(4));
        assert!(toml::from_str::<T>("lanes = \"fast\"").is_err());
        assert_eq!(
            toml::to_string(&T {
                lanes: LaneSetting::Auto
            })
            .unwrap()
            .trim(),
            "lanes = \"auto\""
        );
    }
}
