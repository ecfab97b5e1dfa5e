//! Classical fixed-step Runge-Kutta 4, the reference method (model.md §2.9), with the cubic
//! Hermite spline between steps as its dense output.

use super::dense::Hermite;
use super::IntegratorSettings;
use super::{combine, is_finite, OdeSystem, Step, StepStats, Stepper, StopReason};

/// One classical RK4 step from (y, f = rhs(y)).
#[inline]
pub fn rk4_step<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    y: &[f64; N],
    f: &[f64; N],
    h: f64,
) -> [f64; N] {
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

/// The fixed-step RK4 stepper: every step is accepted, none goes past the end time.
#[derive(Debug, Clone)]
pub struct Rk4 {
    dt_s: f64,
    project: bool,
}

impl Rk4 {
    pub fn new(settings: &IntegratorSettings) -> Rk4 {
        Rk4 {
            dt_s: settings.rk4_dt_s,
            project: settings.renormalise_quaternion,
        }
    }
}

impl<const N: usize> Stepper<N> for Rk4 {
    type Dense = Hermite<N>;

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
        let h_s = self.dt_s.min(t_end_s - t_s);
        let mut y1 = rk4_step(sys, y, f, h_s);
        stats.rhs_evaluations += 3;
        if !is_finite(&y1) {
            return Err(StopReason::NonFiniteState);
        }
        if self.project {
            sys.project(&mut y1);
        }
        let f1 = sys.rhs(&y1);
        stats.rhs_evaluations += 1;
        Ok(Step { h_s, y1, f1 })
    }

    fn dense_output(&self, y0: &[f64; N], f0: &[f64; N], step: &Step<N>) -> Hermite<N> {
        Hermite {
            y0: *y0,
            f0: *f0,
            y1: step.y1,
            f1: step.f1,
            h: step.h_s,
        }
    }
}
