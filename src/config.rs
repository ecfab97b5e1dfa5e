//! Pipeline configuration: the TOML schema, D0 defaults, and validation with key paths.
//!
//! A pipeline file is parsed with unknown keys rejected, then every number is checked against its
//! documented range before any work starts (`docs/config.md` lists the checks). Errors name the
//! file, the key path (`cases[2].slope_sigma`), the value and the allowed range.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::body::BodySpec;
use crate::integrate::{IntegratorSettings, StopSettings};
use crate::model::ModelSwitches;
use crate::sea_state::{WindSeaState, WindSlopeRelation};
use crate::stats::StatsOptions;
use crate::sweep::{self, SweepConfig};

/// The pipeline embedded in the binary: the paper's four cases.
pub const DEFAULT_PIPELINE_TOML: &str =
    include_str!("../pipelines/wave-effect-paper-physical.toml");
/// Where the embedded pipeline says it comes from.
pub const DEFAULT_PIPELINE_NAME: &str = "pipelines/wave-effect-paper-physical.toml (embedded)";

/// Largest number of slope intervals or Monte Carlo members per case.
pub const MAX_MEMBERS_PER_CASE: u32 = 10_000_000;
/// Largest number of requested depths.
pub const MAX_DEPTHS: usize = 10_000;
/// Longest pipeline or case name (bytes). A name becomes a directory and the stem of file names
/// (`mcap/<case>.shard-KKKKK-of-NNNNN.mcap`, and its temporary `.<file>.<pid>.tmp`), which must
/// stay below the 255-byte file-name limit of common file systems with room to spare.
pub const MAX_NAME_LEN: usize = 128;
/// Device names Windows reserves in every directory, whatever the letter case or extension
/// (`con.txt` is the console too); refused so that outputs copy to any file system.
pub const RESERVED_NAMES: &[&str] = &[
    "CON", "PRN", "AUX", "NUL", "COM0", "COM1", "COM2", "COM3", "COM4", "COM5", "COM6", "COM7",
    "COM8", "COM9", "LPT0", "LPT1", "LPT2", "LPT3", "LPT4", "LPT5", "LPT6", "LPT7", "LPT8", "LPT9",
];
/// What a valid pipeline or case name is, as error messages state it.
pub fn name_rule() -> String {
    format!("a single path component: 1 to {MAX_NAME_LEN} ASCII letters, digits, '-', '_' or '.', not starting or ending with '.' (so not '.' or '..'), and not a reserved device name (CON, PRN, AUX, NUL, COM0-9, LPT0-9, in any letter case, with or without an extension)")
}

fn d_s_max() -> f64 {
    5.0
}
fn d_intervals() -> u32 {
    100
}
fn d_true() -> bool {
    true
}
fn d_decimation() -> u32 {
    1
}
fn d_chunk() -> u64 {
    4 * 1024 * 1024
}

/// `[body]`: a preset from `data/bodies/` with optional overrides of any field; or, written as
/// `body = "mk82"`, a preset by name alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct BodyConfig {
    /// Preset name (default `mk84`).
    #[serde(default)]
    pub preset: Option<String>,
    /// Written as `body = "NAME"` (errors then name the key `body`, not `body.preset`).
    #[serde(skip)]
    pub by_name: bool,
    pub mass_kg: Option<f64>,
    pub length_m: Option<f64>,
    pub diameter_m: Option<f64>,
    pub volume_m3: Option<f64>,
    pub cm_cv_offset_m: Option<f64>,
    pub axial_inertia_kgm2: Option<f64>,
    pub transverse_inertia_kgm2: Option<f64>,
}

/// `[ensemble]`: slope sampling defaults shared by the cases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleConfig {
    /// Upper end of the scaled-slope grid, s_max (paper: 5).
    #[serde(default = "d_s_max")]
    pub s_max: f64,
    /// Number of slope intervals I (paper: 100) ⇒ I + 1 members.
    #[serde(default = "d_intervals")]
    pub intervals: u32,
    /// Fixed azimuth of the slope's steepest ascent (deg).
    #[serde(default)]
    pub azimuth_deg: f64,
    /// Monte Carlo only: draw each member's azimuth uniformly on [0, 360) deg.
    #[serde(default)]
    pub random_azimuth: bool,
    /// How a case's `wind_speed_mps` becomes σ (see [`crate::sea_state`]).
    #[serde(default)]
    pub wind_slope_relation: WindSlopeRelation,
}

impl Default for EnsembleConfig {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

/// One `[[cases]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseConfig {
    pub name: String,
    /// V (m/s).
    pub impact_speed_mps: f64,
    /// n of the slope PDF (eq 4).
    pub peakedness_n: f64,
    /// σ, the slope scale (tan μ = σ s); give exactly one of it and `wind_speed_mps`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slope_sigma: Option<f64>,
    /// Wind speed at 12.5 m (m/s), from which σ follows by Cox & Munk's law.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind_speed_mps: Option<f64>,
    /// Override of `ensemble.intervals`.
    #[serde(default)]
    pub intervals: Option<u32>,
    /// Override of `ensemble.s_max`.
    #[serde(default)]
    pub s_max: Option<f64>,
    /// When set, the case is a seeded Monte Carlo ensemble of this many members.
    #[serde(default)]
    pub monte_carlo_members: Option<u32>,
    /// Override of the pipeline seed for this case.
    #[serde(default)]
    pub seed: Option<u64>,
}

