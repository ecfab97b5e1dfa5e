//! Drift statistics per (case, depth): the paper's r-PDF (Chu & Fan eqs
//! 15–17, model.md §2.8, A14/A15) for quadrature ensembles, and sample
//! statistics with bootstrap confidence intervals for Monte Carlo ensembles.
//!
//! Input per (case, depth) is the drift `r̂_i` (metres) of every member as
//! `Option<f64>`; `None` or a non-finite value means the member did not reach
//! the depth.
//!
//! **Quadrature mode.** Slope interval `i` (between members `i` and `i + 1`)
//! carries the probability `P_i`. Inside it `r` is taken linear in `s`, so its
//! probability is spread uniformly over `[a_i, b_i] = [min(r̂_i, r̂_{i+1}),
//! max(r̂_i, r̂_{i+1})]` (a point mass if the two are equal). The r-PDF is the
//! `P_i`-weighted mixture of these uniforms; on the sorted breakpoints
//! `r_0 < … < r_J` it gives `Q_j = Σ_i P_i |[r_j, r_{j+1}] ∩ [a_i, b_i]| /
//! (b_i − a_i)` and `p_j = Q_j / (r_{j+1} − r_j)` — exact bookkeeping also for
//! a non-monotone `r(s)`. Intervals with an unreached endpoint are excluded
//! and their probability is reported as `excluded_probability`.
//!
//! **Monte Carlo mode.** Each reached sample has weight `1/N`; quantiles are
//! Hyndman–Fan type 7 (numpy's default), with percentile-bootstrap
//! confidence intervals.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The quantile levels reported in [`DriftStatistics`] (`q05`, `q50`, `q95`).
pub const QUANTILE_LEVELS: [f64; 3] = [0.05, 0.5, 0.95];

/// Options of the statistics stage (a `[statistics]` table in the pipeline
/// TOML; every field is optional and unknown fields are rejected).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StatsOptions {
    /// Divide by the total included probability (default `true`). With
    /// `false` the CDF tops out at the included mass and a quantile above it
    /// is `None`. Moments are always those of the included (conditional)
    /// distribution.
    pub renormalise: bool,
    /// Radius for `P(r ≤ radius)` (default 2.1 m, the Navy criterion).
    pub clearance_radius_m: f64,
    /// Bootstrap resamples for the Monte Carlo quantile intervals (default
    /// 1000; 0 disables the intervals).
    pub bootstrap_resamples: u32,
    /// Two-sided confidence level of the bootstrap intervals (default 0.95).
    pub confidence_level: f64,
}

impl Default for StatsOptions {
    fn default() -> Self {
        StatsOptions {
            renormalise: true,
            clearance_radius_m: 2.1,
            bootstrap_resamples: 1000,
            confidence_level: 0.95,
        }
    }
}

impl StatsOptions {
    /// Check the option values (call this when loading a configuration).
    pub fn validate(&self) -> Result<(), StatsError> {
        if !(self.confidence_level > 0.0 && self.confidence_level < 1.0) {
            return Err(StatsError::InvalidConfidenceLevel(self.confidence_level));
        }
        if !self.clearance_radius_m.is_finite() || self.clearance_radius_m < 0.0 {
            return Err(StatsError::InvalidClearanceRadius(self.clearance_radius_m));
        }
        Ok(())
    }
}

/// Errors of the statistics stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// `drift_m` must have one entry more than `interval_probabilities`.
    #[error(
        "drift has {drift} entries but {probabilities} interval probabilities were given \
         (expected drift entries = probabilities + 1)"
    )]
    LengthMismatch { drift: usize, probabilities: usize },
    /// An interval probability is negative or not finite.
    #[error("interval probability {index} is {value}; it must be finite and >= 0")]
    InvalidProbability { index: usize, value: f64 },
    /// `confidence_level` outside `(0, 1)`.
    #[error("confidence_level must lie in (0, 1), got {0}")]
    InvalidConfidenceLevel(f64),
    /// `clearance_radius_m` negative or not finite.
    #[error("clearance_radius_m must be finite and >= 0, got {0}")]
    InvalidClearanceRadius(f64),
}

