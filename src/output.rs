//! The output directory of a run: its layout, the refusal to mix pipelines, resume, the manifest,
//! and the order in which the sinks run.
//!
//! ```text
//! OUT/
//!   pipeline.toml                  the pipeline text (identifies the run; shards must agree)
//!   manifest.json                  merged view of manifests/ (hash, seed, version, shards, timings, failures)
//!   manifests/shard-K-of-N.json    one per completed shard: its presence means "done, skip on rerun"
//!   summary.json, report.md, figures/   whole-run products (single process, or `wavestrike stats`)
//!   drift/shard=K-of-N/part-0.parquet, members/shard=K-of-N/…, stats/shard=all/…
//!   mcap/<case>.shard-K-of-N.mcap
//!   clearance/shard=all/part-0.parquet, figures/clearance-*.{png,svg}   sweeps only (whole run)
//! ```
//! Every file is written under a temporary name and renamed when complete, so a killed run leaves
//! no incomplete file under a final name, and a shard's files are named by the shard alone so
//! concurrent shards on shared storage never write the same file.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::Pipeline;
use crate::pipeline::{RunResult, Shard};
use crate::report::{self, CaseDrifts, DriftTable};
use crate::sinks::atomic::write_atomic;
use crate::sinks::parquet;
use crate::sinks::summary::{CaseInput, Summary};
use crate::sinks::SinkError;

/// Name of the copy of the pipeline text in an output directory.
pub const PIPELINE_FILE: &str = "pipeline.toml";
pub const MANIFEST_FILE: &str = "manifest.json";
pub const MANIFEST_DIR: &str = "manifests";
pub const SUMMARY_FILE: &str = "summary.json";
/// Everything `--force` may remove (nothing else in the directory is touched).
pub const OWNED_ENTRIES: &[&str] = &[
    PIPELINE_FILE,
    MANIFEST_FILE,
    MANIFEST_DIR,
    SUMMARY_FILE,
    "report.md",
    "figures",
    "drift",
    "members",
    "stats",
    "mcap",
    "clearance",
];

/// Errors preparing or writing the output directory.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The directory holds another pipeline's results.
    #[error("{0}")]
    Conflict(String),
    #[error(transparent)]
    Sink(#[from] SinkError),
    #[error("{path}: {message}")]
    Read { path: PathBuf, message: String },
    /// The drift samples on disk do not cover the run (shards missing, rows missing).
    #[error("{0}")]
    Incomplete(String),
    /// A shard request that fits neither its own count nor the run in the directory.
    #[error("{0}")]
    BadShard(String),
}

/// `shard=K-of-N` label used in file and directory names.
pub fn shard_label(shard: Shard) -> String {
    format!("{:05}-of-{:05}", shard.index, shard.count)
}

/// A prepared output directory.
#[derive(Debug, Clone)]
pub struct OutputDir {
    pub root: PathBuf,
    pub shard: Shard,
    /// This shard's manifest already exists for the same pipeline: nothing to do.
    pub already_complete: bool,
}

impl OutputDir {
    /// Create `root` if needed, refuse a directory of another pipeline (unless `force`), and
    /// record the pipeline text. Call only after the pipeline validated.
    pub fn prepare(
        root: &Path,
        pipeline: &Pipeline,
        shard: Shard,
        force: bool,
    ) -> Result<OutputDir, OutputError> {
        let existing = root.join(PIPELINE_FILE);
        if existing.exists() {
            let text = fs::read_to_string(&existing).map_err(|e| OutputError::Read {
                path: existing.clone(),
                message: e.to_string(),
            })?;
            if text != pipeline.source_toml {
                if !force {
                    return Err(OutputError::Conflict(format!(
                        "{} already holds results of another pipeline (its {PIPELINE_FILE} differs from {}); refusing to mix results: choose another --out, or pass --force to replace them",
                        root.display(),
                        pipeline.source_name
                    )));
                }
                for entry in OWNED_ENTRIES {
                    let p = root.join(entry);
                    if p.is_dir() {
                        fs::remove_dir_all(&p).map_err(|e| SinkError::io(&p, e))?;
                    } else if p.exists() {
                        fs::remove_file(&p).map_err(|e| SinkError::io(&p, e))?;
                    }
                }
            }
        }
        fs::create_dir_all(root).map_err(|e| SinkError::io(root, e))?;
        if !existing.exists() {
            write_atomic(&existing, pipeline.source_toml.as_bytes())?;
        }
        let already_complete = !force && shard_manifest_path(root, shard).is_file();
        Ok(OutputDir {
            root: root.to_path_buf(),
            shard,
            already_complete,
        })
    }

