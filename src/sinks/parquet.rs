//! Parquet datasets: the per-depth drift samples, the members, and the statistics of a run.
//!
//! ```text
//! OUT/drift/shard=<label>/part-0.parquet     one row per (case, member, depth) of the shard
//! OUT/members/shard=<label>/part-0.parquet   one row per member of the shard
//! OUT/stats/shard=all/part-0.parquet         one row per (case, depth); whole runs and `wavestrike stats`
//! ```
//! Hive-style directories partitioned by shard only (the partition key is never also a column), so
//! a glob over `DATASET/*/*.parquet` reads a whole sharded run with no merge step. Rows are in case
//! order, then member, then depth, and nothing depends on threads, hosts or clocks, so a file is
//! byte-identical for the same pipeline and shard whatever the thread count.
//!
//! The column specifications below are the single source of the schemas; `docs/datasets.md`
//! documents them and a test compares the document with the schemas of written files.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int32Type};
use arrow_array::{
    Array, ArrayRef, BooleanArray, DictionaryArray, Float64Array, Int32Array, Int64Array,
    RecordBatch, StringArray,
};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use super::atomic::AtomicFile;
use super::SinkError;
use crate::config::{Pipeline, Sampling};
use crate::integrate::StopReason;
use crate::layout::{
    parse_shard_label, part_path, part_rel, partition_of_dir, shard_label, Shard, DRIFT_DATASET,
    MEMBERS_DATASET, PART_FILE, STATS_DATASET, STATS_PARTITION,
};
use crate::pipeline::{MemberResult, RunResult};
use crate::slicing::{CrossingSummary, DepthCrossing};
use crate::slope::SlopeMember;
use crate::summary::Summary;

/// Rows per row group: large enough for efficient scans, small enough that a reader can skip
/// and parallelise over groups of a big shard.
pub const ROW_GROUP_ROWS: usize = 262_144;
/// Rows per in-memory batch while writing (bounds the extra memory of the sink).
const BATCH_ROWS: usize = 65_536;
const ZSTD_LEVEL: i32 = 3;
/// Arrow field-metadata keys of the per-column documentation.
pub const FIELD_DOC_KEY: &str = "doc";
pub const FIELD_UNIT_KEY: &str = "unit";
/// Every stop reason, in a fixed order: the dictionary of `stop_reason` columns is the same in
/// every file, so datasets unify across shards.
pub const STOP_REASONS: [StopReason; 6] = [
    StopReason::ReachedDeepestDepth,
    StopReason::SpeedStall,
    StopReason::TimeLimit,
    StopReason::NonFiniteState,
    StopReason::StepSizeUnderflow,
    StopReason::StepLimit,
];
pub const SAMPLINGS: [&str; 2] = ["quadrature", "monte-carlo"];

/// The physical type of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Dictionary-encoded UTF-8 string (int32 keys).
    Dict,
    Int32,
    Int64,
    /// Unsigned 64-bit (the catalog's seeds).
    UInt64,
    Float64,
    Bool,
}

impl Kind {
    pub fn data_type(self) -> DataType {
        match self {
            Kind::Dict => DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8)),
            Kind::Int32 => DataType::Int32,
            Kind::Int64 => DataType::Int64,
            Kind::UInt64 => DataType::UInt64,
            Kind::Float64 => DataType::Float64,
            Kind::Bool => DataType::Boolean,
        }
    }
}

/// The name `docs/datasets.md` uses for an Arrow type (None: a type the datasets never use).
pub fn documented_type_name(dt: &DataType) -> Option<&'static str> {
    match dt {
        DataType::Dictionary(k, v) if **k == DataType::Int32 && **v == DataType::Utf8 => {
            Some("string (dictionary)")
        }
        DataType::Int32 => Some("int32"),
        DataType::Int64 => Some("int64"),
        DataType::UInt64 => Some("uint64"),
        DataType::Float64 => Some("float64"),
        DataType::Boolean => Some("bool"),
        _ => None,
    }
}

/// One column: name (unit-suffixed), type, nullability, unit ("" = dimensionless or none), doc.
#[derive(Debug, Clone, Copy)]
pub struct ColumnSpec {
    pub name: &'static str,
    pub kind: Kind,
    pub nullable: bool,
    pub unit: &'static str,
    pub doc: &'static str,
}

const fn col(
    name: &'static str,
    kind: Kind,
    nullable: bool,
    unit: &'static str,
    doc: &'static str,
) -> ColumnSpec {
    ColumnSpec {
        name,
        kind,
        nullable,
        unit,
        doc,
    }
}

use Kind::{Bool, Dict, Float64, Int32, Int64};

/// The first column of every dataset: the run's id (one dictionary value per file), so that the
/// rows of many runs read together can be told apart.
pub const RUN_COLUMN: ColumnSpec = col(
    "run",
    Dict,
    false,
    "",
    "run id (--run-id, or derived from the pipeline name, hash and seed)",
);