/// Drift statistics of one (case, depth).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DriftStatistics {
    /// Number of ensemble members.
    pub members: u32,
    /// Members that reached the depth (finite drift).
    pub reached: u32,
    /// Quadrature: Σ P_i of intervals with an unreached endpoint. Monte
    /// Carlo: fraction of members that did not reach the depth.
    pub excluded_probability: f64,
    /// Quadrature: Σ P_i of the included intervals (before renormalisation;
    /// included + excluded = F(s_max)). Monte Carlo: `reached / members`.
    pub included_probability: f64,
    pub q05_m: Option<f64>,
    pub q50_m: Option<f64>,
    pub q95_m: Option<f64>,
    /// Mean of the included (conditional) distribution.
    pub mean_m: Option<f64>,
    /// Population standard deviation of the included distribution.
    pub std_m: Option<f64>,
    /// `E[(r−μ)³]/σ³`; `None` also when `σ = 0`.
    pub skewness: Option<f64>,
    /// `P(r ≤ clearance_radius_m)` under the chosen normalisation.
    pub p_within_clearance: Option<f64>,
    /// Monte Carlo only: bootstrap percentile intervals `(lower, upper)` of
    /// the three quantiles; `None` in quadrature mode, without resamples, or
    /// when a quantile is undefined.
    pub quantile_ci_m: Option<[(f64, f64); 3]>,
}

impl DriftStatistics {
    fn empty(members: u32, reached: u32, excluded: f64, included: f64) -> Self {
        DriftStatistics {
            members,
            reached,
            excluded_probability: excluded,
            included_probability: included,
            q05_m: None,
            q50_m: None,
            q95_m: None,
            mean_m: None,
            std_m: None,
            skewness: None,
            p_within_clearance: None,
            quantile_ci_m: None,
        }
    }
}

/// The quadrature r-PDF: piecewise-constant density on the breakpoints plus
/// point masses (at breakpoints). Values are normalised according to
/// [`StatsOptions::renormalise`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RPdf {
    /// Sorted unique breakpoints `r_0 < … < r_J` (endpoints of the included
    /// intervals).
    pub breakpoints_m: Vec<f64>,
    /// `J` densities `p_j` on `[r_j, r_{j+1}]` (per metre).
    pub density_per_m: Vec<f64>,
    /// `J` segment probabilities `Q_j` (`= p_j (r_{j+1} − r_j)`).
    pub segment_probabilities: Vec<f64>,
    /// `(location, probability)` of point masses, sorted by location.
    pub point_masses: Vec<(f64, f64)>,
    /// Total mass: 1 when renormalised (and anything is included), else the
    /// included probability.
    pub total_probability: f64,
}

impl RPdf {
    /// Right-continuous CDF `P(r' ≤ r)`.
    pub fn cdf(&self, r: f64) -> f64 {
        if r.is_nan() {
            return f64::NAN;
        }
        let bp = &self.breakpoints_m;
        let pm = &self.point_masses;
        let mut c = 0.0;
        let mut k = 0;
        for (j, &rj) in bp.iter().enumerate() {
            if r < rj {
                return c;
            }
            while k < pm.len() && pm[k].0 <= rj {
                c += pm[k].1;
                k += 1;
            }
            if let Some(&q) = self.segment_probabilities.get(j) {
                let r1 = bp[j + 1];
                if r < r1 {
                    return c + q * (r - rj) / (r1 - rj);
                }
                c += q;
            }
        }
        c
    }

    /// Smallest `r` with `CDF(r) ≥ p` (jumps at point masses handled);
    /// `None` if `p` is outside `[0, 1]` or above the total mass.
    pub fn quantile(&self, p: f64) -> Option<f64> {
        if !(0.0..=1.0).contains(&p) {
            return None;
        }
        let bp = &self.breakpoints_m;
        let pm = &self.point_masses;
        let mut c = 0.0;
        let mut k = 0;
        for (j, &rj) in bp.iter().enumerate() {
            while k < pm.len() && pm[k].0 <= rj {
                c += pm[k].1;
                k += 1;
            }
            if c >= p {
                return Some(rj);
            }
            if let Some(&q) = self.segment_probabilities.get(j) {
                if q > 0.0 && c + q >= p {
                    let r1 = bp[j + 1];
                    let t = ((p - c) / q).clamp(0.0, 1.0);
                    return Some(rj + (r1 - rj) * t);
                }
                c += q;
            }
        }
        None
    }
}