    pub fn path(&self, rel: &str) -> PathBuf {
        self.root.join(rel)
    }
}

/// The shard counts of the runs whose files are already in `root`, each with one file that shows
/// it: shard manifests (`manifests/shard-K-of-N.json`), drift and members partitions
/// (`shard=K-of-N/`) and MCAP files (`*.shard-K-of-N.mcap`). Hidden temporaries do not count.
pub fn recorded_shard_counts(
    root: &Path,
) -> Result<std::collections::BTreeMap<u32, String>, OutputError> {
    let mut counts = std::collections::BTreeMap::new();
    let places: [(&str, fn(&str) -> Option<&str>); 4] = [
        (MANIFEST_DIR, |n| {
            n.strip_prefix("shard-")?.strip_suffix(".json")
        }),
        (parquet::DRIFT_DATASET, |n| n.strip_prefix("shard=")),
        (parquet::MEMBERS_DATASET, |n| n.strip_prefix("shard=")),
        (crate::sinks::mcap::DIR, |n| {
            n.strip_suffix(".mcap")?
                .rsplit_once(".shard-")
                .map(|(_, l)| l)
        }),
    ];
    for (dir, label_of) in places {
        let path = root.join(dir);
        if !path.is_dir() {
            continue;
        }
        for entry in fs::read_dir(&path).map_err(|e| SinkError::io(&path, e))? {
            let name = entry
                .map_err(|e| SinkError::io(&path, e))?
                .file_name()
                .to_string_lossy()
                .into_owned();
            if name.starts_with('.') {
                continue;
            }
            if let Some(shard) = label_of(&name).and_then(parquet::parse_shard_label) {
                counts
                    .entry(shard.count)
                    .or_insert_with(|| format!("{dir}/{name}"));
            }
        }
    }
    Ok(counts)
}

/// What [`join_run_shape`] decided.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShapeDecision {
    pub shard: Shard,
    /// Set when the requested count was replaced by the run's: why (for stderr).
    pub note: Option<String>,
}

/// Make a shard request fit the run already in `root`, so that a task never starts a run of
/// another shape there.
///
/// Applies only when `root` holds this same pipeline (another pipeline is refused or replaced by
/// [`OutputDir::prepare`]). If the directory's files are of a run of N shards:
/// - a count from `--shard-count` or the default whole run must equal N, else bad input;
/// - a count from a scheduler's environment is only that array's size (a partial or resubmitted
///   array, `--array=2`, reports 1): the task joins the run as shard K of N if K < N.
pub fn join_run_shape(
    root: &Path,
    pipeline: &Pipeline,
    request: &crate::cli::ShardRequest,
) -> Result<ShapeDecision, OutputError> {
    use crate::cli::ShardCountSource;
    let unchanged = || match &request.range_error {
        Some(e) => Err(OutputError::BadShard(e.0.clone())),
        None => Ok(ShapeDecision {
            shard: request.shard,
            note: None,
        }),
    };
    let existing = root.join(PIPELINE_FILE);
    match fs::read_to_string(&existing) {
        Ok(text) if text == pipeline.source_toml => {}
        _ => return unchanged(),
    }
    let counts = recorded_shard_counts(root)?;
    let wanted = request.shard.count;
    if counts.is_empty() || counts.contains_key(&wanted) {
        return unchanged();
    }
    let (&run_count, evidence) = counts.iter().next_back().expect("not empty");
    let index = request.shard.index;
    let refuse = |why: String| {
        OutputError::Conflict(format!(
            "{} holds a run of {run_count} shard(s) of this pipeline ({evidence}); {why} would start a run of another shape there: pass --shard-count {run_count} to join it, or choose another --out",
            root.display()
        ))
    };
    match &request.count_source {
        ShardCountSource::Environment(var) if index < run_count => Ok(ShapeDecision {
            shard: Shard {
                index,
                count: run_count,
            },
            note: Some(format!(
                "wavestrike: {var} = {wanted} is this array's size, not the run's: joining the run of {run_count} shards in {} as shard {index} of {run_count}",
                root.display()
            )),
        }),
        ShardCountSource::Environment(var) => Err(refuse(format!(
            "shard {index} of {wanted} (from {var})"
        ))),
        source => Err(refuse(format!(
            "shard {index} of {wanted} ({})",
            source.describe()
        ))),
    }
}

