//! The `wavestrike` command line: raw flags become a validated configuration first, then the
//! library does the work. Exit codes: 0 success, 1 runtime failure, 2 bad input (usage or config).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};

use wavestrike::config::{ConfigError, Pipeline};
use wavestrike::integrate::Method;
use wavestrike::pipeline::{self, RunOptions, Shard};
use wavestrike::{output, trajectory_cli};

/// Exit code of bad input (a usage or configuration error), distinct from runtime failures (1).
const EXIT_BAD_INPUT: u8 = 2;
const EXIT_RUNTIME: u8 = 1;

#[derive(Parser, Debug)]
#[command(
    name = "wavestrike",
    version,
    about = "Drift of a high-speed bomb striking a wavy sea: STRIKE35 6-DOF ensembles, drift PDFs, MCAP and Parquet"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a pipeline (default: the embedded paper pipeline) and write every output.
    Run(RunArgs),
    /// Integrate one member and print its depth crossings as JSON.
    Trajectory(TrajectoryArgs),
    /// Recompute statistics, summary, report and figures from the drift samples in OUT.
    Stats(StatsArgs),
    /// Check a pipeline file and print the resolved configuration, without running it.
    Validate(ValidateArgs),
    /// Fit the model's unpublished knobs to a reference table of drift quantiles (issue 9).
    Calibrate(wavestrike::calibrate_cli::CalibrateArgs),
}

fn finite_f64(s: &str) -> Result<f64, String> {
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

fn positive_usize(s: &str) -> Result<usize, String> {
    let v: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if v >= 1 {
        Ok(v)
    } else {
        Err("must be at least 1".into())
    }
}

fn positive_u32(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number in [1, 4294967295]"))?;
    if v >= 1 {
        Ok(v)
    } else {
        Err("must be at least 1".into())
    }
}

#[derive(Args, Debug)]
struct RunArgs {
    /// Pipeline TOML (default: the embedded pipelines/wave-effect-paper.toml).
    pipeline: Option<PathBuf>,
    /// Output directory (default: out/<pipeline name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_parser = positive_usize)]
    threads: Option<usize>,
    /// This process's shard (0-based); falls back to SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX,
    /// AWS_BATCH_JOB_ARRAY_INDEX or BATCH_TASK_INDEX.
    #[arg(long)]
    shard_index: Option<u32>,
    /// Number of shards; falls back to SLURM_ARRAY_TASK_COUNT or BATCH_TASK_COUNT.
    #[arg(long, value_parser = positive_u32)]
    shard_count: Option<u32>,
    /// Overwrite an output directory that holds a different pipeline's results.
    #[arg(long)]
    force: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args, Debug)]
struct TrajectoryArgs {
    /// Impact speed V (m/s).
    #[arg(long, value_parser = finite_f64)]
    impact_speed: f64,
    /// Slope scale σ.
    #[arg(long, value_parser = finite_f64)]
    slope_sigma: f64,
    /// Scaled slope s (tan μ = σ s).
    #[arg(long, value_parser = finite_f64)]
    slope: f64,
    /// Azimuth of the slope's steepest ascent (deg).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0)]
    azimuth_deg: f64,
    /// Depths (m), comma separated, strictly increasing (default: the config's or the paper's).
    #[arg(long, value_delimiter = ',', value_parser = finite_f64)]
    depths: Option<Vec<f64>>,
    /// Integrator (default: the config's, dp54).
    #[arg(long, value_parser = ["dp54", "rk4"])]
    integrator: Option<String>,
    /// Pipeline TOML whose body, model, integrator and stopping settings to use.
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct StatsArgs {
    /// Output directory of a run (one shard or all).
    out: PathBuf,
}

#[derive(Args, Debug)]
struct ValidateArgs {
    pipeline: PathBuf,
}

/// An error that is the user's input, not a runtime failure.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct BadInput(String);

fn load_pipeline(path: Option<&PathBuf>) -> anyhow::Result<Pipeline> {
    match path {
        None => Ok(Pipeline::embedded_default()),
        Some(p) => Pipeline::from_path(p).map_err(|e: ConfigError| BadInput(e.to_string()).into()),
    }
}

/// Index and count from the flags, else from the array-job environment of common schedulers.
fn resolve_shard(index: Option<u32>, count: Option<u32>) -> anyhow::Result<Shard> {
    fn env_u32(names: &[&str]) -> anyhow::Result<Option<(String, u32)>> {
        for n in names {
            if let Ok(v) = std::env::var(n) {
                let parsed: u32 = v.trim().parse().map_err(|_| {
                    BadInput(format!(
                        "environment variable {n} = `{v}` is not a whole number"
                    ))
                })?;
                return Ok(Some((n.to_string(), parsed)));
            }
        }
        Ok(None)
    }
    let index = match index {
        Some(i) => Some(i),
        None => env_u32(&[
            "SLURM_ARRAY_TASK_ID",
            "JOB_COMPLETION_INDEX",
            "AWS_BATCH_JOB_ARRAY_INDEX",
            "BATCH_TASK_INDEX",
        ])?
        .map(|(_, v)| v),
    };
    let count = match count {
        Some(c) => Some(c),
        None => env_u32(&["SLURM_ARRAY_TASK_COUNT", "BATCH_TASK_COUNT"])?.map(|(_, v)| v),
    };
    match (index, count) {
        (None, None) => Ok(Shard::default()),
        (Some(_), None) => Err(BadInput("a shard index was given (flag or scheduler environment) but no shard count: pass --shard-count N".into()).into()),
        (None, Some(c)) if c == 1 => Ok(Shard::default()),
        (None, Some(_)) => Err(BadInput("--shard-count was given without --shard-index".into()).into()),
        (Some(i), Some(c)) => {
            if c == 0 {
                return Err(BadInput("shard count = 0 is out of range: allowed an integer >= 1".into()).into());
            }
            if i >= c {
                return Err(BadInput(format!("shard index = {i} is out of range: allowed 0 <= index < shard count ({c})")).into());
            }
            Ok(Shard { index: i, count: c })
        }
    }
}

fn cmd_run(args: RunArgs) -> anyhow::Result<()> {
    let pipeline = load_pipeline(args.pipeline.as_ref())?;
    let shard = resolve_shard(args.shard_index, args.shard_count)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(pipeline.name()));
    let guard =
        output::OutputDir::prepare(&out, &pipeline, shard, args.force).map_err(|e| match e {
            output::OutputError::Conflict(msg) => anyhow::Error::from(BadInput(msg)),
            other => anyhow::Error::from(other),
        })?;
    if guard.already_complete {
        if !args.quiet {
            eprintln!(
                "wavestrike: shard {} of {} of `{}` is already complete in {} (its manifest exists); nothing to do",
                shard.index,
                shard.count,
                pipeline.name(),
                out.display()
            );
        }
        return Ok(());
    }
    let options = RunOptions {
        threads: args.threads,
        shard,
        progress: !args.quiet && std::io::stderr().is_terminal(),
    };
    let result = pipeline::run(&pipeline, &options).context("starting the worker threads")?;
    let report = output::write_run(&guard, &pipeline, result)
        .with_context(|| format!("writing outputs to {}", out.display()))?;
    if !args.quiet {
        print_stdout(&report.table)?;
        eprintln!("{}", report.footer);
    }
    Ok(())
}