const CASE_COLUMNS: &[ColumnSpec] = &[
    RUN_COLUMN,
    col("case", Dict, false, "", "case name from the pipeline"),
    col(
        "sampling",
        Dict,
        false,
        "",
        "slope sampling of the case: quadrature or monte-carlo",
    ),
    col(
        "impact_speed_mps",
        Float64,
        false,
        "m/s",
        "impact speed V of the case",
    ),
    col(
        "peakedness_n",
        Float64,
        false,
        "",
        "peakedness n of the slope distribution",
    ),
    col(
        "slope_sigma",
        Float64,
        false,
        "",
        "slope scale σ of the case (tan μ = σ s)",
    ),
];

const MEMBER_COLUMNS: &[ColumnSpec] = &[
    col("member", Int32, false, "", "member index within the case (0-based)"),
    col("slope_scaled", Float64, false, "", "scaled slope s of the member"),
    col("slope", Float64, false, "", "real slope σ s = tan μ"),
    col("inclination_deg", Float64, false, "deg", "surface inclination μ = atan(σ s)"),
    col("azimuth_deg", Float64, false, "deg", "azimuth of the surface slope, from +x toward +y"),
    col(
        "weight",
        Float64,
        false,
        "",
        "probability weight: P_i of the interval the member opens (quadrature; 0 for the last member), 1/N (Monte Carlo)",
    ),
];

/// Quantities of a state (at a crossing, or the final state): drift column, members column,
/// unit, doc, extractor. The members dataset prefixes `final_`.
type Extract = fn(&CrossingSummary) -> f64;
const STATE_FIELDS: &[(&str, &str, &str, &str, Extract)] = &[
    ("t_s", "final_t_s", "s", "time since water entry", |c| c.t_s),
    (
        "x_m",
        "final_x_m",
        "m",
        "x of the centre of mass (from the impact point)",
        |c| c.x_m,
    ),
    (
        "y_m",
        "final_y_m",
        "m",
        "y of the centre of mass (from the impact point)",
        |c| c.y_m,
    ),
    (
        "r_m",
        "final_r_m",
        "m",
        "horizontal drift r = hypot(x, y) of the centre of mass",
        |c| c.r_m,
    ),
    (
        "vx_mps",
        "final_vx_mps",
        "m/s",
        "velocity, x component (earth frame)",
        |c| c.vx_mps,
    ),
    (
        "vy_mps",
        "final_vy_mps",
        "m/s",
        "velocity, y component (earth frame)",
        |c| c.vy_mps,
    ),
    (
        "vz_mps",
        "final_vz_mps",
        "m/s",
        "velocity, z component (earth frame, z up)",
        |c| c.vz_mps,
    ),
    (
        "speed_mps",
        "final_speed_mps",
        "m/s",
        "speed, the magnitude of the velocity",
        |c| c.speed_mps,
    ),
    (
        "attack_angle_deg",
        "final_attack_angle_deg",
        "deg",
        "angle between the body axis and the motion through the water",
        |c| c.attack_angle_deg,
    ),
    (
        "qw",
        "final_qw",
        "",
        "orientation quaternion (body to earth), w",
        |c| c.qw,
    ),
    (
        "qx",
        "final_qx",
        "",
        "orientation quaternion (body to earth), x",
        |c| c.qx,
    ),
    (
        "qy",
        "final_qy",
        "",
        "orientation quaternion (body to earth), y",
        |c| c.qy,
    ),
    (
        "qz",
        "final_qz",
        "",
        "orientation quaternion (body to earth), z",
        |c| c.qz,
    ),
    (
        "pitch_down_deg",
        "final_pitch_down_deg",
        "deg",
        "angle of the body axis below the horizontal (90 = nose straight down)",
        |c| c.pitch_down_deg,
    ),
    (
        "yaw_deg",
        "final_yaw_deg",
        "deg",
        "azimuth of the body axis' horizontal projection, from +x toward +y",
        |c| c.axis_azimuth_deg,
    ),
    (
        "wx_radps",
        "final_wx_radps",
        "rad/s",
        "angular velocity, body x component",
        |c| c.wx_radps,
    ),
    (
        "wy_radps",
        "final_wy_radps",
        "rad/s",
        "angular velocity, body y component",
        |c| c.wy_radps,
    ),
    (
        "wz_radps",
        "final_wz_radps",
        "rad/s",
        "angular velocity, body z component",
        |c| c.wz_radps,
    ),
];

/// Index of `r_m` in [`STATE_FIELDS`]: `r_over_h` follows it in `drift/`.
const R_FIELD: usize = 3;

