//! Calibration of the model's unpublished choices (model.md §4) against a table of observed drift
//! quantiles (issue 9): `wavestrike calibrate`.
//!
//! The knobs are TOML key paths of the pipeline (`model.k_cm`, `body.mass_kg`, …) freed within
//! the bounds of a `[calibration]` section; every evaluation edits the pipeline's TOML table,
//! re-validates it as a pipeline and runs it with [`pipeline::run`] (parallel over members).
//!
//! Objective. For every reference cell c (case matched by (V, n, σ), depth, quantile level) the
//! error is e_c = |ln(model_c / reference_c)|; a quantile the model cannot produce (depth not
//! reached) counts as [`UNREACHED_ERROR`]. The report gives the median and the maximum of e_c; the
//! search minimises the smooth-enough combination J = mean(e) + w · max(e) (w =
//! `max_weight`, default 0.5): the mean pulls every cell, the max term stops the search from
//! buying a good median with one cell far off.
//!
//! Search (deterministic for a seed, whatever the thread count): differential evolution
//! (DE/current-to-best/1/bin, ChaCha8Rng) in the unit cube of the knob bounds on a coarse ensemble
//! (`coarse_intervals`), started from a population that contains the pipeline's own knob values;
//! then a Nelder-Mead polish at `polish_intervals`; then one confirmation run at the pipeline's
//! full ensemble, whose numbers are the ones reported and written into the calibrated pipeline.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use crate::config::calibration::{
    knob_info, validate_config, CalibrationConfig, CalibrationResultMeta, KnobBound, KnobClass,
    KnobInfo, KNOBS,
};
use crate::config::{ConfigError, Pipeline, Sampling};
use crate::pipeline::{self, RunOptions, RunResult};
use crate::slope::SlopePdf;

/// Error of a cell whose model quantile does not exist (depth not reached): as if ×100 off.
pub const UNREACHED_ERROR: f64 = 4.605_170_185_988_091; // ln 100

/// A calibration failure.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("{file}: line {line}: {message}")]
    Reference {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("{file}: {message}")]
    Setup { file: String, message: String },
    #[error("starting the worker threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    #[error("writing the calibrated pipeline: {0}")]
    Serialize(String),
}

pub use crate::report::paper::Quantile;

/// The calibration report's label of a quantile (two decimals, so the columns line up).
fn quantile_label(q: Quantile) -> &'static str {
    match q {
        Quantile::Q05 => "q0.05",
        Quantile::Q50 => "q0.50",
        Quantile::Q95 => "q0.95",
    }
}

/// One reference value.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceCell {
    /// The table's case label.
    pub case: String,
    pub impact_speed_mps: f64,
    pub peakedness_n: f64,
    pub slope_sigma: f64,
    pub depth_m: f64,
    pub quantile: Quantile,
    pub value_m: f64,
}

/// A reference table: the consistent cells, and how many flagged cells were skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTable {
    pub cells: Vec<ReferenceCell>,
    pub skipped_inconsistent: usize,
}

impl ReferenceTable {
    /// Parse the `data/paper-tables.csv` format; rows flagged inconsistent are skipped.
    pub fn from_csv(text: &str, file: &str) -> Result<ReferenceTable, CalibrationError> {
        let err = |line: usize, message: String| CalibrationError::Reference {
            file: file.to_string(),
            line,
            message,
        };
        let rows =
            crate::report::paper::parse_table_rows(text).map_err(|e| err(e.line, e.message))?;
        let mut cells = Vec::new();
        let mut skipped = 0;
        for r in rows {
            let numbers = [
                r.impact_speed_mps,
                r.peakedness_n,
                r.slope_sigma,
                r.depth_m,
                r.q05_m,
                r.q50_m,
                r.q95_m,
            ];
            if let Some((j, v)) = numbers.iter().enumerate().find(|(_, v)| **v <= 0.0) {
                return Err(err(
                    r.line,
                    format!("column {}: {v} must be a finite number > 0", j + 2),
                ));
            }
            if r.inconsistent {
                skipped += 3;
                continue;
            }
            for q in Quantile::ALL {
                cells.push(ReferenceCell {
                    case: r.case.clone(),
                    impact_speed_mps: r.impact_speed_mps,
                    peakedness_n: r.peakedness_n,
                    slope_sigma: r.slope_sigma,
                    depth_m: r.depth_m,
                    quantile: q,
                    value_m: r.value(q),
                });
            }
        }
        if cells.is_empty() {
            return Err(err(1, "no consistent cells".into()));
        }
        Ok(ReferenceTable {
            cells,
            skipped_inconsistent: skipped,
        })
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300)
}

/// A reference cell located in a pipeline's results.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSlot {
    pub case_index: usize,
    pub depth_index: usize,
}

/// Locate every cell's case (by (V, n, σ)) and depth in a pipeline.
pub fn match_cells(
    p: &Pipeline,
    table: &ReferenceTable,
    file: &str,
) -> Result<Vec<CellSlot>, CalibrationError> {
    table
        .cells
        .iter()
        .map(|c| {
            let case_index = p
                .cases
                .iter()
                .position(|k| close(k.impact_speed_mps, c.impact_speed_mps) && close(k.peakedness_n, c.peakedness_n) && close(k.slope_sigma, c.slope_sigma))
                .ok_or_else(|| CalibrationError::Setup {
                    file: file.to_string(),
                    message: format!(
                        "reference case {} (V = {}, n = {}, σ = {}) matches no case of the pipeline",
                        c.case, c.impact_speed_mps, c.peakedness_n, c.slope_sigma
                    ),
                })?;
            let depth_index = p.depths_m().iter().position(|&d| (d - c.depth_m).abs() <= 1e-6).ok_or_else(|| CalibrationError::Setup {
                file: file.to_string(),
                message: format!("reference depth {} m (case {}) is not a depth of the pipeline", c.depth_m, c.case),
            })?;
            Ok(CellSlot { case_index, depth_index })
        })
        .collect()
}

/// Per-cell errors e_c = |ln(model/reference)| (UNREACHED_ERROR when the model has no value).
pub fn cell_errors(model: &[Option<f64>], reference: &[f64]) -> Vec<f64> {
    model
        .iter()
        .zip(reference)
        .map(|(m, r)| match m {
            Some(m) if *m > 0.0 && m.is_finite() => (m / r).ln().abs(),
            _ => UNREACHED_ERROR,
        })
        .collect()
}

/// Median, mean and maximum of a non-empty list.
pub fn summarise(errors: &[f64]) -> (f64, f64, f64) {
    let mut s = errors.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let median = if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    };
    let mean = s.iter().sum::<f64>() / n as f64;
    (median, mean, s[n - 1])
}

/// J = mean(e) + w · max(e).
pub fn objective(errors: &[f64], max_weight: f64) -> f64 {
    let (_, mean, max) = summarise(errors);
    mean + max_weight * max
}

// ---------------------------------------------------------------------------------------------
// Optimisers (unit cube [0, 1]^d).

/// Settings of [`differential_evolution`].
#[derive(Debug, Clone, Copy)]
pub struct DeSettings {
    pub population: usize,
    pub generations: usize,
    pub differential_weight: f64,
    pub crossover_rate: f64,
    pub seed: u64,
}

