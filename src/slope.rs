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

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// Errors raised when constructing a [`SlopePdf`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SlopeError {
    /// The peakedness coefficient is outside its domain.
    #[error(
        "slope PDF peakedness n must be a finite number > 1 (allowed range 1 < n < inf), got {0}"
    )]
    InvalidPeakedness(f64),
}

/// The isotropic scaled-slope PDF of Chu & Fan eq 4 (Liu et al. 1997).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlopePdf {
    n: f64,
    /// n − 1 (> 0)
    m: f64,
}

impl SlopePdf {
    /// Create the PDF for peakedness `n`; `n` must be finite and `> 1`.
    pub fn new(peakedness_n: f64) -> Result<SlopePdf, SlopeError> {
        if !peakedness_n.is_finite() || peakedness_n <= 1.0 {
            return Err(SlopeError::InvalidPeakedness(peakedness_n));
        }
        let m = peakedness_n - 1.0;
        if m <= 0.0 {
            // unreachable for finite n > 1, kept as a guard
            return Err(SlopeError::InvalidPeakedness(peakedness_n));
        }
        Ok(SlopePdf { n: peakedness_n, m })
    }

    /// The peakedness coefficient `n`.
    pub fn peakedness(&self) -> f64 {
        self.n
    }

    /// `ln(1 + s²/(n−1))` for `s > 0`, robust against overflow of `s²`.
    fn log1p_x(&self, s: f64) -> f64 {
        let x = s * s / self.m;
        if x.is_finite() {
            x.ln_1p()
        } else if s.is_finite() {
            // s²/(n−1) overflows: ln(1 + x) = ln x to full precision here.
            2.0 * s.ln() - self.m.ln()
        } else {
            f64::INFINITY
        }
    }

    /// Probability density `p(s)`; `0` for `s ≤ 0` and `s = ∞`, NaN for NaN.
    pub fn pdf(&self, s: f64) -> f64 {
        if s.is_nan() {
            return f64::NAN;
        }
        if s <= 0.0 || s.is_infinite() {
            return 0.0;
        }
        let e = 0.5 * (self.n + 2.0) * self.log1p_x(s);
        let c = self.n / self.m;
        if e < 600.0 {
            c * s * (-e).exp()
        } else {
            // log form avoids an intermediate underflow of exp(−e) while s·… is
            // still representable
            (c.ln() + s.ln() - e).exp()
        }
    }

    /// Cumulative distribution `F(s) = 1 − [1 + s²/(n−1)]^(−n/2)`; `0` for `s ≤ 0`.
    pub fn cdf(&self, s: f64) -> f64 {
        if s.is_nan() {
            return f64::NAN;
        }
        if s <= 0.0 {
            return 0.0;
        }
        -(-0.5 * self.n * self.log1p_x(s)).exp_m1()
    }

    /// Survival function `1 − F(s) = [1 + s²/(n−1)]^(−n/2)`, accurate in the tail.
    pub fn survival(&self, s: f64) -> f64 {
        if s.is_nan() {
            return f64::NAN;
        }
        if s <= 0.0 {
            return 1.0;
        }
        (-0.5 * self.n * self.log1p_x(s)).exp()
    }

    /// Quantile `s_p = sqrt((n−1)[(1−p)^(−2/n) − 1])` for `p ∈ [0, 1]`
    /// (`0` at `p = 0`, `∞` at `p = 1`, NaN outside `[0, 1]`).
    pub fn quantile(&self, p: f64) -> f64 {
        if !(0.0..=1.0).contains(&p) {
            return f64::NAN;
        }
        if p == 0.0 {
            return 0.0;
        }
        if p == 1.0 {
            return f64::INFINITY;
        }
        (self.m * (-(2.0 / self.n) * (-p).ln_1p()).exp_m1()).sqrt()
    }

    /// Inverse of the survival function: the `s` with `1 − F(s) = q`,
    /// `q ∈ [0, 1]`. More accurate than `quantile(1 − q)` for small `q`.
    pub fn inverse_survival(&self, q: f64) -> f64 {
        if !(0.0..=1.0).contains(&q) {
            return f64::NAN;
        }
        if q == 0.0 {
            return f64::INFINITY;
        }
        (self.m * (-(2.0 / self.n) * q.ln()).exp_m1()).sqrt()
    }

