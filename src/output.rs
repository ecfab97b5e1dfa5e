//! The output directory of a run: its layout, the refusal to mix pipelines, resume, the manifest,
//! and the order in which the sinks run.
//!
//! The names of the directory's files and its tree are in [`crate::layout`].
//!
//! Every file is written under a temporary name and renamed when complete, so a killed run leaves
//! no incomplete file under a final name, and a shard's files are named by the shard alone so
//! concurrent shards on shared storage never write the same file. A run writes only into an empty
//! directory or one marked as wavestrike's, and holds its shard's lock while it writes.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::Pipeline;
use crate::integrity::{self, FileChecksum};
use crate::layout::{
    self, shard_label, Shard, MANIFEST_DIR, MANIFEST_FILE, MANIFEST_LOCK, MARKER_DIR,
    OWNED_ENTRIES, PIPELINE_FILE, SUMMARY_FILE, WHOLE_RUN_ENTRIES,
};
use crate::pipeline::RunResult;
use crate::report::findings::{run_drift_tables, run_drift_views};
use crate::report::{self, CaseDrifts, DriftTable};
use crate::sinks::atomic::write_atomic;
use crate::sinks::parquet;
use crate::sinks::SinkError;
use crate::stats::DriftStatistics;
use crate::summary::{CaseSummaryInput, Summary};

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
    /// The directory is not empty and nothing in it says wavestrike wrote it.
    #[error("{} is not empty and was not written by wavestrike (first entry: `{entry}`); refusing to write into it, since files of the same names would be replaced: choose an empty or new --out, or pass --force to write into it anyway", dir.display())]
    Foreign { dir: PathBuf, entry: String },
    /// Another process holds the lock of what this one would write.
    #[error("{what} in {} is being written by another process (it holds the lock {}); refusing to write it twice at once: wait for that process to finish (a rerun then skips or redoes the shard), or stop it", dir.display(), lock.display())]
    Busy {
        dir: PathBuf,
        what: String,
        lock: PathBuf,
    },
    /// A file does not match the manifest that records it.
    #[error("{0}")]
    Damaged(String),
    /// `verify` was pointed at something that is not an output directory.
    #[error("{0}")]
    NotOutputDir(String),
    /// A shard request that fits neither its own count nor the run in the directory.
    #[error("{0}")]
    BadShard(String),
}

impl From<crate::run_id::RunIdError> for OutputError {
    fn from(e: crate::run_id::RunIdError) -> OutputError {
        use crate::run_id::RunIdError as E;
        match e {
            E::Conflict(message) => OutputError::Conflict(message),
            E::Read { path, message } => OutputError::Read { path, message },
            E::Write { path, source } => OutputError::Sink(SinkError::Io { path, source }),
        }
    }
}

/// A prepared output directory.
#[derive(Debug, Clone)]
pub struct OutputDir {
    pub root: PathBuf,
    pub shard: Shard,
    /// The run's id (recorded in `.wavestrike/run-id`): every output of this run carries it.
    pub run_id: String,
    /// This shard's manifest exists for the same pipeline and every file it records is intact:
    /// nothing to do.
    pub already_complete: bool,
    /// What the command should tell the user: why a shard with a manifest runs again, a merged
    /// manifest rewritten, a lock the file system does not support.
    pub notes: Vec<String>,
    /// The shard's lock, held until the last clone is dropped.
    _lock: Option<Arc<DirLock>>,
}