/// Where a shard's manifest lives.
pub fn shard_manifest_path(root: &Path, shard: Shard) -> PathBuf {
    root.join(MANIFEST_DIR)
        .join(format!("shard-{}.json", shard_label(shard)))
}

/// A quarantined member: it stopped before the deepest depth (numerical failure, time limit, speed stall).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FailedMember {
    pub case: String,
    pub member: u32,
    pub reason: String,
    pub t_s: f64,
}

/// One shard's record (also the whole run's, with count 1).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShardManifest {
    pub pipeline: String,
    pub pipeline_sha256: String,
    pub seed: u64,
    pub crate_version: String,
    pub shard_index: u32,
    pub shard_count: u32,
    pub members_integrated: u64,
    /// Distinct integrations behind those members: members of different cases that enter the
    /// water in the same state (e.g. cases differing only in the peakedness n) share one.
    #[serde(default)]
    pub trajectories_integrated: u64,
    pub steps_accepted: u64,
    pub failed_members: Vec<FailedMember>,
    /// Wall-clock seconds per stage (slope sampling, integration, slicing, statistics, each sink).
    pub timings_s: Vec<(String, f64)>,
    pub threads: usize,
    pub host: String,
    pub finished_at_unix_s: u64,
    pub files: Vec<String>,
}

/// `manifest.json`: the merged view of every completed shard.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub pipeline: String,
    pub pipeline_sha256: String,
    pub seed: u64,
    pub crate_version: String,
    pub shard_count: u32,
    pub shards_completed: Vec<u32>,
    pub complete: bool,
    pub members_integrated: u64,
    pub failed_members: Vec<FailedMember>,
    pub shards: Vec<ShardManifest>,
}

/// Read every shard manifest of `root` and write the merged `manifest.json`.
pub fn write_merged_manifest(root: &Path, pipeline: &Pipeline) -> Result<Manifest, OutputError> {
    let dir = root.join(MANIFEST_DIR);
    let mut shards = Vec::new();
    if dir.is_dir() {
        let mut paths: Vec<PathBuf> = fs::read_dir(&dir)
            .map_err(|e| SinkError::io(&dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        paths.sort();
        for p in paths {
            let text = fs::read_to_string(&p).map_err(|e| OutputError::Read {
                path: p.clone(),
                message: e.to_string(),
            })?;
            let m: ShardManifest = serde_json::from_str(&text).map_err(|e| OutputError::Read {
                path: p.clone(),
                message: e.to_string(),
            })?;
            if m.pipeline_sha256 == pipeline.hash() {
                shards.push(m);
            }
        }
    }
    let shard_count = shards.iter().map(|s| s.shard_count).max().unwrap_or(1);
    let mut completed: Vec<u32> = shards
        .iter()
        .filter(|s| s.shard_count == shard_count)
        .map(|s| s.shard_index)
        .collect();
    completed.sort_unstable();
    completed.dedup();
    let manifest = Manifest {
        pipeline: pipeline.name().to_string(),
        pipeline_sha256: pipeline.hash(),
        seed: pipeline.file.seed,
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        shard_count,
        complete: completed.len() as u32 == shard_count,
        shards_completed: completed,
        members_integrated: shards.iter().map(|s| s.members_integrated).sum(),
        failed_members: shards
            .iter()
            .flat_map(|s| s.failed_members.clone())
            .collect(),
        shards,
    };
    let mut text = serde_json::to_string_pretty(&manifest)
        .map_err(|e| SinkError::format("manifest.json", e))?;
    text.push('\n');
    write_atomic(&root.join(MANIFEST_FILE), text.as_bytes())?;
    Ok(manifest)
}

/// What the command prints after a run.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    /// Per-case quantile table (stdout).
    pub table: String,
    /// One-line account (stderr).
    pub footer: String,
}

/// Times one sink and records it.
pub struct SinkClock<'a> {
    timings: &'a mut Vec<(String, f64)>,
}

