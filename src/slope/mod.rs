//! Sea-surface slope PDF (Chu & Fan, eq 4) and the slope ensembles that
//! drive the trajectory runs: the deterministic quadrature grid of eqs 13–15
//! (model.md §2.8, A12/A13) and a reproducible Monte Carlo ensemble.
//!
//! The scaled slope magnitude `s ≥ 0` has the density
//!
//! ```text
//! p(s) = n/(n−1) · s · [1 + s²/(n−1)]^(−(n+2)/2),      n > 1 (peakedness)
//! F(s) = 1 − [1 + s²/(n−1)]^(−n/2)
//! ```
//!
//! and the real slope is `tan μ = σ s` with the scale parameter `σ`
//! (model.md A16: σ is Liu's scale, not a standard deviation).
//!
//! All functions are written in `ln_1p` / `exp_m1` form so that they stay
//! accurate for every `n > 1`, from `n → 1⁺` (very heavy tail) to `n → ∞`
//! (Rayleigh limit `s·exp(−s²/2)`).
//!
//! This file holds what every ensemble is made of, [`SlopeMember`]; `pdf` the distribution,
//! `quadrature` the grid of eqs 13–15 and `monte_carlo` the seeded draws.

mod monte_carlo;
mod pdf;
mod quadrature;

pub use monte_carlo::{monte_carlo_ensemble, monte_carlo_member, AzimuthMode};
pub use pdf::{SlopeError, SlopePdf};
pub use quadrature::{quadrature_ensemble, QuadratureEnsemble};

/// One slope member of an ensemble (one trajectory run).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SlopeMember {
    /// Member index (0-based).
    pub index: u32,
    /// Scaled slope `s`.
    pub slope_scaled: f64,
    /// Real slope `σ·s = tan μ`.
    pub slope: f64,
    /// Surface inclination `μ = atan(σ s)` in radians.
    pub inclination_rad: f64,
    /// Azimuth of the slope (direction of the surface tilt), radians.
    pub azimuth_rad: f64,
    /// Probability weight of the member (see the ensemble constructors).
    pub weight: f64,
}

impl SlopeMember {
    fn new(index: u32, s: f64, slope_sigma: f64, azimuth_rad: f64, weight: f64) -> Self {
        let slope = slope_sigma * s;
        SlopeMember {
            index,
            slope_scaled: s,
            slope,
            inclination_rad: slope.atan(),
            azimuth_rad,
            weight,
        }
    }
}

#[cfg(test)]
mod tests {
    // Helpers shared with the tests of the submodules.
    pub(super) fn rel(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
        }
    }

    /// Adaptive Simpson with absolute tolerance.
    pub(super) fn simpson<F: Fn(f64) -> f64>(f: &F, a: f64, b: f64, tol: f64) -> f64 {
        #[allow(clippy::too_many_arguments)]
        fn rec<F: Fn(f64) -> f64>(
            f: &F,
            a: f64,
            b: f64,
            fa: f64,
            fm: f64,
            fb: f64,
            whole: f64,
            tol: f64,
            depth: u32,
        ) -> f64 {
            let m = 0.5 * (a + b);
            let lm = 0.5 * (a + m);
            let rm = 0.5 * (m + b);
            let flm = f(lm);
            let frm = f(rm);
            let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
            let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
            let delta = left + right - whole;
            if depth == 0 || delta.abs() <= 15.0 * tol {
                left + right + delta / 15.0
            } else {
                rec(f, a, m, fa, flm, fm, left, 0.5 * tol, depth - 1)
                    + rec(f, m, b, fm, frm, fb, right, 0.5 * tol, depth - 1)
            }
        }
        let fa = f(a);
        let fb = f(b);
        let fm = f(0.5 * (a + b));
        let whole = (b - a) / 6.0 * (fa + 4.0 * fm + fb);
        rec(f, a, b, fa, fm, fb, whole, tol, 50)
    }

    pub(super) const NS: [f64; 9] = [1.0001, 1.01, 1.5, 2.0, 4.0, 10.0, 100.0, 1e4, 1e6];
}