/// Which members go to MCAP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(untagged)]
pub enum MemberSelection {
    /// Every member (`"all"`).
    #[default]
    All,
    /// Only these member indices.
    List(Vec<u32>),
}

impl MemberSelection {
    pub fn includes(&self, member: u32) -> bool {
        match self {
            MemberSelection::All => true,
            MemberSelection::List(v) => v.contains(&member),
        }
    }
}

/// MCAP chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum McapCompression {
    #[default]
    Zstd,
    Lz4,
    None,
}

/// `[outputs.mcap]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McapOutput {
    #[serde(default = "d_true")]
    pub enabled: bool,
    /// `"all"` or a list of member indices.
    #[serde(default, deserialize_with = "de_member_selection")]
    pub members: MemberSelection,
    /// Keep one integrator step in this many (1 = full rate).
    #[serde(default = "d_decimation")]
    pub decimation: u32,
    #[serde(default)]
    pub compression: McapCompression,
    /// Target uncompressed chunk size (bytes).
    #[serde(default = "d_chunk")]
    pub chunk_size_bytes: u64,
    /// zstd level of the chunks when `compression = "zstd"` ([`MCAP_ZSTD_LEVELS`]; negative
    /// levels are zstd's fast levels, 0 is zstd's default level 3).
    #[serde(default = "d_zstd_level")]
    pub zstd_level: i32,
}

/// Allowed `outputs.mcap.zstd_level` values: zstd's fast levels down to -7 (beyond that the
/// ratio falls off faster than the time) up to its highest non-"ultra" level.
pub const MCAP_ZSTD_LEVELS: std::ops::RangeInclusive<i32> = -7..=19;

/// Default `outputs.mcap.zstd_level`: zstd's fast level 5. Measured on the paper run (2 cores),
/// the full-rate sink costs ×1.35–1.6 the integration at level 1 (256 MB), ×1.05–1.2 at -3
/// (281 MB), ×0.95–1.05 at -5 (308 MB) and ×0.6–0.7 uncompressed (431 MB): below -5 the files
/// grow faster than the time falls. See docs/mcap.md.
pub const DEFAULT_MCAP_ZSTD_LEVEL: i32 = -5;

fn d_zstd_level() -> i32 {
    DEFAULT_MCAP_ZSTD_LEVEL
}

/// `body = "NAME"` or a `[body]` table.
fn de_body<'de, D: serde::Deserializer<'de>>(d: D) -> Result<BodyConfig, D::Error> {
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = BodyConfig;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a body preset name (e.g. \"mk82\") or a [body] table")
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<BodyConfig, E> {
            Ok(BodyConfig {
                preset: Some(v.to_string()),
                by_name: true,
                ..BodyConfig::default()
            })
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<BodyConfig, A::Error> {
            BodyConfig::deserialize(serde::de::value::MapAccessDeserializer::new(map))
        }
    }
    d.deserialize_any(V)
}

fn de_member_selection<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<MemberSelection, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Raw {
        Word(String),
        List(Vec<u32>),
    }
    match Raw::deserialize(d)? {
        Raw::Word(w) if w == "all" => Ok(MemberSelection::All),
        Raw::Word(w) => Err(serde::de::Error::custom(format!(
            "expected \"all\" or a list of member indices, found \"{w}\""
        ))),
        Raw::List(v) => Ok(MemberSelection::List(v)),
    }
}

impl Default for McapOutput {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

/// `[outputs]`: which sinks run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputsConfig {
    /// `drift/`, `stats/`, `members/` Parquet datasets.
    #[serde(default = "d_true")]
    pub parquet: bool,
    /// `report.md` against the paper's tables.
    #[serde(default = "d_true")]
    pub report: bool,
    /// PNG and SVG figures.
    #[serde(default = "d_true")]
    pub figures: bool,
    /// With `figures`: each case's own figures (r-PDF, quantiles, drift against slope). `false`
    /// keeps the s-PDF and a sweep's clearance figures only (hundreds of cases draw for minutes).
    #[serde(default = "d_true")]
    pub case_figures: bool,
    #[serde(default)]
    pub mcap: McapOutput,
}

