//! Events: roots of scalar functions of the state on a step's dense output. There are two kinds.
//!
//! - **Depth planes**: z + H for each requested depth H, with z the system's
//!   [`elevation_m`](super::OdeSystem::elevation_m). Each crossing is recorded with the state
//!   there ([`DepthCrossing`]), in depth order; the deepest ends the run with
//!   [`StopReason::ReachedDeepestDepth`](super::StopReason::ReachedDeepestDepth). Located after a
//!   step is accepted, on that step's dense output, to the last bits.
//! - **Kinks**: the system's [`kink_function`](super::OdeSystem::kink_function), whose sign change
//!   marks a surface where the right-hand side has a kink (broadside, for the paper's law). It
//!   stops nothing: the adaptive stepper locates it on each trial's dense output, roughly, and
//!   lands a short step across it (`dopri5`).
//!
//! A crossing is a root on the interpolant, never the nearest sample, so its accuracy is that of
//! the integrator rather than of the output rate.

use super::dense::DenseOutput;
use super::OdeSystem;

/// The state of one member where it crosses one requested depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthCrossing<const N: usize> {
    pub depth_m: f64,
    pub t_s: f64,
    pub state: [f64; N],
}

/// The depth-plane events of one run: which planes are still ahead, and the crossings so far.
#[derive(Debug)]
pub(super) struct DepthPlanes<'a, const N: usize> {
    /// Requested depths (m), increasing.
    depths_m: &'a [f64],
    /// Index of the next plane to cross.
    next: usize,
    crossings: Vec<Option<DepthCrossing<N>>>,
}

impl<'a, const N: usize> DepthPlanes<'a, N> {
    pub(super) fn new(depths_m: &'a [f64]) -> Self {
        DepthPlanes {
            depths_m,
            next: 0,
            crossings: vec![None; depths_m.len()],
        }
    }

    /// One entry per requested depth, `None` when not reached.
    pub(super) fn into_crossings(self) -> Vec<Option<DepthCrossing<N>>> {
        self.crossings
    }

    /// Whether a step ending at `y1` crosses the next plane (only then is its dense output built).
    #[inline]
    pub(super) fn crossed_by<S: OdeSystem<N>>(&self, sys: &S, y1: &[f64; N]) -> bool {
        self.next < self.depths_m.len() && sys.elevation_m(y1) <= -self.depths_m[self.next]
    }

    /// Record every plane that the step from `t_s` of size `h_s`, ending at `y1`, crosses, in
    /// depth order, each at its root on `dense` with the system's projection applied to the
    /// interpolated state. Returns the crossing of the deepest plane when this step reached it.
    pub(super) fn locate<S: OdeSystem<N>, D: DenseOutput<N>>(
        &mut self,
        sys: &S,
        dense: &D,
        t_s: f64,
        h_s: f64,
        y1: &[f64; N],
    ) -> Option<DepthCrossing<N>> {
        while self.crossed_by(sys, y1) {
            let level = -self.depths_m[self.next];
            let theta = bracketed_root(|th| sys.elevation_m(&dense.eval(th)) - level);
            let mut state = dense.eval(theta);
            sys.project(&mut state);
            let crossing = DepthCrossing {
                depth_m: self.depths_m[self.next],
                t_s: t_s + theta * h_s,
                state,
            };
            self.crossings[self.next] = Some(crossing);
            self.next += 1;
            if self.next == self.depths_m.len() {
                return Some(crossing);
            }
        }
        None
    }
}

/// θ ∈ (0, 1) where the system's kink function changes sign inside a trial step, or `None` when
/// the trial does not cross a kink. `g0` is the kink function at the trial's start (computed once
/// per accepted step rather than per trial), `g1` at the trial's end; `dense` builds the trial's
/// dense output, only when the ends bracket a kink. θ is located to within `theta_tolerance`.
#[inline]
pub fn kink_in_step<const N: usize, S: OdeSystem<N>, D: DenseOutput<N>>(
    sys: &S,
    g0: Option<f64>,
    g1: Option<f64>,
    dense: impl FnOnce() -> D,
    theta_tolerance: f64,
) -> Option<f64> {
    let g0 = g0?;
    let g1 = g1?;
    // Opposite signs; NaN (a failing state) is left to the finiteness checks.
    if g0 * g1 >= 0.0 || g0.is_nan() || g1.is_nan() {
        return None;
    }
    let interp = dense();
    let theta = bracketed_root_within(
        |th| sys.kink_function(&interp.eval(th)).unwrap_or(0.0),
        g0,
        g1,
        theta_tolerance,
    );
    (theta > 0.0 && theta < 1.0).then_some(theta)
}

/// Iterations of the bracketing root search: far more than the ~50 bisections that exhaust f64.
const MAX_ROOT_ITERATIONS: usize = 200;

/// θ ∈ [0, 1] where `g` changes sign (g(0) and g(1) of opposite signs, either way round), by the
/// Illinois variant of regula falsi, which keeps a bracket and converges superlinearly. When the
/// ends do not bracket a root (round-off), the end where g has the sign of g(1) is returned.
pub fn bracketed_root(g: impl Fn(f64) -> f64) -> f64 {
    let (g0, g1) = (g(0.0), g(1.0));
    bracketed_root_within(g, g0, g1, 0.0)
}