/// Columns of `drift/`.
pub fn drift_columns() -> Vec<ColumnSpec> {
    let mut v: Vec<ColumnSpec> = CASE_COLUMNS.iter().chain(MEMBER_COLUMNS).copied().collect();
    v.push(col(
        "depth_m",
        Float64,
        false,
        "m",
        "requested depth H below the still-water surface",
    ));
    v.push(col(
        "reached",
        Bool,
        false,
        "",
        "the member crossed this depth",
    ));
    v.push(col(
        "stop_reason",
        Dict,
        false,
        "",
        "why the member's integration ended",
    ));
    for (i, (name, _, unit, doc, _)) in STATE_FIELDS.iter().enumerate() {
        v.push(col(name, Float64, true, unit, doc));
        if i == R_FIELD {
            v.push(col(
                "r_over_h",
                Float64,
                true,
                "",
                "drift over depth, r / H",
            ));
        }
    }
    v
}

/// Columns of `members/`.
pub fn members_columns() -> Vec<ColumnSpec> {
    let mut v: Vec<ColumnSpec> = CASE_COLUMNS.iter().chain(MEMBER_COLUMNS).copied().collect();
    v.push(col(
        "stop_reason",
        Dict,
        false,
        "",
        "why the member's integration ended",
    ));
    v.push(col(
        "failed",
        Bool,
        false,
        "",
        "quarantined: stopped before the deepest depth (numerical failure, time limit or speed stall; see `stop_reason`)",
    ));
    v.push(col(
        "depths_reached",
        Int32,
        false,
        "",
        "number of requested depths crossed",
    ));
    v.push(col(
        "final_depth_m",
        Float64,
        true,
        "m",
        "depth −z of the final state",
    ));
    for (_, name, unit, doc, _) in STATE_FIELDS {
        v.push(col(name, Float64, true, unit, doc));
    }
    v.push(col(
        "steps_accepted",
        Int64,
        false,
        "",
        "accepted integrator steps",
    ));
    v.push(col(
        "steps_rejected",
        Int64,
        false,
        "",
        "rejected integrator steps",
    ));
    v.push(col(
        "rhs_evaluations",
        Int64,
        false,
        "",
        "evaluations of the equations of motion",
    ));
    v
}

/// Columns of `stats/`.
pub fn stats_columns() -> Vec<ColumnSpec> {
    let mut v: Vec<ColumnSpec> = CASE_COLUMNS.to_vec();
    v.extend([
        col("members", Int32, false, "", "members of the case"),
        col(
            "failed_members",
            Int32,
            false,
            "",
            "members quarantined (stopped before the deepest depth)",
        ),
        col(
            "covered_probability",
            Float64,
            true,
            "",
            "quadrature: F(s_max), the slope probability the grid covers",
        ),
        col("depth_m", Float64, false, "m", "requested depth H"),
        col(
            "reached",
            Int32,
            false,
            "",
            "members that reached the depth",
        ),
        col(
            "excluded",
            Int32,
            false,
            "",
            "members that did not, excluded from the statistics",
        ),
        col(
            "excluded_probability",
            Float64,
            false,
            "",
            "probability carried by excluded members or intervals",
        ),
        col("q05_m", Float64, true, "m", "5 % quantile of the drift r"),
        col("q50_m", Float64, true, "m", "median of the drift r"),
        col("q95_m", Float64, true, "m", "95 % quantile of the drift r"),
        col("mean_m", Float64, true, "m", "mean drift"),
        col(
            "std_m",
            Float64,
            true,
            "m",
            "standard deviation of the drift",
        ),
        col("skewness", Float64, true, "", "skewness of the drift"),
        col(
            "clearance_radius_m",
            Float64,
            false,
            "m",
            "clearance radius R of p_within_clearance",
        ),
        col("p_within_clearance", Float64, true, "", "P(r ≤ R)"),
        col(
            "q05_ci_low_m",
            Float64,
            true,
            "m",
            "Monte Carlo: bootstrap interval of q05, lower end",
        ),
        col(
            "q05_ci_high_m",
            Float64,
            true,
            "m",
            "Monte Carlo: bootstrap interval of q05, upper end",
        ),
        col(
            "q50_ci_low_m",
            Float64,
            true,
            "m",
            "Monte Carlo: bootstrap interval of q50, lower end",
        ),
        col(
            "q50_ci_high_m",
            Float64,
            true,
            "m",
            "Monte Carlo: bootstrap interval of q50, upper end",
        ),
        col(
            "q95_ci_low_m",
            Float64,
            true,
            "m",
            "Monte Carlo: bootstrap interval of q95, lower end",
        ),
        col(
            "q95_ci_high_m",
            Float64,
            true,
            "m",
            "Monte Carlo: bootstrap interval of q95, upper end",
        ),
    ]);
    v
}

/// The Arrow schema of a column list, with each column's doc and unit in its field metadata.
pub fn schema(columns: &[ColumnSpec]) -> Schema {
    Schema::new(
        columns
            .iter()
            .map(|c| {
                let mut md = BTreeMap::new();
                md.insert(FIELD_DOC_KEY.to_string(), c.doc.to_string());
                if !c.unit.is_empty() {
                    md.insert(FIELD_UNIT_KEY.to_string(), c.unit.to_string());
                }
                Field::new(c.name, c.kind.data_type(), c.nullable).with_metadata(md)
            })
            .collect::<Vec<_>>(),
    )
}