impl Default for OutputsConfig {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

/// A pipeline file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Seed of every random stream (Monte Carlo slopes, bootstrap).
    #[serde(default)]
    pub seed: u64,
    /// Identity of the run, written into every output (`run` column, summary, manifests, MCAP
    /// metadata). `wavestrike run --run-id` overrides it; absent, it is derived from the name,
    /// the pipeline's hash and the seed (`crate::run_id`), so identical runs stay identical.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
    /// Requested depths H (m), strictly increasing. A sweep may give them as
    /// `[sweep] depths_m` instead; after validation this holds the depths of the run.
    #[serde(default)]
    pub depths_m: Vec<f64>,
    #[serde(default, deserialize_with = "de_body")]
    pub body: BodyConfig,
    #[serde(default)]
    pub model: ModelSwitches,
    #[serde(default)]
    pub integrator: IntegratorSettings,
    #[serde(default)]
    pub stopping: StopSettings,
    #[serde(default)]
    pub ensemble: EnsembleConfig,
    #[serde(default)]
    pub statistics: StatsOptions,
    /// The cases as written (empty for a sweep, whose cases are in [`Pipeline::cases`]).
    #[serde(default)]
    pub cases: Vec<CaseConfig>,
    #[serde(default)]
    pub outputs: OutputsConfig,
    /// Grids expanded into the cases (see [`crate::sweep`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepConfig>,
    /// `[calibration]`: knobs and budget of `wavestrike calibrate` (ignored by `run`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<crate::calibrate::CalibrationConfig>,
}

/// How a case's members are sampled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "mode")]
pub enum Sampling {
    /// The paper's grid s_i = s_max i / I, I + 1 members.
    Quadrature { intervals: u32, s_max: f64 },
    /// Seeded Monte Carlo draws.
    MonteCarlo { members: u32, seed: u64 },
}

/// A case with every default resolved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    pub name: String,
    pub impact_speed_mps: f64,
    pub peakedness_n: f64,
    pub slope_sigma: f64,
    /// Set when σ was resolved from `wind_speed_mps` (recorded next to σ in every output).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sea_state: Option<WindSeaState>,
    pub sampling: Sampling,
    pub azimuth_rad: f64,
    pub random_azimuth: bool,
    /// Sweep coordinates (field, value) in expansion order; empty for a `[[cases]]` entry.
    #[serde(
        serialize_with = "sweep::serialize_grid",
        skip_serializing_if = "Vec::is_empty"
    )]
    pub grid: Vec<(String, f64)>,
}

impl Case {
    /// Number of members the case integrates.
    pub fn member_count(&self) -> u32 {
        match self.sampling {
            Sampling::Quadrature { intervals, .. } => intervals + 1,
            Sampling::MonteCarlo { members, .. } => members,
        }
    }
}

/// A validated pipeline: what every later stage reads.
#[derive(Debug, Clone)]
pub struct Pipeline {
    /// The file as parsed (for metadata).
    pub file: PipelineFile,
    /// The TOML text it came from (embedded as an attachment and in metadata).
    pub source_toml: String,
    /// Where it came from, for messages.
    pub source_name: String,
    pub body: BodySpec,
    pub cases: Vec<Case>,
}