impl OutputDir {
    /// Refuse a foreign directory or one of another pipeline (unless `force`; both before
    /// anything is written), create `root` and its marker, take the shard's lock, record the
    /// pipeline text, and check a completed shard's files against its manifest. Call only after
    /// the pipeline validated.
    pub fn prepare(
        root: &Path,
        pipeline: &Pipeline,
        shard: Shard,
        force: bool,
    ) -> Result<OutputDir, OutputError> {
        let owned = refuse_foreign(root, force)?;
        let existing = root.join(PIPELINE_FILE);
        // (A root that is not a directory fails clearly when it is created, below.)
        let other_pipeline = match fs::read_to_string(&existing) {
            Ok(text) => text != pipeline.source_toml,
            Err(_) if !root.is_dir() || !existing.exists() => false,
            Err(e) => {
                return Err(OutputError::Read {
                    path: existing.clone(),
                    message: e.to_string(),
                })
            }
        };
        if other_pipeline && !force {
            return Err(OutputError::Conflict(format!(
                "{} already holds results of another pipeline (its {PIPELINE_FILE} differs from {}); refusing to mix results: choose another --out, or pass --force to replace them",
                root.display(),
                pipeline.source_name
            )));
        }
        // Another pipeline's run id is not this run's: only a run of this pipeline is joined.
        let claim = if other_pipeline {
            crate::run_id::Claim {
                id: crate::run_id::run_id(pipeline),
                replaces: crate::run_id::recorded(root).ok().flatten(),
            }
        } else {
            crate::run_id::claim(root, pipeline, force)?
        };
        let replace = other_pipeline || claim.replaces.is_some();
        fs::create_dir_all(root).map_err(|e| SinkError::io(root, e))?;
        create_marker(root)?;
        let mut notes = Vec::new();
        let what = format!("shard {}", shard_text(shard));
        let lock = lock_for_writing(root, &layout::shard_lock_name(shard), &what, &mut notes)?;
        crate::run_id::write_record(root, &claim.id, replace)?;
        // Another pipeline's (or run's) results go only when this directory is wavestrike's; in
        // a foreign directory passed with --force nothing but the files this run writes is
        // replaced.
        if replace && owned {
            for entry in OWNED_ENTRIES {
                let p = root.join(entry);
                if p.is_dir() {
                    fs::remove_dir_all(&p).map_err(|e| SinkError::io(&p, e))?;
                } else if p.exists() {
                    fs::remove_file(&p).map_err(|e| SinkError::io(&p, e))?;
                }
            }
        }
        if other_pipeline || !existing.exists() {
            write_atomic(&existing, pipeline.source_toml.as_bytes())?;
        }
        let mut already_complete = false;
        if !force && shard_manifest_path(root, shard).exists() {
            match check_shard(root, pipeline.hash().as_str(), &claim.id, shard, false) {
                Ok(_) => {
                    already_complete = true;
                    if let Some(why) = merged_manifest_problem(root, pipeline)? {
                        write_merged_manifest(root, pipeline)?;
                        notes.push(format!("{why}; rewrote it from the shard manifests"));
                    }
                }
                Err(problems) => notes.push(format!(
                    "shard {} has a manifest, but {}; running the shard again",
                    shard_text(shard),
                    problems.join("; ")
                )),
            }
        }
        Ok(OutputDir {
            root: root.to_path_buf(),
            shard,
            run_id: claim.id,
            already_complete,
            notes,
            _lock: Some(Arc::new(lock)),
        })
    }

    pub fn path(&self, rel: &str) -> PathBuf {
        self.root.join(rel)
    }
}

/// `K of N` for messages.
fn shard_text(shard: Shard) -> String {
    format!("{} of {}", shard.index, shard.count)
}

/// Refuse to write into `root` if it exists, is a non-empty directory and holds neither the
/// marker nor a manifest (directories written before the marker existed), unless `force`.
/// Returns whether the directory is wavestrike's. Writes nothing.
fn refuse_foreign(root: &Path, force: bool) -> Result<bool, OutputError> {
    if !root.is_dir() {
        // Missing (created next), or not a directory (creating it fails with a clear error).
        return Ok(false);
    }
    if [MARKER_DIR, MANIFEST_FILE, MANIFEST_DIR]
        .iter()
        .any(|e| root.join(e).exists())
    {
        return Ok(true);
    }
    let mut entries: Vec<String> = fs::read_dir(root)
        .map_err(|e| SinkError::io(root, e))?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    entries.sort();
    match entries.into_iter().next() {
        Some(entry) if !force => Err(OutputError::Foreign {
            dir: root.to_path_buf(),
            entry,
        }),
        _ => Ok(false),
    }
}

