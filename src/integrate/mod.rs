//! Time integration: a driver over a [`Stepper`], with explicit stop reasons and events.
//!
//! - [`OdeSystem`]: what the integrated model supplies: the right-hand side, and the functions
//!   the stops and events need (speed, elevation, kink function) plus a projection of accepted
//!   states. The crate's model implements it in `model/ode.rs`; this module knows no state layout.
//! - [`Stepper`]: one accepted step at a time. [`rk4`]: fixed-step RK4 (the reference);
//!   [`dopri5`]: adaptive Dormand-Prince 5(4) with its PI controller and the landing on kinks
//!   (the default).
//! - [`dense`]: each stepper's dense output; [`events`]: depth planes and kinks as roots on it.
//! - [`lanes`]: the lane driver, DP5(4) on four members at once (`[integrator] lanes`), each
//!   member's result bit for bit the scalar driver's.
//! - [`settings`], [`stop`], [`observe`]: `[integrator]`/`[stopping]`, stop reasons, observers.
//!
//! The driver never allocates per step: states are stack arrays, and a step's dense output is
//! built only when a requested depth falls inside that step.

pub mod dense;
pub mod dopri5;
pub mod events;
pub mod lanes;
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

use crate::lanes::{Avx2, F64x4, Lanes, AVX2_WIDTH};
use dense::DenseOutput;
use events::DepthPlanes;

/// A system of N autonomous first-order ODEs, and what the driver's stops and events need of it.
pub trait OdeSystem<const N: usize> {
    /// dy/dt (autonomous).
    fn rhs(&self, y: &[f64; N]) -> [f64; N];
    /// dy/dt of four states at once (component-major: `y[i]` holds component i of each lane),
    /// written into `out`, for the lane stepper ([`lanes`]); `avx2` is present when the CPU has
    /// AVX2. Each lane must get exactly the bits [`Self::rhs`] gives it: this default calls it
    /// lane by lane, and a system with a lane-generic right-hand side runs it on all four at once.
    #[inline]
    fn rhs_x4(&self, y: &[F64x4; N], out: &mut [F64x4; N], avx2: Option<Avx2>) {
        let _ = avx2;
        for l in 0..AVX2_WIDTH {
            let f = self.rhs(&std::array::from_fn(|i| y[i].0[l]));
            for (o, fi) in out.iter_mut().zip(f) {
                o.0[l] = fi;
            }
        }
    }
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
    /// For the lane stepper: the kink function at four trials' end states (component-major),
    /// as computed and after [`Self::project`], each lane's bits; `None` when the system has no
    /// kink. This default works lane by lane; a system with lane-generic forms runs them on all
    /// four at once.
    #[inline]
    fn kink_at_trial_ends_x4(&self, y1: &[F64x4; N]) -> Option<KinkAtEnds<F64x4>> {
        let mut ends = KinkAtEnds {
            computed: F64x4::splat(0.0),
            projected: F64x4::splat(0.0),
        };
        for l in 0..AVX2_WIDTH {
            let mut y: [f64; N] = std::array::from_fn(|i| y1[i].0[l]);
            ends.computed.0[l] = self.kink_function(&y)?;
            self.project(&mut y);
            ends.projected.0[l] = self.kink_function(&y)?;
        }
        Some(ends)
    }
    /// Project a state back onto the system's manifold (e.g. a unit quaternion): applied to every
    /// accepted state when the settings ask for it, and to every interpolated crossing state.
    #[inline]
    fn project(&self, _y: &mut [f64; N]) {}
}