/// A configuration error, naming the file, key path, value and allowed range.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: cannot read: {message}")]
    Read { file: String, message: String },
    /// Not TOML at all (a syntax error): no key to name, so the line and column instead.
    #[error("{file}:{line}:{column}: not valid TOML: {message}")]
    Parse {
        file: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// Valid TOML that does not fit the schema: an unknown key, a wrong type, a missing key, a
    /// negative or too-large integer. `message` says what was found and what is allowed.
    #[error("{file}:{line}:{column}: `{key}`: {message}")]
    Schema {
        file: String,
        key: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{file}: `{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        file: String,
        key: String,
        value: String,
        allowed: String,
    },
    #[error("{file}: `{key}` = {value} is not allowed: {message}")]
    Invalid {
        file: String,
        key: String,
        value: String,
        message: String,
    },
}

pub(crate) struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn range(&self, key: &str, value: f64, ok: bool, allowed: &str) -> Result<(), ConfigError> {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(ConfigError::OutOfRange {
                file: self.file.to_string(),
                key: key.to_string(),
                value: format!("{value}"),
                allowed: allowed.to_string(),
            })
        }
    }
    fn positive(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        self.range(key, v, v > 0.0, "a finite number > 0")
    }
    fn finite(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        self.range(key, v, true, "a finite number")
    }
    fn open_unit(&self, key: &str, v: f64) -> Result<(), ConfigError> {
        self.range(key, v, v > 0.0 && v < 1.0, "0 < value < 1")
    }
    fn invalid(
        &self,
        key: &str,
        value: impl std::fmt::Display,
        message: impl Into<String>,
    ) -> ConfigError {
        ConfigError::Invalid {
            file: self.file.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            message: message.into(),
        }
    }
    fn int_range(
        &self,
        key: &str,
        v: i64,
        allowed: std::ops::RangeInclusive<i64>,
    ) -> Result<(), ConfigError> {
        if allowed.contains(&v) {
            Ok(())
        } else {
            Err(ConfigError::OutOfRange {
                file: self.file.to_string(),
                key: key.to_string(),
                value: v.to_string(),
                allowed: format!("an integer in [{}, {}]", allowed.start(), allowed.end()),
            })
        }
    }
    fn count(&self, key: &str, v: u64, min: u64, max: u64) -> Result<(), ConfigError> {
        if v >= min && v <= max {
            Ok(())
        } else {
            Err(ConfigError::OutOfRange {
                file: self.file.to_string(),
                key: key.to_string(),
                value: v.to_string(),
                allowed: format!("an integer in [{min}, {max}]"),
            })
        }
    }
}

/// Why `name` cannot name a directory or a file stem, if it cannot.
pub fn name_problem(name: &str) -> Option<String> {
    let stem = name.split('.').next().unwrap_or("");
    let why = if name.is_empty() {
        "it is empty"
    } else if name.len() > MAX_NAME_LEN {
        return Some(format!("it is longer than {MAX_NAME_LEN} bytes"));
    } else if !name
        .chars()
        .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
    {
        "it holds a character other than ASCII letters, digits, '-', '_' and '.' (a path separator or a space, say)"
    } else if name.starts_with('.') {
        "it starts with '.' ('.' and '..' are directories, other such names are hidden)"
    } else if name.ends_with('.') {
        "it ends with '.' (Windows drops a trailing dot, so `a.` and `a` would clash)"
    } else if RESERVED_NAMES.iter().any(|r| r.eq_ignore_ascii_case(stem)) {
        "it is a reserved device name on Windows"
    } else {
        return None;
    };
    Some(why.to_string())
}

/// A pipeline or case name must be one safe path component ([`name_rule`]): it names `names`.
fn check_name(c: &Checker, key: &str, name: &str, names: &str) -> Result<(), ConfigError> {
    match name_problem(name) {
        None => Ok(()),
        Some(why) => {
            // A 300-character name is shown by its start and length, not in full.
            let shown = if name.len() > MAX_NAME_LEN {
                let start: String = name.chars().take(32).collect();
                format!("{start:?}... ({} bytes)", name.len())
            } else {
                format!("{name:?}")
            };
            Err(c.invalid(
                key,
                shown,
                format!("{why}; allowed {}; it names {names}", name_rule()),
            ))
        }
    }
}

impl Pipeline {
    /// Read and validate a pipeline file.
    pub fn from_path(path: &Path) -> Result<Pipeline, ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            file: name.clone(),
            message: e.to_string(),
        })?;
        Pipeline::from_toml(&text, &name)
    }

    /// The embedded default pipeline (the paper's four cases).
    pub fn embedded_default() -> Pipeline {
        Pipeline::from_toml(DEFAULT_PIPELINE_TOML, DEFAULT_PIPELINE_NAME)
            .expect("the embedded pipeline is valid (checked by tests)")
    }

    /// Parse and validate TOML text; `source_name` is used in messages.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Pipeline, ConfigError> {
        let file: PipelineFile =
            toml::from_str(text).map_err(|e| schema_error(text, source_name, &e))?;
        Pipeline::from_file(file, text.to_string(), source_name)
    }

    /// Validate an already-parsed pipeline.
    pub fn from_file(
        mut file: PipelineFile,
        source_toml: String,
        source_name: &str,
    ) -> Result<Pipeline, ConfigError> {
        let c = Checker { file: source_name };
        check_name(&c, "name", &file.name, "the output directory out/<name>")?;
        if let Some(id) = &file.run_id {
            check_name(&c, "run_id", id, "the run directory ROOT/<name>/<run_id>")?;
        }
        // A sweep supplies the cases (and maybe the depths) in place of `[[cases]]`.
        let expanded = match &file.sweep {
            None => None,
            Some(sw) => {
                if !file.cases.is_empty() {
                    return Err(c.invalid(
                        "cases", "[[cases]]",
                        "a pipeline with [sweep] takes its cases from the sweep: remove [[cases]] (put shared fields in [sweep.base])",
                    ));
                }
                if let Some(g) = &sw.depths_m {
                    if !file.depths_m.is_empty() {
                        return Err(c.invalid(
                            "sweep.depths_m",
                            "given with a top-level depths_m",
                            "depths are given twice: keep either the top-level depths_m or sweep.depths_m",
                        ));
                    }
                    file.depths_m = sweep::sweep_depths(g, source_name)?;
                }
                Some(sweep::expand(sw, source_name)?)
            }
        };
        if file.sweep.is_some() {
            // MCAP is off for sweeps unless members are selected explicitly.
            let given = |key: &str| {
                toml::from_str::<toml::Table>(&source_toml)
                    .ok()
                    .and_then(|t| t.get("outputs")?.get("mcap")?.get(key).map(|_| ()))
                    .is_some()
            };
            if !given("members") {
                if file.outputs.mcap.enabled && given("enabled") {
                    return Err(c.invalid(
                        "outputs.mcap.members", "(not given)",
                        "a sweep writes MCAP only for selected members: give `members` (a list of member indices or \"all\") or drop `enabled = true`",
                    ));
                }
                file.outputs.mcap.enabled = false;
            }
        }
        // Depths.
        c.count(
            "depths_m (length)",
            file.depths_m.len() as u64,
            1,
            MAX_DEPTHS as u64,
        )?;
        for (i, &d) in file.depths_m.iter().enumerate() {
            c.positive(&format!("depths_m[{i}]"), d)?;
            if i > 0 && d <= file.depths_m[i - 1] {
                return Err(ConfigError::OutOfRange {
                    file: source_name.to_string(),
                    key: format!("depths_m[{i}]"),
                    value: format!("{d}"),
                    allowed: format!("strictly greater than depths_m[{}] = {} (strictly increasing, no duplicates)", i - 1, file.depths_m[i - 1]),
                });
            }
        }
        let body = resolve_body(&file.body, &c)?;
        validate_model(&file.model, &c)?;
        validate_added_mass(&file.model, &body, &c)?;
        validate_pressure_centre(&file.model, &body, &c)?;
        validate_integrator(&file.integrator, &c)?;
        c.range(
            "stopping.min_speed_mps",
            file.stopping.min_speed_mps,
            file.stopping.min_speed_mps >= 0.0,
            "a finite number >= 0",
        )?;
        c.positive("stopping.max_time_s", file.stopping.max_time_s)?;
        c.positive("ensemble.s_max", file.ensemble.s_max)?;
        c.count(
            "ensemble.intervals",
            file.ensemble.intervals as u64,
            1,
            MAX_MEMBERS_PER_CASE as u64 - 1,
        )?;
        c.finite("ensemble.azimuth_deg", file.ensemble.azimuth_deg)?;
        validate_statistics(&file.statistics, &c)?;
        if let Some(cal) = &file.calibration {
            crate::calibrate::validate_config(cal, source_name)?;
        }
        let mc = &file.outputs.mcap;
        c.count(
            "outputs.mcap.decimation",
            mc.decimation as u64,
            1,
            u32::MAX as u64,
        )?;
        c.count(
            "outputs.mcap.chunk_size_bytes",
            mc.chunk_size_bytes,
            1024,
            1 << 30,
        )?;
        c.int_range(
            "outputs.mcap.zstd_level",
            mc.zstd_level as i64,
            *MCAP_ZSTD_LEVELS.start() as i64..=*MCAP_ZSTD_LEVELS.end() as i64,
        )?;

        let sources: Vec<(CaseConfig, Vec<(String, f64)>)> = match expanded {
            Some(e) => e.into_iter().map(|x| (x.config, x.grid)).collect(),
            None => {
                c.count("cases (length)", file.cases.len() as u64, 1, 10_000)?;
                file.cases
                    .iter()
                    .map(|cc| (cc.clone(), Vec::new()))
                    .collect()
            }
        };
        let mut cases: Vec<Case> = Vec::with_capacity(sources.len());
        for (i, (cc, grid)) in sources.into_iter().enumerate() {
            let k = |f: &str| match &file.sweep {
                Some(sw) => sw.key_of(f),
                None => format!("cases[{i}].{f}"),
            };
            check_name(
                &c,
                &k("name"),
                &cc.name,
                "output files such as mcap/<name>.shard-K-of-N.mcap",
            )?;
            // Case names become file names: `A` and `a` are one file on a case-insensitive file
            // system (macOS, Windows, many network shares), so they count as the same name.
            if let Some(o) = cases.iter().find(|o| o.name.eq_ignore_ascii_case(&cc.name)) {
                return Err(c.invalid(
                    &k("name"),
                    format!("{:?}", cc.name),
                    format!(
                        "allowed a name no earlier case has, ignoring letter case (case names are unique; it clashes with case {:?}, and they would name the same files on a case-insensitive file system)",
                        o.name
                    ),
                ));
            }
            c.positive(&k("impact_speed_mps"), cc.impact_speed_mps)?;
            c.range(
                &k("peakedness_n"),
                cc.peakedness_n,
                cc.peakedness_n > 1.0,
                "a finite number > 1",
            )?;
            let (slope_sigma, sea_state) =
                resolve_slope_sigma(&cc, file.ensemble.wind_slope_relation, &k, &c)?;
            let sampling = match cc.monte_carlo_members {
                Some(n) => {
                    c.count(
                        &k("monte_carlo_members"),
                        n as u64,
                        1,
                        MAX_MEMBERS_PER_CASE as u64,
                    )?;
                    if cc.intervals.is_some() || cc.s_max.is_some() {
                        return Err(c.invalid(
                            &k("monte_carlo_members"),
                            n,
                            "a Monte Carlo case takes no `intervals` or `s_max` (allowed: remove them, or remove monte_carlo_members for a quadrature case)",
                        ));
                    }
                    Sampling::MonteCarlo {
                        members: n,
                        seed: cc.seed.unwrap_or(file.seed),
                    }
                }
                None => {
                    let intervals = cc.intervals.unwrap_or(file.ensemble.intervals);
                    c.count(
                        &k("intervals"),
                        intervals as u64,
                        1,
                        MAX_MEMBERS_PER_CASE as u64 - 1,
                    )?;
                    let s_max = cc.s_max.unwrap_or(file.ensemble.s_max);
                    c.positive(&k("s_max"), s_max)?;
                    Sampling::Quadrature { intervals, s_max }
                }
            };
            cases.push(Case {
                name: cc.name.clone(),
                impact_speed_mps: cc.impact_speed_mps,
                peakedness_n: cc.peakedness_n,
                slope_sigma,
                sea_state,
                sampling,
                azimuth_rad: file.ensemble.azimuth_deg.to_radians(),
                random_azimuth: file.ensemble.random_azimuth,
                grid,
            });
        }
        if let MemberSelection::List(v) = &mc.members {
            let max = cases.iter().map(|c| c.member_count()).max().unwrap_or(0);
            if let Some(bad) = v.iter().find(|&&m| m >= max) {
                return Err(ConfigError::OutOfRange {
                    file: source_name.to_string(),
                    key: "outputs.mcap.members".into(),
                    value: bad.to_string(),
                    allowed: format!("member indices below {max}"),
                });
            }
        }
        Ok(Pipeline {
            file,
            source_toml,
            source_name: source_name.to_string(),
            body,
            cases,
        })
    }

    /// Hex SHA-256 of the pipeline text: identifies a run's configuration.
    pub fn hash(&self) -> String {
        crate::integrity::sha256_hex(self.source_toml.as_bytes())
    }

    pub fn name(&self) -> &str {
        &self.file.name
    }
    pub fn depths_m(&self) -> &[f64] {
        &self.file.depths_m
    }
    /// `[sweep] required_probability` (the default when the pipeline has no sweep).
    pub fn required_probability(&self) -> f64 {
        self.file
            .sweep
            .as_ref()
            .map_or(sweep::DEFAULT_REQUIRED_PROBABILITY, |s| {
                s.required_probability
            })
    }
}

/// Turn a toml error into a [`ConfigError`] naming the key path of the offending key or value.
fn schema_error(text: &str, source_name: &str, e: &toml::de::Error) -> ConfigError {
    let span = e.span().unwrap_or(0..0);
    let (line, column) = line_column(text, span.start);
    let mut message = e.message().trim().to_string();
    // Say what was found when toml does not (e.g. `1e400`: "floating-point number overflowed").
    if let Some(found) = text.get(span.clone()).map(str::trim) {
        if !found.is_empty()
            && found.len() <= 80
            && !found.contains('\n')
            && !message.contains(found)
        {
            message.push_str(&format!(" (found `{found}`)"));
        }
    }
    for (ty, max) in [("u64", u64::MAX), ("u32", u32::MAX as u64)] {
        if message.contains(&format!("expected {ty}")) {
            message.push_str(&format!("; allowed a whole number in [0, {max}]"));
        }
    }
    if message.starts_with("floating-point number overflowed") {
        message.push_str("; allowed a finite number");
    }
    // A document that is not TOML fails here; one that is fails only the schema.
    match toml::de::DeTable::parse(text) {
        Err(_) => ConfigError::Parse {
            file: source_name.to_string(),
            line,
            column,
            message,
        },
        Ok(doc) => {
            let mut key = String::new();
            walk_table(doc.get_ref(), &span, &mut key);
            // Name the key itself when the message is about one the span does not cover.
            for prefix in ["unknown field `", "missing field `"] {
                if let Some(rest) = message.strip_prefix(prefix) {
                    if let Some(field) = rest.split('`').next() {
                        if key != field && !key.ends_with(&format!(".{field}")) {
                            push_key(&mut key, field);
                        }
                    }
                }
            }
            if key.is_empty() {
                key = "(top level)".into();
            }
            ConfigError::Schema {
                file: source_name.to_string(),
                key,
                line,
                column,
                message,
            }
        }
    }
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