    /// The mode (argmax of `p`), `sqrt((n−1)/(n+1))`.
    pub fn mode(&self) -> f64 {
        (self.m / (self.n + 1.0)).sqrt()
    }

    /// Probability of `a ≤ s ≤ b` (`a ≤ b`), computed as a difference of
    /// distribution functions below the median and of survival functions
    /// above it, so that tail intervals keep full relative precision.
    pub fn interval_probability(&self, a: f64, b: f64) -> f64 {
        if self.cdf(a) < 0.5 {
            self.cdf(b) - self.cdf(a)
        } else {
            self.survival(a) - self.survival(b)
        }
    }
}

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

/// The deterministic slope grid of Chu & Fan eqs 13–15.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct QuadratureEnsemble {
    /// `I + 1` members at `s_i = s_max·i/I`, `i = 0..=I`.
    pub members: Vec<SlopeMember>,
    /// `I` interval probabilities `P_i = F(s_{i+1}) − F(s_i)`, `i = 0..I`.
    pub interval_probabilities: Vec<f64>,
    /// `F(s_max)` (equals `Σ P_i` up to rounding).
    pub covered_probability: f64,
    /// `1 − F(s_max)`, the probability beyond the grid.
    pub tail_probability: f64,
}

/// Build the quadrature ensemble of eqs 13–15 (model.md A12/A13).
///
/// Members are placed at `s_i = s_max·i/I` for `i = 0..=I` (`I = intervals`),
/// i.e. `I + 1` runs; interval `i` (between members `i` and `i + 1`) carries
/// `P_i = ∫_{s_i}^{s_{i+1}} p(s) ds`, computed as a difference of survival
/// functions above the median for accuracy in the tail.
///
/// **Member weights:** member `i < I` carries `weight = P_i` (the probability
/// of the interval it opens); the last member (`i = I`, `s = s_max`) has
/// `weight = 0` — it only closes the last interval. The weights therefore sum
/// to `covered_probability = F(s_max)`; the drift statistics use
/// `interval_probabilities`, not the member weights.
///
/// # Panics
/// If `intervals == 0`, `s_max` is not finite and positive, or `slope_sigma`
/// is not finite and non-negative.
pub fn quadrature_ensemble(
    pdf: &SlopePdf,
    slope_sigma: f64,
    s_max: f64,
    intervals: u32,
    azimuth_rad: f64,
) -> QuadratureEnsemble {
    assert!(
        intervals > 0,
        "quadrature ensemble needs at least one interval"
    );
    assert!(
        s_max.is_finite() && s_max > 0.0,
        "s_max must be finite and > 0, got {s_max}"
    );
    assert!(
        slope_sigma.is_finite() && slope_sigma >= 0.0,
        "slope_sigma must be finite and >= 0, got {slope_sigma}"
    );
    let big_i = intervals as f64;
    let grid: Vec<f64> = (0..=intervals)
        .map(|i| {
            if i == intervals {
                s_max
            } else {
                s_max * i as f64 / big_i
            }
        })
        .collect();
    let interval_probabilities: Vec<f64> = grid
        .windows(2)
        .map(|w| pdf.interval_probability(w[0], w[1]))
        .collect();
    let members = grid
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            let w = interval_probabilities.get(i).copied().unwrap_or(0.0);
            SlopeMember::new(i as u32, s, slope_sigma, azimuth_rad, w)
        })
        .collect();
    QuadratureEnsemble {
        members,
        interval_probabilities,
        covered_probability: pdf.cdf(s_max),
        tail_probability: pdf.survival(s_max),
    }
}

/// Azimuth of the slope of Monte Carlo members.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AzimuthMode {
    /// Every member uses this azimuth (radians); no random draw is spent.
    Fixed(f64),
    /// Azimuth uniform on `[0, 2π)` (second draw of the member's stream).
    Uniform,
}