/// The best point found and how many evaluations it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Optimum {
    pub x: Vec<f64>,
    pub f: f64,
    pub evaluations: u64,
}

/// Bounded DE/current-to-best/1/bin on [0, 1]^d. `start` (if any) is member 0 of the initial
/// population; the rest are uniform draws. Coordinates leaving the cube bounce back halfway to
/// the bound. `on_generation(g, best)` reports progress. Deterministic for a seed.
pub fn differential_evolution(
    dim: usize,
    start: Option<&[f64]>,
    s: &DeSettings,
    mut f: impl FnMut(&[f64]) -> f64,
    mut on_generation: impl FnMut(usize, &Optimum),
) -> Optimum {
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    let np = s.population.max(4);
    let mut pop: Vec<Vec<f64>> = (0..np)
        .map(|i| match (i, start) {
            (0, Some(x0)) => x0.iter().map(|v| v.clamp(0.0, 1.0)).collect(),
            _ => (0..dim).map(|_| rng.random_range(0.0..1.0)).collect(),
        })
        .collect();
    let mut fit: Vec<f64> = pop.iter().map(|x| f(x)).collect();
    let mut evaluations = np as u64;
    let best_of = |fit: &[f64]| {
        (0..fit.len())
            .min_by(|&a, &b| fit[a].total_cmp(&fit[b]))
            .expect("population is not empty")
    };
    let mut best = best_of(&fit);
    on_generation(
        0,
        &Optimum {
            x: pop[best].clone(),
            f: fit[best],
            evaluations,
        },
    );
    for g in 1..=s.generations {
        for i in 0..np {
            let pick = |rng: &mut ChaCha8Rng, not: &[usize]| loop {
                let r = rng.random_range(0..np);
                if !not.contains(&r) {
                    break r;
                }
            };
            let r1 = pick(&mut rng, &[i]);
            let r2 = pick(&mut rng, &[i, r1]);
            let forced = rng.random_range(0..dim);
            let fw = s.differential_weight;
            let trial: Vec<f64> = (0..dim)
                .map(|j| {
                    let cross: f64 = rng.random_range(0.0..1.0);
                    if j != forced && cross >= s.crossover_rate {
                        return pop[i][j];
                    }
                    let v = pop[i][j]
                        + fw * (pop[best][j] - pop[i][j])
                        + fw * (pop[r1][j] - pop[r2][j]);
                    if v < 0.0 {
                        0.5 * pop[i][j]
                    } else if v > 1.0 {
                        0.5 * (pop[i][j] + 1.0)
                    } else {
                        v
                    }
                })
                .collect();
            let ft = f(&trial);
            evaluations += 1;
            if ft <= fit[i] {
                pop[i] = trial;
                fit[i] = ft;
                if ft < fit[best] {
                    best = i;
                }
            }
        }
        best = best_of(&fit);
        on_generation(
            g,
            &Optimum {
                x: pop[best].clone(),
                f: fit[best],
                evaluations,
            },
        );
    }
    Optimum {
        x: pop[best].clone(),
        f: fit[best],
        evaluations,
    }
}

