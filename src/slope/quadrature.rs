//! The deterministic slope grid of Chu & Fan eqs 13–15 (model.md A12/A13): members at equal
//! steps of s, each interval carrying its probability under the slope PDF.

use super::{SlopeMember, SlopePdf};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slope::tests::{rel, simpson};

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
}