/// Create the marker directory (idempotent: concurrent shards may race to create it).
fn create_marker(root: &Path) -> Result<(), OutputError> {
    let marker = root.join(MARKER_DIR);
    match fs::create_dir(&marker) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && marker.is_dir() => Ok(()),
        Err(e) => Err(SinkError::io(&marker, e).into()),
    }
}

/// An advisory lock (flock on Linux) on `OUT/.wavestrike/<name>.lock`, released when dropped
/// (or when the process dies). Lock files are never removed: a new file would be a new lock.
#[derive(Debug)]
struct DirLock {
    _file: Option<File>,
}

/// Take the lock `name` without waiting: another holder means another process writes the same
/// files now, and the run is refused ([`OutputError::Busy`]). A file system without locks
/// (some network mounts) gets a note and no lock (`docs/robustness.md`).
fn lock_for_writing(
    root: &Path,
    name: &str,
    what: &str,
    notes: &mut Vec<String>,
) -> Result<DirLock, OutputError> {
    let (file, path) = open_lock_file(root, name)?;
    match file.try_lock() {
        Ok(()) => Ok(DirLock { _file: Some(file) }),
        Err(fs::TryLockError::WouldBlock) => Err(OutputError::Busy {
            dir: root.to_path_buf(),
            what: what.to_string(),
            lock: path,
        }),
        Err(fs::TryLockError::Error(e)) => {
            notes.push(format!(
                "cannot lock {} ({e}): this file system does not support locks, so nothing stops a second process from writing {what} at the same time",
                path.display()
            ));
            Ok(DirLock { _file: None })
        }
    }
}

/// Open (creating it empty) the lock file `OUT/.wavestrike/<name>.lock`.
fn open_lock_file(root: &Path, name: &str) -> Result<(File, PathBuf), OutputError> {
    let path = root.join(layout::lock_rel(name));
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| SinkError::io(&path, e))?;
    Ok((file, path))
}

/// Hold `OUT/.wavestrike/manifest.lock` (waiting for it) while `f` rewrites the merged manifest,
/// so that shards finishing together do not drop each other from it.
fn with_manifest_lock<T>(
    root: &Path,
    f: impl FnOnce() -> Result<T, OutputError>,
) -> Result<T, OutputError> {
    create_marker(root)?;
    let (file, _) = open_lock_file(root, MANIFEST_LOCK)?;
    // Without lock support the rewrite goes on unguarded (as for the shard lock).
    let _ = file.lock();
    f()
}