/// Nelder-Mead on [0, 1]^d (points clamped into the cube), from `start` with initial steps
/// `step` (toward the interior), at most `max_evaluations`. Standard coefficients 1, 2, ½, ½.
pub fn nelder_mead(
    start: &[f64],
    step: f64,
    max_evaluations: usize,
    mut f: impl FnMut(&[f64]) -> f64,
) -> Optimum {
    let d = start.len();
    let clamp = |x: Vec<f64>| -> Vec<f64> { x.into_iter().map(|v| v.clamp(0.0, 1.0)).collect() };
    let mut evals = 0usize;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        f(x)
    };
    let x0 = clamp(start.to_vec());
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(d + 1);
    let f0 = eval(&x0, &mut evals);
    simplex.push((x0.clone(), f0));
    for j in 0..d {
        let mut x = x0.clone();
        x[j] = if x[j] + step <= 1.0 {
            x[j] + step
        } else {
            x[j] - step
        };
        let fx = eval(&x, &mut evals);
        simplex.push((x, fx));
    }
    while evals < max_evaluations {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let spread = simplex[d].1 - simplex[0].1;
        let size = simplex
            .iter()
            .map(|(x, _)| {
                x.iter()
                    .zip(&simplex[0].0)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        if spread.abs() < 1e-12 && size < 1e-9 {
            break;
        }
        let centroid: Vec<f64> = (0..d)
            .map(|j| simplex[..d].iter().map(|(x, _)| x[j]).sum::<f64>() / d as f64)
            .collect();
        let along = |t: f64| {
            clamp(
                (0..d)
                    .map(|j| centroid[j] + t * (simplex[d].0[j] - centroid[j]))
                    .collect(),
            )
        };
        let xr = along(-1.0);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = along(-2.0);
            let fe = eval(&xe, &mut evals);
            simplex[d] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[d - 1].1 {
            simplex[d] = (xr, fr);
        } else {
            let (xc, fc) = if fr < simplex[d].1 {
                let xc = along(-0.5);
                let fc = eval(&xc, &mut evals);
                (xc, fc)
            } else {
                let xc = along(0.5);
                let fc = eval(&xc, &mut evals);
                (xc, fc)
            };
            if fc < simplex[d].1.min(fr) {
                simplex[d] = (xc, fc);
            } else {
                let best = simplex[0].0.clone();
                for vertex in simplex.iter_mut().skip(1) {
                    let x = clamp(
                        (0..d)
                            .map(|j| best[j] + 0.5 * (vertex.0[j] - best[j]))
                            .collect(),
                    );
                    let fx = eval(&x, &mut evals);
                    *vertex = (x, fx);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    Optimum {
        x: simplex[0].0.clone(),
        f: simplex[0].1,
        evaluations: evals as u64,
    }
}

// ---------------------------------------------------------------------------------------------
// The calibration problem.

/// A freed knob with its bounds and start value.
#[derive(Debug, Clone)]
pub struct FreeKnob {
    pub info: &'static KnobInfo,
    pub lower: f64,
    pub upper: f64,
    pub log_scale: bool,
    /// The pipeline's own value (D0 for the paper pipeline).
    pub start: f64,
}

impl FreeKnob {
    fn to_value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log_scale {
            (self.lower.ln() + u * (self.upper.ln() - self.lower.ln()))
                .exp()
                .clamp(self.lower, self.upper)
        } else {
            self.lower + u * (self.upper - self.lower)
        }
    }
    fn to_unit(&self, v: f64) -> f64 {
        if self.log_scale {
            ((v.max(self.lower).ln() - self.lower.ln()) / (self.upper.ln() - self.lower.ln()))
                .clamp(0.0, 1.0)
        } else {
            ((v - self.lower) / (self.upper - self.lower)).clamp(0.0, 1.0)
        }
    }
}

/// The value of a knob in a validated pipeline.
pub fn knob_value(p: &Pipeline, name: &str) -> Option<f64> {
    let m = &p.model;
    Some(match name {
        "model.k_cd" => m.k_cd,
        "model.k_cl" => m.k_cl,
        "model.k_cm" => m.k_cm,
        "model.k_cm_tail" => m.k_cm_tail,
        "model.entry.k_alpha" => m.entry.k_alpha,
        "model.entry.alpha_exponent" => m.entry.alpha_exponent,
        "model.entry.speed_exponent" => m.entry.speed_exponent,
        "model.entry.pitch_rate_coeff_radps" => m.entry.pitch_rate_coeff_radps,
        "model.entry.immersion_length_m" => m.entry.immersion_length_m,
        "model.kinematic_viscosity_m2ps" => m.kinematic_viscosity_m2ps,
        "model.added_mass_axial_kg" => m.added_mass_axial_kg,
        "model.added_mass_transverse_kg" => m.added_mass_transverse_kg,
        "model.added_pitch_inertia_kgm2" => m.added_pitch_inertia_kgm2,
        "model.center_of_pressure_m" => m.center_of_pressure_m,
        "model.entry.impulse_fraction" => m.entry.impulse_fraction,
        "model.pitch_damping_coeff" => m.pitch_damping_coeff,
        "body.mass_kg" => p.body.mass_kg,
        "body.length_m" => p.body.length_m,
        "body.volume_m3" => p.body.volume_m3,
        "body.cm_cv_offset_m" => p.body.cm_cv_offset_m,
        "body.transverse_inertia_kgm2" => p.body.transverse_inertia(),
        _ => return None,
    })
}

/// Set a dotted key path in a TOML table, creating tables on the way.
fn set_path(table: &mut toml::Table, path: &str, value: toml::Value) {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().expect("non-empty path");
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        t = entry.as_table_mut().expect("just made a table");
    }
    t.insert(last.to_string(), value);
}

/// Issue 9's targets for a fit: median cell error ≤ ×1.15, every cell within ×2.0.
pub const FIT_MEDIAN_TARGET: f64 = 1.15;
pub const FIT_MAX_TARGET: f64 = 2.0;
/// Issue 20's targets for the physical preset: median ≤ ×1.25, every cell within ×3.0.
pub const PHYSICAL_MEDIAN_TARGET: f64 = 1.25;
pub const PHYSICAL_MAX_TARGET: f64 = 3.0;

/// Which knob classes a run frees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Freed {
    All,
    PaperBounded,
    /// Paper-bounded and physical knobs: never a fit multiplier or a fit-only exponent.
    Physical,
}

impl Freed {
    /// Whether a knob of `class` is free.
    pub fn frees(self, class: KnobClass) -> bool {
        match self {
            Freed::All => true,
            Freed::PaperBounded => class == KnobClass::PaperBounded,
            Freed::Physical => matches!(class, KnobClass::PaperBounded | KnobClass::Physical),
        }
    }

    /// The calibrated pipeline's headline comment.
    fn headline(self, base: &str) -> String {
        match self {
            Freed::Physical => format!("a CALIBRATED PHYSICAL PRESET of {base}: eqs 8-12 as printed (k_cd = k_cl = k_cm = k_cm_tail = 1) with the physically argued terms of model.md §2.6a and §2.7 (c) fitted to the reference."),
            _ => format!("a CALIBRATED FIT of {base} — not the paper's published model."),
        }
    }

    /// The report's opening paragraph.
    fn report_intro(self) -> &'static str {
        match self {
            Freed::Physical => "**This preset keeps eqs 8-12 as printed** (no multiplier, no fit-only exponent) and adds what the paper's wording implies but its equations leave out (model.md §2.6a, A22): the lift acting at a centre of pressure aft of the centre of mass, pitch damping, and the slam of the slanted surface as an impulse along its normal (§2.7 option (c)). Those knobs, and the entry and body knobs the paper bounds, were fitted to the paper's own tables by `wavestrike calibrate --free physical`; each fitted value is set against its documented range below.",
            _ => "**This preset is a fit**, not the paper's model: the paper does not publish the choices that decide its numbers (model.md §4), so `wavestrike calibrate` fitted them to the paper's own tables. The default model is the physical preset (`pipelines/wave-effect-paper-physical.toml`), not this fit.",
        }
    }

    /// The (median, max) cell-error factors a preset of this kind aims for: issue 9's for fits
    /// (×1.15, ×2.0), issue 20's for the physical preset (×1.25, ×3.0).
    pub fn targets(self) -> (f64, f64) {
        match self {
            Freed::Physical => (PHYSICAL_MEDIAN_TARGET, PHYSICAL_MAX_TARGET),
            _ => (FIT_MEDIAN_TARGET, FIT_MAX_TARGET),
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Freed::All => "all",
            Freed::PaperBounded => "paper-bounded",
            Freed::Physical => "physical",
        }
    }
}

/// One evaluation of the model against the reference.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub model_m: Vec<Option<f64>>,
    pub errors: Vec<f64>,
    pub objective: f64,
    pub median: f64,
    pub max: f64,
}

