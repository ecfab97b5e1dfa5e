//! Time integration: a driver over a [`Stepper`], with explicit stop reasons and events.
//!
//! - [`OdeSystem`]: what the integrated model supplies: the right-hand side, and the functions
//!   the stops and events need (speed, elevation, kink function) plus a projection of accepted
//!   states. The crate's model implements it in `model/ode.rs`; this module knows no state layout.
//! - [`Stepper`]: one accepted step at a time. [`rk4`]: fixed-step RK4 (the reference);
//!   [`dopri5`]: adaptive Dormand-Prince 5(4) with its PI controller and the landing on kinks
//!   (the default).
//! - [`dense`]: each stepper's dense output; [`events`]: depth planes and kinks as roots on it.
//! - [`settings`], [`stop`], [`observe`]: `[integrator]`/`[stopping]`, stop reasons, observers.
//!
//! The driver never allocates per step: states are stack arrays, and a step's dense output is
//! built only when a requested depth falls inside that step.

pub mod dense;
pub mod dopri5;
pub mod events;
pub mod observe;
pub mod rk4;
pub mod settings;
pub mod stop;

pub use dopri5::{dopri_step, Dopri5, DopriStages, DopriStep};
pub use events::DepthCrossing;
pub use observe::{StepObserver, TrajectoryRecorder};
pub use rk4::{rk4_step, Rk4};
pub use settings::{IntegratorSettings, Method, StopSettings};
pub use stop::StopReason;

use dense::DenseOutput;
use events::DepthPlanes;

/// A system of N autonomous first-order ODEs, and what the driver's stops and events need of it.
pub trait OdeSystem<const N: usize> {
    /// dy/dt (autonomous).
    fn rhs(&self, y: &[f64; N]) -> [f64; N];
    /// Speed through the water, for the stall stop (m/s).
    fn speed_mps(&self, y: &[f64; N]) -> f64;
    /// Height (m, up) whose crossings of the planes −H are the depth events.
    fn elevation_m(&self, y: &[f64; N]) -> f64;
    /// A continuous function of the state whose sign change marks a surface where the right-hand
    /// side has a kink (a jump in a derivative), or `None` when the system has none. The adaptive
    /// stepper lands a step on such a surface: error estimates across a kink are unreliable, and
    /// the error they let through does not shrink with the tolerance.
    #[inline]
    fn kink_function(&self, _y: &[f64; N]) -> Option<f64> {
        None
    }
    /// Project a state back onto the system's manifold (e.g. a unit quaternion): applied to every
    /// accepted state when the settings ask for it, and to every interpolated crossing state.
    #[inline]
    fn project(&self, _y: &mut [f64; N]) {}
}

/// An accepted step: its size, the end state (projected) and the derivative the next step starts
/// from.
#[derive(Debug, Clone, Copy)]
pub struct Step<const N: usize> {
    pub h_s: f64,
    pub y1: [f64; N],
    pub f1: [f64; N],
}

/// Work counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepStats {
    pub accepted: u64,
    pub rejected: u64,
    pub rhs_evaluations: u64,
}

/// Advances one member by accepted steps; the driver owns the time, the state and its
/// derivative, the events and the stops, the stepper its step control (step size, controller
/// memory, stages, the kink it last crossed).
///
/// The driver is generic over the stepper, so each method's inner loop is monomorphised and
/// inlined (no `dyn`); the method is chosen once, before the loop.
///
/// A lane-parallel stepper (issue #24: four members per AVX2 instruction) would sit beside this
/// trait rather than implement it: a `LaneStepper<N, L>` whose `step` takes `[[f64; N]; L]`-shaped
/// (t, y, f) and a mask of live lanes, keeps each of this trait's step-control fields per lane
/// (`h`, controller memory, `kink_g` as `[f64; L]`), and returns a mask of accepted lanes with
/// their `Step`s, each lane's accept/reject and kink redo chosen by masks in one pass. The
/// driver's per-member parts (`DepthPlanes`, the stop checks, `StepStats`) are per lane already:
/// a lane driver runs this driver's loop body for each accepted lane, building a lane's dense
/// output through `dense_output` on that lane's stages, and retires lanes as they stop.
pub trait Stepper<const N: usize> {
    /// The step's dense output.
    type Dense: DenseOutput<N>;

    /// Trial steps from (t, y, f = rhs(y)), none past `t_end_s`, until one is accepted; or the
    /// numerical failure that ends the integration. Counts rejections and right-hand sides in
    /// `stats` (not the acceptance: the driver does).
    fn step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t_s: f64,
        y: &[f64; N],
        f: &[f64; N],
        t_end_s: f64,
        stats: &mut StepStats,
    ) -> Result<Step<N>, StopReason>;

    /// The dense output of `step`, just accepted from (y0, f0).
    fn dense_output(&self, y0: &[f64; N], f0: &[f64; N], step: &Step<N>) -> Self::Dense;
}

