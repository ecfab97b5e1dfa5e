//! `[integrator]` and `[stopping]` of a pipeline: which method, its tolerances and step limits,
//! and when a member stops.

use serde::{Deserialize, Serialize};

use crate::lanes::LaneSetting;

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