/// A calibration problem: base pipeline, reference, freed knobs.
pub struct Problem {
    pub base: Pipeline,
    base_table: toml::Table,
    pub config: CalibrationConfig,
    pub knobs: Vec<FreeKnob>,
    pub reference: ReferenceTable,
    pub reference_name: String,
    pub reference_sha256: String,
    slots: Vec<CellSlot>,
    pub threads: Option<usize>,
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Problem {
    /// Build the problem. `config` overrides the pipeline's own `[calibration]` when given.
    pub fn new(
        base: Pipeline,
        config: Option<CalibrationConfig>,
        reference_csv: &str,
        reference_name: &str,
        freed: Freed,
        threads: Option<usize>,
    ) -> Result<Problem, CalibrationError> {
        let config = match config.or_else(|| base.calibration.clone()) {
            Some(c) => c,
            None => {
                return Err(CalibrationError::Setup {
                    file: base.source_name.clone(),
                    message:
                        "no [calibration] section (in the pipeline or given with --calibration)"
                            .into(),
                })
            }
        };
        validate_config(&config, &base.source_name)?;
        let reference = ReferenceTable::from_csv(reference_csv, reference_name)?;
        let slots = match_cells(&base, &reference, reference_name)?;
        let base_table: toml::Table =
            toml::from_str(&base.source_toml).map_err(|e| CalibrationError::Setup {
                file: base.source_name.clone(),
                message: e.to_string(),
            })?;
        let knobs: Vec<FreeKnob> = config
            .knobs
            .iter()
            .filter_map(|k| {
                let info = knob_info(&k.name).expect("validated");
                freed.frees(info.class).then(|| FreeKnob {
                    info,
                    lower: k.lower,
                    upper: k.upper,
                    log_scale: k.log_scale,
                    start: knob_value(&base, &k.name).expect("every catalogue knob has a value"),
                })
            })
            .collect();
        if knobs.is_empty() {
            return Err(CalibrationError::Setup {
                file: base.source_name.clone(),
                message: format!(
                    "no knob of class `{}` is listed in [calibration] knobs",
                    freed.label()
                ),
            });
        }
        let problem = Problem {
            base,
            base_table,
            config,
            knobs,
            reference,
            reference_name: reference_name.to_string(),
            reference_sha256: sha256_hex(reference_csv.as_bytes()),
            slots,
            threads,
        };
        // Both corners of the box must be valid pipelines (bounds vs. coupled checks such as
        // |cm_cv_offset_m| <= length_m / 2): fail now, naming the key path, not mid-search.
        for corner in [0.0, 1.0] {
            let x = vec![corner; problem.knobs.len()];
            problem.pipeline_at(&x, None)?;
        }
        Ok(problem)
    }

    /// Knob values (physical units) of a unit-cube point.
    pub fn values(&self, x: &[f64]) -> Vec<f64> {
        self.knobs
            .iter()
            .zip(x)
            .map(|(k, &u)| k.to_value(u))
            .collect()
    }

    /// The unit-cube point of the pipeline's own knob values (clamped into the bounds).
    pub fn start_point(&self) -> Vec<f64> {
        self.knobs.iter().map(|k| k.to_unit(k.start)).collect()
    }

    /// The TOML table of the pipeline at knob values `values`.
    fn table_at_values(&self, values: &[f64]) -> toml::Table {
        let mut t = self.base_table.clone();
        for (k, &v) in self.knobs.iter().zip(values) {
            set_path(&mut t, k.info.name, toml::Value::Float(v));
        }
        t
    }

    /// The pipeline at unit point x, with every quadrature case at `intervals` (None = as written).
    pub fn pipeline_at(
        &self,
        x: &[f64],
        intervals: Option<u32>,
    ) -> Result<Pipeline, CalibrationError> {
        let mut t = self.table_at_values(&self.values(x));
        // Evaluation runs write nothing: keep no trajectories in memory.
        set_path(&mut t, "outputs.mcap.enabled", toml::Value::Boolean(false));
        if let Some(k) = intervals {
            if let Some(toml::Value::Array(cases)) = t.get_mut("cases") {
                for c in cases.iter_mut().filter_map(|c| c.as_table_mut()) {
                    if c.contains_key("monte_carlo_members") {
                        c.insert(
                            "monte_carlo_members".into(),
                            toml::Value::Integer(k as i64 + 1),
                        );
                    } else {
                        c.insert("intervals".into(), toml::Value::Integer(k as i64));
                    }
                }
            }
        }
        let text = toml::to_string(&t).map_err(|e| CalibrationError::Serialize(e.to_string()))?;
        Ok(Pipeline::from_toml(&text, &self.base.source_name)?)
    }

    /// Run the pipeline at x and compare with the reference.
    pub fn evaluate(
        &self,
        x: &[f64],
        intervals: Option<u32>,
    ) -> Result<(Evaluation, RunResult), CalibrationError> {
        let p = self.pipeline_at(x, intervals)?;
        let run = pipeline::run(
            &p,
            &RunOptions {
                threads: self.threads,
                ..Default::default()
            },
        )?;
        let model_m: Vec<Option<f64>> = self
            .reference
            .cells
            .iter()
            .zip(&self.slots)
            .map(|(c, s)| {
                c.quantile
                    .of(&run.cases[s.case_index].statistics[s.depth_index])
            })
            .collect();
        let reference: Vec<f64> = self.reference.cells.iter().map(|c| c.value_m).collect();
        let errors = cell_errors(&model_m, &reference);
        let (median, mean, max) = summarise(&errors);
        Ok((
            Evaluation {
                model_m,
                errors,
                objective: mean + self.config.max_weight * max,
                median,
                max,
            },
            run,
        ))
    }

    fn objective_at(&self, x: &[f64], intervals: Option<u32>) -> f64 {
        match self.evaluate(x, intervals) {
            Ok((e, _)) => e.objective,
            // Every corner was validated, so this is a run that cannot start: worst possible.
            Err(_) => f64::INFINITY,
        }
    }
}

/// What a calibration produced.
pub struct Outcome {
    pub freed: Freed,
    /// Unit point and knob values of the result.
    pub x: Vec<f64>,
    pub values: Vec<f64>,
    /// The pipeline's own knob values at the full ensemble (D0 for the paper).
    pub start: Evaluation,
    pub coarse_objective: f64,
    pub polish_objective: f64,
    /// The result at the full ensemble: these numbers are reported.
    pub confirm: Evaluation,
    pub confirm_run: RunResult,
    pub evaluations: u64,
}

/// Run the search: DE on the coarse ensemble, Nelder-Mead polish, confirmation at full size.
pub fn calibrate(
    problem: &Problem,
    freed: Freed,
    progress: bool,
) -> Result<Outcome, CalibrationError> {
    let cfg = &problem.config;
    let dim = problem.knobs.len();
    let say = |m: String| {
        if progress {
            eprintln!("calibrate: {m}");
        }
    };
    let clock = std::time::Instant::now();
    let (start, _) = problem.evaluate(&problem.start_point(), None)?;
    say(format!(
        "start (pipeline's own knobs, full ensemble): J = {:.4}, median ×{:.3}, max ×{:.3}",
        start.objective,
        start.median.exp(),
        start.max.exp()
    ));
    let population = if cfg.population == 0 {
        (4 * dim).max(12)
    } else {
        cfg.population as usize
    };
    let de = DeSettings {
        population,
        generations: cfg.generations as usize,
        differential_weight: cfg.differential_weight,
        crossover_rate: cfg.crossover_rate,
        seed: cfg.seed,
    };
    let coarse = Some(cfg.coarse_intervals);
    let x0 = problem.start_point();
    let global = differential_evolution(
        dim,
        Some(&x0),
        &de,
        |x| problem.objective_at(x, coarse),
        |g, best| {
            say(format!(
                "DE generation {g}/{} (I = {}, population {population}): best J = {:.4} after {} evaluations [{:.0} s]",
                de.generations,
                cfg.coarse_intervals,
                best.f,
                best.evaluations,
                clock.elapsed().as_secs_f64()
            ))
        },
    );
    let mut evaluations = global.evaluations + 1;
    let polish_grid = Some(cfg.polish_intervals);
    let polished = if cfg.polish_evaluations > 0 {
        say(format!(
            "Nelder-Mead polish at I = {} ({} evaluations at most)",
            cfg.polish_intervals, cfg.polish_evaluations
        ));
        let from_de = problem.objective_at(&global.x, polish_grid);
        let nm = nelder_mead(&global.x, 0.05, cfg.polish_evaluations as usize, |x| {
            problem.objective_at(x, polish_grid)
        });
        evaluations += nm.evaluations + 1;
        if nm.f <= from_de {
            nm
        } else {
            Optimum {
                x: global.x.clone(),
                f: from_de,
                evaluations: 0,
            }
        }
    } else {
        global.clone()
    };
    say(format!(
        "polish: J = {:.4} [{:.0} s]",
        polished.f,
        clock.elapsed().as_secs_f64()
    ));
    let (confirm, confirm_run) = problem.evaluate(&polished.x, None)?;
    evaluations += 1;
    say(format!(
        "confirmation at the full ensemble: J = {:.4}, median ×{:.3}, max ×{:.3} [{:.0} s, {evaluations} evaluations]",
        confirm.objective,
        confirm.median.exp(),
        confirm.max.exp(),
        clock.elapsed().as_secs_f64()
    ));
    Ok(Outcome {
        freed,
        values: problem.values(&polished.x),
        x: polished.x,
        start,
        coarse_objective: global.f,
        polish_objective: polished.f,
        confirm,
        confirm_run,
        evaluations,
    })
}

// ---------------------------------------------------------------------------------------------
// Outputs.

fn knob_names(problem: &Problem, class: KnobClass) -> Vec<String> {
    problem
        .knobs
        .iter()
        .filter(|k| k.info.class == class)
        .map(|k| k.info.name.to_string())
        .collect()
}

/// The calibrated pipeline's TOML text: the base pipeline with the fitted knobs written in,
/// renamed, and `[calibration.result]` metadata; a comment header says it is a fit.
pub fn calibrated_pipeline_toml(
    problem: &Problem,
    outcome: &Outcome,
    name: &str,
) -> Result<String, CalibrationError> {
    let mut t = problem.table_at_values(&outcome.values);
    t.insert("name".into(), toml::Value::String(name.to_string()));
    t.insert(
        "description".into(),
        toml::Value::String(format!(
            "{}: {} with {} knobs calibrated to {} (median ×{:.3}, max ×{:.3} over {} cells)",
            match outcome.freed {
                Freed::Physical => "PHYSICAL PRESET, eqs 8-12 as printed plus centre of pressure, pitch damping and the slam impulse",
                _ => "FIT, not the paper's model",
            },
            problem.base.name(),
            outcome.freed.label(),
            problem.reference_name,
            outcome.confirm.median.exp(),
            outcome.confirm.max.exp(),
            problem.reference.cells.len()
        )),
    );
    let mut cal = problem.config.clone();
    cal.result = Some(CalibrationResultMeta {
        freed: outcome.freed.label().to_string(),
        objective: outcome.confirm.objective,
        median_abs_log_error: outcome.confirm.median,
        max_abs_log_error: outcome.confirm.max,
        median_factor: outcome.confirm.median.exp(),
        max_factor: outcome.confirm.max.exp(),
        cells: problem.reference.cells.len() as u32,
        reference: problem.reference_name.clone(),
        reference_sha256: problem.reference_sha256.clone(),
        base_pipeline: problem.base.source_name.clone(),
        base_pipeline_sha256: problem.base.hash(),
        fit_knobs: knob_names(problem, KnobClass::Fit),
        paper_bounded_knobs: knob_names(problem, KnobClass::PaperBounded),
        outside_paper_knobs: knob_names(problem, KnobClass::OutsidePaper),
        physical_knobs: knob_names(problem, KnobClass::Physical),
        evaluations: outcome.evaluations,
    });
    t.insert(
        "calibration".into(),
        toml::Value::try_from(&cal).map_err(|e| CalibrationError::Serialize(e.to_string()))?,
    );
    let body = toml::to_string(&t).map_err(|e| CalibrationError::Serialize(e.to_string()))?;
    let mut head = String::new();
    let _ = writeln!(
        head,
        "# {name}: {}",
        outcome.freed.headline(problem.base.name())
    );
    let _ = writeln!(
        head,
        "# Reference: {} (sha256 {}), {} cells ({} flagged inconsistent skipped).",
        problem.reference_name,
        problem.reference_sha256,
        problem.reference.cells.len(),
        problem.reference.skipped_inconsistent
    );
    let _ = writeln!(
        head,
        "# Objective J = mean + {} max of |ln(model/reference)| = {:.4}; median cell error x{:.3}, max x{:.3} (full ensemble).",
        problem.config.max_weight,
        outcome.confirm.objective,
        outcome.confirm.median.exp(),
        outcome.confirm.max.exp()
    );
    let _ = writeln!(
        head,
        "# Freed knobs ({}), fitted value [bounds] (class):",
        outcome.freed.label()
    );
    for (k, v) in problem.knobs.iter().zip(&outcome.values) {
        let _ = writeln!(
            head,
            "#   {} = {v:.6} [{}, {}] ({}; start {})",
            k.info.name,
            k.lower,
            k.upper,
            k.info.class.label(),
            k.start
        );
    }
    let _ = writeln!(
        head,
        "# Knobs of class `fit` are free fit parameters the paper does not constrain."
    );
    let _ = writeln!(head);
    let text = head + &body;
    // The file must load as a pipeline.
    Pipeline::from_toml(&text, name)?;
    Ok(text)
}

/// One qualitative finding of model.md §5.3.
#[derive(Debug, Clone)]
pub struct Finding {
    pub id: u32,
    pub statement: &'static str,
    /// None = cannot be evaluated (the cases are missing).
    pub held: Option<bool>,
    pub detail: String,
}

/// The paper's cases by their parameters (V, n, σ).
const PAPER_CASES: [(f64, f64, f64); 4] = [
    (300.0, 2.0, 0.2),
    (300.0, 100.0, 0.2),
    (300.0, 2.0, 1.0),
    (200.0, 2.0, 0.2),
];

/// Compute findings 1-7 of model.md §5.3 from a full run's statistics and members.
pub fn findings(run: &RunResult, depths: &[f64]) -> Vec<Finding> {
    let case = |k: usize| {
        let (v, n, s) = PAPER_CASES[k];
        run.cases.iter().find(|c| {
            close(c.case.impact_speed_mps, v)
                && close(c.case.peakedness_n, n)
                && close(c.case.slope_sigma, s)
        })
    };
    let depth = |h: f64| depths.iter().position(|&d| (d - h).abs() < 1e-6);
    let fmt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3}"));
    let mut out = Vec::new();
    // 1. Medians increase with depth in every case.
    {
        let mut ok = true;
        let mut detail = String::new();
        for c in &run.cases {
            let m: Vec<Option<f64>> = c.statistics.iter().map(|s| s.q50_m).collect();
            let mono = m
                .windows(2)
                .all(|w| matches!((w[0], w[1]), (Some(a), Some(b)) if b > a));
            ok &= mono;
            let _ = write!(
                detail,
                "{}: {} {}; ",
                c.case.name,
                m.iter().map(|v| fmt(*v)).collect::<Vec<_>>().join(" → "),
                if mono { "✓" } else { "✗" }
            );
        }
        out.push(Finding {
            id: 1,
            statement: "median drift increases monotonically with depth in every case",
            held: Some(ok),
            detail,
        });
    }
    let skew = |k: usize, h: f64| -> Option<f64> {
        case(k)
            .zip(depth(h))
            .and_then(|(c, d)| c.statistics.get(d))
            .and_then(|s| s.skewness)
    };
    let deep: Vec<f64> = depths
        .iter()
        .copied()
        .filter(|&d| d >= 91.4 - 1e-6)
        .collect();
    // 2. Case 1 skewness pattern.
    {
        let s12 = skew(0, 12.2);
        let s50 = skew(0, 50.0);
        let sd: Vec<Option<f64>> = deep.iter().map(|&h| skew(0, h)).collect();
        let held = match (s12, s50, sd.iter().all(|v| v.is_some()) && !sd.is_empty()) {
            (Some(a), Some(b), true) => {
                let sd: Vec<f64> = sd.iter().map(|v| v.expect("checked")).collect();
                Some(
                    a > 0.0
                        && b < a
                        && sd.iter().all(|&v| v < 0.0)
                        && sd.windows(2).all(|w| w[1] <= w[0]),
                )
            }
            _ => None,
        };
        out.push(Finding {
            id: 2,
            statement: "Case 1: r-PDF positively skewed at 12.2 m, less at 50 m, negative from 91.4 m and more negative deeper",
            held,
            detail: format!("skewness 12.2 m {}, 50 m {}, ≥91.4 m {}", fmt(s12), fmt(s50), sd.iter().map(|v| fmt(*v)).collect::<Vec<_>>().join(", ")),
        });
    }
    // 3. Larger n (Case 2) or σ (Case 3) reduce the shallow skewness and enhance the negative one.
    {
        let mut held = Some(true);
        let mut detail = String::new();
        for (k, label) in [(1usize, "Case 2 (n = 100)"), (2, "Case 3 (σ = 1)")] {
            let mut hs = vec![12.2];
            hs.extend(deep.iter().copied());
            for h in hs {
                match (skew(0, h), skew(k, h)) {
                    (Some(a), Some(b)) => {
                        if b >= a {
                            held = held.map(|_| false);
                        }
                        let _ = write!(detail, "{label} {h} m: {b:.3} vs Case 1 {a:.3}; ");
                    }
                    _ => held = None,
                }
            }
        }
        out.push(Finding { id: 3, statement: "larger n or σ reduce the positive skewness at 12.2 m and enhance the negative skewness at ≥ 91.4 m (skewness below Case 1's)", held, detail });
    }
    // 4. Case 2 medians ≈ Case 1 (within ×1.25), Case 3 medians > Case 1.
    {
        let med =
            |k: usize| case(k).map(|c| c.statistics.iter().map(|s| s.q50_m).collect::<Vec<_>>());
        let held = match (med(0), med(1), med(2)) {
            (Some(a), Some(b), Some(c)) => {
                let near = a.iter().zip(&b).all(|(x, y)| matches!((x, y), (Some(x), Some(y)) if (y / x).ln().abs() <= 1.25f64.ln()));
                let above = a
                    .iter()
                    .zip(&c)
                    .all(|(x, y)| matches!((x, y), (Some(x), Some(y)) if y > x));
                Some(near && above)
            }
            _ => None,
        };
        let row = |k: usize| {
            med(k).map_or("—".into(), |m| {
                m.iter().map(|v| fmt(*v)).collect::<Vec<_>>().join(", ")
            })
        };
        out.push(Finding { id: 4, statement: "Case 2 medians ≈ Case 1 (within ×1.25 at every depth); Case 3 medians > Case 1 at every depth", held, detail: format!("Case 1: {}; Case 2: {}; Case 3: {}", row(0), row(1), row(2)) });
    }
    // 5. q95 < 2.1 m at 12.2 m for all cases, > 2.1 m from 50 m.
    {
        let mut held = Some(true);
        let mut detail = String::new();
        for c in &run.cases {
            for (d, s) in depths.iter().zip(&c.statistics) {
                let ok = match s.q95_m {
                    Some(q) if *d < 50.0 - 1e-6 => q < 2.1,
                    Some(q) => q > 2.1,
                    None => false,
                };
                if !ok {
                    held = Some(false);
                    let _ = write!(detail, "{} {d} m: q0.95 = {}; ", c.case.name, fmt(s.q95_m));
                }
            }
        }
        if detail.is_empty() {
            detail = "every case".into();
        }
        out.push(Finding {
            id: 5,
            statement: "q0.95 < 2.1 m at 12.2 m in every case, > 2.1 m from 50 m",
            held,
            detail,
        });
    }
    // 6. Weak slope dependence at depth: q0.95/q0.05 < 2.5 at ≥ 150 m (paper: at most 2.14) while
    //    the slope itself varies ×7-×19 between those levels.
    {
        let mut held = Some(true);
        let mut detail = String::new();
        for c in &run.cases {
            for (d, s) in depths.iter().zip(&c.statistics) {
                if *d < 150.0 - 1e-6 {
                    continue;
                }
                match (s.q05_m, s.q95_m) {
                    (Some(a), Some(b)) if a > 0.0 => {
                        let r = b / a;
                        if r >= 2.5 {
                            held = Some(false);
                        }
                        let _ = write!(detail, "{} {d} m ×{r:.2}; ", c.case.name);
                    }
                    _ => held = Some(false),
                }
            }
        }
        out.push(Finding { id: 6, statement: "drift at depth depends only weakly on slope: q0.95/q0.05 < 2.5 at every depth ≥ 150 m (paper ≤ 2.14)", held, detail });
    }
    // 7. r(μ = 0) = 0 exactly; non-monotone r(μ) is allowed (reported).
    {
        let mut held = None;
        let mut detail = String::new();
        for c in &run.cases {
            if let Some(m0) = c.members.iter().find(|m| m.member.slope_scaled == 0.0) {
                let zero = (0..depths.len()).all(|d| m0.drift_m(d).is_some_and(|r| r.abs() < 1e-9));
                held = Some(held.unwrap_or(true) && zero);
                let nonmono = (0..depths.len())
                    .filter(|&d| {
                        let r: Vec<f64> = c.members.iter().filter_map(|m| m.drift_m(d)).collect();
                        r.windows(2).any(|w| w[1] < w[0]) && r.windows(2).any(|w| w[1] > w[0])
                    })
                    .count();
                let _ = write!(
                    detail,
                    "{}: r(0) {}; r(s) non-monotone at {nonmono} of {} depths; ",
                    c.case.name,
                    if zero { "= 0" } else { "≠ 0" },
                    depths.len()
                );
            }
        }
        out.push(Finding {
            id: 7,
            statement: "r(μ = 0) = 0 exactly (non-monotone r(μ) allowed)",
            held,
            detail,
        });
    }
    out
}

