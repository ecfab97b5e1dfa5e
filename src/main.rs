//! The `wavestrike` command line: raw flags become a validated configuration first, then the
//! library does the work. Exit codes: 0 success, 1 runtime failure, 2 bad input (usage or config).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;

use wavestrike::cli::{
    resolve_shard_request, Cli, Command, RunArgs, StatsArgs, TrajectoryArgs, ValidateArgs,
    EXIT_BAD_INPUT, EXIT_RUNTIME,
};
use wavestrike::config::{ConfigError, Pipeline};
use wavestrike::integrate::Method;
use wavestrike::pipeline::{self, RunOptions};
use wavestrike::{output, trajectory_cli};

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

/// A directory that holds something this run must not mix with is bad input (exit 2).
fn bad_if_conflict(e: output::OutputError) -> anyhow::Error {
    match e {
        output::OutputError::Conflict(msg) | output::OutputError::BadShard(msg) => {
            anyhow::Error::from(BadInput(msg))
        }
        other => anyhow::Error::from(other),
    }
}

fn cmd_run(args: RunArgs) -> anyhow::Result<()> {
    let pipeline = load_pipeline(args.pipeline.as_ref())?;
    let request = resolve_shard_request(args.shard_index, args.shard_count, |n| {
        std::env::var(n).ok()
    })
    .map_err(|e| BadInput(e.to_string()))?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(pipeline.name()));
    let decision = output::join_run_shape(&out, &pipeline, &request).map_err(bad_if_conflict)?;
    if let (Some(note), false) = (&decision.note, args.quiet) {
        eprintln!("{note}");
    }
    let shard = decision.shard;
    let guard =
        output::OutputDir::prepare(&out, &pipeline, shard, args.force).map_err(bad_if_conflict)?;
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
    // One pool of `--threads` workers for the integration and for the sinks (MCAP files,
    // figures), which write in parallel too: the whole job stays within the thread budget.
    let pool = pipeline::thread_pool(args.threads).context("starting the worker threads")?;
    let report = pool
        .install(|| {
            let result = pipeline::run_in_current_pool(&pipeline, &options);
            output::write_run(&guard, &pipeline, result)
        })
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
    let pool = pipeline::thread_pool(args.threads).context("starting the worker threads")?;
    let report = pool
        .install(|| output::recompute_stats(&args.out))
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
    let command = cli.command.unwrap_or(Command::Run(RunArgs::default()));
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
