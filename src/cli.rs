//! The command-line schema (clap) and the checks of its flags, in the library so that tests and
//! the fuzzer reach them; `main.rs` only dispatches. Every flag is checked while parsing: a bad
//! value is a clap error (exit 2) before any file is read or written.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Exit code of bad input (a usage or configuration error), distinct from runtime failures.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code of a runtime failure (an output error, a thread pool that cannot start, a damaged
/// output found by `stats` or `verify`).
pub const EXIT_RUNTIME: u8 = 1;
/// Exit code when another process holds the lock of the shard (or whole-run products) this one
/// would write: nothing was done, and a later rerun is safe.
pub const EXIT_BUSY: u8 = 3;
/// Largest `--threads`: far above any machine, low enough that a typo cannot exhaust the OS.
pub const MAX_THREADS: usize = 4096;

#[derive(Parser, Debug)]
#[command(
    name = "wavestrike",
    version,
    about = "Drift of a high-speed bomb striking a wavy sea: STRIKE35 6-DOF ensembles, drift PDFs, MCAP and Parquet"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a pipeline (default: the embedded paper pipeline) and write every output.
    Run(RunArgs),
    /// Integrate one member and print its depth crossings as JSON.
    Trajectory(TrajectoryArgs),
    /// Recompute statistics, summary, report and figures from the drift samples in OUT.
    Stats(StatsArgs),
    /// Check a pipeline file and print the resolved configuration, without running it.
    Validate(ValidateArgs),
    /// Check every file of an output directory against its manifests (sizes and SHA-256); exit 1
    /// on any mismatch, naming the file and its shard.
    Verify(VerifyArgs),
    /// List every run under ROOT (complete, partial, damaged or running) and write
    /// ROOT/catalog.parquet: one row per (run, case, depth).
    Catalog(CatalogArgs),
    /// Fit the model's unpublished knobs to a reference table of drift quantiles.
    Calibrate(crate::calibrate_cli::CalibrateArgs),
    /// P(r <= R) at a depth and the deepest depth cleared, for a body, impact speed and wind,
    /// with the embedded default pipeline's model (in memory; writes only with --out).
    Clearance(ClearanceArgs),
}

/// A float flag: NaN and infinity are rejected like any non-number.
pub fn finite_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!(
            "`{s}` is not finite (NaN and infinity are rejected)"
        ))
    }
}

/// `--threads`: 1 ..= [`MAX_THREADS`].
pub fn thread_count(s: &str) -> Result<usize, String> {
    let v: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number in [1, {MAX_THREADS}]"))?;
    if (1..=MAX_THREADS).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is out of range: allowed [1, {MAX_THREADS}]"))
    }
}

/// `--shard-count`: 1 ..= u32::MAX.
pub fn positive_u32(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number in [1, 4294967295]"))?;
    if v >= 1 {
        Ok(v)
    } else {
        Err("0 is out of range: allowed [1, 4294967295]".into())
    }
}

/// `--shard-index`: 0 ..= u32::MAX (checked against the count after parsing).
pub fn shard_index(s: &str) -> Result<u32, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number in [0, 4294967295]"))
}

