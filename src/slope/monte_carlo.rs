//! The seeded Monte Carlo ensemble: member k drawn from its own ChaCha8 stream, so it depends only
//! on (seed, k) and members can be made in any order or in parallel.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

use super::{SlopeMember, SlopePdf};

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