fn span_holds(span: &std::ops::Range<usize>, at: &std::ops::Range<usize>) -> bool {
    span.start <= at.start && at.end <= span.end && span.start < span.end
}

fn push_key(path: &mut String, key: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(key);
}

/// Append to `path` the keys (and `[i]` indices) leading to the innermost item whose span holds `at`.
fn walk_table(t: &toml::de::DeTable, at: &std::ops::Range<usize>, path: &mut String) {
    for (k, v) in t.iter() {
        if span_holds(&k.span(), at) {
            push_key(path, k.get_ref());
            return;
        }
        if span_holds(&v.span(), at) {
            push_key(path, k.get_ref());
            walk_value(v.get_ref(), at, path);
            return;
        }
    }
    // Tables opened by a `[header]` may not span their body: look inside every sub-table.
    for (k, v) in t.iter() {
        let before = path.len();
        push_key(path, k.get_ref());
        let inner = path.len();
        walk_value(v.get_ref(), at, path);
        if path.len() > inner {
            return;
        }
        path.truncate(before);
    }
}

fn walk_value(v: &toml::de::DeValue, at: &std::ops::Range<usize>, path: &mut String) {
    match v {
        toml::de::DeValue::Table(t) => walk_table(t, at, path),
        toml::de::DeValue::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                let before = path.len();
                path.push_str(&format!("[{i}]"));
                let inner = path.len();
                if span_holds(&e.span(), at) {
                    walk_value(e.get_ref(), at, path);
                    return;
                }
                walk_value(e.get_ref(), at, path);
                if path.len() > inner {
                    return;
                }
                path.truncate(before);
            }
        }
        _ => {}
    }
}