impl SinkClock<'_> {
    fn time<T>(
        &mut self,
        name: &str,
        f: impl FnOnce() -> Result<T, OutputError>,
    ) -> Result<T, OutputError> {
        let t = Instant::now();
        let r = f()?;
        self.timings
            .push((format!("sink:{name}"), t.elapsed().as_secs_f64()));
        Ok(r)
    }
}

fn failed_members(pipeline: &Pipeline, result: &RunResult) -> Vec<FailedMember> {
    result
        .cases
        .iter()
        .flat_map(|c| c.members.iter())
        .filter(|m| m.stop_reason.is_quarantined())
        .map(|m| FailedMember {
            case: pipeline.cases[m.case_index].name.clone(),
            member: m.member.index,
            reason: m.stop_reason.as_str().to_string(),
            t_s: m.t_final_s,
        })
        .collect()
}

/// Write every enabled output of a run (or shard) into `dir`, then its manifest.
pub fn write_run(
    dir: &OutputDir,
    pipeline: &Pipeline,
    result: RunResult,
) -> Result<RunReport, OutputError> {
    let mut timings: Vec<(String, f64)> = vec![
        ("slope_sampling".into(), result.timings.slope_sampling_s),
        ("integration".into(), result.timings.integration_s),
        ("slicing".into(), result.timings.slicing_s),
        ("statistics".into(), result.timings.statistics_s),
    ];
    let mut files = Vec::new();
    let mut clock = SinkClock {
        timings: &mut timings,
    };
    let failed = failed_members(pipeline, &result);

    let mut table = String::new();
    let mut whole_summary = None;
    if result.shard.is_whole_run() {
        let inputs: Vec<CaseInput> = result
            .cases
            .iter()
            .enumerate()
            .map(|(ci, c)| CaseInput {
                case_index: ci,
                members: c.members.len() as u32,
                failed_members: c
                    .members
                    .iter()
                    .filter(|m| m.stop_reason.is_quarantined())
                    .count() as u32,
                covered_probability: c.ensemble.covered_probability,
                statistics: &c.statistics,
            })
            .collect();
        let summary = Summary::build(pipeline, &inputs);
        clock.time("summary", || Ok(summary.write(&dir.path(SUMMARY_FILE))?))?;
        files.push(SUMMARY_FILE.to_string());
        table = summary.table();
        let outputs = &pipeline.file.outputs;
        if outputs.report || outputs.figures {
            let depths = pipeline.depths_m().len();
            let tables: Vec<DriftTable> = result
                .cases
                .iter()
                .map(|c| DriftTable::from_case(c, depths))
                .collect();
            let drifts: Vec<CaseDrifts> = tables
                .iter()
                .zip(&result.cases)
                .enumerate()
                .map(|(ci, (t, c))| t.view(ci, &c.ensemble))
                .collect();
            if outputs.report {
                files.extend(clock.time("report", || {
                    Ok(report::write_report(
                        &dir.root, pipeline, &summary, &drifts,
                    )?)
                })?);
            }
            if outputs.figures {
                files.extend(clock.time("figures", || {
                    Ok(report::write_figures(
                        &dir.root, pipeline, &summary, &drifts,
                    )?)
                })?);
            }
        }
        if pipeline.file.sweep.is_some() {
            let stats: Vec<&[_]> = result.cases.iter().map(|c| &c.statistics[..]).collect();
            files.extend(clearance_outputs(dir, pipeline, &stats, &mut clock)?);
        }
        whole_summary = Some(summary);
    }
    if pipeline.file.outputs.parquet {
        clock.time("parquet", || {
            files.extend(parquet::write_shard(&dir.root, pipeline, &result)?);
            if let Some(summary) = &whole_summary {
                files.push(parquet::write_stats(&dir.root, pipeline, summary)?);
            }
            Ok(())
        })?;
    }

    if pipeline.file.outputs.mcap.enabled {
        let written = clock.time(crate::sinks::mcap::SINK_NAME, || {
            Ok(crate::sinks::mcap::write_run(&dir.root, pipeline, &result)?)
        })?;
        files.extend(written.into_iter().map(|f| f.file));
    }

    let manifest = ShardManifest {
        pipeline: pipeline.name().to_string(),
        pipeline_sha256: pipeline.hash(),
        seed: pipeline.file.seed,
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        shard_index: result.shard.index,
        shard_count: result.shard.count,
        members_integrated: result.members_integrated,
        trajectories_integrated: result.trajectories_integrated,
        steps_accepted: result.steps_accepted,
        failed_members: failed.clone(),
        timings_s: timings,
        threads: rayon::current_num_threads(),
        host: hostname(),
        finished_at_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        files,
    };
    let mut text =
        serde_json::to_string_pretty(&manifest).map_err(|e| SinkError::format("manifest", e))?;
    text.push('\n');
    check_pipeline_file(&dir.root, pipeline)?;
    write_atomic(&shard_manifest_path(&dir.root, dir.shard), text.as_bytes())?;
    let merged = write_merged_manifest(&dir.root, pipeline)?;
    let footer = format!(
        "wavestrike: {} members integrated ({} distinct trajectories, {} failed) in {:.2} s; shard {} of {}; {} of {} shards complete; outputs in {}",
        result.members_integrated,
        result.trajectories_integrated,
        failed.len(),
        result.timings.integration_s,
        dir.shard.index,
        dir.shard.count,
        merged.shards_completed.len(),
        merged.shard_count,
        dir.root.display()
    );
    Ok(RunReport { table, footer })
}