/// A pair of reference cells that no drift rising with slope can match exactly.
#[derive(Debug, Clone)]
pub struct DataConflict {
    pub low_slope: (String, f64, Quantile, f64, f64),
    pub high_slope: (String, f64, Quantile, f64, f64),
    /// sqrt(ref_low / ref_high): at least one of the two cells is off by this factor.
    pub factor: f64,
}

/// The slope tan μ at quantile level p of a case's (truncated, renormalised) slope distribution.
pub fn slope_at_level(n: f64, sigma: f64, s_max: f64, p: f64) -> f64 {
    let pdf = SlopePdf::new(n).expect("n > 1");
    sigma * pdf.quantile(p * pdf.cdf(s_max))
}

/// Conflicts in a reference table. The entry depends only on (V, tan μ), so cells of equal V and
/// depth sample one drift-versus-slope function r(tan μ); with q_p ≈ r(slope_p) (r rising), a
/// cell at a smaller slope with a larger drift than another cannot both be matched: the best split
/// leaves both off by sqrt(ratio).
pub fn data_conflicts(table: &ReferenceTable, s_max: f64) -> Vec<DataConflict> {
    let mut out = Vec::new();
    let slope = |c: &ReferenceCell| {
        slope_at_level(c.peakedness_n, c.slope_sigma, s_max, c.quantile.level())
    };
    for a in &table.cells {
        for b in &table.cells {
            if !(close(a.impact_speed_mps, b.impact_speed_mps)
                && (a.depth_m - b.depth_m).abs() < 1e-6)
            {
                continue;
            }
            let (sa, sb) = (slope(a), slope(b));
            if sa < sb && a.value_m > b.value_m {
                out.push(DataConflict {
                    low_slope: (a.case.clone(), a.depth_m, a.quantile, sa, a.value_m),
                    high_slope: (b.case.clone(), b.depth_m, b.quantile, sb, b.value_m),
                    factor: (a.value_m / b.value_m).sqrt(),
                });
            }
        }
    }
    out.sort_by(|x, y| y.factor.total_cmp(&x.factor));
    out
}