/// σ of a case: `slope_sigma` as given, or resolved from `wind_speed_mps` (exactly one of them).
fn resolve_slope_sigma(
    cc: &CaseConfig,
    relation: WindSlopeRelation,
    key: &dyn Fn(&str) -> String,
    c: &Checker,
) -> Result<(f64, Option<WindSeaState>), ConfigError> {
    match (cc.slope_sigma, cc.wind_speed_mps) {
        (Some(sigma), None) => {
            c.positive(&key("slope_sigma"), sigma)?;
            Ok((sigma, None))
        }
        (None, Some(wind)) => {
            c.range(
                &key("wind_speed_mps"),
                wind,
                (crate::sea_state::WIND_SPEED_MIN_MPS..=crate::sea_state::WIND_SPEED_MAX_MPS)
                    .contains(&wind),
                &format!(
                    "{} to {} m/s (Cox & Munk's clean-surface data, wind at 12.5 m; docs/sea-state.md)",
                    crate::sea_state::WIND_SPEED_MIN_MPS,
                    crate::sea_state::WIND_SPEED_MAX_MPS
                ),
            )?;
            let state = WindSeaState::resolve(wind, relation, cc.peakedness_n).map_err(|e| {
                c.invalid(
                    "ensemble.wind_slope_relation",
                    format!("{:?}", relation.as_str()),
                    format!("{e} (at {})", key("peakedness_n")),
                )
            })?;
            Ok((state.slope_sigma, Some(state)))
        }
        (Some(_), Some(_)) => Err(c.invalid(
            &key("wind_speed_mps"),
            "given with slope_sigma",
            "allowed exactly one of slope_sigma and wind_speed_mps (σ follows from the wind)",
        )),
        (None, None) => Err(c.invalid(
            &key("slope_sigma"),
            "(not given)",
            "missing field: give exactly one of slope_sigma and wind_speed_mps",
        )),
    }
}