/// The result of integrating one member.
#[derive(Debug, Clone)]
pub struct IntegrationOutcome<const N: usize> {
    pub stop_reason: StopReason,
    /// One entry per requested depth, `None` when not reached.
    pub crossings: Vec<Option<DepthCrossing<N>>>,
    pub t_final_s: f64,
    pub final_state: [f64; N],
    pub steps_accepted: u64,
    pub steps_rejected: u64,
    pub rhs_evaluations: u64,
}

/// Integrate one member from `y0` until the deepest of `depths_m` (increasing, positive) is crossed
/// or another stop applies.
pub fn integrate<const N: usize, S: OdeSystem<N>, O: StepObserver<N>>(
    sys: &S,
    y0: [f64; N],
    depths_m: &[f64],
    settings: &IntegratorSettings,
    stop: &StopSettings,
    observer: &mut O,
) -> IntegrationOutcome<N> {
    let steps = settings.max_steps;
    match settings.method {
        Method::Rk4 => drive(sys, Rk4::new(settings), y0, depths_m, steps, stop, observer),
        Method::Dp54 => {
            let stepper = Dopri5::new(sys, &y0, settings);
            drive(sys, stepper, y0, depths_m, steps, stop, observer)
        }
    }
}

/// The driver: steps until a stop, observing each accepted state and locating the depth events
/// of each step that crosses one.
fn drive<const N: usize, S: OdeSystem<N>, T: Stepper<N>, O: StepObserver<N>>(
    sys: &S,
    mut stepper: T,
    y0: [f64; N],
    depths_m: &[f64],
    max_steps: u64,
    stop: &StopSettings,
    observer: &mut O,
) -> IntegrationOutcome<N> {
    let mut planes = DepthPlanes::new(depths_m);
    let (mut t, mut y) = (0.0, y0);
    let mut f = sys.rhs(&y);
    let mut stats = StepStats {
        rhs_evaluations: 1,
        ..StepStats::default()
    };
    observer.observe(t, &y);
    let stop_reason = if !is_finite(&y) || !is_finite(&f) {
        StopReason::NonFiniteState
    } else if depths_m.is_empty() {
        StopReason::ReachedDeepestDepth
    } else {
        loop {
            if stats.accepted >= max_steps {
                break StopReason::StepLimit;
            }
            let step = match stepper.step(sys, t, &y, &f, stop.max_time_s, &mut stats) {
                Ok(step) => step,
                Err(failure) => break failure,
            };
            stats.accepted += 1;
            if planes.crossed_by(sys, &step.y1) {
                let dense = stepper.dense_output(&y, &f, &step);
                if let Some(deepest) = planes.locate(sys, &dense, t, step.h_s, &step.y1) {
                    (t, y) = (deepest.t_s, deepest.state);
                    observer.observe(t, &y);
                    break StopReason::ReachedDeepestDepth;
                }
            }
            t += step.h_s;
            (y, f) = (step.y1, step.f1);
            observer.observe(t, &y);
            if sys.speed_mps(&y) < stop.min_speed_mps {
                break StopReason::SpeedStall;
            }
            if t >= stop.max_time_s {
                break StopReason::TimeLimit;
            }
        }
    };
    IntegrationOutcome {
        stop_reason,
        crossings: planes.into_crossings(),
        t_final_s: t,
        final_state: y,
        steps_accepted: stats.accepted,
        steps_rejected: stats.rejected,
        rhs_evaluations: stats.rhs_evaluations,
    }
}

#[inline]
fn is_finite<const N: usize>(y: &[f64; N]) -> bool {
    y.iter().all(|v| v.is_finite())
}

/// y + h Σ c_i k_i.
#[inline(always)]
fn combine<const N: usize, const M: usize>(
    y: &[f64; N],
    h: f64,
    terms: [(f64, &[f64; N]); M],
) -> [f64; N] {
    // The last stage is the one just computed: everything else is summed while it is being
    // computed, and it joins with one multiply and one add.
    let (c_last, k_last) = terms[M - 1];
    let h_last = h * c_last;
    let mut out = *y;
    for i in 0..N {
        if M > 1 {
            let mut acc = 0.0;
            for (c, k) in &terms[..M - 1] {
                acc += c * k[i];
            }
            out[i] += h * acc;
        }
        out[i] += h_last * k_last[i];
    }
    out
}
