//! MCAP sink throughput against integration, on the paper pipeline by default.
//!
//! `cargo run --profile test --example mcap_throughput -- [PIPELINE] [--out DIR] [--threads N]`
//! prints integration and sink wall times, their ratio, and messages/s and MB/s written. The
//! issue's budget: the sink at full rate costs at most as much time again as integration.

use std::path::PathBuf;
use std::time::Instant;

use wavestrike::config::Pipeline;
use wavestrike::pipeline::{run, RunOptions};
use wavestrike::sinks::mcap;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut pipeline_path = None;
    let mut out = None;
    let mut threads = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = args.next().map(PathBuf::from),
            "--threads" => threads = args.next().map(|t| t.parse()).transpose()?,
            _ => pipeline_path = Some(PathBuf::from(a)),
        }
    }
    let pipeline = match pipeline_path {
        Some(p) => Pipeline::from_path(&p)?,
        None => Pipeline::embedded_default(),
    };
    let tmp = tempfile::tempdir()?;
    let root = out.unwrap_or_else(|| tmp.path().to_path_buf());
    let t0 = Instant::now();
    let result = run(
        &pipeline,
        &RunOptions {
            threads,
            ..Default::default()
        },
    )?;
    let total_run = t0.elapsed().as_secs_f64();
    let integration = result.timings.integration_s;
    let t1 = Instant::now();
    let files = mcap::write_run(&root, &pipeline, &result)?;
    let sink = t1.elapsed().as_secs_f64();
    let messages: u64 = files.iter().map(|f| f.messages).sum();
    let bytes: u64 = files.iter().map(|f| f.bytes).sum();
    let samples: u64 = result
        .cases
        .iter()
        .flat_map(|c| &c.members)
        .filter_map(|m| m.trajectory.as_ref().map(|t| t.len() as u64))
        .sum();
    println!(
        "pipeline {}: {} members, {} samples; run {:.3} s (integration {:.3} s)",
        pipeline.name(),
        result.members_integrated,
        samples,
        total_run,
        integration
    );
    println!(
        "mcap sink: {:.3} s = {:.2} x integration; {} files, {} messages, {:.1} MB; {:.0} messages/s, {:.1} MB/s",
        sink,
        sink / integration,
        files.len(),
        messages,
        bytes as f64 / 1e6,
        messages as f64 / sink,
        bytes as f64 / 1e6 / sink
    );
    Ok(())
}