#[derive(Args, Debug, Default)]
pub struct RunArgs {
    /// Pipeline TOML (default: the embedded pipelines/wave-effect-paper-physical.toml).
    pub pipeline: Option<PathBuf>,
    /// Output directory (default: out/<pipeline name>, or ROOT/<pipeline name>/<run id> with
    /// --root).
    #[arg(long, conflicts_with = "root")]
    pub out: Option<PathBuf>,
    /// Dataset root holding many runs: write into ROOT/<pipeline name>/<run id>/ (see
    /// `wavestrike catalog ROOT`).
    #[arg(long, value_name = "ROOT")]
    pub root: Option<PathBuf>,
    /// The run's id, written into every output (default: the pipeline's `run_id`, else derived
    /// from its name, hash and seed; a shard joining a run adopts the run's). Nightly:
    /// --run-id $(date +%F).
    #[arg(long, value_name = "ID", value_parser = crate::run_id::parse_run_id)]
    pub run_id: Option<String>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_parser = thread_count)]
    pub threads: Option<usize>,
    /// Members each DP5(4) stepper advances at once: auto (4 where the CPU has AVX2, else 1),
    /// 1 or 4; overrides `[integrator] lanes`. Results do not depend on it.
    #[arg(long, value_name = "auto|1|4")]
    pub lanes: Option<crate::integrate::settings::LaneSetting>,
    /// This process's shard (0-based); falls back to SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX,
    /// AWS_BATCH_JOB_ARRAY_INDEX or BATCH_TASK_INDEX.
    #[arg(long, value_parser = shard_index)]
    pub shard_index: Option<u32>,
    /// Number of shards; falls back to SLURM_ARRAY_TASK_COUNT or BATCH_TASK_COUNT.
    #[arg(long, value_parser = positive_u32)]
    pub shard_count: Option<u32>,
    /// Replace a different pipeline's results in the output directory, write into a non-empty
    /// directory wavestrike did not create, and redo a shard that is already complete.
    #[arg(long)]
    pub force: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct TrajectoryArgs {
    /// Impact speed V (m/s).
    #[arg(long, value_parser = finite_f64)]
    pub impact_speed: f64,
    /// Slope scale σ.
    #[arg(long, value_parser = finite_f64)]
    pub slope_sigma: f64,
    /// Scaled slope s (tan μ = σ s).
    #[arg(long, value_parser = finite_f64)]
    pub slope: f64,
    /// Azimuth of the slope's steepest ascent (deg).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0)]
    pub azimuth_deg: f64,
    /// Depths (m), comma separated, strictly increasing (default: the config's or the paper's).
    #[arg(long, value_delimiter = ',', value_parser = finite_f64)]
    pub depths: Option<Vec<f64>>,
    /// Integrator (default: the config's, dp54).
    #[arg(long, value_parser = ["dp54", "rk4"])]
    pub integrator: Option<String>,
    /// Pipeline TOML whose body, model, integrator and stopping settings to use.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct ClearanceArgs {
    /// Body of the library (data/bodies/): mk82, mk83, mk84, blu109, mk84-sri-1-12.
    #[arg(long)]
    pub body: String,
    /// Impact speed V (m/s).
    #[arg(long, value_parser = finite_f64)]
    pub impact_speed: f64,
    /// Wind speed at 12.5 m (m/s), 1 to 14 (Cox & Munk); σ follows from it.
    #[arg(long, value_parser = finite_f64, allow_negative_numbers = true)]
    pub wind: f64,
    /// Depth H (m) of the question; at most the embedded pipeline's deepest depth.
    #[arg(long, value_parser = finite_f64, allow_negative_numbers = true)]
    pub depth: f64,
    /// Clearance radius R (m) (default: the embedded pipeline's, 2.1 m).
    #[arg(long, value_parser = finite_f64, allow_negative_numbers = true)]
    pub radius: Option<f64>,
    /// Probability P(r <= R) a depth must reach to count as cleared.
    #[arg(long, value_parser = finite_f64, default_value_t = crate::clearance_cli::DEFAULT_CONFIDENCE)]
    pub confidence: f64,
    /// Peakedness n of the slope PDF (default: the embedded pipeline's first case's).
    #[arg(long, value_parser = finite_f64)]
    pub peakedness: Option<f64>,
    /// Spacing (m) of the depth grid the clearable depth is interpolated on.
    #[arg(long, value_parser = finite_f64, default_value_t = crate::clearance_cli::DEFAULT_DEPTH_STEP_M)]
    pub depth_step: f64,
    /// A seeded Monte Carlo ensemble of N members (with a bootstrap interval of P) instead of
    /// the quadrature.
    #[arg(long, value_name = "N")]
    pub monte_carlo: Option<u32>,
    /// Print the answer as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also write every output of the run (as `wavestrike run`) into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite an --out directory that holds a different pipeline's results.
    #[arg(long)]
    pub force: bool,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_parser = thread_count)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct StatsArgs {
    /// Output directory of a run (one shard or all).
    pub out: PathBuf,
    /// Worker threads for rebuilding the outputs (default: all cores). Results do not depend on it.
    #[arg(long, value_parser = thread_count)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct CatalogArgs {
    /// Dataset root: every directory under it holding a run (`.wavestrike/`) is listed.
    pub root: PathBuf,
    /// Worker threads for verifying the runs' files (default: all cores).
    #[arg(long, value_parser = thread_count)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct ValidateArgs {
    pub pipeline: PathBuf,
}

#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// Output directory of a run (one shard or all).
    pub out: PathBuf,
    /// Worker threads for hashing the files (default: all cores).
    #[arg(long, value_parser = thread_count)]
    pub threads: Option<usize>,
}