/// The `clearance` dataset and, when figures are on, its figures (sweeps, whole run).
pub fn clearance_outputs(
    dir: &OutputDir,
    pipeline: &Pipeline,
    statistics: &[&[crate::stats::DriftStatistics]],
    clock: &mut SinkClock,
) -> Result<Vec<String>, OutputError> {
    use crate::sinks::{clearance, clearance_figures};
    let rows = clearance::build_rows(pipeline, statistics);
    clock.time("clearance", || {
        Ok(clearance::write(&dir.root, pipeline, &rows)?)
    })?;
    let mut files = vec![clearance::PART_PATH.to_string()];
    if pipeline.file.outputs.figures {
        files.extend(clock.time("clearance_figures", || {
            Ok(clearance_figures::write_figures(
                &dir.root, pipeline, &rows,
            )?)
        })?);
    }
    Ok(files)
}

/// Recompute the whole-run products of `root` from the drift samples on disk: `summary.json`,
/// `stats/` and the merged manifest, exactly as a single-process run writes them.
///
/// Works from the drift files of a whole run or of every shard of a sharded one; a member absent
/// from every file is a shard that has not run yet, and the error names those shards.
pub fn recompute_stats(root: &Path) -> Result<RunReport, OutputError> {
    let p = root.join(PIPELINE_FILE);
    let pipeline = Pipeline::from_path(&p).map_err(|e| OutputError::Read {
        path: p.clone(),
        message: e.to_string(),
    })?;
    let table = parquet::read_drift(root)?;
    if table.files.is_empty() {
        return Err(OutputError::Incomplete(format!(
            "{} holds no drift samples ({}/shard=*/{}): run the pipeline with [outputs] parquet = true first",
            root.display(),
            parquet::DRIFT_DATASET,
            parquet::PART_FILE
        )));
    }
    let cases = drift_from_disk(&pipeline, &table)?;
    let inputs: Vec<CaseInput> = cases
        .iter()
        .enumerate()
        .map(|(ci, c)| CaseInput {
            case_index: ci,
            members: c.members,
            failed_members: c.failed_members,
            covered_probability: c.covered_probability,
            statistics: &c.statistics,
        })
        .collect();
    let summary = Summary::build(&pipeline, &inputs);
    summary.write(&root.join(SUMMARY_FILE))?;
    parquet::write_stats(root, &pipeline, &summary)?;
    let drifts: Vec<CaseDrifts> = cases
        .iter()
        .enumerate()
        .map(|(ci, c)| c.drift.view(ci, &c.ensemble))
        .collect();
    report::write_all(root, &pipeline, &summary, &drifts)?;
    if pipeline.file.sweep.is_some() {
        let stats: Vec<&[_]> = cases.iter().map(|c| &c.statistics[..]).collect();
        let dir = OutputDir {
            root: root.to_path_buf(),
            shard: Shard::default(),
            already_complete: false,
        };
        let mut timings = Vec::new();
        let mut clock = SinkClock {
            timings: &mut timings,
        };
        clearance_outputs(&dir, &pipeline, &stats, &mut clock)?;
    }
    let merged = write_merged_manifest(root, &pipeline)?;
    let footer = format!(
        "wavestrike stats: {} drift rows from {} shard file(s) of `{}` ({} of {} shard manifests complete); wrote {SUMMARY_FILE}, {}/, the report and figures in {}",
        table.num_rows(),
        table.files.len(),
        pipeline.name(),
        merged.shards_completed.len(),
        merged.shard_count,
        parquet::STATS_DATASET,
        root.display()
    );
    Ok(RunReport {
        table: summary.table(),
        footer,
    })
}