fn resolve_body(b: &BodyConfig, c: &Checker) -> Result<BodySpec, ConfigError> {
    let preset = b.preset.as_deref().unwrap_or("mk84");
    let key = if b.by_name { "body" } else { "body.preset" };
    let mut spec = BodySpec::preset(preset)
        .map_err(|e| c.invalid(key, format!("{preset:?}"), e.to_string()))?;
    let set = |dst: &mut f64, v: Option<f64>| {
        if let Some(v) = v {
            *dst = v;
        }
    };
    set(&mut spec.mass_kg, b.mass_kg);
    set(&mut spec.length_m, b.length_m);
    set(&mut spec.diameter_m, b.diameter_m);
    set(&mut spec.volume_m3, b.volume_m3);
    set(&mut spec.cm_cv_offset_m, b.cm_cv_offset_m);
    if b.axial_inertia_kgm2.is_some() {
        spec.axial_inertia_kgm2 = b.axial_inertia_kgm2;
    }
    if b.transverse_inertia_kgm2.is_some() {
        spec.transverse_inertia_kgm2 = b.transverse_inertia_kgm2;
    }
    c.positive("body.mass_kg", spec.mass_kg)?;
    c.positive("body.length_m", spec.length_m)?;
    c.positive("body.diameter_m", spec.diameter_m)?;
    c.positive("body.volume_m3", spec.volume_m3)?;
    c.range(
        "body.cm_cv_offset_m",
        spec.cm_cv_offset_m,
        spec.cm_cv_offset_m.abs() <= spec.length_m / 2.0,
        "a finite number with |value| <= length_m / 2",
    )?;
    c.positive("body.axial_inertia_kgm2", spec.axial_inertia())?;
    c.positive("body.transverse_inertia_kgm2", spec.transverse_inertia())?;
    Ok(spec)
}

/// Added mass and inertia (outside the paper) are bounded by the displaced water: ρΠ and ρΠL²/12.
fn validate_added_mass(m: &ModelSwitches, body: &BodySpec, c: &Checker) -> Result<(), ConfigError> {
    let displaced = m.water_density_kgpm3 * body.volume_m3;
    let pitch = displaced * body.length_m * body.length_m / 12.0;
    for (key, v, max, what) in [
        (
            "model.added_mass_axial_kg",
            m.added_mass_axial_kg,
            displaced,
            "ρΠ",
        ),
        (
            "model.added_mass_transverse_kg",
            m.added_mass_transverse_kg,
            displaced,
            "ρΠ",
        ),
        (
            "model.added_pitch_inertia_kgm2",
            m.added_pitch_inertia_kgm2,
            pitch,
            "ρΠL²/12",
        ),
    ] {
        c.range(
            key,
            v,
            (0.0..=max).contains(&v),
            &format!("a finite number in [0, {what} = {max}]"),
        )?;
    }
    // A slender body is easier to push across its axis than along it (m_a1 ≤ m_a2).
    c.range(
        "model.added_mass_axial_kg",
        m.added_mass_axial_kg,
        m.added_mass_axial_kg <= m.added_mass_transverse_kg,
        &format!(
            "a finite number in [0, model.added_mass_transverse_kg = {}] (a slender body's axial added mass is at most its transverse one)",
            m.added_mass_transverse_kg
        ),
    )?;
    Ok(())
}