/// The shard counts of the runs whose files are already in `root`, each with one file that shows
/// it: shard manifests (`manifests/shard-K-of-N.json`), drift and members partitions
/// (`shard=K-of-N/`) and MCAP files (`*.shard-K-of-N.mcap`). Hidden temporaries do not count.
pub fn recorded_shard_counts(
    root: &Path,
) -> Result<std::collections::BTreeMap<u32, String>, OutputError> {
    let mut counts = std::collections::BTreeMap::new();
    let places: [(&str, fn(&str) -> Option<&str>); 4] = [
        (MANIFEST_DIR, layout::label_of_shard_manifest),
        (layout::DRIFT_DATASET, layout::partition_of_dir),
        (layout::MEMBERS_DATASET, layout::partition_of_dir),
        (layout::MCAP_DIR, layout::label_of_mcap_file),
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
            if let Some(shard) = label_of(&name).and_then(layout::parse_shard_label) {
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
    root.join(layout::shard_manifest_rel(shard))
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
    /// The run's id (`crate::run_id`).
    #[serde(default)]
    pub run_id: String,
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
    /// Wall-clock seconds per stage: `slope_sampling`, `integration` (depth crossings are located
    /// inside it), `drift_gathering` (crossings into per-case drift tables), `statistics`, then
    /// `sink:<name>` per sink (`summary`, `report`, `figures`, `clearance`, `clearance_figures`,
    /// `stats`, `parquet`, `mcap`).
    pub timings_s: Vec<(String, f64)>,
    pub threads: usize,
    pub host: String,
    pub finished_at_unix_s: u64,
    pub files: Vec<String>,
    /// Size and SHA-256 of each of `files`, taken after they were written: a rerun skips the
    /// shard, and `stats` reads it, only while every file still matches.
    #[serde(default)]
    pub file_checksums: Vec<FileChecksum>,
    /// SHA-256 of this manifest's text with this value empty (the last field): tells a damaged
    /// manifest from a good one.
    #[serde(default)]
    pub manifest_sha256: String,
}

/// `manifest.json`: the merged view of every completed shard.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    /// The run's id (`crate::run_id`).
    #[serde(default)]
    pub run_id: String,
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
    /// SHA-256 of this file's text with this value empty (the last field).
    #[serde(default)]
    pub manifest_sha256: String,
}

/// `manifests/stats.json`: what `wavestrike stats` read and wrote. No clock or host in it, so the
/// same drift files give the same bytes.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StatsManifest {
    /// The run's id (`crate::run_id`).
    #[serde(default)]
    pub run_id: String,
    pub pipeline: String,
    pub pipeline_sha256: String,
    pub crate_version: String,
    /// The drift files the statistics were computed from.
    pub inputs: Vec<FileChecksum>,
    pub files: Vec<String>,
    pub file_checksums: Vec<FileChecksum>,
    /// SHA-256 of this file's text with this value empty (the last field).
    pub manifest_sha256: String,
}

/// Pretty JSON of `value` (whose last field is an empty `manifest_sha256`), sealed.
fn sealed_json<T: Serialize>(value: &T, what: &'static str) -> Result<String, OutputError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| SinkError::format(what, e))?;
    text.push('\n');
    Ok(integrity::seal(&text).map_err(|e| SinkError::format(what, e))?)
}

/// Read the sealed manifest `root/rel`; the error names it (relative to `root`) and says what is
/// wrong with it.
pub(crate) fn read_sealed<T: serde::de::DeserializeOwned>(
    root: &Path,
    rel: &str,
) -> Result<T, String> {
    let text = fs::read_to_string(root.join(rel)).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => format!("{rel} is missing"),
        _ => format!("{rel} cannot be read ({e})"),
    })?;
    integrity::check_seal(&text).map_err(|e| format!("{rel} {e}"))?;
    serde_json::from_str(&text).map_err(|e| format!("{rel} is not a manifest ({e})"))
}

/// Whether `rel` (a path relative to the output directory) is a whole-run product.
pub fn is_whole_run_product(rel: &str) -> bool {
    let top = rel.split('/').next().unwrap_or(rel);
    WHOLE_RUN_ENTRIES.contains(&top)
}