/// One case rebuilt from the drift samples.
struct CaseFromDisk {
    ensemble: crate::pipeline::CaseEnsemble,
    drift: DriftTable,
    members: u32,
    failed_members: u32,
    covered_probability: Option<f64>,
    statistics: Vec<crate::stats::DriftStatistics>,
}

/// Put every member's drift back at its (case, member, depth) and compute the statistics.
fn drift_from_disk(
    pipeline: &Pipeline,
    table: &parquet::DriftTable,
) -> Result<Vec<CaseFromDisk>, OutputError> {
    use crate::integrate::StopReason;
    use crate::pipeline::{case_ensemble, case_statistics};

    let bad = |msg: String| OutputError::Incomplete(format!("drift/: {msg}"));
    let shards = table.shards();
    if shards.len() != table.files.len() {
        let odd: Vec<&str> = table
            .files
            .iter()
            .filter(|f| f.shard.is_none())
            .map(|f| f.partition.as_str())
            .collect();
        return Err(bad(format!(
            "partitions {odd:?} are not shard labels K-of-N"
        )));
    }
    let count = shards[0].count;
    if let Some(s) = shards.iter().find(|s| s.count != count) {
        return Err(bad(format!(
            "files of runs with different shard counts ({} and {}) are mixed",
            count, s.count
        )));
    }
    let depths = pipeline.depths_m();
    let ensembles: Vec<_> = pipeline.cases.iter().map(case_ensemble).collect();
    // drift[case][depth][member]: None = no row yet; Some(r) = the row's drift (None if unreached).
    let mut drift: Vec<Vec<Vec<Option<Option<f64>>>>> = ensembles
        .iter()
        .map(|e| vec![vec![None; e.members.len()]; depths.len()])
        .collect();
    let mut failed: Vec<Vec<bool>> = ensembles
        .iter()
        .map(|e| vec![false; e.members.len()])
        .collect();
    for s in table.samples()? {
        let ci = pipeline
            .cases
            .iter()
            .position(|c| c.name == s.case)
            .ok_or_else(|| bad(format!("case `{}` is not in {PIPELINE_FILE}", s.case)))?;
        let d = depths.iter().position(|&h| h == s.depth_m).ok_or_else(|| {
            bad(format!(
                "depth {} m of case `{}` is not in {PIPELINE_FILE}",
                s.depth_m, s.case
            ))
        })?;
        let m = s.member as usize;
        let slot = drift[ci][d]
            .get_mut(m)
            .ok_or_else(|| bad(format!("case `{}` has no member {}", s.case, s.member)))?;
        if slot.is_some() {
            return Err(bad(format!(
                "member {} of case `{}` at {} m appears twice",
                s.member, s.case, s.depth_m
            )));
        }
        if s.reached != s.r_m.is_some() {
            return Err(bad(format!(
                "member {} of case `{}` at {} m: reached = {} but r_m is {}",
                s.member,
                s.case,
                s.depth_m,
                s.reached,
                if s.r_m.is_some() { "set" } else { "null" }
            )));
        }
        *slot = Some(s.r_m);
        let reason: StopReason =
            serde_json::from_value(serde_json::Value::String(s.stop_reason.clone()))
                .map_err(|_| bad(format!("unknown stop_reason `{}`", s.stop_reason)))?;
        failed[ci][m] |= reason.is_quarantined();
    }

    // Rows missing: name the shards that own them and have not written their file.
    let present: std::collections::BTreeSet<u32> = shards.iter().map(|s| s.index).collect();
    let mut missing_rows = 0u64;
    let mut first_missing = None;
    let mut owners = std::collections::BTreeSet::new();
    let mut ordinal = 0u64;
    for (ci, by_depth) in drift.iter().enumerate() {
        for m in 0..ensembles[ci].members.len() {
            let absent = by_depth.iter().filter(|row| row[m].is_none()).count();
            if absent > 0 {
                missing_rows += absent as u64;
                first_missing.get_or_insert((ci, m));
                owners.insert((ordinal % count as u64) as u32);
            }
            ordinal += 1;
        }
    }
    if missing_rows > 0 {
        let not_run: Vec<String> = owners
            .iter()
            .filter(|i| !present.contains(i))
            .map(|&index| shard_label(Shard { index, count }))
            .collect();
        let (ci, m) = first_missing.unwrap_or((0, 0));
        return Err(if !not_run.is_empty() {
            OutputError::Incomplete(format!(
                "drift samples of {} of {count} shard(s) are missing: shard {} (found {} of {count}); run the missing shards (wavestrike run PIPELINE --shard-index K --shard-count {count}), then wavestrike stats again",
                not_run.len(),
                not_run.join(", "),
                present.len()
            ))
        } else {
            bad(format!(
                "every shard's file is present but {missing_rows} row(s) are missing (first: member {m} of case `{}`); the files are damaged: rerun with --force",
                pipeline.cases[ci].name
            ))
        });
    }

    Ok(ensembles
        .iter()
        .enumerate()
        .map(|(ci, e)| {
            let by_depth: Vec<Vec<Option<f64>>> = drift[ci]
                .iter()
                .map(|row| row.iter().map(|v| v.flatten()).collect())
                .collect();
            CaseFromDisk {
                members: e.members.len() as u32,
                failed_members: failed[ci].iter().filter(|&&f| f).count() as u32,
                covered_probability: e.covered_probability,
                statistics: case_statistics(pipeline, ci, e, &by_depth),
                drift: DriftTable {
                    drift_by_depth: by_depth,
                    slope_scaled: e.members.iter().map(|m| m.slope_scaled).collect(),
                },
                ensemble: e.clone(),
            }
        })
        .collect())
}

/// The directory must still be this pipeline's before a manifest declares the shard done: a
/// `pipeline.toml` removed or replaced mid-run (a cleanup, another run with `--force`) stops it.
pub fn check_pipeline_file(root: &Path, pipeline: &Pipeline) -> Result<(), OutputError> {
    let p = root.join(PIPELINE_FILE);
    match fs::read_to_string(&p) {
        Ok(text) if text == pipeline.source_toml => Ok(()),
        Ok(_) => Err(OutputError::Read {
            path: p,
            message: "was replaced by another pipeline during the run; not publishing this shard's manifest".into(),
        }),
        Err(e) => Err(OutputError::Read {
            path: p,
            message: format!("disappeared during the run ({e}); not publishing this shard's manifest"),
        }),
    }
}

fn hostname() -> String {
    std::env::var("HOSTNAME")
        .ok()
        .or_else(|| {
            fs::read_to_string("/etc/hostname")
                .ok()
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_default()
}