fn cmd_trajectory(args: TrajectoryArgs) -> anyhow::Result<()> {
    let pipeline = load_pipeline(args.config.as_ref())?;
    let method = match args.integrator.as_deref() {
        None => None,
        Some("rk4") => Some(Method::Rk4),
        Some(_) => Some(Method::Dp54),
    };
    let request = trajectory_cli::TrajectoryRequest {
        impact_speed_mps: args.impact_speed,
        slope_sigma: args.slope_sigma,
        slope_scaled: args.slope,
        azimuth_deg: args.azimuth_deg,
        depths_m: args.depths,
        method,
    };
    let json = trajectory_cli::run(&pipeline, &request).map_err(|e| BadInput(e.to_string()))?;
    print_stdout(&format!("{json}\n"))
}

/// Print to stdout; a closed pipe (`| head`) ends quietly instead of panicking.
fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

fn cmd_stats(args: StatsArgs) -> anyhow::Result<()> {
    let report = output::recompute_stats(&args.out)
        .with_context(|| format!("recomputing statistics in {}", args.out.display()))?;
    print_stdout(&report.table)?;
    eprintln!("{}", report.footer);
    Ok(())
}

fn cmd_validate(args: ValidateArgs) -> anyhow::Result<()> {
    let p = load_pipeline(Some(&args.pipeline))?;
    println!(
        "{}: valid; {} cases, {} depths, {} members",
        args.pipeline.display(),
        p.cases.len(),
        p.depths_m().len(),
        p.cases.iter().map(|c| c.member_count() as u64).sum::<u64>()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let command = cli.command.unwrap_or(Command::Run(RunArgs {
        pipeline: None,
        out: None,
        threads: None,
        shard_index: None,
        shard_count: None,
        force: false,
        quiet: false,
    }));
    let result = match command {
        Command::Run(a) => cmd_run(a),
        Command::Trajectory(a) => cmd_trajectory(a),
        Command::Stats(a) => cmd_stats(a),
        Command::Validate(a) => cmd_validate(a),
        Command::Calibrate(a) => match wavestrike::calibrate_cli::run(&a) {
            Ok(text) => print_stdout(&text),
            Err(wavestrike::calibrate_cli::CalibrateCliError::BadInput(m)) => {
                Err(BadInput(m).into())
            }
            Err(e) => Err(e.into()),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let bad_input = e.downcast_ref::<BadInput>().is_some()
                || e.chain().any(|c| c.downcast_ref::<BadInput>().is_some());
            eprintln!("error: {e:#}");
            ExitCode::from(if bad_input {
                EXIT_BAD_INPUT
            } else {
                EXIT_RUNTIME
            })
        }
    }
}
