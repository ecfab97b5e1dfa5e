//! Adaptive Dormand-Prince 5(4) (Dormand & Prince 1980; Hairer, Nørsett & Wanner, DOPRI5): the
//! tableau, one trial step, the PI step-size controller and the landing on kinks.

use super::dense::DopriDense;
use super::events::kink_in_step;
use super::{
    combine_into, for_each_index, IntegratorSettings, KinkAtEnds, OdeSystem, Step, StepStats,
    Stepper, StopReason,
};
use crate::elementary::{exp, ln_lanes};
use crate::lanes::Lanes;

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

/// Bounds of the step-size factor (Hairer's DOPRI5 `fac1`, `fac2`): no step shrinks below a
/// fifth of the last, and none grows more than tenfold (nor at all right after a rejection).
const MIN_FACTOR: f64 = 0.2;
const MAX_GROWTH: f64 = 10.0;
const MAX_GROWTH_AFTER_REJECTION: f64 = 1.0;

/// The factor a trial with a non-finite error shrinks by.
const NON_FINITE_FACTOR: f64 = 0.1;

/// A rejected trial's factor is err^(−1/5) (1/(q + 1) for the 4th-order error estimate).
const REJECTION_EXPONENT: f64 = 0.2;

/// One Dormand-Prince trial: the 5th-order solution and the mean square of the scaled error
/// (≤ 1 accepts; its square root is Hairer's RMS error norm, which the controller never needs:
/// the next step's size waits for it, so it skips the square root), and ln of that norm for the
/// controller ([`ln_error_lanes`], computed with the trial: on four lanes at once).
/// Its stages stay in the caller's [`DopriStages`], where the next step and the dense output
/// read them: a trial moves no stage.
#[derive(Debug, Clone, Copy)]
pub struct DopriStep<const N: usize> {
    /// The trial's size (s).
    pub h_s: f64,
    pub y1: [f64; N],
    pub error_mean_square: f64,
    pub ln_error: f64,
}

/// ln err = ½ ln(mean square), the mean square floored at (1e-10)² as in Hairer's DOPRI5, lane
/// by lane: what the PI controller takes of a trial, by the crate's own `ln` so that the scalar
/// and the lane stepper share its bits (libm's `ln` and `exp` per lane were a tenth of the lane
/// driver).
#[inline(always)]
pub(crate) fn ln_error_lanes<L: Lanes>(error_mean_square: L) -> L {
    L::splat(0.5) * ln_lanes(error_mean_square.max(L::splat(ERR_MEAN_SQUARE_FLOOR)))
}

/// What the lane stepper evaluated of one lane's trial together with the other lanes', for the
/// step control to take instead of evaluating it (the scalar stepper passes none).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LaneTerms {
    /// The kink function at the trial's end (`None`: the system has no kink).
    pub kink: Option<KinkAtEnds>,
    /// e^([`PiController::exponent_lanes`]): the step-size factor before safety and clamping.
    pub factor_exp: f64,
}

/// The seven stage derivatives of a DP5(4) step: `[0]` = f(y) (given; FSAL from the step
/// before), `[1..6]` the inner stages, `[6]` = f(y1).
pub type DopriStages<const N: usize> = [[f64; N]; 7];

/// Σ v_i as a balanced tree (pairs, then pairs of pairs, an odd one out carried up): for 13
/// terms 4 additions deep instead of 12 in a row (the error norm is on the path from a trial's
/// last stage to the next trial's first).
#[inline(always)]
fn tree_sum<L: Lanes, const N: usize>(v: &[L; N]) -> L {
    if N == 0 {
        return L::splat(0.0);
    }
    // The first level reads `v` itself: a copy of it cost a `memcpy` call on four lanes.
    let mut level = [L::splat(0.0); N];
    for i in 0..N / 2 {
        level[i] = v[2 * i] + v[2 * i + 1];
    }
    if N % 2 == 1 {
        level[N / 2] = v[N - 1];
    }
    let mut n = N.div_ceil(2);
    while n > 1 {
        let half = n / 2;
        for i in 0..half {
            level[i] = level[2 * i] + level[2 * i + 1];
        }
        if n % 2 == 1 {
            level[half] = level[n - 1];
        }
        n = n.div_ceil(2);
    }
    level[0]
}