/// Check a shard's manifest and every file it records (`shard_files_only`: skip the whole-run
/// products, which `wavestrike stats` rewrites). Err lists each problem, naming the file.
pub fn check_shard(
    root: &Path,
    pipeline_sha256: &str,
    run_id: &str,
    shard: Shard,
    shard_files_only: bool,
) -> Result<ShardManifest, Vec<String>> {
    let rel = layout::shard_manifest_rel(shard);
    let m: ShardManifest = read_sealed(root, &rel).map_err(|e| vec![e])?;
    let mut problems = Vec::new();
    if m.pipeline_sha256 != pipeline_sha256 {
        problems.push(format!(
            "{rel} records another pipeline (sha256 {}, {PIPELINE_FILE} has {pipeline_sha256})",
            m.pipeline_sha256
        ));
    }
    if m.run_id != run_id {
        problems.push(format!(
            "{rel} records run `{}` where the directory's run is `{run_id}`",
            m.run_id
        ));
    }
    if (m.shard_index, m.shard_count) != (shard.index, shard.count) {
        problems.push(format!(
            "{rel} records shard {} of {}",
            m.shard_index, m.shard_count
        ));
    }
    let wanted = |f: &&String| !(shard_files_only && is_whole_run_product(f));
    if let Some(f) = m
        .files
        .iter()
        .filter(wanted)
        .find(|f| !m.file_checksums.iter().any(|c| &c.path == *f))
    {
        problems.push(format!(
            "{rel} records no checksum of {f} (written by a wavestrike that did not record checksums)"
        ));
    }
    let records: Vec<FileChecksum> = m
        .file_checksums
        .iter()
        .filter(|c| wanted(&&c.path))
        .cloned()
        .collect();
    for (r, damage) in integrity::check_files(root, &records) {
        problems.push(format!("{} {damage}", r.path));
    }
    if problems.is_empty() {
        Ok(m)
    } else {
        Err(problems)
    }
}

/// The shard manifests in `root/manifests/` (`shard-*.json`), sorted by name.
pub fn shard_manifest_paths(root: &Path) -> Result<Vec<PathBuf>, OutputError> {
    let dir = root.join(MANIFEST_DIR);
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut paths: Vec<PathBuf> = fs::read_dir(&dir)
        .map_err(|e| SinkError::io(&dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| layout::label_of_shard_manifest(n).is_some())
        })
        .collect();
    paths.sort();
    Ok(paths)
}

/// The shard a `manifests/shard-K-of-N.json` path names, if it names one.
pub fn shard_of_manifest(path: &Path) -> Option<Shard> {
    let name = path.file_name()?.to_str()?;
    layout::parse_shard_label(layout::label_of_shard_manifest(name)?)
}

/// Read every shard manifest of `root` and write the merged `manifest.json` (under its lock).
pub fn write_merged_manifest(root: &Path, pipeline: &Pipeline) -> Result<Manifest, OutputError> {
    with_manifest_lock(root, || {
        let manifest = merged_manifest(root, pipeline)?;
        let text = sealed_json(&manifest, MANIFEST_FILE)?;
        write_atomic(&root.join(MANIFEST_FILE), text.as_bytes())?;
        Ok(manifest)
    })
}

/// Why `manifest.json` is not what the shard manifests make of it now, if it is not: missing,
/// damaged, or stale. Compared through the shards' seals, so timings never decide.
pub fn merged_manifest_problem(
    root: &Path,
    pipeline: &Pipeline,
) -> Result<Option<String>, OutputError> {
    let on_disk: Manifest = match read_sealed(root, MANIFEST_FILE) {
        Ok(m) => m,
        Err(e) => return Ok(Some(e)),
    };
    let seals = |m: &Manifest| -> Vec<String> {
        m.shards.iter().map(|s| s.manifest_sha256.clone()).collect()
    };
    let now = merged_manifest(root, pipeline)?;
    Ok(
        (seals(&on_disk) != seals(&now) || on_disk.pipeline_sha256 != now.pipeline_sha256).then(
            || {
                format!(
                    "{MANIFEST_FILE} does not list the shard manifests in {MANIFEST_DIR}/ (stale)"
                )
            },
        ),
    )
}

