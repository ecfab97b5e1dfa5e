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
use crate::sinks::atomic::write_atomic;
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
        let already_complete = !force && shard_manifest_path(root, shard).exists();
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

/// Where a shard's manifest lives.
pub fn shard_manifest_path(root: &Path, shard: Shard) -> PathBuf {
    root.join(MANIFEST_DIR)
        .join(format!("shard-{}.json", shard_label(shard)))
}

/// A member quarantined by a numerical failure.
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
        .filter(|m| m.stop_reason.is_failure())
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
                    .filter(|m| m.stop_reason.is_failure())
                    .count() as u32,
                covered_probability: c.ensemble.covered_probability,
                statistics: &c.statistics,
            })
            .collect();
        let summary = Summary::build(pipeline, &inputs);
        clock.time("summary", || Ok(summary.write(&dir.path(SUMMARY_FILE))?))?;
        files.push(SUMMARY_FILE.to_string());
        table = summary.table();
        if pipeline.file.sweep.is_some() {
            let stats: Vec<&[_]> = result.cases.iter().map(|c| &c.statistics[..]).collect();
            files.extend(clearance_outputs(dir, pipeline, &stats, &mut clock)?);
        }
    }

    let manifest = ShardManifest {
        pipeline: pipeline.name().to_string(),
        pipeline_sha256: pipeline.hash(),
        seed: pipeline.file.seed,
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        shard_index: result.shard.index,
        shard_count: result.shard.count,
        members_integrated: result.members_integrated,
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
    write_atomic(&shard_manifest_path(&dir.root, dir.shard), text.as_bytes())?;
    let merged = write_merged_manifest(&dir.root, pipeline)?;
    let footer = format!(
        "wavestrike: {} members integrated ({} failed) in {:.2} s; shard {} of {}; {} of {} shards complete; outputs in {}",
        result.members_integrated,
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

/// Recompute the whole-run products of `root` from the drift samples on disk.
pub fn recompute_stats(root: &Path) -> Result<RunReport, OutputError> {
    let p = root.join(PIPELINE_FILE);
    let pipeline = Pipeline::from_path(&p).map_err(|e| OutputError::Read {
        path: p.clone(),
        message: e.to_string(),
    })?;
    let _ = pipeline;
    Err(OutputError::Read {
        path: root.to_path_buf(),
        message: "reading drift samples needs the Parquet sink".into(),
    })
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