/// One trial step of size `h` from `y`, with `k[0]` = f(y) given; fills `k[1..7]`.
#[inline]
pub fn dopri_step<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    y: &[f64; N],
    k: &mut DopriStages<N>,
    h: f64,
    rtol: f64,
    atol: f64,
) -> DopriStep<N> {
    let mut y1 = [0.0; N];
    let (error_mean_square, ln_error) = dopri_trial(
        |y, out: &mut [f64; N]| *out = sys.rhs(y),
        y,
        k,
        &mut y1,
        h,
        rtol,
        atol,
    );
    DopriStep {
        h_s: h,
        y1,
        error_mean_square,
        ln_error,
    }
}

/// [`dopri_step`] lane by lane, over any right-hand side of the lane type: the 5th-order
/// solution of each lane into `y1` (written in place: returned, four lanes' solution was one
/// more `memcpy` call), the error's mean square of each lane and its [`ln_error_lanes`]. One
/// member is `L = f64`.
#[inline(always)]
pub(crate) fn dopri_trial<L: Lanes, const N: usize>(
    rhs: impl Fn(&[L; N], &mut [L; N]),
    y: &[L; N],
    k: &mut [[L; N]; 7],
    y1: &mut [L; N],
    h: L,
    rtol: f64,
    atol: f64,
) -> (L, L) {
    // One buffer for the five inner stages' arguments.
    let mut stage = [L::splat(0.0); N];
    combine_into(&mut stage, y, h, [(A21, &k[0])]);
    rhs(&stage, &mut k[1]);
    combine_into(&mut stage, y, h, [(A31, &k[0]), (A32, &k[1])]);
    rhs(&stage, &mut k[2]);
    combine_into(&mut stage, y, h, [(A41, &k[0]), (A42, &k[1]), (A43, &k[2])]);
    rhs(&stage, &mut k[3]);
    combine_into(
        &mut stage,
        y,
        h,
        [(A51, &k[0]), (A52, &k[1]), (A53, &k[2]), (A54, &k[3])],
    );
    rhs(&stage, &mut k[4]);
    combine_into(
        &mut stage,
        y,
        h,
        [
            (A61, &k[0]),
            (A62, &k[1]),
            (A63, &k[2]),
            (A64, &k[3]),
            (A65, &k[4]),
        ],
    );
    rhs(&stage, &mut k[5]);
    combine_into(
        y1,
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
    let (atol, rtol) = (L::splat(atol), L::splat(rtol));
    let c = L::splat;
    let mut inv_scale = [L::splat(0.0); N];
    let mut err_early = [L::splat(0.0); N];
    for_each_index::<N>(
        #[inline(always)]
        |i| {
            inv_scale[i] = L::splat(1.0) / (atol + rtol * y[i].abs().max(y1[i].abs()));
            err_early[i] = h
                * (c(E1) * k[0][i]
                    + c(E3) * k[2][i]
                    + c(E4) * k[3][i]
                    + c(E5) * k[4][i]
                    + c(E6) * k[5][i]);
        },
    );
    rhs(y1, &mut k[6]);
    let h_e7 = h * c(E7);
    let mut squares = [L::splat(0.0); N];
    for_each_index::<N>(
        #[inline(always)]
        |i| {
            let scaled = (err_early[i] + h_e7 * k[6][i]) * inv_scale[i];
            squares[i] = scaled * scaled;
        },
    );
    let error_mean_square = tree_sum(&squares) * c(1.0 / N as f64);
    (error_mean_square, ln_error_lanes(error_mean_square))
}

/// The PI step-size controller (Gustafsson; Hairer & Wanner II.4), on the mean square of the
/// scaled error.
#[derive(Debug, Clone)]
pub struct PiController {
    safety: f64,
    /// β: exponent on the last accepted error.
    beta: f64,
    /// α = 1/5 − 3β/4: exponent on this error.
    alpha: f64,
    /// ln of the last accepted error, floored (Hairer's DOPRI5 starts it at and floors it to 1e-4).
    ln_err_prev: f64,
}

impl PiController {
    pub fn new(safety_factor: f64, pi_beta: f64) -> PiController {
        PiController {
            safety: safety_factor,
            beta: pi_beta,
            alpha: 0.2 - 0.75 * pi_beta,
            ln_err_prev: LN_ERR_PREV_FLOOR,
        }
    }

    /// ln of the last accepted error, floored.
    #[inline]
    pub(crate) fn ln_err_prev(&self) -> f64 {
        self.ln_err_prev
    }

    /// The step-size factor's logarithm before safety and clamping, lane by lane, for a trial
    /// with error mean square `err_ms` and [`ln_error_lanes`] `ln_err`: err^(−α) · err_prev^β
    /// where the trial is accepted (mean square ≤ 1), err^(−1/5) where it is not. The scalar
    /// stepper takes e^ of it one member at a time, the lane stepper on four at once, by the
    /// same `exp`.
    #[inline(always)]
    pub(crate) fn exponent_lanes<L: Lanes>(&self, ln_err_prev: L, err_ms: L, ln_err: L) -> L {
        L::select(
            err_ms.le(L::splat(1.0)),
            L::splat(self.beta) * ln_err_prev - L::splat(self.alpha) * ln_err,
            L::splat(-REJECTION_EXPONENT) * ln_err,
        )
    }

    /// e^[`Self::exponent_lanes`] for one member.
    #[inline]
    pub fn factor_exp(&self, err_ms: f64, ln_err: f64) -> f64 {
        exp(self.exponent_lanes(self.ln_err_prev, err_ms, ln_err))
    }

    /// The factor on the step size after an accepted trial whose error has the logarithm
    /// `ln_err` ([`ln_error_lanes`]) and `factor_exp` = [`Self::factor_exp`], growing at most
    /// by `growth_cap`; remembers the error for the next.
    #[inline]
    pub fn accepted(&mut self, ln_err: f64, factor_exp: f64, growth_cap: f64) -> f64 {
        let factor = (self.safety * factor_exp).clamp(MIN_FACTOR, growth_cap);
        self.ln_err_prev = ln_err.max(LN_ERR_PREV_FLOOR);
        factor
    }

    /// The factor on the step size after a rejected trial with error mean square `err_ms`
    /// (> 1, or not finite) and `factor_exp` = [`Self::factor_exp`].
    #[inline]
    pub fn rejected(&self, err_ms: f64, factor_exp: f64) -> f64 {
        if err_ms.is_finite() {
            (self.safety * factor_exp).clamp(MIN_FACTOR, 1.0)
        } else {
            NON_FINITE_FACTOR
        }
    }
}

/// The adaptive DP5(4) stepper: trials until one is accepted, and the landing on kinks.
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
    rtol: f64,
    atol: f64,
    max_step_s: f64,
    min_step_s: f64,
    project: bool,
    /// The kink step (s) when landing on kinks, `None` for plain error control.
    kink_step_s: Option<f64>,
    controller: PiController,
    /// The next trial's size (s).
    h_s: f64,
    last_rejected: bool,
    /// Time of the last kink crossed, while the steps after it are still growing away from it.
    kink_at_s: Option<f64>,
    /// The kink function at the current state (recomputed when a step is accepted).
    kink_g: Option<f64>,
    /// The stages of the last trial (`stages[0]` is f at its start).
    stages: DopriStages<N>,
    /// The last accepted y1 as the step computed it (before the projection), for the dense output.
    y1_computed: [f64; N],
}

