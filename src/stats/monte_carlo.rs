//! Monte Carlo mode: sample statistics of the reached members.
//!
//! Each reached sample has weight `1/N`; quantiles are
//! Hyndman–Fan type 7 (numpy's default), with percentile-bootstrap
//! confidence intervals.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{count_u32, finite, DriftStatistics, StatsOptions, QUANTILE_LEVELS};

/// Type-7 quantile of sorted data (`x` non-empty, `p ∈ [0, 1]`).
fn type7_sorted(x: &[f64], p: f64) -> f64 {
    let n = x.len();
    let h = (n - 1) as f64 * p;
    let lo = (h.floor() as usize).min(n - 1);
    let frac = h - lo as f64;
    if frac > 0.0 && lo + 1 < n {
        x[lo] + frac * (x[lo + 1] - x[lo])
    } else {
        x[lo]
    }
}

/// Type-7 quantiles of unsorted data by selection (O(n) per level); `levels`
/// must be ascending. Reorders `buf`. Gives the same values as
/// [`type7_sorted`] on the sorted data.
fn type7_select(buf: &mut [f64], levels: &[f64], out: &mut [f64]) {
    let n = buf.len();
    let mut start = 0;
    for (p, o) in levels.iter().zip(out.iter_mut()) {
        let h = (n - 1) as f64 * p;
        let lo = (h.floor() as usize).min(n - 1).max(start);
        let frac = h - lo as f64;
        buf[start..].select_nth_unstable_by(lo - start, f64::total_cmp);
        start = lo;
        let x0 = buf[lo];
        *o = if frac > 0.0 && lo + 1 < n {
            let x1 = buf[lo + 1..].iter().copied().fold(f64::INFINITY, f64::min);
            x0 + frac * (x1 - x0)
        } else {
            x0
        };
    }
}

/// Monte Carlo statistics of the reached samples (weight `1/N` each).
///
/// Quantiles are type 7 (numpy's default); with `renormalise = false` the
/// level `p` is applied to the CDF over *all* members (unreached ones above
/// every drift), i.e. the type-7 level `p·members/reached` of the reached
/// samples, `None` if that exceeds 1; `P(r ≤ radius)` then divides by
/// `members`. Mean, population standard deviation and Fisher–Pearson `g1`
/// are those of the reached samples.
///
/// Bootstrap: `opts.bootstrap_resamples` resamples of the reached samples
/// (with replacement, same size) from `ChaCha8Rng::seed_from_u64(bootstrap_seed)`;
/// the interval of each quantile is the type-7 percentile interval at
/// `(1 ∓ confidence_level)/2` of its bootstrap distribution.
///
/// # Panics
/// If `opts` fails [`StatsOptions::validate`].
pub fn monte_carlo_statistics(
    drift_m: &[Option<f64>],
    opts: &StatsOptions,
    bootstrap_seed: u64,
) -> DriftStatistics {
    if let Err(e) = opts.validate() {
        panic!("invalid statistics options: {e}");
    }
    let mut x: Vec<f64> = drift_m.iter().filter_map(|v| finite(*v)).collect();
    let m = drift_m.len();
    let n = x.len();
    let (included, excluded) = if m > 0 {
        (n as f64 / m as f64, (m - n) as f64 / m as f64)
    } else {
        (0.0, 0.0)
    };
    let mut out = DriftStatistics::empty(count_u32(m), count_u32(n), excluded, included);
    if n == 0 {
        return out;
    }
    x.sort_by(f64::total_cmp);
    let level_scale = if opts.renormalise {
        1.0
    } else {
        m as f64 / n as f64
    };
    let levels: [Option<f64>; 3] = QUANTILE_LEVELS.map(|p| {
        let e = p * level_scale;
        (e <= 1.0).then_some(e)
    });
    let [q05, q50, q95] = levels.map(|l| l.map(|p| type7_sorted(&x, p)));
    out.q05_m = q05;
    out.q50_m = q50;
    out.q95_m = q95;

    let nf = n as f64;
    let mean = x.iter().sum::<f64>() / nf;
    let (mut m2, mut m3) = (0.0, 0.0);
    for &v in &x {
        let d = v - mean;
        m2 += d * d;
        m3 += d * d * d;
    }
    m2 /= nf;
    m3 /= nf;
    let sd = m2.sqrt();
    if x[0] == x[n - 1] {
        out.mean_m = Some(x[0]);
        out.std_m = Some(0.0);
    } else {
        out.mean_m = Some(mean);
        out.std_m = Some(sd);
        out.skewness = (sd > 0.0).then(|| m3 / (sd * sd * sd));
    }
    let within = x.partition_point(|&v| v <= opts.clearance_radius_m);
    let denom = if opts.renormalise { n } else { m };
    out.p_within_clearance = Some(within as f64 / denom as f64);

    let b = opts.bootstrap_resamples as usize;
    if b > 0 {
        if let [Some(l0), Some(l1), Some(l2)] = levels {
            out.quantile_ci_m = Some(bootstrap_ci(&x, [l0, l1, l2], b, opts, bootstrap_seed));
        }
    }
    out
}