/// Keys of the Parquet key-value metadata every file carries.
pub const META_DATASET: &str = "wavestrike.dataset";
pub const META_PARTITION: &str = "wavestrike.shard";
pub const META_PIPELINE_NAME: &str = "wavestrike.pipeline_name";
pub const META_PIPELINE_TOML: &str = "wavestrike.pipeline_toml";
pub const META_PIPELINE_SHA256: &str = "wavestrike.pipeline_sha256";
pub const META_SEED: &str = "wavestrike.seed";
pub const META_MODEL: &str = "wavestrike.model_switches";
pub const META_DEPTHS: &str = "wavestrike.depths_m";
pub const META_CRATE_VERSION: &str = "wavestrike.crate_version";
pub const META_RUN_ID: &str = "wavestrike.run_id";

fn key_values(
    pipeline: &Pipeline,
    dataset: &str,
    partition: &str,
) -> Result<Vec<KeyValue>, SinkError> {
    let model = to_json(&pipeline.model)?;
    let depths = to_json(&pipeline.depths_m)?;
    let sea_states = pipeline
        .sea_states_json()
        .map(|v| (crate::sea_state::META_SEA_STATES, v));
    Ok([
        (META_DATASET, dataset.to_string()),
        (META_PARTITION, partition.to_string()),
        (META_RUN_ID, crate::run_id::run_id(pipeline)),
        (META_PIPELINE_NAME, pipeline.name().to_string()),
        (META_PIPELINE_TOML, pipeline.source_toml.clone()),
        (META_PIPELINE_SHA256, pipeline.hash()),
        (META_SEED, pipeline.seed.to_string()),
        (META_MODEL, model),
        (META_DEPTHS, depths),
        (META_CRATE_VERSION, env!("CARGO_PKG_VERSION").to_string()),
    ]
    .into_iter()
    .chain(sea_states)
    .map(|(k, v)| KeyValue::new(k.to_string(), v))
    .collect())
}

fn to_json<T: serde::Serialize>(v: &T) -> Result<String, SinkError> {
    serde_json::to_string(v).map_err(|e| SinkError::format("parquet", e))
}

fn parquet_error(path: &Path, e: impl std::fmt::Display) -> SinkError {
    SinkError::format("parquet", format!("{}: {e}", path.display()))
}

/// Named columns of one batch, assembled against a column list (catches a missing, extra,
/// misplaced or mistyped column before anything is written).
#[derive(Default)]
struct Columns(Vec<(&'static str, ArrayRef)>);

impl Columns {
    fn push(&mut self, name: &'static str, a: ArrayRef) {
        self.0.push((name, a));
    }
    fn f64(&mut self, name: &'static str, v: impl IntoIterator<Item = f64>) {
        self.push(name, Arc::new(Float64Array::from_iter_values(v)));
    }
    fn opt_f64(&mut self, name: &'static str, v: impl IntoIterator<Item = Option<f64>>) {
        self.push(name, Arc::new(v.into_iter().collect::<Float64Array>()));
    }
    fn i32(&mut self, name: &'static str, v: impl IntoIterator<Item = i32>) {
        self.push(name, Arc::new(Int32Array::from_iter_values(v)));
    }
    fn i64(&mut self, name: &'static str, v: impl IntoIterator<Item = i64>) {
        self.push(name, Arc::new(Int64Array::from_iter_values(v)));
    }
    fn bool(&mut self, name: &'static str, v: impl IntoIterator<Item = bool>) {
        self.push(
            name,
            Arc::new(v.into_iter().map(Some).collect::<BooleanArray>()),
        );
    }
    /// Dictionary column with a fixed dictionary `values` and keys into it.
    fn dict(
        &mut self,
        name: &'static str,
        values: &[&str],
        keys: impl IntoIterator<Item = i32>,
    ) -> Result<(), SinkError> {
        let keys = Int32Array::from_iter_values(keys);
        let values: ArrayRef = Arc::new(StringArray::from_iter_values(values.iter()));
        let a = DictionaryArray::<Int32Type>::try_new(keys, values)
            .map_err(|e| SinkError::format("parquet", format!("column {name}: {e}")))?;
        self.push(name, Arc::new(a));
        Ok(())
    }

    fn into_batch(self, schema: &SchemaRef) -> Result<RecordBatch, SinkError> {
        let mut by_name: BTreeMap<&str, ArrayRef> = BTreeMap::new();
        for (n, a) in self.0 {
            if by_name.insert(n, a).is_some() {
                return Err(SinkError::format(
                    "parquet",
                    format!("column {n} built twice"),
                ));
            }
        }
        let mut arrays = Vec::with_capacity(schema.fields().len());
        for f in schema.fields() {
            arrays.push(by_name.remove(f.name().as_str()).ok_or_else(|| {
                SinkError::format("parquet", format!("column {} was not built", f.name()))
            })?);
        }
        if let Some(n) = by_name.keys().next() {
            return Err(SinkError::format(
                "parquet",
                format!("column {n} is not in the schema"),
            ));
        }
        RecordBatch::try_new(schema.clone(), arrays).map_err(|e| SinkError::format("parquet", e))
    }
}

/// Writes the batches of one dataset file through an [`AtomicFile`].
struct PartWriter {
    path: PathBuf,
    schema: SchemaRef,
    writer: ArrowWriter<AtomicFile>,
}

impl PartWriter {
    fn create(
        root: &Path,
        pipeline: &Pipeline,
        dataset: &str,
        partition: &str,
        schema: SchemaRef,
    ) -> Result<PartWriter, SinkError> {
        let path = part_path(root, dataset, partition);
        let level = ZstdLevel::try_new(ZSTD_LEVEL).map_err(|e| parquet_error(&path, e))?;
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(level))
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .set_key_value_metadata(Some(key_values(pipeline, dataset, partition)?))
            .build();
        let file = AtomicFile::create(&path)?;
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(props))
            .map_err(|e| parquet_error(&path, e))?;
        Ok(PartWriter {
            path,
            schema,
            writer,
        })
    }

    fn write(&mut self, cols: Columns) -> Result<(), SinkError> {
        let batch = cols.into_batch(&self.schema)?;
        self.writer
            .write(&batch)
            .map_err(|e| parquet_error(&self.path, e))
    }

    fn commit(self) -> Result<(), SinkError> {
        let file = self
            .writer
            .into_inner()
            .map_err(|e| parquet_error(&self.path, e))?;
        file.commit()?;
        Ok(())
    }
}