impl<const N: usize> Dopri5<N> {
    /// The stepper for an integration from `y0`.
    pub fn new<S: OdeSystem<N>>(sys: &S, y0: &[f64; N], settings: &IntegratorSettings) -> Self {
        Dopri5 {
            rtol: settings.rtol,
            atol: settings.atol,
            max_step_s: settings.max_step_s,
            min_step_s: settings.min_step_s,
            project: settings.renormalise_quaternion,
            kink_step_s: settings.land_on_kinks.then_some(settings.kink_step_s),
            controller: PiController::new(settings.safety_factor, settings.pi_beta),
            h_s: settings.initial_step_s.min(settings.max_step_s),
            last_rejected: false,
            kink_at_s: None,
            kink_g: if settings.land_on_kinks {
                sys.kink_function(y0)
            } else {
                None
            },
            stages: [[0.0; N]; 7],
            y1_computed: [0.0; N],
        }
    }

    /// Its step-size controller (the lane stepper evaluates the controller's exponential of four
    /// lanes at once).
    #[inline]
    pub(crate) fn controller(&self) -> &PiController {
        &self.controller
    }

    /// The size of the next trial from `t_s` (none goes past `t_end_s`).
    #[inline]
    pub(crate) fn trial_size(&self, t_s: f64, t_end_s: f64) -> f64 {
        self.h_s.min(t_end_s - t_s)
    }

    /// The stages a trial fills (`[0]` = f at its start), for the lane stepper, which computes
    /// them elsewhere and hands over `[6]` before [`Self::judge`], the rest only when a dense
    /// output needs them.
    #[inline]
    pub(crate) fn stages_mut(&mut self) -> &mut DopriStages<N> {
        &mut self.stages
    }