/// One mixture component: uniform on `[a, b]` (point mass if `a == b`).
#[derive(Debug, Clone, Copy)]
struct Component {
    a: f64,
    b: f64,
    w: f64,
}

struct Mixture {
    components: Vec<Component>,
    included: f64,
    excluded: f64,
    members: u32,
    reached: u32,
}

fn finite(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

fn count_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

fn build_mixture(drift_m: &[Option<f64>], p: &[f64]) -> Result<Mixture, StatsError> {
    if drift_m.len() != p.len() + 1 {
        return Err(StatsError::LengthMismatch {
            drift: drift_m.len(),
            probabilities: p.len(),
        });
    }
    if let Some((index, &value)) = p
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err(StatsError::InvalidProbability { index, value });
    }
    let mut components = Vec::with_capacity(p.len());
    let (mut included, mut excluded) = (0.0, 0.0);
    for (i, &w) in p.iter().enumerate() {
        match (finite(drift_m[i]), finite(drift_m[i + 1])) {
            (Some(x), Some(y)) => {
                components.push(Component {
                    a: x.min(y),
                    b: x.max(y),
                    w,
                });
                included += w;
            }
            _ => excluded += w,
        }
    }
    Ok(Mixture {
        components,
        included,
        excluded,
        members: count_u32(drift_m.len()),
        reached: count_u32(drift_m.iter().filter(|x| finite(**x).is_some()).count()),
    })
}

fn rpdf_from_mixture(mix: &Mixture, renormalise: bool) -> RPdf {
    let mut bp: Vec<f64> = mix.components.iter().flat_map(|c| [c.a, c.b]).collect();
    bp.sort_by(f64::total_cmp);
    bp.dedup();
    let segs = bp.len().saturating_sub(1);
    let mut q = vec![0.0; segs];
    let mut dens = vec![0.0; segs];
    let mut mass = vec![0.0; bp.len()];
    let idx = |x: f64| bp.partition_point(|&v| v < x);
    for c in &mix.components {
        let ja = idx(c.a);
        if c.a == c.b {
            mass[ja] += c.w;
            continue;
        }
        let jb = idx(c.b);
        let width = c.b - c.a;
        for j in ja..jb {
            q[j] += c.w * (bp[j + 1] - bp[j]) / width;
            dens[j] += c.w / width;
        }
    }
    let scale = if renormalise && mix.included > 0.0 {
        1.0 / mix.included
    } else {
        1.0
    };
    let total_probability = if mix.included > 0.0 {
        mix.included * scale
    } else {
        0.0
    };
    for v in q.iter_mut().chain(dens.iter_mut()) {
        *v *= scale;
    }
    let point_masses = bp
        .iter()
        .zip(&mass)
        .filter(|(_, &m)| m > 0.0)
        .map(|(&r, &m)| (r, m * scale))
        .collect();
    RPdf {
        breakpoints_m: bp,
        density_per_m: dens,
        segment_probabilities: q,
        point_masses,
        total_probability,
    }
}

/// The quadrature r-PDF of eqs 16–17 (see the module docs), normalised by the
/// included probability when `opts.renormalise`.
///
/// `drift_m` has `I + 1` entries (members), `interval_probabilities` `I`.
pub fn quadrature_rpdf(
    drift_m: &[Option<f64>],
    interval_probabilities: &[f64],
    opts: &StatsOptions,
) -> Result<RPdf, StatsError> {
    let mix = build_mixture(drift_m, interval_probabilities)?;
    Ok(rpdf_from_mixture(&mix, opts.renormalise))
}