/// The kink function at a trial's end state, as the step computed it and after the projection
/// (the kink check asks for the first, the next step's start is the second).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinkAtEnds<L = f64> {
    pub computed: L,
    pub projected: L,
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
/// The lane driver ([`lanes`]) does not implement this trait: it runs four members' trials at
/// once and hands each lane's trial to that member's [`Dopri5`] step control
/// (`Dopri5::judge`, which [`Dopri5`]'s `step` uses too) and its accepted steps to the same
/// per-member code as [`drive`] ([`Member`]).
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
    let mut member = match Member::start(sys, y0, depths_m, max_steps, observer) {
        Ok(member) => member,
        Err((finished, _)) => return finished,
    };
    let stop_reason = loop {
        let step = match stepper.step(
            sys,
            member.t_s,
            &member.y,
            &member.f,
            stop.max_time_s,
            &mut member.stats,
        ) {
            Ok(step) => step,
            Err(failure) => break failure,
        };
        if let Some(reason) = member.accept(sys, &stepper, step, max_steps, stop) {
            break reason;
        }
    };
    member.finish(stop_reason)
}

/// One member's integration as the drivers see it between steps: time, state, derivative,
/// depth events, work counters and observer. The scalar driver and the lane driver both advance
/// a member only through [`Member::start`] and [`Member::accept`], so a member's result does not
/// depend on which driver ran it.
pub(crate) struct Member<'a, const N: usize, O> {
    pub(crate) t_s: f64,
    pub(crate) y: [f64; N],
    /// rhs(y).
    pub(crate) f: [f64; N],
    pub(crate) stats: StepStats,
    planes: DepthPlanes<'a, N>,
    observer: O,
}

impl<'a, const N: usize, O: StepObserver<N>> Member<'a, N, O> {
    /// A member at y0, or its outcome when it ends before its first step (a non-finite start, no
    /// depths requested, a step limit of 0).
    pub(crate) fn start<S: OdeSystem<N>>(
        sys: &S,
        y0: [f64; N],
        depths_m: &'a [f64],
        max_steps: u64,
        mut observer: O,
    ) -> Result<Self, (IntegrationOutcome<N>, O)> {
        let f = sys.rhs(&y0);
        observer.observe(0.0, &y0);
        let member = Member {
            t_s: 0.0,
            y: y0,
            f,
            stats: StepStats {
                rhs_evaluations: 1,
                ..StepStats::default()
            },
            planes: DepthPlanes::new(depths_m),
            observer,
        };
        let reason = if !is_finite(&member.y) || !is_finite(&member.f) {
            Some(StopReason::NonFiniteState)
        } else if depths_m.is_empty() {
            Some(StopReason::ReachedDeepestDepth)
        } else if max_steps == 0 {
            Some(StopReason::StepLimit)
        } else {
            None
        };
        match reason {
            Some(reason) => Err(member.finish_observed(reason)),
            None => Ok(member),
        }
    }

    /// Whether the step to `y1` crosses the next depth plane: then [`Self::accept`] asks the
    /// stepper for its dense output.
    #[inline]
    pub(crate) fn crosses_a_depth<S: OdeSystem<N>>(&self, sys: &S, y1: &[f64; N]) -> bool {
        self.planes.crossed_by(sys, y1)
    }

    /// Take an accepted step: its depth crossings, the new state, the stops. `Some` when the
    /// member stops here (the step limit included: no further step may be taken).
    pub(crate) fn accept<S: OdeSystem<N>, T: Stepper<N>>(
        &mut self,
        sys: &S,
        stepper: &T,
        step: Step<N>,
        max_steps: u64,
        stop: &StopSettings,
    ) -> Option<StopReason> {
        self.stats.accepted += 1;
        if self.planes.crossed_by(sys, &step.y1) {
            let dense = stepper.dense_output(&self.y, &self.f, &step);
            if let Some(deepest) = self
                .planes
                .locate(sys, &dense, self.t_s, step.h_s, &step.y1)
            {
                (self.t_s, self.y) = (deepest.t_s, deepest.state);
                self.observer.observe(self.t_s, &self.y);
                return Some(StopReason::ReachedDeepestDepth);
            }
        }
        self.t_s += step.h_s;
        (self.y, self.f) = (step.y1, step.f1);
        self.observer.observe(self.t_s, &self.y);
        if sys.speed_mps(&self.y) < stop.min_speed_mps {
            return Some(StopReason::SpeedStall);
        }
        if self.t_s >= stop.max_time_s {
            return Some(StopReason::TimeLimit);
        }
        if self.stats.accepted >= max_steps {
            return Some(StopReason::StepLimit);
        }
        None
    }