    /// The step control's verdict on a trial from (`t_s`, `y`) whose stages are in
    /// `self.stages`: the accepted step, the failure that ends the integration, or `None` to try
    /// again (with the next size set). Counts the trial's right-hand sides and any rejection.
    /// `self.stages[6]` must hold the trial's last stage; `complete_stages` fills the others
    /// where the caller left them out, and runs only when the kink check needs the dense output.
    /// `lane_terms` holds what the lane stepper evaluated for the trial (the kink function at its
    /// end, the controller's exponential); without them they are evaluated here. The scalar
    /// stepper and the lane stepper both decide through this, so a member's steps do not depend
    /// on which ran it.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn judge<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t_s: f64,
        y: &[f64; N],
        trial: &DopriStep<N>,
        lane_terms: Option<LaneTerms>,
        stats: &mut StepStats,
        complete_stages: impl FnOnce(&mut DopriStages<N>),
    ) -> Option<Result<Step<N>, StopReason>> {
        let h_s = trial.h_s;
        stats.rhs_evaluations += 6;
        // The mean square of the scaled error: ≤ 1 exactly when the RMS norm is.
        let err_ms = trial.error_mean_square;
        if let Some(kink_step_s) = self.kink_step_s.filter(|_| err_ms.is_finite()) {
            let g1 = match lane_terms {
                None => sys.kink_function(&trial.y1),
                Some(terms) => terms.kink.map(|e| e.computed),
            };
            if let Some(h_redo) =
                self.kink_redo(sys, t_s, y, trial, g1, kink_step_s, complete_stages)
            {
                stats.rejected += 1;
                self.h_s = h_redo;
                self.last_rejected = true;
                return None;
            }
        }
        let factor_exp = match lane_terms {
            None => self.controller.factor_exp(err_ms, trial.ln_error),
            Some(terms) => terms.factor_exp,
        };
        if !err_ms.is_finite() || err_ms > 1.0 {
            stats.rejected += 1;
            self.h_s = h_s * self.controller.rejected(err_ms, factor_exp);
            self.last_rejected = true;
            if self.h_s < self.min_step_s {
                return Some(Err(if err_ms.is_finite() {
                    StopReason::StepSizeUnderflow
                } else {
                    StopReason::NonFiniteState
                }));
            }
            return None;
        }
        let growth_cap = if self.last_rejected {
            MAX_GROWTH_AFTER_REJECTION
        } else {
            MAX_GROWTH
        };
        let factor = self
            .controller
            .accepted(trial.ln_error, factor_exp, growth_cap);
        self.h_s = (h_s * factor).min(self.max_step_s);
        if let Some(t_kink) = self.kink_at_s {
            let since = t_s + h_s - t_kink;
            if since > 0.0 && self.h_s > KINK_GROWTH * since {
                self.h_s = KINK_GROWTH * since;
            } else if self.h_s <= KINK_GROWTH * since {
                self.kink_at_s = None;
            }
        }
        self.last_rejected = false;
        self.y1_computed = trial.y1;
        let mut y1 = trial.y1;
        if self.project {
            sys.project(&mut y1);
        }
        if self.kink_g.is_some() {
            self.kink_g = match lane_terms {
                None => sys.kink_function(&y1),
                Some(terms) => terms.kink.map(|e| {
                    if self.project {
                        e.projected
                    } else {
                        e.computed
                    }
                }),
            };
        }
        Some(Ok(Step {
            h_s,
            y1,
            f1: self.stages[6],
        }))
    }

    /// A trial from `t_s` that crosses a kink is redone so that the kink is crossed
    /// by one short step centred on it, whatever its (there unreliable) error estimate says:
    /// returns the size of the redo, or `None` when this trial is the step that crosses it (then
    /// remembered) or crosses none.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn kink_redo<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t_s: f64,
        y: &[f64; N],
        trial: &DopriStep<N>,
        g1: Option<f64>,
        kink_step_s: f64,
        complete_stages: impl FnOnce(&mut DopriStages<N>),
    ) -> Option<f64> {
        let h_s = trial.h_s;
        let theta_tolerance = KINK_LOCATION_TOLERANCE * kink_step_s / h_s;
        let stages = &mut self.stages;
        let theta = kink_in_step(
            sys,
            self.kink_g,
            g1,
            || {
                complete_stages(stages);
                DopriDense::new(stages, y, &trial.y1, h_s)
            },
            theta_tolerance,
        )?;
        let to_kink = theta * h_s;
        let half = 0.5 * kink_step_s;
        let slack = KINK_CENTRING_SLACK * kink_step_s;
        if to_kink > half + slack {
            Some(to_kink - half)
        } else if h_s > kink_step_s {
            Some(kink_step_s)
        } else {
            // This (short) trial crosses the kink: remember where it is.
            self.kink_at_s = Some(t_s + to_kink);
            None
        }
    }
}

