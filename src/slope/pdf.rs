//! The isotropic scaled-slope PDF of Chu & Fan eq 4 (Liu et al. 1997): density, CDF, survival,
//! quantiles and interval probabilities, each in a form accurate for every n > 1.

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slope::tests::{rel, simpson, NS};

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
}