/// Monte Carlo member `index` of an ensemble of `members` members.
///
/// The draws come from `ChaCha8Rng::seed_from_u64(seed)` with
/// `set_stream(index)`, so the member depends only on `(seed, index)` and can be
/// generated in any order or in parallel. The first draw `u ∈ [0, 1)` gives
/// `s = quantile(u)` (finite because `u < 1`); with [`AzimuthMode::Uniform`]
/// the second draw gives `azimuth = 2π u`. `weight = 1/members`.
pub fn monte_carlo_member(
    pdf: &SlopePdf,
    slope_sigma: f64,
    members: u32,
    seed: u64,
    index: u32,
    azimuth: AzimuthMode,
) -> SlopeMember {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    let u: f64 = rng.random(); // [0, 1)
    let s = pdf.quantile(u);
    let az = match azimuth {
        AzimuthMode::Fixed(a) => a,
        AzimuthMode::Uniform => {
            let a = TAU * rng.random::<f64>();
            // guard against rounding up to 2π
            if a >= TAU {
                0.0
            } else {
                a
            }
        }
    };
    let weight = if members > 0 {
        1.0 / members as f64
    } else {
        0.0
    };
    SlopeMember::new(index, s, slope_sigma, az, weight)
}

/// All `members` Monte Carlo members `0..members` (see [`monte_carlo_member`]).
pub fn monte_carlo_ensemble(
    pdf: &SlopePdf,
    slope_sigma: f64,
    members: u32,
    seed: u64,
    azimuth: AzimuthMode,
) -> Vec<SlopeMember> {
    (0..members)
        .map(|k| monte_carlo_member(pdf, slope_sigma, members, seed, k, azimuth))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
        }
    }

    /// Adaptive Simpson with absolute tolerance.
    fn simpson<F: Fn(f64) -> f64>(f: &F, a: f64, b: f64, tol: f64) -> f64 {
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

    const NS: [f64; 9] = [1.0001, 1.01, 1.5, 2.0, 4.0, 10.0, 100.0, 1e4, 1e6];

    #[test]
    fn rejects_invalid_peakedness() {
        for n in [1.0, 0.5, -3.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = SlopePdf::new(n).unwrap_err();
            assert!(matches!(e, SlopeError::InvalidPeakedness(_)));
            assert!(e.to_string().contains("> 1"), "{e}");
        }
        assert!(SlopePdf::new(1.0 + 1e-12).is_ok());
        assert_eq!(SlopePdf::new(2.5).unwrap().peakedness(), 2.5);
    }

    #[test]
    fn pdf_integrates_to_one_numerically() {
        // ∫_0^1 p(s) ds + ∫_1^∞ p(s) ds, the latter via s = 1/t:
        // ∫_0^1 p(1/t)/t² dt (integrand ~ t^(n−1) → 0 at t = 0).
        for n in [1.5, 2.0, 4.0, 10.0, 100.0] {
            let d = SlopePdf::new(n).unwrap();
            let head = simpson(&|s| d.pdf(s), 0.0, 1.0, 1e-13);
            let tail = simpson(
                &|t: f64| {
                    if t == 0.0 {
                        0.0
                    } else {
                        d.pdf(1.0 / t) / (t * t)
                    }
                },
                0.0,
                1.0,
                1e-13,
            );
            let total = head + tail;
            assert!((total - 1.0).abs() < 1e-9, "n={n}: ∫p = {total}");
            // the pieces against the analytic distribution function
            assert!((head - d.cdf(1.0)).abs() < 1e-10, "n={n}");
            assert!((tail - d.survival(1.0)).abs() < 1e-9, "n={n}");
            // finite range plus analytic tail
            let s_max = 20.0;
            let finite = simpson(&|s| d.pdf(s), 0.0, s_max, 1e-13);
            assert!((finite + d.survival(s_max) - 1.0).abs() < 1e-10, "n={n}");
        }
    }

    #[test]
    fn pdf_is_derivative_of_cdf() {
        for n in NS {
            let d = SlopePdf::new(n).unwrap();
            for s in [0.01, 0.3, 1.0, 2.5, 7.0] {
                let h = 1e-5 * s;
                let fd = (d.cdf(s + h) - d.cdf(s - h)) / (2.0 * h);
                let sd = (d.survival(s - h) - d.survival(s + h)) / (2.0 * h);
                let p = d.pdf(s);
                let fd = if d.cdf(s) < 0.5 { fd } else { sd };
                assert!(
                    (fd - p).abs() <= 1e-6 * p.max(1e-300) + 1e-12,
                    "n={n} s={s}: {fd} vs {p}"
                );
            }
        }
    }

    #[test]
    fn edge_values() {
        for n in NS {
            let d = SlopePdf::new(n).unwrap();
            assert_eq!(d.pdf(-1.0), 0.0);
            assert_eq!(d.pdf(0.0), 0.0);
            assert_eq!(d.pdf(f64::INFINITY), 0.0);
            assert_eq!(d.cdf(-1.0), 0.0);
            assert_eq!(d.cdf(0.0), 0.0);
            assert_eq!(d.cdf(f64::INFINITY), 1.0);
            assert_eq!(d.survival(0.0), 1.0);
            assert_eq!(d.survival(f64::INFINITY), 0.0);
            assert_eq!(d.quantile(0.0), 0.0);
            assert_eq!(d.quantile(1.0), f64::INFINITY);
            assert!(d.quantile(-0.1).is_nan() && d.quantile(1.1).is_nan());
            assert!(d.pdf(f64::NAN).is_nan() && d.cdf(f64::NAN).is_nan());
            for s in [1e-300, 1e-8, 1.0, 1e8, 1e150, 1e300] {
                for v in [d.pdf(s), d.cdf(s), d.survival(s)] {
                    assert!(v.is_finite() && v >= 0.0, "n={n} s={s}: {v}");
                }
                assert!(d.cdf(s) <= 1.0 && d.survival(s) <= 1.0);
            }
            // huge s where s² overflows: the tail stays a power law, not 0/NaN
            let s: f64 = 1e200;
            let expect_ln = -0.5 * n * (2.0 * s.ln() - (n - 1.0).ln());
            let got = d.survival(s);
            if expect_ln > -700.0 {
                assert!(rel(got.ln(), expect_ln) < 1e-12, "n={n}");
            }
        }
    }

    #[test]
    fn cdf_quantile_roundtrip() {
        let ps = [
            1e-12, 1e-6, 1e-3, 0.01, 0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95, 0.99, 0.999,
        ];
        for n in NS {
            let d = SlopePdf::new(n).unwrap();
            for p in ps {
                let s = d.quantile(p);
                assert!(s.is_finite() && s > 0.0);
                let back = d.cdf(s);
                assert!(rel(back, p) < 1e-12, "n={n} p={p}: cdf(q(p))={back}");
                let s2 = d.quantile(d.cdf(s));
                assert!(rel(s2, s) < 1e-12, "n={n} p={p}: q(cdf(s))={s2} vs {s}");
                // upper tail through the survival pair
                let q = p;
                let su = d.inverse_survival(q);
                assert!(rel(d.survival(su), q) < 1e-12, "n={n} q={q}");
                assert!(rel(d.inverse_survival(d.survival(su)), su) < 1e-12);
            }
            // quantile∘cdf on a grid of s
            for s in [1e-6, 0.01, 0.2, 0.5, 1.0, 1.7, 3.0, 5.0] {
                if d.survival(s) > 1e-4 {
                    let back = d.quantile(d.cdf(s));
                    assert!(rel(back, s) < 1e-12, "n={n} s={s}: {back}");
                }
                let back = d.inverse_survival(d.survival(s));
                if d.survival(s) > 1e-300 && d.cdf(s) > 1e-4 {
                    assert!(rel(back, s) < 1e-12, "n={n} s={s}: {back}");
                }
            }
        }
    }

    #[test]
    fn n2_closed_form() {
        let d = SlopePdf::new(2.0).unwrap();
        for s in [0.0, 0.1, 0.5, 1.0, 2.0, 4.359, 5.0, 30.0] {
            let f = s * s / (1.0 + s * s);
            assert!((d.cdf(s) - f).abs() < 1e-15, "s={s}");
            let p = 2.0 * s / (1.0 + s * s).powi(2);
            assert!((d.pdf(s) - p).abs() < 1e-15, "s={s}");
            assert!((d.survival(s) - 1.0 / (1.0 + s * s)).abs() < 1e-15);
        }
        for p in [0.05f64, 0.5, 0.95] {
            let s = (p / (1.0 - p)).sqrt();
            assert!(rel(d.quantile(p), s) < 1e-14);
        }
    }

    #[test]
    fn reference_numbers_model_md() {
        let d2 = SlopePdf::new(2.0).unwrap();
        assert!((d2.quantile(0.05) - 0.229).abs() < 5e-4);
        assert!((d2.quantile(0.5) - 1.0).abs() < 1e-14);
        assert!((d2.quantile(0.95) - 4.359).abs() < 5e-4);
        assert!((d2.cdf(5.0) - 0.9615).abs() < 5e-5);
        // renormalised to [0, 5]: s_0.95 = 3.249
        assert!((d2.quantile(0.95 * d2.cdf(5.0)) - 3.249).abs() < 5e-4);
        let d100 = SlopePdf::new(100.0).unwrap();
        assert!((d100.quantile(0.05) - 0.319).abs() < 5e-4);
        assert!((d100.quantile(0.5) - 1.176).abs() < 5e-4);
        assert!((d100.quantile(0.95) - 2.472).abs() < 5e-4);
        // inclination at the n = 2, σ = 0.2 quantiles: 2.6°, 11.3°, 41.1°
        for (p, deg) in [(0.05, 2.6), (0.5, 11.3), (0.95, 41.1)] {
            let mu = (0.2 * d2.quantile(p)).atan().to_degrees();
            assert!((mu - deg).abs() < 0.05, "p={p}: {mu}");
        }
    }

    #[test]
    fn mode_is_argmax() {
        for n in NS {
            let d = SlopePdf::new(n).unwrap();
            let m = d.mode();
            assert!(rel(m, ((n - 1.0) / (n + 1.0)).sqrt()) < 1e-15);
            let pm = d.pdf(m);
            for h in [1e-2, 1e-3] {
                let h = h * m;
                assert!(d.pdf(m + h) < pm && d.pdf(m - h) < pm, "n={n} h={h}");
            }
            // brute-force grid maximum
            let (mut best, mut best_s) = (0.0, 0.0);
            for k in 1..20000 {
                let s = m * k as f64 / 5000.0;
                if d.pdf(s) > best {
                    best = d.pdf(s);
                    best_s = s;
                }
            }
            assert!((best_s - m).abs() <= m / 5000.0 + 1e-15, "n={n}");
        }
    }

    #[test]
    fn large_n_approaches_rayleigh() {
        let mut prev = f64::INFINITY;
        for n in [10.0, 100.0, 1e3, 1e4, 1e6] {
            let d = SlopePdf::new(n).unwrap();
            let mut worst: f64 = 0.0;
            for k in 0..=500 {
                let s = 6.0 * k as f64 / 500.0;
                let ray = s * (-0.5 * s * s).exp();
                worst = worst.max((d.pdf(s) - ray).abs());
                let ray_cdf = -(-0.5 * s * s).exp_m1();
                worst = worst.max((d.cdf(s) - ray_cdf).abs());
            }
            assert!(worst < prev, "n={n}: not converging");
            // deviation is O(1/n)
            assert!(worst < 5.0 / n, "n={n}: {worst}");
            prev = worst;
        }
        let d = SlopePdf::new(1e6).unwrap();
        assert!(rel(d.quantile(0.5), (2.0 * 2f64.ln()).sqrt()) < 1e-5);
        assert!(rel(d.mode(), 1.0) < 1e-5);
    }

    #[test]
    fn near_one_heavy_tail_is_finite_and_consistent() {
        let d = SlopePdf::new(1.0001).unwrap();
        // F(s) ≈ 1 − (1 + s²/m)^(−n/2), with m = 1e−4: half the mass below
        // s ≈ sqrt(m·(2^(2/n) − 1))
        let med = d.quantile(0.5);
        let expect = (1e-4 * (2f64.powf(2.0 / 1.0001) - 1.0)).sqrt();
        assert!(rel(med, expect) < 1e-9, "{med} vs {expect}");
        assert!(d.quantile(0.999_999).is_finite());
        assert!(d.pdf(med) > 0.0 && d.pdf(med).is_finite());
    }

    #[test]
    fn quadrature_ensemble_structure_and_sums() {
        for n in [1.01, 2.0, 10.0, 100.0, 1e6] {
            let d = SlopePdf::new(n).unwrap();
            let ens = quadrature_ensemble(&d, 0.2, 5.0, 100, 0.3);
            assert_eq!(ens.members.len(), 101);
            assert_eq!(ens.interval_probabilities.len(), 100);
            for (i, m) in ens.members.iter().enumerate() {
                assert_eq!(m.index as usize, i);
                assert!((m.slope_scaled - 5.0 * i as f64 / 100.0).abs() < 1e-15);
                assert!((m.slope - 0.2 * m.slope_scaled).abs() < 1e-16);
                assert!((m.inclination_rad - m.slope.atan()).abs() < 1e-16);
                assert_eq!(m.azimuth_rad, 0.3);
                if i < 100 {
                    assert_eq!(m.weight, ens.interval_probabilities[i]);
                } else {
                    assert_eq!(m.weight, 0.0);
                }
            }
            assert_eq!(ens.members[100].slope_scaled, 5.0);
            let sum: f64 = ens.interval_probabilities.iter().sum();
            assert!(
                (sum - d.cdf(5.0)).abs() < 1e-14,
                "n={n}: ΣP={sum} F={}",
                d.cdf(5.0)
            );
            assert_eq!(ens.covered_probability, d.cdf(5.0));
            assert!((ens.covered_probability + ens.tail_probability - 1.0).abs() < 1e-15);
            assert!(ens.interval_probabilities.iter().all(|&p| p >= 0.0));
            // each P_i against the integral of the pdf
            for (i, &p) in ens.interval_probabilities.iter().enumerate().step_by(7) {
                let a = 0.05 * i as f64;
                let q = simpson(&|s| d.pdf(s), a, a + 0.05, 1e-16);
                assert!((p - q).abs() <= 1e-9 * q + 1e-15, "n={n} i={i}");
            }
        }
        // σ = 1, n = 2: μ_max = atan 5 = 78.7°
        let d = SlopePdf::new(2.0).unwrap();
        let ens = quadrature_ensemble(&d, 1.0, 5.0, 100, 0.0);
        assert!((ens.members[100].inclination_rad.to_degrees() - 78.69).abs() < 0.01);
        assert!((ens.tail_probability - 1.0 / 26.0).abs() < 1e-15);
    }

    #[test]
    fn tail_intervals_keep_relative_precision() {
        // far in the tail F(s_i) ≈ 1 and a cdf difference would cancel; the
        // survival difference must agree with the exact value to ~1e-13.
        let d = SlopePdf::new(100.0).unwrap();
        let ens = quadrature_ensemble(&d, 0.2, 20.0, 100, 0.0);
        let i = 99; // [19.8, 20]
        let (a, b) = (19.8, 20.0);
        let exact = d.survival(a) - d.survival(b);
        assert!(exact > 0.0);
        assert!(rel(ens.interval_probabilities[i], exact) < 1e-13);
        let naive = d.cdf(b) - d.cdf(a);
        // (the naive cdf difference cancels completely here)
        assert!(rel(naive, exact) > 1e-3);
    }

    #[test]
    #[should_panic]
    fn quadrature_zero_intervals_panics() {
        let d = SlopePdf::new(2.0).unwrap();
        let _ = quadrature_ensemble(&d, 0.2, 5.0, 0, 0.0);
    }

    #[test]
    fn monte_carlo_members_are_independent_of_generation_order() {
        let d = SlopePdf::new(2.0).unwrap();
        for mode in [AzimuthMode::Fixed(1.25), AzimuthMode::Uniform] {
            let ens = monte_carlo_ensemble(&d, 0.2, 500, 42, mode);
            assert_eq!(ens.len(), 500);
            for k in [0u32, 1, 17, 250, 499] {
                let alone = monte_carlo_member(&d, 0.2, 500, 42, k, mode);
                assert_eq!(alone, ens[k as usize]);
                assert_eq!(alone.index, k);
            }
            // a larger ensemble with the same seed shares the draws
            let big = monte_carlo_ensemble(&d, 0.2, 1000, 42, mode);
            for k in 0..500 {
                assert_eq!(big[k].slope_scaled, ens[k].slope_scaled);
                assert_eq!(big[k].azimuth_rad, ens[k].azimuth_rad);
                assert_eq!(big[k].weight, 1e-3);
            }
            // another seed gives other draws
            let other = monte_carlo_ensemble(&d, 0.2, 500, 43, mode);
            assert!(other
                .iter()
                .zip(&ens)
                .all(|(a, b)| a.slope_scaled != b.slope_scaled));
            // members are distinct from each other (streams really differ)
            assert_ne!(ens[0].slope_scaled, ens[1].slope_scaled);
            for m in &ens {
                assert_eq!(m.weight, 1.0 / 500.0);
                assert!(m.slope_scaled.is_finite() && m.slope_scaled >= 0.0);
                assert!((m.slope - 0.2 * m.slope_scaled).abs() < 1e-15 * m.slope.max(1.0));
                assert_eq!(m.inclination_rad, m.slope.atan());
            }
        }
        // Fixed keeps the azimuth and does not change the slope draw
        let f = monte_carlo_member(&d, 0.2, 10, 7, 3, AzimuthMode::Fixed(0.5));
        let u = monte_carlo_member(&d, 0.2, 10, 7, 3, AzimuthMode::Uniform);
        assert_eq!(f.azimuth_rad, 0.5);
        assert_eq!(f.slope_scaled, u.slope_scaled);
    }

    fn ks_statistic(d: &SlopePdf, xs: &mut [f64]) -> f64 {
        xs.sort_by(f64::total_cmp);
        let n = xs.len() as f64;
        let mut dmax: f64 = 0.0;
        for (i, &x) in xs.iter().enumerate() {
            let f = d.cdf(x);
            dmax = dmax.max((i as f64 + 1.0) / n - f).max(f - i as f64 / n);
        }
        dmax
    }

    #[test]
    fn monte_carlo_passes_kolmogorov_smirnov() {
        let n_draws = 20_000u32;
        let crit = 1.95 / (n_draws as f64).sqrt();
        for (n, seed) in [
            (1.0001, 1u64),
            (1.5, 2),
            (2.0, 3),
            (10.0, 4),
            (100.0, 5),
            (1e6, 6),
        ] {
            let d = SlopePdf::new(n).unwrap();
            let ens = monte_carlo_ensemble(&d, 0.2, n_draws, seed, AzimuthMode::Uniform);
            let mut xs: Vec<f64> = ens.iter().map(|m| m.slope_scaled).collect();
            assert!(xs.iter().all(|x| x.is_finite()));
            let ks = ks_statistic(&d, &mut xs);
            assert!(ks < crit, "n={n}: KS {ks} >= {crit}");
            // the test has power: the same draws against another n fail
            let wrong = SlopePdf::new(if n < 5.0 { n + 2.0 } else { 2.0 }).unwrap();
            assert!(
                ks_statistic(&wrong, &mut xs) > crit,
                "n={n}: KS has no power"
            );
            // uniform azimuths in [0, 2π) and roughly uniform
            let mut az: Vec<f64> = ens.iter().map(|m| m.azimuth_rad).collect();
            assert!(az.iter().all(|&a| (0.0..TAU).contains(&a)));
            az.sort_by(f64::total_cmp);
            let nn = az.len() as f64;
            let ks_az = az
                .iter()
                .enumerate()
                .map(|(i, &a)| {
                    let f = a / TAU;
                    ((i as f64 + 1.0) / nn - f).max(f - i as f64 / nn)
                })
                .fold(0.0, f64::max);
            assert!(ks_az < crit, "azimuth KS {ks_az}");
        }
    }
}