impl<const N: usize> Stepper<N> for Dopri5<N> {
    type Dense = DopriDense<N>;

    #[inline]
    fn step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t_s: f64,
        y: &[f64; N],
        f: &[f64; N],
        t_end_s: f64,
        stats: &mut StepStats,
    ) -> Result<Step<N>, StopReason> {
        loop {
            let h_s = self.trial_size(t_s, t_end_s);
            self.stages[0] = *f;
            let trial = dopri_step(sys, y, &mut self.stages, h_s, self.rtol, self.atol);
            // The trial filled every stage.
            let verdict = self.judge(sys, t_s, y, &trial, None, stats, |_| ());
            if let Some(verdict) = verdict {
                return verdict;
            }
        }
    }

    fn dense_output(&self, y0: &[f64; N], _f0: &[f64; N], step: &Step<N>) -> DopriDense<N> {
        DopriDense::new(&self.stages, y0, &self.y1_computed, step.h_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn after_a_step_below_the_floor_the_next_growth_uses_the_floor() {
        // Hairer's defaults: safety 0.9, β = 0.04, so α = 0.2 − 0.75 · 0.04 = 0.17.
        let mut c = PiController::new(0.9, 0.04);
        // First step, error 1e-6 (mean square 1e-12), with the previous error starting at the
        // floor 1e-4: 0.9 · (1e-4)^0.04 · (1e-6)^−0.17 = 0.9 · 10^(−0.16 + 1.02) = 0.9 · 10^0.86.
        let ln_err = ln_error_lanes(1e-12);
        let first = c.accepted(ln_err, c.factor_exp(1e-12, ln_err), MAX_GROWTH);
        assert!(
            (first - 0.9 * 7.244_359_600_749_901).abs() < 1e-12,
            "{first}"
        );
        // Second step, error 1e-2 (mean square 1e-4). The previous error, 1e-6, is below the
        // floor, so it counts as 1e-4: 0.9 · 10^(−0.16 + 0.34) = 0.9 · 10^0.18. (Without the
        // floor: 0.9 · 10^(−0.24 + 0.34) = 0.9 · 10^0.1 = 1.1331.)
        let ln_err = ln_error_lanes(1e-4);
        let second = c.accepted(ln_err, c.factor_exp(1e-4, ln_err), MAX_GROWTH);
        assert!(
            (second - 0.9 * 1.513_561_248_436_208_2).abs() < 1e-12,
            "{second}"
        );
    }

    #[test]
    fn a_rejected_trial_shrinks_by_the_fifth_root_of_its_error() {
        // Mean square 4 (RMS error 2): 0.9 · 2^(−1/5) = 0.9 · 0.870 550 563 296 124 = 0.7835;
        // mean square 1e6 (error 1000): 0.9 · 1000^(−0.2) = 0.9 · 0.251 = 0.226, above the
        // floor 0.2; 1e10 (error 1e5): 0.9 · 0.1 = 0.09, floored to 0.2; NaN: the fixed 0.1.
        let c = PiController::new(0.9, 0.04);
        let rejected =
            |err_ms: f64| c.rejected(err_ms, c.factor_exp(err_ms, ln_error_lanes(err_ms)));
        assert!((rejected(4.0) - 0.9 * 0.870_550_563_296_124).abs() < 1e-14);
        assert!((rejected(1e6) - 0.9 * 0.251_188_643_150_958).abs() < 1e-14);
        assert_eq!(rejected(1e10), MIN_FACTOR);
        assert_eq!(rejected(f64::NAN), NON_FINITE_FACTOR);
        assert_eq!(rejected(f64::INFINITY), NON_FINITE_FACTOR);
    }

    #[test]
    fn the_balanced_sum_adds_every_term() {
        let v: [f64; 13] = std::array::from_fn(|i| (i + 1) as f64);
        assert_eq!(tree_sum(&v), 91.0);
        assert_eq!(tree_sum(&[2.5]), 2.5);
        assert_eq!(tree_sum(&[1.0, 2.0, 4.0]), 7.0);
    }
}