/// The calibration report (markdown).
pub fn report_markdown(problem: &Problem, outcome: &Outcome, calibrated_name: &str) -> String {
    let mut r = String::new();
    let c = &outcome.confirm;
    let w = problem.config.max_weight;
    let _ = writeln!(
        r,
        "# Calibration report: `{calibrated_name}` ({} knobs free)\n",
        outcome.freed.label()
    );
    let _ = writeln!(r, "{}\n", outcome.freed.report_intro());
    let _ = writeln!(
        r,
        "- Base pipeline: `{}` (sha256 `{}`)",
        problem.base.source_name,
        problem.base.hash()
    );
    let _ = writeln!(
        r,
        "- Reference: `{}` (sha256 `{}`): {} cells used, {} cells flagged inconsistent skipped",
        problem.reference_name,
        problem.reference_sha256,
        problem.reference.cells.len(),
        problem.reference.skipped_inconsistent
    );
    let _ = writeln!(r, "- Objective: e = |ln(model/reference)| per cell; J = mean(e) + {w} · max(e) minimised; an unreached depth counts as e = ln 100");
    let cfg = &problem.config;
    let _ = writeln!(r, "- Search: differential evolution (seed {}, population {}, {} generations) at I = {}, Nelder-Mead polish ({} evaluations at most) at I = {}, confirmation at the pipeline's ensemble; {} model runs in all\n", cfg.seed, if cfg.population == 0 { (4 * problem.knobs.len()).max(12) } else { cfg.population as usize }, cfg.generations, cfg.coarse_intervals, cfg.polish_evaluations, cfg.polish_intervals, outcome.evaluations);
    let _ = writeln!(r, "## Result\n");
    let _ = writeln!(
        r,
        "| | J | median cell error | max cell error |\n|---|---|---|---|"
    );
    let _ = writeln!(
        r,
        "| start (pipeline's own knobs) | {:.4} | ×{:.3} | ×{:.3} |",
        outcome.start.objective,
        outcome.start.median.exp(),
        outcome.start.max.exp()
    );
    let _ = writeln!(
        r,
        "| calibrated, coarse search (I = {}) | {:.4} | | |",
        cfg.coarse_intervals, outcome.coarse_objective
    );
    let _ = writeln!(
        r,
        "| calibrated, polish (I = {}) | {:.4} | | |",
        cfg.polish_intervals, outcome.polish_objective
    );
    let _ = writeln!(
        r,
        "| **calibrated, full ensemble** | **{:.4}** | **×{:.3}** | **×{:.3}** |\n",
        c.objective,
        c.median.exp(),
        c.max.exp()
    );
    let (median_target, max_target) = outcome.freed.targets();
    let median_ok = c.median <= median_target.ln();
    let max_ok = c.max <= max_target.ln();
    let _ = writeln!(
        r,
        "Targets: median ≤ ×{median_target} — {}; every cell within ×{max_target} — {}.\n",
        if median_ok {
            "**reached**"
        } else {
            "**not reached**"
        },
        if max_ok {
            "**reached**"
        } else {
            "**not reached**"
        }
    );
    let _ = writeln!(
        r,
        "## Knobs\n\n| knob | class | meaning | documented range | bounds | start | fitted |\n|---|---|---|---|---|---|---|"
    );
    for (k, v) in problem.knobs.iter().zip(&outcome.values) {
        let documented = k
            .info
            .documented
            .map_or("—".to_string(), |(lo, hi)| format!("[{lo}, {hi}]"));
        let _ = writeln!(
            r,
            "| `{}` | {} | {} | {documented} | [{}, {}] | {} | {v:.5} |",
            k.info.name,
            k.info.class.label(),
            k.info.note,
            k.lower,
            k.upper,
            k.start
        );
    }
    let _ = writeln!(r, "\nKnobs not listed keep the base pipeline's values.\n");
    let _ = writeln!(r, "## Every cell (full ensemble)\n\n| case | V (m/s) | n | σ | depth (m) | quantile | reference (m) | model (m) | model/ref | start model (m) |\n|---|---|---|---|---|---|---|---|---|---|");
    for (i, cell) in problem.reference.cells.iter().enumerate() {
        let m = c.model_m[i];
        let _ = writeln!(
            r,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            cell.case,
            cell.impact_speed_mps,
            cell.peakedness_n,
            cell.slope_sigma,
            cell.depth_m,
            quantile_label(cell.quantile),
            cell.value_m,
            m.map_or("unreached".into(), |v| format!("{v:.3}")),
            m.map_or("—".into(), |v| format!("{:.3}", v / cell.value_m)),
            outcome.start.model_m[i].map_or("unreached".into(), |v| format!("{v:.3}")),
        );
    }
    let _ = writeln!(
        r,
        "\nMedian |ln ratio| = {:.4} (×{:.3}); max = {:.4} (×{:.3}).\n",
        c.median,
        c.median.exp(),
        c.max,
        c.max.exp()
    );
    let s_max = problem.base.cases.iter().find_map(|k| match k.sampling {
        Sampling::Quadrature { s_max, .. } => Some(s_max),
        _ => None,
    });
    let _ = writeln!(r, "## The bound the data sets\n");
    let _ = writeln!(r, "The entry depends only on the impact speed V and the surface slope tan μ (no knob depends on n or σ), so all cells of one V and one depth sample a single function r(tan μ). Cases 1 and 2 share V and σ, and Case 3 shares V. If r rises with slope and a quantile q_p sits near r at the slope quantile tan μ_p (the slope distribution truncated at s_max and renormalised), then a cell at a smaller slope with a larger drift than another cannot both be matched: the best a model can do leaves both off by sqrt(ratio).\n");
    if let Some(s_max) = s_max {
        let conflicts = data_conflicts(&problem.reference, s_max);
        if conflicts.is_empty() {
            let _ = writeln!(r, "No such pair in this reference.\n");
        } else {
            let _ = writeln!(r, "| depth (m) | low-slope cell | tan μ | ref (m) | high-slope cell | tan μ | ref (m) | bound |\n|---|---|---|---|---|---|---|---|");
            for k in conflicts.iter().take(8) {
                let _ = writeln!(
                    r,
                    "| {} | case {} {} | {:.3} | {} | case {} {} | {:.3} | {} | ×{:.2} |",
                    k.low_slope.1,
                    k.low_slope.0,
                    k.low_slope.2.label(),
                    k.low_slope.3,
                    k.low_slope.4,
                    k.high_slope.0,
                    k.high_slope.2.label(),
                    k.high_slope.3,
                    k.high_slope.4,
                    k.factor
                );
            }
            let _ = writeln!(r, "\nSo no model whose drift rises with slope gets every cell within better than ×{:.2}: for the paper, Case 1 q0.05 at 12.2 m is 0.13 m at slope 0.045 while Case 2 q0.05 is 0.05 m at the larger slope 0.064. A model can only beat this bound with a drift that falls with slope there, which the same table contradicts elsewhere (the medians rise with slope).\n", conflicts[0].factor);
        }
    }
    let _ = writeln!(r, "## The paper's qualitative findings (model.md §5.3), from the calibrated run\n\n| # | finding | held | detail |\n|---|---|---|---|");
    for f in findings(&outcome.confirm_run, problem.base.depths_m()) {
        let held = match f.held {
            Some(true) => "yes",
            Some(false) => "**no**",
            None => "n/a",
        };
        let _ = writeln!(
            r,
            "| {} | {} | {held} | {} |",
            f.id,
            f.statement,
            f.detail.trim_end_matches("; ")
        );
    }
    let _ = writeln!(r, "\nSensitivity (model.md §5.2): at ≥ 91.4 m a member near a switch between two tumbling branches can change branch with a knob's fourth significant digit, so quantiles there can move by a few per cent between the coarse, polish and full ensembles; the numbers above are those of the full ensemble.");
    r
}

