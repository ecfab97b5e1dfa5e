//! Time integration: fixed-step RK4 (the reference) and adaptive Dormand-Prince 5(4) with dense
//! output (the default), behind one driver with explicit stop reasons and depth-crossing events.
//!
//! The driver never allocates per step: states are stack arrays, and a step's interpolant is built
//! only when a requested depth falls inside that step.

use serde::{Deserialize, Serialize};

use crate::model::dynamics::{normalise_quaternion, Dynamics, State, POS, STATE_LEN};
use crate::slicing::{bracketed_root_within, locate_crossing, DepthCrossing, StepInterpolant};

/// A system of 13 first-order ODEs in the layout of [`State`].
pub trait OdeSystem {
    /// dy/dt (autonomous).
    fn rhs(&self, y: &State) -> State;
    /// Speed through the water, for the stall stop (m/s).
    fn speed(&self, y: &State) -> f64;
    /// A continuous function of the state whose sign change marks a surface where the right-hand
    /// side has a kink (a jump in a derivative), or `None` when the system has none. The adaptive
    /// driver lands a step on such a surface: error estimates across a kink are unreliable, and
    /// the error they let through does not shrink with the tolerance.
    #[inline]
    fn kink_function(&self, _y: &State) -> Option<f64> {
        None
    }
}

impl OdeSystem for Dynamics {
    #[inline]
    fn rhs(&self, y: &State) -> State {
        Dynamics::rhs(self, y)
    }
    #[inline]
    fn speed(&self, y: &State) -> f64 {
        self.speed_through_water(y)
    }
    #[inline]
    fn kink_function(&self, y: &State) -> Option<f64> {
        self.broadside_function(y)
    }
}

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
    /// Rescale the quaternion to unit length after every accepted step.
    #[serde(default = "d_true")]
    pub renormalise_quaternion: bool,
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

/// Why a member's integration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Crossed the deepest requested depth (success).
    ReachedDeepestDepth,
    /// Speed through the water fell below the threshold.
    SpeedStall,
    /// Simulated time limit reached.
    TimeLimit,
    /// The state became NaN or infinite (numerical failure).
    NonFiniteState,
    /// The adaptive step fell below its minimum (numerical failure).
    StepSizeUnderflow,
    /// Too many steps (numerical failure).
    StepLimit,
}

impl StopReason {
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::ReachedDeepestDepth => "reached-deepest-depth",
            StopReason::SpeedStall => "speed-stall",
            StopReason::TimeLimit => "time-limit",
            StopReason::NonFiniteState => "non-finite-state",
            StopReason::StepSizeUnderflow => "step-size-underflow",
            StopReason::StepLimit => "step-limit",
        }
    }
    /// The member stopped before the deepest requested depth, for any reason (a numerical failure,
    /// the time limit, a speed stall): it is quarantined, i.e. listed with its reason in the
    /// manifest and the member outputs and counted as excluded at every depth it did not reach.
    pub fn is_quarantined(self) -> bool {
        self != StopReason::ReachedDeepestDepth
    }
    /// A numerical failure (as opposed to a physical stop).
    pub fn is_failure(self) -> bool {
        matches!(
            self,
            StopReason::NonFiniteState | StopReason::StepSizeUnderflow | StopReason::StepLimit
        )
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Sees the state at t = 0, after every accepted step, and at the final crossing.
pub trait StepObserver {
    fn observe(&mut self, t_s: f64, y: &State);
}

/// The observer that records nothing.
impl StepObserver for () {
    #[inline]
    fn observe(&mut self, _t_s: f64, _y: &State) {}
}

/// Records every observed state (the full-rate trajectory for MCAP), with optional decimation.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryRecorder {
    /// Keep one sample in `every` (1 = full rate); the last sample is always kept.
    pub every: usize,
    pub samples: Vec<(f64, State)>,
    seen: usize,
    pending: Option<(f64, State)>,
}

impl TrajectoryRecorder {
    pub fn new(every: usize) -> Self {
        TrajectoryRecorder {
            every: every.max(1),
            ..Default::default()
        }
    }
    /// The samples, with the final state kept even when decimation would drop it.
    pub fn finish(mut self) -> Vec<(f64, State)> {
        if let Some(p) = self.pending.take() {
            self.samples.push(p);
        }
        self.samples
    }
}

impl StepObserver for TrajectoryRecorder {
    fn observe(&mut self, t_s: f64, y: &State) {
        if self.seen.is_multiple_of(self.every) {
            self.samples.push((t_s, *y));
            self.pending = None;
        } else {
            self.pending = Some((t_s, *y));
        }
        self.seen += 1;
    }
}