/// [`bracketed_root`] given g(0) = `g0` and g(1) = `g1`, stopping once the bracket is at most
/// `theta_tolerance` wide (0: to the last bits), for roots that are needed only roughly.
pub fn bracketed_root_within(
    g: impl Fn(f64) -> f64,
    g0: f64,
    g1: f64,
    theta_tolerance: f64,
) -> f64 {
    // Orient so that the search sees g(a) ≥ 0 at a = 0.
    let flip = if g0 < 0.0 { -1.0 } else { 1.0 };
    let g = |th: f64| flip * g(th);
    let (mut a, mut b) = (0.0f64, 1.0f64);
    let (mut ga, mut gb) = (flip * g0, flip * g1);
    if gb == 0.0 {
        return 1.0;
    }
    if !(ga > 0.0 && gb < 0.0) {
        // The interpolant disagrees with the step ends only at round-off: fall back to an end.
        return if ga <= 0.0 { 0.0 } else { 1.0 };
    }
    let mut side = 0i8;
    for _ in 0..MAX_ROOT_ITERATIONS {
        let c = (a * gb - b * ga) / (gb - ga);
        let c = if c > a && c < b { c } else { 0.5 * (a + b) };
        let gc = g(c);
        if gc == 0.0 || (b - a) < 4.0 * f64::EPSILON {
            return c;
        }
        if gc > 0.0 {
            a = c;
            ga = gc;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            b = c;
            gb = gc;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
        if (b - a).abs() < 1e-15 || b - a <= theta_tolerance {
            break;
        }
    }
    if ga.abs() < gb.abs() {
        a
    } else {
        b
    }
}

#[cfg(test)]
mod tests {
    use super::super::dense::Hermite;
    use super::*;

    /// z(t) = 1 − 3t + t³ as a one-component system (the elevation is the state itself).
    struct Cubic;
    impl OdeSystem<1> for Cubic {
        fn rhs(&self, y: &[f64; 1]) -> [f64; 1] {
            [y[0]]
        }
        fn speed_mps(&self, _y: &[f64; 1]) -> f64 {
            1.0
        }
        fn elevation_m(&self, y: &[f64; 1]) -> f64 {
            y[0]
        }
    }

    #[test]
    fn depth_planes_are_located_in_order_on_the_dense_output() {
        let z = |t: f64| 1.0 - 3.0 * t + t * t * t;
        let dz = |t: f64| -3.0 + 3.0 * t * t;
        let dense = Hermite {
            y0: [z(0.0)],
            f0: [dz(0.0)],
            y1: [z(1.0)],
            f1: [dz(1.0)],
            h: 1.0,
        };
        // Depths 0.5 and 0.8: z = −0.5 and −0.8 inside [0, 1] (z(1) = −1); a third one below.
        let depths = [0.5, 0.8, 5.0];
        let mut planes = DepthPlanes::new(&depths);
        assert!(planes.crossed_by(&Cubic, &dense.y1));
        assert_eq!(planes.locate(&Cubic, &dense, 2.0, 1.0, &dense.y1), None);
        let c = planes.into_crossings();
        for (k, level) in [(0, -0.5), (1, -0.8)] {
            let ck = c[k].expect("crossed");
            let th = ck.t_s - 2.0;
            assert!((z(th) - level).abs() < 1e-14, "θ = {th}");
            assert!((ck.state[0] - level).abs() < 1e-14, "{ck:?}");
        }
        assert!(c[2].is_none());
    }

    #[test]
    fn bracketed_root_finds_rising_and_falling_roots_and_falls_back_to_an_end() {
        let falling = bracketed_root(|t| 0.3 - t * t);
        assert!((falling - 0.3f64.sqrt()).abs() < 1e-15, "{falling}");
        let rising = bracketed_root(|t| (t - 0.7).powi(3));
        assert!((rising - 0.7).abs() < 1e-5, "{rising}");
        assert!((bracketed_root(|t| t - 0.25) - 0.25).abs() < 1e-15);
        // No sign change: an end, never NaN.
        assert_eq!(bracketed_root(|t| 1.0 + t), 1.0);
        assert_eq!(bracketed_root(|_| 0.0), 1.0);
    }

    #[test]
    fn a_tolerance_stops_the_root_search_within_it() {
        let g = |t: f64| (t - 0.3141).powi(3) + 0.01 * (t - 0.3141);
        let full = bracketed_root(g);
        assert!((full - 0.3141).abs() < 1e-15, "{full}");
        for tol in [1e-3, 1e-6, 1e-9] {
            let rough = bracketed_root_within(g, g(0.0), g(1.0), tol);
            assert!((rough - 0.3141).abs() <= tol, "tol {tol}: {rough}");
        }
        // Fewer evaluations for a looser tolerance.
        let count = |tol: f64| {
            let evals = std::cell::Cell::new(0);
            bracketed_root_within(
                |t| {
                    evals.set(evals.get() + 1);
                    g(t)
                },
                g(0.0),
                g(1.0),
                tol,
            );
            evals.get()
        };
        assert!(
            count(1e-3) < count(0.0),
            "{} vs {}",
            count(1e-3),
            count(0.0)
        );
    }
}