fn sampling_key(s: &Sampling) -> i32 {
    match s {
        Sampling::Quadrature { .. } => 0,
        Sampling::MonteCarlo { .. } => 1,
    }
}

fn stop_key(r: StopReason) -> i32 {
    STOP_REASONS.iter().position(|&s| s == r).unwrap_or(0) as i32
}

fn stop_names() -> Vec<&'static str> {
    STOP_REASONS.iter().map(|s| s.as_str()).collect()
}

/// The `run` column of `rows` rows: the run id as a one-value dictionary.
fn push_run(cols: &mut Columns, pipeline: &Pipeline, rows: usize) -> Result<(), SinkError> {
    let id = crate::run_id::run_id(pipeline);
    cols.dict(
        RUN_COLUMN.name,
        &[id.as_str()],
        std::iter::repeat_n(0, rows),
    )
}

/// Case and member input columns for `rows`, where each row names its (case, member).
fn push_inputs(
    cols: &mut Columns,
    pipeline: &Pipeline,
    rows: &[(usize, &SlopeMember)],
) -> Result<(), SinkError> {
    let names: Vec<&str> = pipeline.cases.iter().map(|c| c.name.as_str()).collect();
    let case = |ci: usize| &pipeline.cases[ci];
    push_run(cols, pipeline, rows.len())?;
    cols.dict("case", &names, rows.iter().map(|(ci, _)| *ci as i32))?;
    cols.dict(
        "sampling",
        &SAMPLINGS,
        rows.iter().map(|(ci, _)| sampling_key(&case(*ci).sampling)),
    )?;
    cols.f64(
        "impact_speed_mps",
        rows.iter().map(|(ci, _)| case(*ci).impact_speed_mps),
    );
    cols.f64(
        "peakedness_n",
        rows.iter().map(|(ci, _)| case(*ci).peakedness_n),
    );
    cols.f64(
        "slope_sigma",
        rows.iter().map(|(ci, _)| case(*ci).slope_sigma),
    );
    cols.i32("member", rows.iter().map(|(_, m)| m.index as i32));
    cols.f64("slope_scaled", rows.iter().map(|(_, m)| m.slope_scaled));
    cols.f64("slope", rows.iter().map(|(_, m)| m.slope));
    cols.f64(
        "inclination_deg",
        rows.iter().map(|(_, m)| m.inclination_rad.to_degrees()),
    );
    cols.f64(
        "azimuth_deg",
        rows.iter().map(|(_, m)| m.azimuth_rad.to_degrees()),
    );
    cols.f64("weight", rows.iter().map(|(_, m)| m.weight));
    Ok(())
}

/// Members of this shard in run order, in chunks of at most about [`BATCH_ROWS`] rows.
fn member_chunks(result: &RunResult, rows_per_member: usize) -> Vec<Vec<&MemberResult>> {
    let per_chunk = (BATCH_ROWS / rows_per_member.max(1)).max(1);
    let all: Vec<&MemberResult> = result.cases.iter().flat_map(|c| c.members.iter()).collect();
    all.chunks(per_chunk).map(|c| c.to_vec()).collect()
}