/// The result of integrating one member.
#[derive(Debug, Clone)]
pub struct IntegrationOutcome {
    pub stop_reason: StopReason,
    /// One entry per requested depth, `None` when not reached.
    pub crossings: Vec<Option<DepthCrossing>>,
    pub t_final_s: f64,
    pub final_state: State,
    pub steps_accepted: u64,
    pub steps_rejected: u64,
    pub rhs_evaluations: u64,
}

#[inline]
fn is_finite(y: &State) -> bool {
    y.iter().all(|v| v.is_finite())
}

/// y + h Σ c_i k_i.
#[inline(always)]
fn combine<const N: usize>(y: &State, h: f64, terms: [(f64, &State); N]) -> State {
    // The last stage is the one just computed: everything else is summed while it is being
    // computed, and it joins with one multiply and one add.
    let (c_last, k_last) = terms[N - 1];
    let h_last = h * c_last;
    let mut out = *y;
    for i in 0..STATE_LEN {
        if N > 1 {
            let mut acc = 0.0;
            for (c, k) in &terms[..N - 1] {
                acc += c * k[i];
            }
            out[i] += h * acc;
        }
        out[i] += h_last * k_last[i];
    }
    out
}

/// One classical RK4 step from (y, f = rhs(y)).
#[inline]
pub fn rk4_step<S: OdeSystem>(sys: &S, y: &State, f: &State, h: f64) -> State {
    let k1 = f;
    let k2 = sys.rhs(&combine(y, h, [(0.5, k1)]));
    let k3 = sys.rhs(&combine(y, h, [(0.5, &k2)]));
    let k4 = sys.rhs(&combine(y, h, [(1.0, &k3)]));
    combine(
        y,
        h,
        [
            (1.0 / 6.0, k1),
            (1.0 / 3.0, &k2),
            (1.0 / 3.0, &k3),
            (1.0 / 6.0, &k4),
        ],
    )
}