/// Quadrature-mode statistics (model.md §2.8, A14, A15): quantiles from the
/// piecewise-linear CDF of the r-PDF, analytic mixture moments, `P(r ≤
/// radius) = CDF(radius)`. `quantile_ci_m` is `None`.
pub fn quadrature_statistics(
    drift_m: &[Option<f64>],
    interval_probabilities: &[f64],
    opts: &StatsOptions,
) -> Result<DriftStatistics, StatsError> {
    opts.validate()?;
    let mix = build_mixture(drift_m, interval_probabilities)?;
    let mut out = DriftStatistics::empty(mix.members, mix.reached, mix.excluded, mix.included);
    if mix.components.is_empty() || mix.included <= 0.0 {
        return Ok(out);
    }
    let pdf = rpdf_from_mixture(&mix, opts.renormalise);
    let [q05, q50, q95] = QUANTILE_LEVELS.map(|p| pdf.quantile(p));
    out.q05_m = q05;
    out.q50_m = q50;
    out.q95_m = q95;
    out.p_within_clearance = Some(pdf.cdf(opts.clearance_radius_m));

    // Moments of the conditional mixture, two-pass about the mean: component
    // uniform with centre c and half-width h, d = c − μ:
    // E(r−μ)² = d² + h²/3, E(r−μ)³ = d³ + d h².
    let w_tot = mix.included;
    let active = mix.components.iter().filter(|c| c.w > 0.0);
    let mean = active.clone().map(|c| c.w * 0.5 * (c.a + c.b)).sum::<f64>() / w_tot;
    let (lo, hi) = active
        .clone()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), c| {
            (l.min(c.a), h.max(c.b))
        });
    out.mean_m = Some(mean);
    if lo == hi {
        out.mean_m = Some(lo);
        out.std_m = Some(0.0);
        return Ok(out);
    }
    let (mut m2, mut m3) = (0.0, 0.0);
    for c in active {
        let d = 0.5 * (c.a + c.b) - mean;
        let h = 0.5 * (c.b - c.a);
        m2 += c.w * (d * d + h * h / 3.0);
        m3 += c.w * (d * d * d + d * h * h);
    }
    m2 /= w_tot;
    m3 /= w_tot;
    let sd = m2.sqrt();
    out.std_m = Some(sd);
    out.skewness = (sd > 0.0).then(|| m3 / (sd * sd * sd));
    Ok(out)
}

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

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn opts(renormalise: bool) -> StatsOptions {
        StatsOptions {
            renormalise,
            ..StatsOptions::default()
        }
    }

    fn somes(v: &[f64]) -> Vec<Option<f64>> {
        v.iter().map(|&x| Some(x)).collect()
    }

    /// Raw-moment reference (the formulas of the brief), independent of the
    /// centred implementation.
    fn raw_moments(comps: &[(f64, f64, f64)]) -> (f64, f64, f64) {
        let w: f64 = comps.iter().map(|c| c.2).sum();
        let e1 = comps
            .iter()
            .map(|&(a, b, p)| p * (a + b) / 2.0)
            .sum::<f64>()
            / w;
        let e2 = comps
            .iter()
            .map(|&(a, b, p)| p * (a * a + a * b + b * b) / 3.0)
            .sum::<f64>()
            / w;
        let e3 = comps
            .iter()
            .map(|&(a, b, p)| p * (a + b) * (a * a + b * b) / 4.0)
            .sum::<f64>()
            / w;
        let var = e2 - e1 * e1;
        let m3 = e3 - 3.0 * e1 * e2 + 2.0 * e1 * e1 * e1;
        (e1, var.sqrt(), m3 / var.powf(1.5))
    }

    #[test]
    fn options_defaults_and_toml() {
        let d = StatsOptions::default();
        assert!(d.renormalise);
        assert_eq!(d.clearance_radius_m, 2.1);
        assert_eq!(d.bootstrap_resamples, 1000);
        assert_eq!(d.confidence_level, 0.95);
        assert!(d.validate().is_ok());
        let o: StatsOptions =
            toml::from_str("renormalise = false\nclearance_radius_m = 3.0").unwrap();
        assert!(!o.renormalise);
        assert_eq!(o.clearance_radius_m, 3.0);
        assert_eq!(o.bootstrap_resamples, 1000);
        let e: StatsOptions = toml::from_str("").unwrap();
        assert_eq!(e, d);
        assert!(toml::from_str::<StatsOptions>("renormalize = false").is_err());
        let bad = StatsOptions {
            confidence_level: 1.0,
            ..d
        };
        assert!(matches!(
            bad.validate(),
            Err(StatsError::InvalidConfidenceLevel(_))
        ));
        let bad = StatsOptions {
            clearance_radius_m: f64::NAN,
            ..d
        };
        assert!(bad.validate().is_err());
        assert!(quadrature_statistics(&somes(&[0.0, 1.0]), &[1.0], &bad).is_err());
    }

    #[test]
    fn length_and_probability_errors() {
        let o = StatsOptions::default();
        let e = quadrature_statistics(&somes(&[0.0, 1.0, 2.0]), &[0.5, 0.2, 0.3], &o).unwrap_err();
        assert_eq!(
            e,
            StatsError::LengthMismatch {
                drift: 3,
                probabilities: 3
            }
        );
        assert!(e.to_string().contains("3 entries"));
        assert!(quadrature_statistics(&[], &[], &o).is_err());
        assert!(quadrature_rpdf(&somes(&[0.0]), &[1.0], &o).is_err());
        let e = quadrature_statistics(&somes(&[0.0, 1.0, 2.0]), &[0.5, -0.1], &o).unwrap_err();
        assert_eq!(
            e,
            StatsError::InvalidProbability {
                index: 1,
                value: -0.1
            }
        );
        assert!(quadrature_statistics(&somes(&[0.0, 1.0]), &[f64::NAN], &o).is_err());
    }

    #[test]
    fn non_monotone_hand_example() {
        // r rises 0→2, falls 2→1, rises 1→3; intervals [0,2] .2, [1,2] .3, [1,3] .5
        let drift = somes(&[0.0, 2.0, 1.0, 3.0]);
        let p = [0.2, 0.3, 0.5];
        let o = opts(true);
        let pdf = quadrature_rpdf(&drift, &p, &o).unwrap();
        assert_eq!(pdf.breakpoints_m, vec![0.0, 1.0, 2.0, 3.0]);
        // Q_0 = .2·½ ; Q_1 = .2·½ + .3 + .5·½ ; Q_2 = .5·½
        let q = [0.1, 0.65, 0.25];
        for (j, &qj) in q.iter().enumerate() {
            assert!(close(pdf.segment_probabilities[j], qj, 1e-15), "Q_{j}");
            assert!(close(pdf.density_per_m[j], qj, 1e-15), "p_{j}");
        }
        assert!(pdf.point_masses.is_empty());
        assert!(close(pdf.total_probability, 1.0, 1e-15));
        assert_eq!(pdf.cdf(-1.0), 0.0);
        assert!(close(pdf.cdf(0.5), 0.05, 1e-15));
        assert!(close(pdf.cdf(1.5), 0.1 + 0.325, 1e-15));
        assert!(close(pdf.cdf(3.0), 1.0, 1e-15));
        assert!(close(pdf.cdf(9.0), 1.0, 1e-15));

        let s = quadrature_statistics(&drift, &p, &o).unwrap();
        assert_eq!((s.members, s.reached), (4, 4));
        assert!(close(s.q05_m.unwrap(), 0.5, 1e-14));
        assert!(close(s.q50_m.unwrap(), 1.0 + 0.4 / 0.65, 1e-14));
        assert!(close(s.q95_m.unwrap(), 2.8, 1e-14));
        let (mean, sd, sk) = raw_moments(&[(0.0, 2.0, 0.2), (1.0, 2.0, 0.3), (1.0, 3.0, 0.5)]);
        assert!(close(mean, 1.65, 1e-15));
        assert!(close(s.mean_m.unwrap(), mean, 1e-14));
        assert!(close(s.std_m.unwrap(), sd, 1e-13));
        assert!(close(
            s.std_m.unwrap(),
            (9.4 / 3.0 - 1.65f64 * 1.65).sqrt(),
            1e-13
        ));
        assert!(close(s.skewness.unwrap(), sk, 1e-11));
        // CDF(2.1) = 0.75 + .25·0.1
        assert!(close(s.p_within_clearance.unwrap(), 0.775, 1e-14));
        assert_eq!(s.quantile_ci_m, None);
        assert_eq!(s.excluded_probability, 0.0);
        assert!(close(s.included_probability, 1.0, 1e-15));
    }

    #[test]
    fn rises_then_falls() {
        // r: 0 → 4 → 2 ; intervals [0,4] .6 and [2,4] .4
        let drift = somes(&[0.0, 4.0, 2.0]);
        let pdf = quadrature_rpdf(&drift, &[0.6, 0.4], &opts(true)).unwrap();
        assert_eq!(pdf.breakpoints_m, vec![0.0, 2.0, 4.0]);
        assert!(close(pdf.segment_probabilities[0], 0.3, 1e-15));
        assert!(close(pdf.segment_probabilities[1], 0.7, 1e-15));
        assert!(close(pdf.density_per_m[0], 0.15, 1e-15));
        assert!(close(pdf.density_per_m[1], 0.35, 1e-15));
        let s = quadrature_statistics(&drift, &[0.6, 0.4], &opts(true)).unwrap();
        // median: 0.3 + 0.35 (r − 2) = 0.5
        assert!(close(s.q50_m.unwrap(), 2.0 + 0.2 / 0.35, 1e-14));
    }

    #[test]
    fn equal_neighbours_give_point_masses() {
        let drift = somes(&[1.0, 1.0, 2.0]);
        let p = [0.4, 0.6];
        let pdf = quadrature_rpdf(&drift, &p, &opts(true)).unwrap();
        assert_eq!(pdf.breakpoints_m, vec![1.0, 2.0]);
        assert_eq!(pdf.point_masses.len(), 1);
        assert!(close(pdf.point_masses[0].0, 1.0, 0.0));
        assert!(close(pdf.point_masses[0].1, 0.4, 1e-15));
        assert!(close(pdf.segment_probabilities[0], 0.6, 1e-15));
        assert_eq!(pdf.cdf(0.999), 0.0);
        assert!(close(pdf.cdf(1.0), 0.4, 1e-15));
        let s = quadrature_statistics(&drift, &p, &opts(true)).unwrap();
        assert_eq!(s.q05_m, Some(1.0)); // inside the jump
        assert!(close(s.q50_m.unwrap(), 1.0 + 0.1 / 0.6, 1e-14));
        assert!(close(s.q95_m.unwrap(), 1.0 + 0.55 / 0.6, 1e-14));
        let (mean, sd, sk) = raw_moments(&[(1.0, 1.0, 0.4), (1.0, 2.0, 0.6)]);
        assert!(close(s.mean_m.unwrap(), mean, 1e-14));
        assert!(close(s.std_m.unwrap(), sd, 1e-13));
        assert!(close(s.skewness.unwrap(), sk, 1e-11));

        // a single point mass: all quantiles at it, zero spread
        let drift = somes(&[3.0, 3.0, 3.0]);
        let s = quadrature_statistics(&drift, &[0.3, 0.2], &opts(true)).unwrap();
        assert_eq!(
            (s.q05_m, s.q50_m, s.q95_m),
            (Some(3.0), Some(3.0), Some(3.0))
        );
        assert_eq!(s.mean_m, Some(3.0));
        assert_eq!(s.std_m, Some(0.0));
        assert_eq!(s.skewness, None);
        assert_eq!(s.p_within_clearance, Some(0.0));
        let pdf = quadrature_rpdf(&drift, &[0.3, 0.2], &opts(true)).unwrap();
        assert!(pdf.density_per_m.is_empty());
        assert!(close(pdf.cdf(3.0), 1.0, 1e-15));
        assert_eq!(pdf.cdf(2.999), 0.0);
    }

    #[test]
    fn excluded_members_and_normalisation() {
        let drift = vec![Some(0.0), Some(1.0), None, Some(3.0), Some(4.0)];
        let p = [0.25, 0.25, 0.25, 0.25];
        let s = quadrature_statistics(&drift, &p, &opts(true)).unwrap();
        assert_eq!((s.members, s.reached), (5, 4));
        assert!(close(s.excluded_probability, 0.5, 1e-15));
        assert!(close(s.included_probability, 0.5, 1e-15));
        assert!(close(s.q05_m.unwrap(), 0.1, 1e-14));
        assert!(close(s.q50_m.unwrap(), 1.0, 1e-14));
        assert!(close(s.q95_m.unwrap(), 3.9, 1e-14));
        assert!(close(s.p_within_clearance.unwrap(), 0.5, 1e-15));
        assert!(close(s.mean_m.unwrap(), 2.0, 1e-14));

        let s = quadrature_statistics(&drift, &p, &opts(false)).unwrap();
        assert!(close(s.q05_m.unwrap(), 0.2, 1e-14));
        assert!(close(s.q50_m.unwrap(), 4.0, 1e-14)); // CDF reaches 0.5 only at 4
        assert_eq!(s.q95_m, None);
        assert!(close(s.p_within_clearance.unwrap(), 0.25, 1e-15));
        // moments stay conditional
        assert!(close(s.mean_m.unwrap(), 2.0, 1e-14));
        let pdf = quadrature_rpdf(&drift, &p, &opts(false)).unwrap();
        assert!(close(pdf.total_probability, 0.5, 1e-15));
        assert!(close(pdf.cdf(100.0), 0.5, 1e-15));
        assert_eq!(pdf.quantile(0.6), None);

        // non-finite drift counts as unreached
        let drift2 = vec![Some(0.0), Some(1.0), Some(f64::NAN), Some(3.0), Some(4.0)];
        assert_eq!(
            quadrature_statistics(&drift2, &p, &opts(true)).unwrap(),
            quadrature_statistics(&drift, &p, &opts(true)).unwrap()
        );

        // nothing reached → None everywhere
        let none = vec![None; 5];
        let s = quadrature_statistics(&none, &p, &opts(true)).unwrap();
        assert_eq!(s.reached, 0);
        assert!(close(s.excluded_probability, 1.0, 1e-15));
        assert!(s.q50_m.is_none() && s.mean_m.is_none() && s.p_within_clearance.is_none());
        // isolated reached member without a reached neighbour → still nothing
        let iso = vec![None, Some(1.0), None];
        let s = quadrature_statistics(&iso, &[0.5, 0.5], &opts(true)).unwrap();
        assert_eq!(s.reached, 1);
        assert!(s.q50_m.is_none());
    }

    #[test]
    fn single_uniform_moments() {
        let drift = somes(&[2.0, 5.0]);
        for renorm in [true, false] {
            let s = quadrature_statistics(&drift, &[0.7], &opts(renorm)).unwrap();
            assert!(close(s.mean_m.unwrap(), 3.5, 1e-14));
            // E r² = (4 + 10 + 25)/3 = 13, var = 13 − 12.25 = 9/12
            assert!(close(s.std_m.unwrap(), 0.75f64.sqrt(), 1e-14));
            assert!(s.skewness.unwrap().abs() < 1e-12);
            let scale = if renorm { 1.0 } else { 0.7 };
            assert!(close(
                s.p_within_clearance.unwrap(),
                scale * 0.1 / 3.0,
                1e-14
            ));
            let q50 = if renorm { 3.5 } else { 2.0 + 3.0 * 0.5 / 0.7 };
            assert!(close(s.q50_m.unwrap(), q50, 1e-14));
        }
    }

    #[test]
    fn skewness_sign() {
        let p = [0.45, 0.45, 0.1];
        let right = somes(&[0.0, 1.0, 2.0, 10.0]);
        let left = somes(&[10.0, 9.0, 8.0, 0.0]);
        let sr = quadrature_statistics(&right, &p, &opts(true)).unwrap();
        let sl = quadrature_statistics(&left, &p, &opts(true)).unwrap();
        let kr = sr.skewness.unwrap();
        let kl = sl.skewness.unwrap();
        assert!(kr > 0.5, "{kr}");
        assert!(kl < -0.5, "{kl}");
        assert!(close(kr, -kl, 1e-12));
        assert!(close(sr.std_m.unwrap(), sl.std_m.unwrap(), 1e-12));
        assert!(close(sr.mean_m.unwrap() + sl.mean_m.unwrap(), 10.0, 1e-12));
        let (_, _, sk) = raw_moments(&[(0.0, 1.0, 0.45), (1.0, 2.0, 0.45), (2.0, 10.0, 0.1)]);
        assert!(close(kr, sk, 1e-11));
        // mirrored quantiles
        assert!(close(sr.q05_m.unwrap(), 10.0 - sl.q95_m.unwrap(), 1e-12));
    }

    #[test]
    fn linear_drift_reproduces_slope_pdf() {
        let c = 3.0;
        let intervals = 2000;
        for (n, renorm) in [(100.0, false), (2.0, true), (2.0, false), (10.0, true)] {
            let d = SlopePdf::new(n).unwrap();
            let ens = quadrature_ensemble(&d, 0.2, 5.0, intervals, 0.0);
            let fmax = ens.covered_probability;
            let o = opts(renorm);
            // increasing r = c s and decreasing r = c (5 − s)
            for decreasing in [false, true] {
                let drift: Vec<Option<f64>> = ens
                    .members
                    .iter()
                    .map(|m| {
                        Some(if decreasing {
                            c * (5.0 - m.slope_scaled)
                        } else {
                            c * m.slope_scaled
                        })
                    })
                    .collect();
                let s = quadrature_statistics(&drift, &ens.interval_probabilities, &o).unwrap();
                let got = [s.q05_m, s.q50_m, s.q95_m];
                for (k, &p) in QUANTILE_LEVELS.iter().enumerate() {
                    let target = if renorm { p * fmax } else { p };
                    let expect = if decreasing {
                        // P(r ≤ x) = P(s ≥ 5 − x/c) = F(5) − F(5 − x/c)
                        let mass = if renorm { 1.0 } else { fmax };
                        if p > mass {
                            assert_eq!(got[k], None);
                            continue;
                        }
                        c * (5.0 - d.quantile(fmax - target))
                    } else {
                        c * d.quantile(target)
                    };
                    let g = got[k].unwrap();
                    assert!(
                        (g - expect).abs() < 2e-5 * expect.max(1.0),
                        "n={n} renorm={renorm} dec={decreasing} p={p}: {g} vs {expect}"
                    );
                }
                // densities ≈ p(r/c)/c (midpoint rule, O(h²))
                let pdf = quadrature_rpdf(&drift, &ens.interval_probabilities, &o).unwrap();
                assert_eq!(pdf.density_per_m.len(), intervals as usize);
                let norm = if renorm { fmax } else { 1.0 };
                let peak = d.pdf(d.mode()) / c / norm;
                for j in 0..intervals as usize {
                    let rm = 0.5 * (pdf.breakpoints_m[j] + pdf.breakpoints_m[j + 1]);
                    let sm = if decreasing { 5.0 - rm / c } else { rm / c };
                    let expect = d.pdf(sm) / c / norm;
                    let got = pdf.density_per_m[j];
                    assert!(
                        (got - expect).abs() < 1e-5 * peak,
                        "n={n} j={j}: {got} vs {expect}"
                    );
                    let len = pdf.breakpoints_m[j + 1] - pdf.breakpoints_m[j];
                    assert!(close(got * len, pdf.segment_probabilities[j], 1e-15));
                }
                // CDF at breakpoints equals the slope CDF exactly (bookkeeping)
                if !decreasing {
                    for i in (0..=intervals as usize).step_by(97) {
                        let sv = ens.members[i].slope_scaled;
                        let cd = pdf.cdf(c * sv);
                        assert!(close(cd, d.cdf(sv) / norm, 1e-13), "n={n} i={i}");
                    }
                }
            }
        }
        // model.md reference: n = 2 renormalised to [0, 5]: s_0.95 = 3.249
        let d = SlopePdf::new(2.0).unwrap();
        let ens = quadrature_ensemble(&d, 0.2, 5.0, 100, 0.0);
        let drift: Vec<Option<f64>> = ens.members.iter().map(|m| Some(m.slope_scaled)).collect();
        let s = quadrature_statistics(&drift, &ens.interval_probabilities, &opts(true)).unwrap();
        assert!(close(s.q95_m.unwrap(), 3.249, 2e-3), "{:?}", s.q95_m);
        assert!(close(
            s.q50_m.unwrap(),
            1.0 / (1.0 / 0.5 / 0.9615 - 1.0f64).sqrt(),
            2e-3
        ));
    }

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
