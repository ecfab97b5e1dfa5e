//! Depth slicing: the exact state where the centre of mass crosses z = −H.
//!
//! A crossing is a root of z(t) + H on the step's interpolant (DP5(4) dense output, or the cubic
//! Hermite spline of an RK4 step), never the nearest sample, so its accuracy is that of the
//! integrator rather than of the output rate.

use nalgebra::Vector3;
use serde::Serialize;

use crate::model::dynamics::{orientation, velocity, State, POS, STATE_LEN};

/// The state of one member where it crosses one requested depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthCrossing {
    pub depth_m: f64,
    pub t_s: f64,
    pub state: State,
}

/// Derived quantities of a crossing, in SI units with degrees only at this edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CrossingSummary {
    pub depth_m: f64,
    pub t_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    /// Horizontal drift from the impact point (A20: of the centre of mass).
    pub r_m: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub vz_mps: f64,
    pub speed_mps: f64,
    /// Angle between the body axis and the velocity (deg).
    pub attack_angle_deg: f64,
    pub qw: f64,
    pub qx: f64,
    pub qy: f64,
    pub qz: f64,
    /// Angle of the body axis below the horizontal (deg; 90 = nose straight down).
    pub pitch_down_deg: f64,
    /// Azimuth of the body axis' horizontal projection (deg, from +x toward +y).
    pub axis_azimuth_deg: f64,
    pub wx_radps: f64,
    pub wy_radps: f64,
    pub wz_radps: f64,
}

impl DepthCrossing {
    /// Horizontal drift r (m).
    pub fn drift_m(&self) -> f64 {
        self.state[POS].hypot(self.state[POS + 1])
    }

    /// The derived quantities, with the attack angle measured against the body's motion through
    /// water moving at `water_velocity_mps`.
    pub fn summary(&self, water_velocity_mps: [f64; 3]) -> CrossingSummary {
        let y = &self.state;
        let q = orientation(y);
        let e = q * Vector3::x();
        let v = velocity(y);
        let through_water = v - Vector3::from(water_velocity_mps);
        let attack = if through_water.norm() > 0.0 {
            e.dot(&through_water.normalize()).clamp(-1.0, 1.0).acos()
        } else {
            0.0
        };
        CrossingSummary {
            depth_m: self.depth_m,
            t_s: self.t_s,
            x_m: y[0],
            y_m: y[1],
            z_m: y[2],
            r_m: self.drift_m(),
            vx_mps: v.x,
            vy_mps: v.y,
            vz_mps: v.z,
            speed_mps: v.norm(),
            attack_angle_deg: attack.to_degrees(),
            qw: q.w,
            qx: q.i,
            qy: q.j,
            qz: q.k,
            pitch_down_deg: (-e.z).clamp(-1.0, 1.0).asin().to_degrees(),
            axis_azimuth_deg: e.y.atan2(e.x).to_degrees(),
            wx_radps: y[10],
            wy_radps: y[11],
            wz_radps: y[12],
        }
    }
}

/// The continuous solution over one accepted step [t, t + h], as a function of θ ∈ [0, 1].
#[derive(Debug, Clone)]
pub enum StepInterpolant {
    /// No interpolant was built (no crossing in the step).
    None,
    /// Cubic Hermite from end values and derivatives (RK4).
    Hermite {
        y0: State,
        f0: State,
        y1: State,
        f1: State,
        h: f64,
    },
    /// Dormand-Prince 4th-order dense output coefficients.
    Dopri { coeffs: [State; 5] },
}

impl StepInterpolant {
    /// Component `i` at θ.
    #[inline]
    pub fn eval_component(&self, theta: f64, i: usize) -> f64 {
        match self {
            StepInterpolant::None => f64::NAN,
            StepInterpolant::Hermite { y0, f0, y1, f1, h } => {
                let t2 = theta * theta;
                let t3 = t2 * theta;
                let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
                let h10 = t3 - 2.0 * t2 + theta;
                let h01 = -2.0 * t3 + 3.0 * t2;
                let h11 = t3 - t2;
                h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
            }
            StepInterpolant::Dopri { coeffs: r } => {
                let s = 1.0 - theta;
                r[0][i] + theta * (r[1][i] + s * (r[2][i] + theta * (r[3][i] + s * r[4][i])))
            }
        }
    }

    /// The whole state at θ.
    pub fn eval(&self, theta: f64) -> State {
        let mut out = [0.0; STATE_LEN];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.eval_component(theta, i);
        }
        out
    }
}

/// Iterations of the bracketing root search: far more than the ~50 bisections that exhaust f64.
const MAX_ROOT_ITERATIONS: usize = 200;

/// θ ∈ [0, 1] where the interpolated z equals `level` (z(0) > level ≥ z(1)).
pub fn locate_crossing(interp: &StepInterpolant, level: f64) -> f64 {
    bracketed_root(|th| interp.eval_component(th, POS + 2) - level)
}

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
    use super::*;

    #[test]
    fn hermite_reproduces_a_cubic_and_its_root() {
        // z(t) = 1 − 3t + t³ on [0, 1] (h = 1): Hermite is exact for cubics.
        let z = |t: f64| 1.0 - 3.0 * t + t * t * t;
        let dz = |t: f64| -3.0 + 3.0 * t * t;
        let mut y0 = [0.0; STATE_LEN];
        let mut y1 = [0.0; STATE_LEN];
        let mut f0 = [0.0; STATE_LEN];
        let mut f1 = [0.0; STATE_LEN];
        y0[2] = z(0.0);
        y1[2] = z(1.0);
        f0[2] = dz(0.0);
        f1[2] = dz(1.0);
        let interp = StepInterpolant::Hermite {
            y0,
            f0,
            y1,
            f1,
            h: 1.0,
        };
        for &th in &[0.1, 0.37, 0.9] {
            assert!((interp.eval_component(th, 2) - z(th)).abs() < 1e-14);
        }
        let level = -0.5;
        let th = locate_crossing(&interp, level);
        assert!((z(th) - level).abs() < 1e-14, "θ = {th}");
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