fn write_drift(root: &Path, pipeline: &Pipeline, result: &RunResult) -> Result<String, SinkError> {
    let label = shard_label(result.shard);
    let schema = Arc::new(schema(&drift_columns()));
    let mut w = PartWriter::create(root, pipeline, DRIFT_DATASET, &label, schema)?;
    let depths = pipeline.depths_m();
    let water = pipeline.model.water_velocity_mps;
    let stops = stop_names();
    for chunk in member_chunks(result, depths.len()) {
        let mut inputs = Vec::new();
        let mut depth_m = Vec::new();
        let mut stop = Vec::new();
        let mut crossing: Vec<Option<CrossingSummary>> = Vec::new();
        for m in &chunk {
            for (d, &h) in depths.iter().enumerate() {
                inputs.push((m.case_index, &m.member));
                depth_m.push(h);
                stop.push(stop_key(m.stop_reason));
                crossing.push(
                    m.crossings
                        .get(d)
                        .copied()
                        .flatten()
                        .map(|c| c.summary(water)),
                );
            }
        }
        let mut cols = Columns::default();
        push_inputs(&mut cols, pipeline, &inputs)?;
        cols.f64("depth_m", depth_m.iter().copied());
        cols.bool("reached", crossing.iter().map(|c| c.is_some()));
        cols.dict("stop_reason", &stops, stop)?;
        for (i, (name, _, _, _, get)) in STATE_FIELDS.iter().enumerate() {
            cols.opt_f64(name, crossing.iter().map(|c| c.as_ref().map(get)));
            if i == R_FIELD {
                cols.opt_f64(
                    "r_over_h",
                    crossing
                        .iter()
                        .zip(&depth_m)
                        .map(|(c, h)| c.map(|c| c.r_m / h)),
                );
            }
        }
        w.write(cols)?;
    }
    w.commit()?;
    Ok(part_rel(DRIFT_DATASET, &label))
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn write_members(
    root: &Path,
    pipeline: &Pipeline,
    result: &RunResult,
) -> Result<String, SinkError> {
    let label = shard_label(result.shard);
    let schema = Arc::new(schema(&members_columns()));
    let mut w = PartWriter::create(root, pipeline, MEMBERS_DATASET, &label, schema)?;
    let water = pipeline.model.water_velocity_mps;
    let stops = stop_names();
    for chunk in member_chunks(result, 1) {
        let inputs: Vec<(usize, &SlopeMember)> =
            chunk.iter().map(|m| (m.case_index, &m.member)).collect();
        let finals: Vec<CrossingSummary> = chunk
            .iter()
            .map(|m| {
                DepthCrossing {
                    depth_m: -m.final_state[2],
                    t_s: m.t_final_s,
                    state: m.final_state,
                }
                .summary(water)
            })
            .collect();
        let mut cols = Columns::default();
        push_inputs(&mut cols, pipeline, &inputs)?;
        cols.dict(
            "stop_reason",
            &stops,
            chunk.iter().map(|m| stop_key(m.stop_reason)),
        )?;
        cols.bool(
            "failed",
            chunk.iter().map(|m| m.stop_reason.is_quarantined()),
        );
        cols.i32(
            "depths_reached",
            chunk
                .iter()
                .map(|m| m.crossings.iter().filter(|c| c.is_some()).count() as i32),
        );
        cols.opt_f64("final_depth_m", finals.iter().map(|f| finite(-f.z_m)));
        for (_, name, _, _, get) in STATE_FIELDS {
            cols.opt_f64(name, finals.iter().map(|f| finite(get(f))));
        }
        let count = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
        cols.i64(
            "steps_accepted",
            chunk.iter().map(|m| count(m.steps_accepted)),
        );
        cols.i64(
            "steps_rejected",
            chunk.iter().map(|m| count(m.steps_rejected)),
        );
        cols.i64(
            "rhs_evaluations",
            chunk.iter().map(|m| count(m.rhs_evaluations)),
        );
        w.write(cols)?;
    }
    w.commit()?;
    Ok(part_rel(MEMBERS_DATASET, &label))
}

/// Write this shard's `drift/` and `members/` files; returns their paths relative to `root`.
pub fn write_shard(
    root: &Path,
    pipeline: &Pipeline,
    result: &RunResult,
) -> Result<Vec<String>, SinkError> {
    Ok(vec![
        write_drift(root, pipeline, result)?,
        write_members(root, pipeline, result)?,
    ])
}

/// Write `stats/shard=all/part-0.parquet` from the run's summary (so `stats/` and
/// `summary.json` hold the same numbers by construction); returns its relative path.
pub fn write_stats(
    root: &Path,
    pipeline: &Pipeline,
    summary: &Summary,
) -> Result<String, SinkError> {
    let schema = Arc::new(schema(&stats_columns()));
    let mut w = PartWriter::create(root, pipeline, STATS_DATASET, STATS_PARTITION, schema)?;
    let names: Vec<&str> = summary.cases.iter().map(|c| c.name.as_str()).collect();
    let rows: Vec<(
        usize,
        &crate::summary::CaseSummary,
        &crate::summary::DepthSummary,
    )> = summary
        .cases
        .iter()
        .enumerate()
        .flat_map(|(ci, c)| c.depths.iter().map(move |d| (ci, c, d)))
        .collect();
    let sampling = |s: &str| SAMPLINGS.iter().position(|&x| x == s).unwrap_or(0) as i32;
    let mut cols = Columns::default();
    push_run(&mut cols, pipeline, rows.len())?;
    cols.dict("case", &names, rows.iter().map(|(ci, _, _)| *ci as i32))?;
    cols.dict(
        "sampling",
        &SAMPLINGS,
        rows.iter().map(|(_, c, _)| sampling(&c.sampling)),
    )?;
    cols.f64(
        "impact_speed_mps",
        rows.iter().map(|(_, c, _)| c.impact_speed_mps),
    );
    cols.f64("peakedness_n", rows.iter().map(|(_, c, _)| c.peakedness_n));
    cols.f64("slope_sigma", rows.iter().map(|(_, c, _)| c.slope_sigma));
    cols.i32("members", rows.iter().map(|(_, c, _)| c.members as i32));
    cols.i32(
        "failed_members",
        rows.iter().map(|(_, c, _)| c.failed_members as i32),
    );
    cols.opt_f64(
        "covered_probability",
        rows.iter().map(|(_, c, _)| c.covered_probability),
    );
    cols.f64("depth_m", rows.iter().map(|(_, _, d)| d.depth_m));
    cols.i32("reached", rows.iter().map(|(_, _, d)| d.reached as i32));
    cols.i32("excluded", rows.iter().map(|(_, _, d)| d.excluded as i32));
    cols.f64(
        "excluded_probability",
        rows.iter().map(|(_, _, d)| d.excluded_probability),
    );
    cols.opt_f64("q05_m", rows.iter().map(|(_, _, d)| d.q05_m));
    cols.opt_f64("q50_m", rows.iter().map(|(_, _, d)| d.q50_m));
    cols.opt_f64("q95_m", rows.iter().map(|(_, _, d)| d.q95_m));
    cols.opt_f64("mean_m", rows.iter().map(|(_, _, d)| d.mean_m));
    cols.opt_f64("std_m", rows.iter().map(|(_, _, d)| d.std_m));
    cols.opt_f64("skewness", rows.iter().map(|(_, _, d)| d.skewness));
    cols.f64(
        "clearance_radius_m",
        rows.iter().map(|_| summary.clearance_radius_m),
    );
    cols.opt_f64(
        "p_within_clearance",
        rows.iter().map(|(_, _, d)| d.p_within_clearance),
    );
    const CI: [(&str, &str); 3] = [
        ("q05_ci_low_m", "q05_ci_high_m"),
        ("q50_ci_low_m", "q50_ci_high_m"),
        ("q95_ci_low_m", "q95_ci_high_m"),
    ];
    for (k, (lo, hi)) in CI.iter().enumerate() {
        cols.opt_f64(
            lo,
            rows.iter()
                .map(|(_, _, d)| d.quantile_ci_m.map(|ci| ci[k].0)),
        );
        cols.opt_f64(
            hi,
            rows.iter()
                .map(|(_, _, d)| d.quantile_ci_m.map(|ci| ci[k].1)),
        );
    }
    w.write(cols)?;
    w.commit()?;
    Ok(part_rel(STATS_DATASET, STATS_PARTITION))
}

/// The files of one dataset partition directory, with the shard parsed from `shard=K-of-N`.
#[derive(Debug, Clone)]
pub struct PartitionFile {
    pub path: PathBuf,
    /// The partition value (`00000-of-00001`, or `all`).
    pub partition: String,
    /// The shard it names, when it names one.
    pub shard: Option<Shard>,
}

/// Every `root/dataset/shard=*/part-0.parquet`, sorted by partition value.
pub fn partition_files(root: &Path, dataset: &str) -> Result<Vec<PartitionFile>, SinkError> {
    let dir = root.join(dataset);
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for entry in fs::read_dir(&dir).map_err(|e| SinkError::io(&dir, e))? {
        let entry = entry.map_err(|e| SinkError::io(&dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(value) = partition_of_dir(&name) else {
            continue;
        };
        let path = entry.path().join(PART_FILE);
        if path.is_file() {
            out.push(PartitionFile {
                shard: parse_shard_label(value),
                partition: value.to_string(),
                path,
            });
        }
    }
    out.sort_by(|a, b| a.partition.cmp(&b.partition));
    Ok(out)
}

/// Read every row of one Parquet file.
pub fn read_file(path: &Path) -> Result<(SchemaRef, Vec<RecordBatch>), SinkError> {
    let file = File::open(path).map_err(|e| SinkError::io(path, e))?;
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| parquet_error(path, e))?;
    let schema = builder.schema().clone();
    let reader = builder.build().map_err(|e| parquet_error(path, e))?;
    let batches = reader
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| parquet_error(path, e))?;
    Ok((schema, batches))
}

/// One drift sample: what the statistics need of a `drift/` row.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftSample {
    pub case: String,
    pub member: u32,
    pub depth_m: f64,
    pub reached: bool,
    pub stop_reason: String,
    /// Null (None) when the depth was not reached.
    pub r_m: Option<f64>,
}