/// Monte Carlo: bootstrap percentile interval of `P(r ≤ clearance_radius_m)` at
/// `opts.confidence_level`, resampling the members (with replacement, same size) from
/// `ChaCha8Rng::seed_from_u64(bootstrap_seed)`; each resample's P is formed as in
/// [`monte_carlo_statistics`] (over its reached members when renormalising, else over all).
/// None without resamples or when no member reached the depth.
pub fn bootstrap_within_clearance_ci(
    drift_m: &[Option<f64>],
    opts: &StatsOptions,
    bootstrap_seed: u64,
) -> Option<(f64, f64)> {
    let m = drift_m.len();
    let resamples = opts.bootstrap_resamples as usize;
    if resamples == 0 || !drift_m.iter().any(|v| finite(*v).is_some()) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(bootstrap_seed);
    let mut boot = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        let (mut reached, mut within) = (0usize, 0usize);
        for _ in 0..m {
            if let Some(r) = finite(drift_m[rng.random_range(0..m)]) {
                reached += 1;
                within += usize::from(r <= opts.clearance_radius_m);
            }
        }
        let denom = if opts.renormalise { reached } else { m };
        if denom > 0 {
            boot.push(within as f64 / denom as f64);
        }
    }
    boot.sort_by(f64::total_cmp);
    let lo = 0.5 * (1.0 - opts.confidence_level);
    let hi = 0.5 * (1.0 + opts.confidence_level);
    (!boot.is_empty()).then(|| (type7_sorted(&boot, lo), type7_sorted(&boot, hi)))
}