/// Unit-cube values of `outcome` as a map, for tests and messages.
pub fn values_by_name(problem: &Problem, outcome: &Outcome) -> BTreeMap<String, f64> {
    problem
        .knobs
        .iter()
        .zip(&outcome.values)
        .map(|(k, &v)| (k.info.name.to_string(), v))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objective_of_identical_tables_is_zero() {
        let r = [0.1, 2.0, 30.0];
        let m: Vec<Option<f64>> = r.iter().map(|&v| Some(v)).collect();
        let e = cell_errors(&m, &r);
        assert_eq!(summarise(&e), (0.0, 0.0, 0.0));
        assert_eq!(objective(&e, 0.5), 0.0);
    }

    #[test]
    fn one_cell_off_by_two_gives_ln2_max() {
        let r = [0.1, 2.0, 30.0, 4.0, 5.0];
        let mut m: Vec<Option<f64>> = r.iter().map(|&v| Some(v)).collect();
        m[2] = Some(60.0);
        let e = cell_errors(&m, &r);
        let (median, mean, max) = summarise(&e);
        assert!((max - 2f64.ln()).abs() < 1e-15);
        assert_eq!(median, 0.0);
        assert!((mean - 2f64.ln() / 5.0).abs() < 1e-15);
        // ×½ is the same error as ×2.
        m[2] = Some(15.0);
        assert!((summarise(&cell_errors(&m, &r)).2 - 2f64.ln()).abs() < 1e-15);
        m[2] = None;
        assert_eq!(summarise(&cell_errors(&m, &r)).2, UNREACHED_ERROR);
    }

    fn shifted_quadratic(x: &[f64]) -> f64 {
        let c = [0.3, 0.7, 0.55, 0.2];
        x.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum()
    }

    #[test]
    fn de_finds_the_minimum_of_a_shifted_quadratic_deterministically() {
        let s = DeSettings {
            population: 20,
            generations: 120,
            differential_weight: 0.7,
            crossover_rate: 0.9,
            seed: 42,
        };
        let a = differential_evolution(4, None, &s, shifted_quadratic, |_, _| {});
        let b = differential_evolution(4, None, &s, shifted_quadratic, |_, _| {});
        assert_eq!(a, b, "same seed, same result");
        assert!(a.f < 1e-8, "{a:?}");
        for (x, c) in a.x.iter().zip([0.3, 0.7, 0.55, 0.2]) {
            assert!((x - c).abs() < 1e-4, "{a:?}");
        }
        assert_eq!(a.evaluations, 20 * 121);
        let other = differential_evolution(
            4,
            None,
            &DeSettings { seed: 43, ..s },
            shifted_quadratic,
            |_, _| {},
        );
        assert_ne!(a.x, other.x, "the seed matters");
    }

    #[test]
    fn de_respects_the_bounds_when_the_minimum_is_outside() {
        // Minimum of (x − 1.5)² on [0, 1] is the bound x = 1.
        let s = DeSettings {
            population: 8,
            generations: 60,
            differential_weight: 0.7,
            crossover_rate: 0.9,
            seed: 1,
        };
        let a = differential_evolution(1, Some(&[0.0]), &s, |x| (x[0] - 1.5).powi(2), |_, _| {});
        assert!(a.x[0] <= 1.0 && a.x[0] > 0.999, "{a:?}");
    }

    #[test]
    fn nelder_mead_finds_the_rosenbrock_minimum() {
        // Rosenbrock with its minimum (1, 1) mapped to the unit point (0.5, 0.5): x = 4u − 1.
        let f = |u: &[f64]| {
            let (x, y) = (4.0 * u[0] - 1.0, 4.0 * u[1] - 1.0);
            (1.0 - x).powi(2) + 100.0 * (y - x * x).powi(2)
        };
        let a = nelder_mead(&[0.2, 0.6], 0.05, 2000, f);
        assert!(a.f < 1e-10, "{a:?}");
        assert!(
            (a.x[0] - 0.5).abs() < 1e-5 && (a.x[1] - 0.5).abs() < 1e-5,
            "{a:?}"
        );
        assert_eq!(a, nelder_mead(&[0.2, 0.6], 0.05, 2000, f));
    }

    #[test]
    fn reference_table_parses_and_skips_inconsistent_rows() {
        let t =
            ReferenceTable::from_csv(include_str!("../data/paper-tables.csv"), "paper").unwrap();
        assert_eq!(t.cells.len(), 63);
        assert_eq!(t.skipped_inconsistent, 9);
        let bad = format!(
            "{}\n1,300,2,0.2,12.2,0.13,x,0.32,false\n",
            crate::report::paper::TABLE_HEADER
        );
        let e = ReferenceTable::from_csv(&bad, "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.csv: line 2") && e.contains("`x`"), "{e}");
    }

    #[test]
    fn the_paper_table_has_the_161_bound() {
        let t =
            ReferenceTable::from_csv(include_str!("../data/paper-tables.csv"), "paper").unwrap();
        let c = data_conflicts(&t, 5.0);
        let top = &c[0];
        assert!(
            (top.factor - (0.13f64 / 0.05).sqrt()).abs() < 1e-12,
            "{top:?}"
        );
        assert!(
            (top.low_slope.3 - 0.045).abs() < 5e-4 && (top.high_slope.3 - 0.064).abs() < 5e-4,
            "{top:?}"
        );
        assert_eq!(top.low_slope.1, 12.2);
    }

    fn cfg(knobs: &str) -> Result<CalibrationConfig, ConfigError> {
        let c: CalibrationConfig = toml::from_str(knobs).unwrap();
        validate_config(&c, "p.toml").map(|_| c)
    }

    #[test]
    fn config_errors_name_the_key_path() {
        let e = cfg("[[knobs]]\nname = \"model.k_cm\"\nlower = 0.5\nupper = 0.1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("calibration.knobs[0].upper"), "{e}");
        let e = cfg("[[knobs]]\nname = \"model.k_cm\"\nlower = 0.1\nupper = 1\n[[knobs]]\nname = \"model.k_xx\"\nlower = 0\nupper = 1\n").unwrap_err().to_string();
        assert!(
            e.contains("calibration.knobs[1].name") && e.contains("model.k_xx"),
            "{e}"
        );
        let e = cfg("[[knobs]]\nname = \"body.mass_kg\"\nlower = 800\nupper = 950\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("calibration.knobs[0].lower") && e.contains("documented range"),
            "{e}"
        );
        let e = cfg("coarse_intervals = 1\n").unwrap_err().to_string();
        assert!(e.contains("calibration.coarse_intervals"), "{e}");
        let e = cfg("crossover_rate = 1.5\n").unwrap_err().to_string();
        assert!(e.contains("calibration.crossover_rate"), "{e}");
        assert!(cfg("[[knobs]]\nname = \"model.k_cm\"\nlower = 0.1\nupper = 1\n").is_ok());
    }
}