/// The `drift/` dataset of an output directory: every shard file found, and its rows.
#[derive(Debug, Clone)]
pub struct DriftDataset {
    pub files: Vec<PartitionFile>,
    pub schema: Option<SchemaRef>,
    /// Batches of every file, in file (partition) order.
    pub batches: Vec<RecordBatch>,
}

impl DriftDataset {
    pub fn num_rows(&self) -> usize {
        self.batches.iter().map(|b| b.num_rows()).sum()
    }

    /// The shards whose files were found.
    pub fn shards(&self) -> Vec<Shard> {
        self.files.iter().filter_map(|f| f.shard).collect()
    }

    /// Every row's (case, member, depth, reached, stop reason, drift).
    pub fn samples(&self) -> Result<Vec<DriftSample>, SinkError> {
        let mut out = Vec::with_capacity(self.num_rows());
        for b in &self.batches {
            let case = strings(b, "case")?;
            let stop = strings(b, "stop_reason")?;
            let member = column(b, "member")?
                .as_primitive_opt::<Int32Type>()
                .ok_or_else(|| type_error("member", "int32"))?;
            let depth = f64_column(b, "depth_m")?;
            let r = f64_column(b, "r_m")?;
            let reached = column(b, "reached")?
                .as_boolean_opt()
                .ok_or_else(|| type_error("reached", "bool"))?;
            for i in 0..b.num_rows() {
                let m = member.value(i);
                out.push(DriftSample {
                    case: case[i].clone(),
                    member: u32::try_from(m).map_err(|_| {
                        SinkError::format("parquet", format!("drift: negative member index {m}"))
                    })?,
                    depth_m: depth.value(i),
                    reached: reached.value(i),
                    stop_reason: stop[i].clone(),
                    r_m: r.is_valid(i).then(|| r.value(i)),
                });
            }
        }
        Ok(out)
    }
}

