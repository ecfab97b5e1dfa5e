//! End-to-end benchmarks of the paper run (issue 8): `cargo bench --bench pipeline`.
//!
//! The paper pipeline (4 cases × 101 members × 6 depths) with outputs off, with Parquet, with
//! full-rate MCAP, and thread scaling from 1 to all cores. Each iteration integrates every member
//! and computes the statistics; the output variants also write into a scratch directory.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use wavestrike::config::Pipeline;
use wavestrike::output::{write_run, OutputDir};
use wavestrike::pipeline::{run, RunOptions};

fn variant(parquet: bool, mcap: bool) -> Pipeline {
    let mut p = Pipeline::embedded_default();
    p.file.outputs.parquet = parquet;
    p.file.outputs.mcap.enabled = mcap;
    p.file.outputs.report = false;
    p.file.outputs.figures = false;
    p
}

fn paper_run(c: &mut Criterion) {
    let mut group = c.benchmark_group("paper run");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(15))
        .warm_up_time(Duration::from_secs(1));
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    for threads in 1..=cores {
        let p = variant(false, false);
        let opts = RunOptions {
            threads: Some(threads),
            ..Default::default()
        };
        group.bench_function(format!("outputs off, {threads} thread(s)"), |b| {
            b.iter(|| run(&p, &opts).unwrap().members_integrated)
        });
    }
    let scratch = tempfile::tempdir().unwrap();
    for (name, parquet, mcap) in [
        ("statistics + Parquet", true, false),
        ("statistics + Parquet + full-rate MCAP", true, true),
    ] {
        let p = variant(parquet, mcap);
        let opts = RunOptions::default();
        group.bench_function(format!("{name}, all threads"), |b| {
            b.iter(|| {
                let out = scratch.path().join(name.replace(' ', "_"));
                let _ = std::fs::remove_dir_all(&out);
                let dir = OutputDir::prepare(&out, &p, opts.shard, true).unwrap();
                let result = run(&p, &opts).unwrap();
                write_run(&dir, &p, result).unwrap().footer.len()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, paper_run);
criterion_main!(benches);