// Dormand-Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Nørsett & Wanner, DOPRI5).
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error estimate coefficients (5th minus 4th order).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output coefficients (Hairer's DOPRI5 contd5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// After crossing a kink, a step may be at most this multiple of the time since the kink: the
/// solution there behaves like (t − t_kink)^1.7, and the error estimate holds only for steps short
/// against the distance to the singularity.
const KINK_GROWTH: f64 = 2.0;

/// How closely a kink is located, as a fraction of the kink step: the crossing step is centred on
/// it to this fraction (the root search stops there instead of at the last bits).
const KINK_LOCATION_TOLERANCE: f64 = 1e-3;

/// A trial that finds the kink no more than this fraction of a kink step beyond half a kink step
/// from its start is not shortened to land a sliver before the kink: the kink step starts where
/// the trial did, with the kink a little past its midpoint. Located on each trial's own
/// interpolant, a kink moves by round-off and the location tolerance, so a landing step often
/// found it again just beyond half a kink step away; its sliver of a landing step (< 0.1 µs before
/// 27 of the D0 member's 126 crossings) was followed by steps regrowing ×10 at a time from
/// nanoseconds. Without those the drift no longer scatters with the entry state's last bits, and
/// takes ~3.5 % fewer right-hand sides.
const KINK_CENTRING_SLACK: f64 = 0.1;

/// ln 1e-4: floor of the previous error in the PI controller (Hairer's DOPRI5 `facold`).
const LN_ERR_PREV_FLOOR: f64 = -9.210_340_371_976_182;

/// Floor of the error's mean square in the PI controller: (1e-10)², Hairer's DOPRI5 floor of
/// the norm, so that an exact step grows by the growth cap rather than to infinity.
const ERR_MEAN_SQUARE_FLOOR: f64 = 1e-20;

/// One Dormand-Prince trial: the 5th-order solution and the mean square of the scaled error
/// (≤ 1 accepts; its square root is Hairer's RMS error norm, which the controller never needs:
/// the next step's size waits for it, so it skips the square root).
/// Its stages stay in the caller's [`DopriStages`], where the next step and the dense output
/// read them: a trial moves no stage.
#[derive(Debug, Clone, Copy)]
pub struct DopriStep {
    pub y1: State,
    pub error_mean_square: f64,
}

/// Σ v_i as a balanced tree: 4 additions deep instead of 12 in a row (the error norm is on the
/// path from a trial's last stage to the next trial's first).
#[inline(always)]
fn tree_sum(v: &State) -> f64 {
    const _: () = assert!(STATE_LEN == 13, "tree_sum adds 13 terms");
    let pairs: [f64; 6] = std::array::from_fn(|i| v[2 * i] + v[2 * i + 1]);
    ((pairs[0] + pairs[1]) + (pairs[2] + pairs[3])) + ((pairs[4] + pairs[5]) + v[12])
}

/// The seven stage derivatives of a DP5(4) step: `[0]` = f(y) (given; FSAL from the step
/// before), `[1..6]` the inner stages, `[6]` = f(y1).
pub type DopriStages = [State; 7];

#[inline]
pub fn dopri_step<S: OdeSystem>(
    sys: &S,
    y: &State,
    k: &mut DopriStages,
    h: f64,
    rtol: f64,
    atol: f64,
) -> DopriStep {
    k[1] = sys.rhs(&combine(y, h, [(A21, &k[0])]));
    k[2] = sys.rhs(&combine(y, h, [(A31, &k[0]), (A32, &k[1])]));
    k[3] = sys.rhs(&combine(y, h, [(A41, &k[0]), (A42, &k[1]), (A43, &k[2])]));
    k[4] = sys.rhs(&combine(
        y,
        h,
        [(A51, &k[0]), (A52, &k[1]), (A53, &k[2]), (A54, &k[3])],
    ));
    k[5] = sys.rhs(&combine(
        y,
        h,
        [
            (A61, &k[0]),
            (A62, &k[1]),
            (A63, &k[2]),
            (A64, &k[3]),
            (A65, &k[4]),
        ],
    ));
    let y1 = combine(
        y,
        h,
        [
            (A71, &k[0]),
            (A73, &k[2]),
            (A74, &k[3]),
            (A75, &k[4]),
            (A76, &k[5]),
        ],
    );
    // The scales and the error's first five terms are ready before the last stage is.
    let mut inv_scale = [0.0; STATE_LEN];
    let mut err_early = [0.0; STATE_LEN];
    for i in 0..STATE_LEN {
        inv_scale[i] = 1.0 / (atol + rtol * y[i].abs().max(y1[i].abs()));
        err_early[i] =
            h * (E1 * k[0][i] + E3 * k[2][i] + E4 * k[3][i] + E5 * k[4][i] + E6 * k[5][i]);
    }
    k[6] = sys.rhs(&y1);
    let h_e7 = h * E7;
    let squares: State = std::array::from_fn(|i| {
        let scaled = (err_early[i] + h_e7 * k[6][i]) * inv_scale[i];
        scaled * scaled
    });
    DopriStep {
        y1,
        error_mean_square: tree_sum(&squares) * (1.0 / STATE_LEN as f64),
    }
}

/// Coefficients of the 4th-order continuous extension over the step [t, t + h] from `y0` to
/// `y1` with stages `k`.
pub fn dopri_dense(k: &DopriStages, y0: &State, y1: &State, h: f64) -> [State; 5] {
    let mut r = [[0.0; STATE_LEN]; 5];
    for i in 0..STATE_LEN {
        let dy = y1[i] - y0[i];
        let bspl = h * k[0][i] - dy;
        r[0][i] = y0[i];
        r[1][i] = dy;
        r[2][i] = bspl;
        r[3][i] = dy - h * k[6][i] - bspl;
        r[4][i] = h
            * (D1 * k[0][i]
                + D3 * k[2][i]
                + D4 * k[3][i]
                + D5 * k[4][i]
                + D6 * k[5][i]
                + D7 * k[6][i]);
    }
    r
}

/// Integrate one member from `y0` until the deepest of `depths_m` (increasing, positive) is crossed
/// or another stop applies. Depth crossings are roots of z + H on the step's interpolant.
pub fn integrate<S: OdeSystem, O: StepObserver>(
    sys: &S,
    y0: State,
    depths_m: &[f64],
    settings: &IntegratorSettings,
    stop: &StopSettings,
    observer: &mut O,
) -> IntegrationOutcome {
    let mut crossings: Vec<Option<DepthCrossing>> = vec![None; depths_m.len()];
    let mut next_depth = 0usize;
    let mut t = 0.0;
    let mut y = y0;
    let mut f = sys.rhs(&y);
    // The DP5(4) stages, reused by every trial (`stages[0]` is f at the step's start).
    let mut stages: DopriStages = [[0.0; STATE_LEN]; 7];
    let mut evals: u64 = 1;
    let mut accepted: u64 = 0;
    let mut rejected: u64 = 0;
    observer.observe(t, &y);

    let finish = |reason, t, y, crossings, accepted, rejected, evals| IntegrationOutcome {
        stop_reason: reason,
        crossings,
        t_final_s: t,
        final_state: y,
        steps_accepted: accepted,
        steps_rejected: rejected,
        rhs_evaluations: evals,
    };
    if !is_finite(&y) || !is_finite(&f) {
        return finish(
            StopReason::NonFiniteState,
            t,
            y,
            crossings,
            accepted,
            rejected,
            evals,
        );
    }
    if depths_m.is_empty() {
        return finish(
            StopReason::ReachedDeepestDepth,
            t,
            y,
            crossings,
            accepted,
            rejected,
            evals,
        );
    }

    let mut h = match settings.method {
        Method::Rk4 => settings.rk4_dt_s,
        Method::Dp54 => settings.initial_step_s.min(settings.max_step_s),
    };
    let mut last_rejected = false;
    // Time of the last kink crossed, while the steps after it are still growing away from it.
    let mut kink_at: Option<f64> = None;
    // The kink function at the current state (recomputed when a step is accepted).
    let mut kink_g = if settings.land_on_kinks && settings.method == Method::Dp54 {
        sys.kink_function(&y)
    } else {
        None
    };
    // PI controller (Gustafsson; Hairer & Wanner II.4): exponents on this and the last error.
    let alpha_exp = 0.2 - 0.75 * settings.pi_beta;
    // ln of the last accepted error, floored (Hairer's DOPRI5 starts it at and floors it to 1e-4).
    let mut ln_err_prev: f64 = LN_ERR_PREV_FLOOR;
    loop {
        if accepted >= settings.max_steps {
            return finish(
                StopReason::StepLimit,
                t,
                y,
                crossings,
                accepted,
                rejected,
                evals,
            );
        }
        let step_h = h.min(stop.max_time_s - t);
        // Take one step; on acceptance we have y1, f1 and, in `stages` (DP5(4)) or in y, f, y1,
        // f1 (RK4), what the step's interpolant is built from when a depth falls in the step.
        // (y1 as the step computed it, before the quaternion's renormalisation.)
        let mut y1_unnormalised = y;
        let (y1, f1) = match settings.method {
            Method::Rk4 => {
                let y1 = rk4_step(sys, &y, &f, step_h);
                evals += 3;
                if !is_finite(&y1) {
                    return finish(
                        StopReason::NonFiniteState,
                        t,
                        y,
                        crossings,
                        accepted,
                        rejected,
                        evals,
                    );
                }
                let mut y1n = y1;
                if settings.renormalise_quaternion {
                    normalise_quaternion(&mut y1n);
                }
                let f1 = sys.rhs(&y1n);
                evals += 1;
                (y1n, f1)
            }
            Method::Dp54 => {
                stages[0] = f;
                let step = dopri_step(sys, &y, &mut stages, step_h, settings.rtol, settings.atol);
                evals += 6;
                // The mean square of the scaled error: ≤ 1 exactly when the RMS norm is.
                let err_ms = step.error_mean_square;
                // A trial across a kink is redone so that the kink is crossed by one short step
                // centred on it, whatever its (there unreliable) error estimate says.
                if settings.land_on_kinks && err_ms.is_finite() {
                    let theta_tolerance = KINK_LOCATION_TOLERANCE * settings.kink_step_s / step_h;
                    if let Some(theta) =
                        kink_in_step(sys, &y, kink_g, &stages, &step, step_h, theta_tolerance)
                    {
                        let to_kink = theta * step_h;
                        let half = 0.5 * settings.kink_step_s;
                        let slack = KINK_CENTRING_SLACK * settings.kink_step_s;
                        let redo = if to_kink > half + slack {
                            Some(to_kink - half)
                        } else if step_h > settings.kink_step_s {
                            Some(settings.kink_step_s)
                        } else {
                            None
                        };
                        if let Some(h_redo) = redo {
                            rejected += 1;
                            h = h_redo;
                            last_rejected = true;
                            continue;
                        }
                        // This (short) trial crosses the kink: remember where it is.
                        kink_at = Some(t + to_kink);
                    }
                }
                if !err_ms.is_finite() || err_ms > 1.0 {
                    rejected += 1;
                    // err^(−1/5) = (mean square)^(−1/10).
                    let factor = if err_ms.is_finite() {
                        (settings.safety_factor * err_ms.powf(-0.1)).clamp(0.2, 1.0)
                    } else {
                        0.1
                    };
                    h = step_h * factor;
                    last_rejected = true;
                    if h < settings.min_step_s {
                        let reason = if err_ms.is_finite() {
                            StopReason::StepSizeUnderflow
                        } else {
                            StopReason::NonFiniteState
                        };
                        return finish(reason, t, y, crossings, accepted, rejected, evals);
                    }
                    continue;
                }
                let growth_cap = if last_rejected { 1.0 } else { 10.0 };
                // err^(−α) · err_prev^β through logarithms: one ln and one exp per step;
                // ln err = ½ ln(mean square), floored at ln 1e-10 as in Hairer's DOPRI5.
                let ln_err = 0.5 * err_ms.max(ERR_MEAN_SQUARE_FLOOR).ln();
                let factor = (settings.safety_factor
                    * (settings.pi_beta * ln_err_prev - alpha_exp * ln_err).exp())
                .clamp(0.2, growth_cap);
                ln_err_prev = ln_err.max(LN_ERR_PREV_FLOOR);
                h = (step_h * factor).min(settings.max_step_s);
                if let Some(t_kink) = kink_at {
                    let since = t + step_h - t_kink;
                    if since > 0.0 && h > KINK_GROWTH * since {
                        h = KINK_GROWTH * since;
                    } else if h <= KINK_GROWTH * since {
                        kink_at = None;
                    }
                }
                last_rejected = false;
                y1_unnormalised = step.y1;
                let mut y1 = step.y1;
                if settings.renormalise_quaternion {
                    normalise_quaternion(&mut y1);
                }
                (y1, stages[6])
            }
        };
        accepted += 1;
        let t1 = t + step_h;

        // Depth crossings inside this step, in depth order, on the step's interpolant (built
        // only for such a step: it is 65 numbers).
        let interp = if crossing_in_step(&y1, depths_m, next_depth) {
            match settings.method {
                Method::Rk4 => StepInterpolant::Hermite {
                    y0: y,
                    f0: f,
                    y1,
                    f1,
                    h: step_h,
                },
                Method::Dp54 => StepInterpolant::Dopri {
                    coeffs: dopri_dense(&stages, &y, &y1_unnormalised, step_h),
                },
            }
        } else {
            StepInterpolant::None
        };
        while next_depth < depths_m.len() && y1[POS + 2] <= -depths_m[next_depth] {
            let level = -depths_m[next_depth];
            let theta = locate_crossing(&interp, level);
            let mut state = interp.eval(theta);
            normalise_quaternion(&mut state);
            let crossing = DepthCrossing {
                depth_m: depths_m[next_depth],
                t_s: t + theta * step_h,
                state,
            };
            crossings[next_depth] = Some(crossing);
            next_depth += 1;
            if next_depth == depths_m.len() {
                let c = crossing;
                observer.observe(c.t_s, &c.state);
                return finish(
                    StopReason::ReachedDeepestDepth,
                    c.t_s,
                    c.state,
                    crossings,
                    accepted,
                    rejected,
                    evals,
                );
            }
        }

        t = t1;
        y = y1;
        f = f1;
        if kink_g.is_some() {
            kink_g = sys.kink_function(&y);
        }
        observer.observe(t, &y);
        if sys.speed(&y) < stop.min_speed_mps {
            return finish(
                StopReason::SpeedStall,
                t,
                y,
                crossings,
                accepted,
                rejected,
                evals,
            );
        }
        if t >= stop.max_time_s {
            return finish(
                StopReason::TimeLimit,
                t,
                y,
                crossings,
                accepted,
                rejected,
                evals,
            );
        }
    }
}

/// θ ∈ (0, 1) where a kink of `sys` lies inside the trial step from `y`, located on the trial's
/// dense output, or `None` when the step does not cross one.
/// `g0` is the kink function at `y`, computed once per accepted step rather than per trial; θ is
/// located to within `theta_tolerance`.
fn kink_in_step<S: OdeSystem>(
    sys: &S,
    y: &State,
    g0: Option<f64>,
    stages: &DopriStages,
    step: &DopriStep,
    h: f64,
    theta_tolerance: f64,
) -> Option<f64> {
    let g0 = g0?;
    let g1 = sys.kink_function(&step.y1)?;
    // Opposite signs; NaN (a failing state) is left to the finiteness checks.
    if g0 * g1 >= 0.0 || g0.is_nan() || g1.is_nan() {
        return None;
    }
    let interp = StepInterpolant::Dopri {
        coeffs: dopri_dense(stages, y, &step.y1, h),
    };
    let theta = bracketed_root_within(
        |th| sys.kink_function(&interp.eval(th)).unwrap_or(0.0),
        g0,
        g1,
        theta_tolerance,
    );
    (theta > 0.0 && theta < 1.0).then_some(theta)
}

#[inline]
fn crossing_in_step(y1: &State, depths_m: &[f64], next_depth: usize) -> bool {
    next_depth < depths_m.len() && y1[POS + 2] <= -depths_m[next_depth]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_controller_floor_is_ln_of_1e_minus_4() {
        assert_eq!(LN_ERR_PREV_FLOOR, 1e-4f64.ln());
    }
}