fn type_error(name: &str, expected: &str) -> SinkError {
    SinkError::format("parquet", format!("drift: column {name} is not {expected}"))
}

fn column<'a>(b: &'a RecordBatch, name: &str) -> Result<&'a ArrayRef, SinkError> {
    b.column_by_name(name)
        .ok_or_else(|| SinkError::format("parquet", format!("drift: no column {name}")))
}

fn f64_column<'a>(
    b: &'a RecordBatch,
    name: &str,
) -> Result<&'a arrow_array::PrimitiveArray<Float64Type>, SinkError> {
    column(b, name)?
        .as_primitive_opt::<Float64Type>()
        .ok_or_else(|| type_error(name, "float64"))
}

/// A string column (dictionary-encoded or plain) as owned strings.
fn strings(b: &RecordBatch, name: &str) -> Result<Vec<String>, SinkError> {
    let a = column(b, name)?;
    if let Some(d) = a.as_dictionary_opt::<Int32Type>() {
        let values = d
            .values()
            .as_string_opt::<i32>()
            .ok_or_else(|| type_error(name, "a string dictionary"))?;
        return Ok(d
            .keys()
            .iter()
            .map(|k| {
                k.map(|k| values.value(k as usize).to_string())
                    .unwrap_or_default()
            })
            .collect());
    }
    let s = a
        .as_string_opt::<i32>()
        .ok_or_else(|| type_error(name, "a string"))?;
    Ok(s.iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

/// Read the whole `drift/` dataset of `root` (every `drift/shard=*/part-0.parquet`).
pub fn read_drift(root: &Path) -> Result<DriftDataset, SinkError> {
    let files = partition_files(root, DRIFT_DATASET)?;
    let mut schema = None;
    let mut batches = Vec::new();
    for f in &files {
        let (s, b) = read_file(&f.path)?;
        schema.get_or_insert(s);
        batches.extend(b);
    }
    Ok(DriftDataset {
        files,
        schema,
        batches,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_names_are_unique_and_carry_docs() {
        for cols in [drift_columns(), members_columns(), stats_columns()] {
            let mut names: Vec<&str> = cols.iter().map(|c| c.name).collect();
            let n = names.len();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), n, "duplicate column names");
            assert!(cols.iter().all(|c| !c.doc.is_empty()));
            assert!(
                !names.contains(&crate::layout::PARTITION_KEY),
                "partition key stored as a column"
            );
        }
    }
}