/// A22: the centre of pressure lies within the body's aft half (0 ≤ x_cp ≤ L/2).
fn validate_pressure_centre(
    m: &ModelSwitches,
    body: &BodySpec,
    c: &Checker,
) -> Result<(), ConfigError> {
    let half = body.length_m / 2.0;
    c.range(
        "model.center_of_pressure_m",
        m.center_of_pressure_m,
        (0.0..=half).contains(&m.center_of_pressure_m),
        &format!("a finite number in [0, body.length_m / 2 = {half}] (metres aft of the centre of mass, within the body)"),
    )
}

fn validate_model(m: &ModelSwitches, c: &Checker) -> Result<(), ConfigError> {
    c.positive("model.gravity_mps2", m.gravity_mps2)?;
    c.positive("model.water_density_kgpm3", m.water_density_kgpm3)?;
    c.positive("model.kinematic_viscosity_m2ps", m.kinematic_viscosity_m2ps)?;
    c.positive("model.critical_reynolds", m.critical_reynolds)?;
    for (i, v) in m.water_velocity_mps.iter().enumerate() {
        c.finite(&format!("model.water_velocity_mps[{i}]"), *v)?;
    }
    c.finite("model.cl_omega_exponent", m.cl_omega_exponent)?;
    c.positive("model.theta_exponent", m.theta_exponent)?;
    c.finite(
        "model.cm_nose_reynolds_exponent",
        m.cm_nose_reynolds_exponent,
    )?;
    for (key, v) in [
        ("model.k_cd", m.k_cd),
        ("model.k_cl", m.k_cl),
        ("model.k_cm", m.k_cm),
        ("model.k_cm_tail", m.k_cm_tail),
    ] {
        c.range(key, v, v >= 0.0, "a finite number >= 0")?;
    }
    c.open_unit("model.lift_direction_threshold", m.lift_direction_threshold)?;
    c.range(
        "model.pitch_damping_coeff",
        m.pitch_damping_coeff,
        m.pitch_damping_coeff >= 0.0,
        "a finite number >= 0",
    )?;
    if let crate::model::CoefficientModel::Constant { cd, cl, cm } = m.coefficients {
        c.finite("model.coefficients.cd", cd)?;
        c.finite("model.coefficients.cl", cl)?;
        c.finite("model.coefficients.cm", cm)?;
    }
    let e = &m.entry;
    c.range(
        "model.entry.k_alpha",
        e.k_alpha,
        e.k_alpha >= 0.0,
        "a finite number >= 0",
    )?;
    c.positive("model.entry.alpha_exponent", e.alpha_exponent)?;
    c.finite("model.entry.speed_exponent", e.speed_exponent)?;
    c.positive("model.entry.reference_speed_mps", e.reference_speed_mps)?;
    c.finite(
        "model.entry.pitch_rate_coeff_radps",
        e.pitch_rate_coeff_radps,
    )?;
    c.range(
        "model.entry.immersion_length_m",
        e.immersion_length_m,
        e.immersion_length_m >= 0.0,
        "a finite number >= 0",
    )?;
    c.finite("model.entry.initial_spin_radps", e.initial_spin_radps)?;
    c.range(
        "model.entry.impulse_fraction",
        e.impulse_fraction,
        (0.0..=1.0).contains(&e.impulse_fraction),
        "0 <= value <= 1 (a fraction of the normal momentum)",
    )?;
    Ok(())
}

fn validate_integrator(s: &IntegratorSettings, c: &Checker) -> Result<(), ConfigError> {
    c.positive("integrator.rk4_dt_s", s.rk4_dt_s)?;
    c.open_unit("integrator.rtol", s.rtol)?;
    c.open_unit("integrator.atol", s.atol)?;
    c.positive("integrator.initial_step_s", s.initial_step_s)?;
    c.positive("integrator.max_step_s", s.max_step_s)?;
    c.positive("integrator.min_step_s", s.min_step_s)?;
    if s.min_step_s > s.max_step_s {
        return Err(ConfigError::OutOfRange {
            file: c.file.to_string(),
            key: "integrator.min_step_s".into(),
            value: format!("{}", s.min_step_s),
            allowed: format!(
                "a finite number > 0 and <= integrator.max_step_s = {}",
                s.max_step_s
            ),
        });
    }
    c.open_unit("integrator.safety_factor", s.safety_factor)?;
    // α = 0.2 − 0.75 β of the PI controller must stay positive (Hairer & Wanner II.4).
    c.range(
        "integrator.pi_beta",
        s.pi_beta,
        (0.0..=0.2).contains(&s.pi_beta),
        "0 <= value <= 0.2",
    )?;
    c.positive("integrator.kink_step_s", s.kink_step_s)?;
    c.count("integrator.max_steps", s.max_steps, 1, u64::MAX)?;
    Ok(())
}

fn validate_statistics(s: &StatsOptions, c: &Checker) -> Result<(), ConfigError> {
    c.range(
        "statistics.clearance_radius_m",
        s.clearance_radius_m,
        s.clearance_radius_m >= 0.0,
        "a finite number >= 0",
    )?;
    c.count(
        "statistics.bootstrap_resamples",
        s.bootstrap_resamples as u64,
        0,
        1_000_000,
    )?;
    c.open_unit("statistics.confidence_level", s.confidence_level)?;
    Ok(())
}