/// The merged view of every shard manifest of this pipeline in `root`.
fn merged_manifest(root: &Path, pipeline: &Pipeline) -> Result<Manifest, OutputError> {
    let run_id = dir_run_id(root, pipeline)?;
    // A damaged or unsealed shard manifest does not count: that shard is not complete (its
    // next run redoes it, and `wavestrike verify` names the file).
    let mut shards = Vec::new();
    for p in shard_manifest_paths(root)? {
        let rel = p.strip_prefix(root).unwrap_or(&p).display().to_string();
        if let Ok(m) = read_sealed::<ShardManifest>(root, &rel) {
            if m.pipeline_sha256 == pipeline.hash() && m.run_id == run_id {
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
        run_id,
        pipeline: pipeline.name().to_string(),
        pipeline_sha256: pipeline.hash(),
        seed: pipeline.seed,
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
        manifest_sha256: String::new(),
    };
    Ok(manifest)
}

/// The run id of the directory `root`: its record, else the pipeline's ([`crate::run_id::run_id`]:
/// a directory written before run ids were recorded).
pub fn dir_run_id(root: &Path, pipeline: &Pipeline) -> Result<String, OutputError> {
    Ok(crate::run_id::recorded(root)?.unwrap_or_else(|| crate::run_id::run_id(pipeline)))
}

/// What the command prints after a run.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    /// Per-case quantile table (stdout).
    pub table: String,
    /// One-line account (stderr).
    pub footer: String,
    /// What the user should know besides (stderr): a merged manifest rewritten, no lock support.
    pub notes: Vec<String>,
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
    // Every sink reads the run id from the pipeline: make it the directory's (adopted on resume).
    let with_id;
    let pipeline = if pipeline.run_id.as_deref() == Some(dir.run_id.as_str()) {
        pipeline
    } else {
        let mut p = pipeline.clone();
        p.run_id = Some(dir.run_id.clone());
        with_id = p;
        &with_id
    };
    let mut timings: Vec<(String, f64)> = vec![
        ("slope_sampling".into(), result.timings.slope_sampling_s),
        ("integration".into(), result.timings.integration_s),
        ("drift_gathering".into(), result.timings.drift_gathering_s),
        ("statistics".into(), result.timings.statistics_s),
    ];
    let mut files = Vec::new();
    let mut clock = SinkClock {
        timings: &mut timings,
    };
    let failed = failed_members(pipeline, &result);

    let mut table = String::new();
    if result.shard.is_whole_run() {
        let summary = Summary::of_run(pipeline, &result);
        table = summary.table();
        let tables = run_drift_tables(pipeline, &result);
        let drifts = run_drift_views(&tables, &result);
        let statistics: Vec<&[_]> = result.cases.iter().map(|c| &c.statistics[..]).collect();
        files.extend(write_whole_run_products(
            &dir.root,
            pipeline,
            &summary,
            &drifts,
            &statistics,
            &mut clock,
        )?);
    }
    if pipeline.outputs.parquet {
        clock.time("parquet", || {
            files.extend(parquet::write_shard(&dir.root, pipeline, &result)?);
            Ok(())
        })?;
    }

    if pipeline.outputs.mcap.enabled {
        let written = clock.time(crate::sinks::mcap::SINK_NAME, || {
            Ok(crate::sinks::mcap::write_run(&dir.root, pipeline, &result)?)
        })?;
        files.extend(written.into_iter().map(|f| f.file));
    }

    let manifest = ShardManifest {
        run_id: dir.run_id.clone(),
        pipeline: pipeline.name().to_string(),
        pipeline_sha256: pipeline.hash(),
        seed: pipeline.seed,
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
        file_checksums: integrity::checksum_files(&dir.root, &files)?,
        files,
        manifest_sha256: String::new(),
    };
    let text = sealed_json(&manifest, "manifest")?;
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
    Ok(RunReport {
        table,
        footer,
        notes: Vec::new(),
    })
}

/// The whole-run products of a summary and its cases' drifts, wired one way for a run and for
/// `wavestrike stats`: `summary.json`, `report.md` and `figures/` (as `[outputs]` asks), the
/// clearance dataset and figures (sweeps), and `stats/` (Parquet on). Returns the files written.
fn write_whole_run_products(
    root: &Path,
    pipeline: &Pipeline,
    summary: &Summary,
    drifts: &[CaseDrifts],
    statistics: &[&[DriftStatistics]],
    clock: &mut SinkClock,
) -> Result<Vec<String>, OutputError> {
    let mut files = Vec::new();
    clock.time("summary", || {
        let text = summary
            .to_json()
            .map_err(|e| SinkError::format(SUMMARY_FILE, e))?;
        write_atomic(&root.join(SUMMARY_FILE), text.as_bytes())?;
        Ok(())
    })?;
    files.push(SUMMARY_FILE.to_string());
    if pipeline.outputs.report {
        files.extend(clock.time("report", || {
            Ok(report::write_report(root, pipeline, summary, drifts)?)
        })?);
    }
    if pipeline.outputs.figures {
        files.extend(clock.time("figures", || {
            Ok(report::write_figures(root, pipeline, summary, drifts)?)
        })?);
    }
    if pipeline.sweep.is_some() {
        files.extend(clearance_outputs(root, pipeline, statistics, clock)?);
    }
    if pipeline.outputs.parquet {
        files.push(clock.time("stats", || {
            Ok(parquet::write_stats(root, pipeline, summary)?)
        })?);
    }
    Ok(files)
}

/// The `clearance` dataset and, when figures are on, its figures (sweeps, whole run).
fn clearance_outputs(
    root: &Path,
    pipeline: &Pipeline,
    statistics: &[&[DriftStatistics]],
    clock: &mut SinkClock,
) -> Result<Vec<String>, OutputError> {
    use crate::sinks::{clearance, clearance_figures};
    let rows = clearance::build_rows(pipeline, statistics);
    clock.time("clearance", || Ok(clearance::write(root, pipeline, &rows)?))?;
    let mut files = vec![layout::part_rel(
        layout::CLEARANCE_DATASET,
        layout::STATS_PARTITION,
    )];
    if pipeline.outputs.figures {
        files.extend(clock.time("clearance_figures", || {
            Ok(clearance_figures::write_figures(root, pipeline, &rows)?)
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
    let mut pipeline = Pipeline::from_path(&p).map_err(|e| OutputError::Read {
        path: p.clone(),
        message: e.to_string(),
    })?;
    let run_id = dir_run_id(root, &pipeline)?;
    pipeline.run_id = Some(run_id.clone());
    // The whole-run products are what a whole run (shard 0 of 1) writes too: same lock.
    create_marker(root)?;
    let mut notes = Vec::new();
    let lock = lock_for_writing(
        root,
        &layout::shard_lock_name(Shard::default()),
        "the whole-run products (summary, statistics, report, figures)",
        &mut notes,
    )?;
    let inputs = verified_drift_inputs(root, &pipeline, &run_id)?;
    let table = parquet::read_drift(root)?;
    if table.files.is_empty() {
        return Err(OutputError::Incomplete(format!(
            "{} holds no drift samples ({}): run the pipeline with [outputs] parquet = true first",
            root.display(),
            layout::part_rel(layout::DRIFT_DATASET, "*")
        )));
    }
    let cases = drift_from_disk(&pipeline, &table)?;
    let summary_inputs: Vec<CaseSummaryInput> = cases
        .iter()
        .enumerate()
        .map(|(ci, c)| CaseSummaryInput {
            case_index: ci,
            members: c.members,
            failed_members: c.failed_members,
            covered_probability: c.covered_probability,
            statistics: &c.statistics,
        })
        .collect();
    let summary = Summary::of_cases(&pipeline, &summary_inputs);
    let drifts: Vec<CaseDrifts> = cases
        .iter()
        .enumerate()
        .map(|(ci, c)| c.drift.view(ci, &c.ensemble))
        .collect();
    let statistics: Vec<&[_]> = cases.iter().map(|c| &c.statistics[..]).collect();
    // `stats` reports no timings: its clock's are dropped.
    let mut timings = Vec::new();
    let files = write_whole_run_products(
        root,
        &pipeline,
        &summary,
        &drifts,
        &statistics,
        &mut SinkClock {
            timings: &mut timings,
        },
    )?;
    let record = StatsManifest {
        run_id: run_id.clone(),
        pipeline: pipeline.name().to_string(),
        pipeline_sha256: pipeline.hash(),
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        inputs,
        file_checksums: integrity::checksum_files(root, &files)?,
        files,
        manifest_sha256: String::new(),
    };
    let text = sealed_json(&record, "stats manifest")?;
    write_atomic(&root.join(layout::stats_manifest_rel()), text.as_bytes())?;
    let merged = write_merged_manifest(root, &pipeline)?;
    drop(lock);
    let footer = format!(
        "wavestrike stats: {} drift rows from {} shard file(s) of `{}` ({} of {} shard manifests complete); wrote {SUMMARY_FILE}, {}/, the report and figures in {}",
        table.num_rows(),
        table.files.len(),
        pipeline.name(),
        merged.shards_completed.len(),
        merged.shard_count,
        layout::STATS_DATASET,
        root.display()
    );
    Ok(RunReport {
        table: summary.table(),
        footer,
        notes,
    })
}

/// Check every shard whose drift file is on disk against its manifest (all of the shard's own
/// files, not the whole-run products `stats` rewrites) and return the drift files' records.
/// Any mismatch stops `stats` with a message naming each file and its shard.
fn verified_drift_inputs(
    root: &Path,
    pipeline: &Pipeline,
    run_id: &str,
) -> Result<Vec<FileChecksum>, OutputError> {
    let hash = pipeline.hash();
    // Every shard with a drift file or a manifest, by (count, index), with its drift file.
    let mut shards: std::collections::BTreeMap<(u32, u32), Option<String>> = Default::default();
    for f in parquet::partition_files(root, layout::DRIFT_DATASET)? {
        // A partition that names no shard is refused with a reason when the samples are read.
        let Some(shard) = f.shard else { continue };
        let rel = f.path.strip_prefix(root).unwrap_or(&f.path);
        shards.insert((shard.count, shard.index), Some(rel.display().to_string()));
    }
    for p in shard_manifest_paths(root)? {
        if let Some(shard) = shard_of_manifest(&p) {
            shards.entry((shard.count, shard.index)).or_insert(None);
        }
    }
    let mut inputs = Vec::new();
    let mut problems = Vec::new();
    for (&(count, index), drift) in &shards {
        let shard = Shard { index, count };
        match check_shard(root, &hash, run_id, shard, true) {
            Ok(m) => match drift {
                None => {}
                Some(rel) => match m.file_checksums.iter().find(|c| &c.path == rel) {
                    Some(c) => inputs.push(c.clone()),
                    None => problems.push(format!(
                        "shard {}: {rel} is not recorded in {}",
                        shard_text(shard),
                        layout::shard_manifest_rel(shard)
                    )),
                },
            },
            Err(ps) => problems.extend(
                ps.into_iter()
                    .map(|p| format!("shard {}: {p}", shard_text(shard))),
            ),
        }
    }
    if problems.is_empty() {
        Ok(inputs)
    } else {
        Err(OutputError::Damaged(format!(
            "{} does not match its manifests, so its statistics would not be those of the run: {}; run each shard named again (`wavestrike run PIPELINE --shard-index K --shard-count N` redoes a damaged shard), then `wavestrike stats` again",
            root.display(),
            problems.join("; ")
        )))
    }
}

/// One case rebuilt from the drift samples.
struct CaseFromDisk {
    ensemble: crate::pipeline::CaseEnsemble,
    drift: DriftTable,
    members: u32,
    failed_members: u32,
    covered_probability: Option<f64>,
    statistics: Vec<DriftStatistics>,
}

/// Put every member's drift back at its (case, member, depth) and compute the statistics.
fn drift_from_disk(
    pipeline: &Pipeline,
    table: &parquet::DriftDataset,
) -> Result<Vec<CaseFromDisk>, OutputError> {
    use crate::integrate::StopReason;
    use crate::pipeline::{case_ensemble, case_statistics};

    let bad = |msg: String| OutputError::Incomplete(format!("{}/: {msg}", layout::DRIFT_DATASET));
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