    /// The outcome, once the member has stopped.
    pub(crate) fn finish(self, stop_reason: StopReason) -> IntegrationOutcome<N> {
        self.finish_observed(stop_reason).0
    }

    /// The outcome and the observer.
    pub(crate) fn finish_observed(self, stop_reason: StopReason) -> (IntegrationOutcome<N>, O) {
        (
            IntegrationOutcome {
                stop_reason,
                crossings: self.planes.into_crossings(),
                t_final_s: self.t_s,
                final_state: self.y,
                steps_accepted: self.stats.accepted,
                steps_rejected: self.stats.rejected,
                rhs_evaluations: self.stats.rhs_evaluations,
            },
            self.observer,
        )
    }
}

#[inline]
fn is_finite<const N: usize>(y: &[f64; N]) -> bool {
    y.iter().all(|v| v.is_finite())
}

/// y + h Σ c_i k_i, lane by lane (one member: `L = f64`).
#[inline(always)]
fn combine<L: Lanes, const N: usize, const M: usize>(
    y: &[L; N],
    h: L,
    terms: [(f64, &[L; N]); M],
) -> [L; N] {
    let mut out = [L::splat(0.0); N];
    combine_into(&mut out, y, h, terms);
    out
}

/// [`combine`] written into `out`: on four lanes a returned array may be built in one place and
/// copied to where it is used (a `memcpy` call of 416 bytes).
#[inline(always)]
fn combine_into<L: Lanes, const N: usize, const M: usize>(
    out: &mut [L; N],
    y: &[L; N],
    h: L,
    terms: [(f64, &[L; N]); M],
) {
    // The last stage is the one just computed: everything else is summed while it is being
    // computed, and it joins with one multiply and one add.
    let (c_last, k_last) = terms[M - 1];
    let h_last = h * L::splat(c_last);
    for_each_index::<N>(
        #[inline(always)]
        |i| {
            let mut sum = y[i];
            if M > 1 {
                let mut acc = L::splat(0.0);
                for (c, k) in &terms[..M - 1] {
                    acc = acc + L::splat(*c) * k[i];
                }
                sum = sum + h * acc;
            }
            out[i] = sum + h_last * k_last[i];
        },
    );
}

/// `f(i)` for i = 0, 1, …, N − 1 in order, four indices per loop turn. LLVM leaves the four-lane
/// form of a plain loop over the components rolled (its body is four times larger before
/// vectorization), and there the loop control cost a fifth of the stage arithmetic.
#[inline(always)]
pub(crate) fn for_each_index<const N: usize>(mut f: impl FnMut(usize)) {
    let mut i = 0;
    while i + 4 <= N {
        f(i);
        f(i + 1);
        f(i + 2);
        f(i + 3);
        i += 4;
    }
    while i < N {
        f(i);
        i += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::for_each_index;

    #[test]
    fn for_each_index_visits_every_component_once_in_order() {
        fn visited<const N: usize>() -> Vec<usize> {
            let mut seen = Vec::new();
            for_each_index::<N>(|i| seen.push(i));
            seen
        }
        // Below, at and past multiples of the four-per-turn unrolling, and the model's 13.
        assert_eq!(visited::<0>(), Vec::<usize>::new());
        assert_eq!(visited::<1>(), vec![0]);
        assert_eq!(visited::<3>(), vec![0, 1, 2]);
        assert_eq!(visited::<4>(), vec![0, 1, 2, 3]);
        assert_eq!(visited::<5>(), vec![0, 1, 2, 3, 4]);
        assert_eq!(visited::<8>(), (0..8).collect::<Vec<_>>());
        assert_eq!(visited::<13>(), (0..13).collect::<Vec<_>>());
    }
}