fn bootstrap_ci(
    x: &[f64],
    levels: [f64; 3],
    resamples: usize,
    opts: &StatsOptions,
    seed: u64,
) -> [(f64, f64); 3] {
    let n = x.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut buf = vec![0.0; n];
    let mut boot: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(resamples));
    let mut q = [0.0; 3];
    for _ in 0..resamples {
        for v in buf.iter_mut() {
            *v = x[rng.random_range(0..n)];
        }
        type7_select(&mut buf, &levels, &mut q);
        for (bk, &qk) in boot.iter_mut().zip(&q) {
            bk.push(qk);
        }
    }
    let lo = 0.5 * (1.0 - opts.confidence_level);
    let hi = 0.5 * (1.0 + opts.confidence_level);
    boot.map(|mut v| {
        v.sort_by(f64::total_cmp);
        (type7_sorted(&v, lo), type7_sorted(&v, hi))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slope::{monte_carlo_ensemble, quadrature_ensemble, AzimuthMode, SlopePdf};
    use crate::stats::quadrature_statistics;
    use crate::stats::tests::close;

    #[test]
    fn type7_hand_example() {
        // numpy.quantile([1, 2, 3, 4, 10], [.05, .5, .95]) = [1.2, 3.0, 8.8]
        let drift = vec![
            Some(10.0),
            None,
            Some(3.0),
            Some(1.0),
            Some(f64::NAN),
            Some(4.0),
            Some(2.0),
        ];
        let o = StatsOptions {
            bootstrap_resamples: 0,
            ..StatsOptions::default()
        };
        let s = monte_carlo_statistics(&drift, &o, 1);
        assert_eq!((s.members, s.reached), (7, 5));
        assert!(close(s.excluded_probability, 2.0 / 7.0, 1e-15));
        assert!(close(s.included_probability, 5.0 / 7.0, 1e-15));
        assert!(close(s.q05_m.unwrap(), 1.2, 1e-14));
        assert!(close(s.q50_m.unwrap(), 3.0, 1e-14));
        assert!(close(s.q95_m.unwrap(), 8.8, 1e-14));
        // mean 4, m2 = 10, m3 = 36 → g1 = 36/10^1.5 (scipy.stats.skew: 1.1384199576606167)
        assert!(close(s.mean_m.unwrap(), 4.0, 1e-14));
        assert!(close(s.std_m.unwrap(), 10f64.sqrt(), 1e-14));
        assert!(close(s.skewness.unwrap(), 1.1384199576606167, 1e-13));
        assert!(close(s.p_within_clearance.unwrap(), 0.4, 1e-15));
        assert_eq!(s.quantile_ci_m, None);

        // renormalise = false: levels over all 7 members (unreached on top)
        let o2 = StatsOptions {
            renormalise: false,
            ..o
        };
        let s = monte_carlo_statistics(&drift, &o2, 1);
        // level 0.05·7/5 = 0.07 → h = 0.28 → 1.28 ; 0.5·7/5 = 0.7 → h = 2.8 → 3.8
        assert!(close(s.q05_m.unwrap(), 1.28, 1e-14));
        assert!(close(s.q50_m.unwrap(), 3.8, 1e-14));
        assert_eq!(s.q95_m, None);
        assert!(close(s.p_within_clearance.unwrap(), 2.0 / 7.0, 1e-15));
        // the CI needs all three quantiles
        let s = monte_carlo_statistics(
            &drift,
            &StatsOptions {
                bootstrap_resamples: 50,
                ..o2
            },
            1,
        );
        assert_eq!(s.quantile_ci_m, None);

        // nothing reached / no members
        let s = monte_carlo_statistics(&[None, Some(f64::INFINITY)], &o, 1);
        assert_eq!(s.reached, 0);
        assert_eq!(s.excluded_probability, 1.0);
        assert!(s.q50_m.is_none() && s.mean_m.is_none() && s.quantile_ci_m.is_none());
        let s = monte_carlo_statistics(&[], &o, 1);
        assert_eq!((s.members, s.excluded_probability), (0, 0.0));
        // single sample, constant samples
        let s = monte_carlo_statistics(&[Some(2.5)], &StatsOptions::default(), 3);
        assert_eq!(
            (s.q05_m, s.q95_m, s.std_m, s.skewness),
            (Some(2.5), Some(2.5), Some(0.0), None)
        );
        assert_eq!(s.quantile_ci_m, Some([(2.5, 2.5); 3]));
    }

    #[test]
    fn selection_quantiles_match_sorted() {
        let d = SlopePdf::new(2.0).unwrap();
        for (len, seed) in [(1usize, 1u64), (2, 2), (7, 3), (100, 4), (1001, 5)] {
            let ens = monte_carlo_ensemble(&d, 1.0, len as u32, seed, AzimuthMode::Fixed(0.0));
            let mut v: Vec<f64> = ens.iter().map(|m| m.slope_scaled).collect();
            // ties, too
            if len > 4 {
                v[1] = v[0];
                v[3] = v[0];
            }
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            let levels = [0.0, 0.05, 0.05, 0.3, 0.5, 0.95, 1.0];
            let mut out = [0.0; 7];
            type7_select(&mut v, &levels, &mut out);
            for (k, &p) in levels.iter().enumerate() {
                assert_eq!(out[k], type7_sorted(&sorted, p), "len={len} p={p}");
            }
        }
    }

    #[test]
    fn monte_carlo_converges_to_quadrature() {
        let c = 2.0;
        for (n, seed) in [(10.0, 11u64), (100.0, 12)] {
            let d = SlopePdf::new(n).unwrap();
            let ens = quadrature_ensemble(&d, 0.2, 12.0, 2000, 0.0);
            assert!(ens.tail_probability < 1e-6);
            let drift_q: Vec<Option<f64>> = ens
                .members
                .iter()
                .map(|m| Some(c * m.slope_scaled))
                .collect();
            let o = StatsOptions {
                bootstrap_resamples: 0,
                ..StatsOptions::default()
            };
            let sq = quadrature_statistics(&drift_q, &ens.interval_probabilities, &o).unwrap();
            let mc = monte_carlo_ensemble(&d, 0.2, 200_000, seed, AzimuthMode::Fixed(0.0));
            let drift_mc: Vec<Option<f64>> = mc.iter().map(|m| Some(c * m.slope_scaled)).collect();
            let sm = monte_carlo_statistics(&drift_mc, &o, 0);
            let pairs = [
                (sq.q05_m, sm.q05_m, 0.01),
                (sq.q50_m, sm.q50_m, 0.01),
                (sq.q95_m, sm.q95_m, 0.01),
                (sq.mean_m, sm.mean_m, 0.01),
                (sq.std_m, sm.std_m, 0.02),
                (sq.skewness, sm.skewness, 0.10),
            ];
            for (k, (a, b, tol)) in pairs.into_iter().enumerate() {
                let (a, b) = (a.unwrap(), b.unwrap());
                assert!(
                    (a - b).abs() <= tol * a.abs(),
                    "n={n} stat {k}: quad {a} vs mc {b}"
                );
            }
            let (pa, pb) = (
                sq.p_within_clearance.unwrap(),
                sm.p_within_clearance.unwrap(),
            );
            assert!((pa - pb).abs() < 0.01, "n={n}: {pa} vs {pb}");
            // and both match the analytic slope quantiles
            assert!(close(sq.q50_m.unwrap(), c * d.quantile(0.5), 1e-4));
            assert!(close(sq.p_within_clearance.unwrap(), d.cdf(2.1 / c), 1e-6));
        }
    }

    /// P is a binomial proportion: with N = 400 members, half within the radius, the bootstrap
    /// interval at 95 % is close to the normal one, 0.5 ± 1.96·√(0.25/400) = 0.5 ± 0.049.
    #[test]
    fn bootstrap_interval_of_p_within_clearance() {
        let o = StatsOptions {
            bootstrap_resamples: 2000,
            ..StatsOptions::default()
        };
        let half: Vec<Option<f64>> = (0..400)
            .map(|i| Some(if i % 2 == 0 { 1.0 } else { 3.0 }))
            .collect();
        let (lo, hi) = bootstrap_within_clearance_ci(&half, &o, 5).unwrap();
        assert!(
            (lo - 0.451).abs() < 0.015 && (hi - 0.549).abs() < 0.015,
            "{lo} {hi}"
        );
        assert_eq!(bootstrap_within_clearance_ci(&half, &o, 5), Some((lo, hi)));
        // Every member within (or none): no spread.
        let all: Vec<Option<f64>> = vec![Some(0.5); 50];
        assert_eq!(bootstrap_within_clearance_ci(&all, &o, 1), Some((1.0, 1.0)));
        let none: Vec<Option<f64>> = vec![Some(5.0), None, Some(7.0)];
        assert_eq!(
            bootstrap_within_clearance_ci(&none, &o, 1),
            Some((0.0, 0.0))
        );
        // Nothing reached, or no resamples: no interval.
        assert_eq!(bootstrap_within_clearance_ci(&[None, None], &o, 1), None);
        let off = StatsOptions {
            bootstrap_resamples: 0,
            ..o
        };
        assert_eq!(bootstrap_within_clearance_ci(&half, &off, 1), None);
    }

    #[test]
    fn bootstrap_intervals() {
        let d = SlopePdf::new(4.0).unwrap();
        let c = 1.5;
        let mc = monte_carlo_ensemble(&d, 0.2, 4000, 99, AzimuthMode::Uniform);
        let mut drift: Vec<Option<f64>> = mc.iter().map(|m| Some(c * m.slope_scaled)).collect();
        drift[10] = None;
        let o = StatsOptions {
            bootstrap_resamples: 400,
            ..StatsOptions::default()
        };
        let s1 = monte_carlo_statistics(&drift, &o, 7);
        let s2 = monte_carlo_statistics(&drift, &o, 7);
        let s3 = monte_carlo_statistics(&drift, &o, 8);
        assert_eq!(s1, s2, "same seed must reproduce");
        let (ci1, ci3) = (s1.quantile_ci_m.unwrap(), s3.quantile_ci_m.unwrap());
        assert_ne!(ci1, ci3, "another seed must give other intervals");
        let est = [s1.q05_m.unwrap(), s1.q50_m.unwrap(), s1.q95_m.unwrap()];
        for k in 0..3 {
            let (lo, hi) = ci1[k];
            assert!(lo < est[k] && est[k] < hi, "k={k}: {lo} {} {hi}", est[k]);
            let (lo3, hi3) = ci3[k];
            assert!(lo3 < est[k] && est[k] < hi3);
            // the true quantile lies inside (fixed seeds)
            let truth = c * d.quantile(QUANTILE_LEVELS[k]);
            assert!(
                lo < truth && truth < hi,
                "k={k}: truth {truth} not in ({lo}, {hi})"
            );
            // width ≈ 2·1.96·sqrt(p(1−p)/N)/f(q): within a factor 2
            let p = QUANTILE_LEVELS[k];
            let f = d.pdf(truth / c) / c;
            let w = 2.0 * 1.96 * (p * (1.0 - p) / 3999.0).sqrt() / f;
            assert!(
                (hi - lo) > 0.5 * w && (hi - lo) < 2.0 * w,
                "k={k}: {} vs {w}",
                hi - lo
            );
        }
        // the other statistics do not depend on the bootstrap seed
        assert_eq!(s1.q50_m, s3.q50_m);
        assert_eq!(s1.skewness, s3.skewness);
        // narrower confidence → narrower interval
        let o90 = StatsOptions {
            confidence_level: 0.5,
            ..o
        };
        let ci90 = monte_carlo_statistics(&drift, &o90, 7)
            .quantile_ci_m
            .unwrap();
        for k in 0..3 {
            assert!(ci90[k].1 - ci90[k].0 < ci1[k].1 - ci1[k].0);
        }
        // serialisable
        let js = serde_json::to_string(&s1).unwrap();
        assert!(js.contains("quantile_ci_m") && js.contains("q50_m"));
    }
}
