//! The scheduler files in deploy/ are valid and do what they say: the Slurm scripts pass `bash -n`
//! and shellcheck, the Kubernetes manifest validates against the Kubernetes schemas
//! (kubernetes-validate, strict; a broken copy is rejected, so the check can fail), the array
//! script runs a 1-based array as local processes, submit.sh submits what it documents (to a
//! recording stand-in for sbatch; tests/slurm.rs runs it on a real Slurm), and the manifest's
//! container command lines, run as local processes with the environment Kubernetes sets, give
//! the outputs of a single-process run.

mod common;

use std::path::Path;
use std::process::Command;

fn venv_tool(name: &str) -> std::path::PathBuf {
    common::client_python().parent().unwrap().join(name)
}

#[test]
fn slurm_scripts_pass_bash_n_and_shellcheck() {
    for script in [
        "deploy/slurm/wavestrike-array.sh",
        "deploy/slurm/wavestrike-stats.sh",
        "deploy/slurm/submit.sh",
        "tests/slurm/cluster.sh",
        "tests/slurm/run.sh",
    ] {
        let path = common::root().join(script);
        let o = Command::new("bash").arg("-n").arg(&path).output().unwrap();
        assert!(
            o.status.success(),
            "bash -n {script}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let o = Command::new(venv_tool("shellcheck"))
            .arg("--external-sources")
            .current_dir(common::root())
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "shellcheck {script}:\n{}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    // A script with an unquoted variable is flagged: shellcheck really runs.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.sh");
    std::fs::write(&bad, "#!/usr/bin/env bash\nout=$1\nrm -rf $out/*\n").unwrap();
    assert!(!Command::new(venv_tool("shellcheck"))
        .arg(&bad)
        .output()
        .unwrap()
        .status
        .success());
}

#[test]
fn kubernetes_manifest_validates_and_a_broken_one_does_not() {
    let manifest = common::root().join("deploy/kubernetes/wavestrike-indexed-job.yaml");
    let validate = |p: &std::path::Path| {
        Command::new(venv_tool("kubernetes-validate"))
            .args(["--strict", "--quiet"])
            .arg(p)
            .output()
            .unwrap()
    };
    let o = validate(&manifest);
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(&manifest).unwrap();
    assert!(text.contains("completionMode: Indexed") && text.contains("\"stats\""));
    // The shard count passed to wavestrike equals the Job's completions.
    let completions = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("completions: "))
        .unwrap();
    assert!(
        text.contains(&format!("- --shard-count\n            - \"{completions}\"")),
        "shard count must equal completions ({completions})"
    );
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.yaml");
    std::fs::write(
        &bad,
        text.replacen("completions: 16", "completions: sixteen", 1),
    )
    .unwrap();
    assert!(!validate(&bad).status.success());
}

/// The array script with the environment Slurm gives a task (and the caller's variables).
fn array_task(out: &Path, task_id: u32, env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new("bash");
    c.arg(common::root().join("deploy/slurm/wavestrike-array.sh"))
        .arg(common::smoke_pipeline())
        .arg(out)
        .env("WAVESTRIKE_BIN", env!("CARGO_BIN_EXE_wavestrike"))
        .env("SLURM_ARRAY_TASK_ID", task_id.to_string())
        .env("SLURM_CPUS_PER_TASK", "1");
    for var in [
        "WAVESTRIKE_SHARD_COUNT",
        "WAVESTRIKE_SHARD_INDEX_BASE",
        "SLURM_ARRAY_TASK_COUNT",
    ] {
        c.env_remove(var);
    }
    c.envs(env.iter().copied());
    c.output().unwrap()
}

#[test]
fn a_one_based_slurm_array_runs_every_shard_and_equals_a_single_run() {
    // `sbatch --array=1-3` with WAVESTRIKE_SHARD_INDEX_BASE=1: tasks 1, 2, 3 are shards 0, 1, 2.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    for task in 1..=3 {
        let o = array_task(
            &out,
            task,
            &[
                ("SLURM_ARRAY_TASK_COUNT", "3"),
                ("WAVESTRIKE_SHARD_COUNT", "3"),
                ("WAVESTRIKE_SHARD_INDEX_BASE", "1"),
            ],
        );
        assert!(
            o.status.success(),
            "task {task}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(out
            .join(format!("manifests/shard-0000{}-of-00003.json", task - 1))
            .is_file());
    }
    // A task below the base is refused by the script before wavestrike runs.
    let o = array_task(&out, 0, &[("WAVESTRIKE_SHARD_INDEX_BASE", "1")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("WAVESTRIKE_SHARD_INDEX_BASE = 1"));
    let o = Command::new("bash")
        .arg(common::root().join("deploy/slurm/wavestrike-stats.sh"))
        .arg(&out)
        .env("WAVESTRIKE_BIN", env!("CARGO_BIN_EXE_wavestrike"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    common::assert_equals_smoke_reference(&out, "1-based array");
}

#[test]
fn submit_sh_submits_the_array_and_the_stats_job_and_refuses_bad_arguments() {
    // A stand-in for sbatch that records its arguments and answers like `sbatch --parsable`.
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let calls = dir.path().join("calls");
    let fake = bin.join("sbatch");
    std::fs::write(
        &fake,
        format!(
            "#!/usr/bin/env bash\necho \"$*\" >> {}\necho $((100 + $(wc -l < {})))\n",
            calls.display(),
            calls.display()
        ),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let submit = |args: &[&str]| {
        Command::new("bash")
            .arg(common::root().join("deploy/slurm/submit.sh"))
            .arg(common::smoke_pipeline())
            .arg(dir.path().join("out"))
            .args(args)
            .env(
                "PATH",
                format!("{}:{}", bin.display(), std::env::var("PATH").unwrap()),
            )
            .env("WAVESTRIKE_BIN", env!("CARGO_BIN_EXE_wavestrike"))
            .output()
            .unwrap()
    };
    for (args, needle) in [
        (&["--shards", "0"][..], "--shards = '0' is out of range"),
        (&["--cpus", "two"][..], "--cpus = 'two' is out of range"),
        (&["--indices", "1;rm"][..], "--indices"),
        (&["--bogus"][..], "unknown argument '--bogus'"),
    ] {
        let o = submit(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(needle),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!calls.exists(), "{args:?}: sbatch was called");
    }
    let o = submit(&["--shards", "3", "--cpus", "2", "--", "--partition=batch"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        "array_job=101\nstats_job=102\n"
    );
    let recorded = std::fs::read_to_string(&calls).unwrap();
    let lines: Vec<&str> = recorded.lines().collect();
    assert_eq!(lines.len(), 2, "{recorded}");
    for want in [
        "--parsable",
        "--array=0-2",
        "--cpus-per-task=2",
        "WAVESTRIKE_SHARD_COUNT=3",
        "--partition=batch",
        "deploy/slurm/wavestrike-array.sh",
    ] {
        assert!(lines[0].contains(want), "{want} not in {}", lines[0]);
    }
    for want in [
        "--dependency=afterok:101",
        "--kill-on-invalid-dep=yes",
        "--partition=batch",
        "deploy/slurm/wavestrike-stats.sh",
    ] {
        assert!(lines[1].contains(want), "{want} not in {}", lines[1]);
    }
    // A retry of one index keeps the run's shard count.
    std::fs::remove_file(&calls).unwrap();
    let o = submit(&["--shards", "3", "--indices", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let recorded = std::fs::read_to_string(&calls).unwrap();
    assert!(
        recorded.contains("--array=1 ") && recorded.contains("WAVESTRIKE_SHARD_COUNT=3"),
        "{recorded}"
    );
}

/// The manifest's documents as JSON (parsed by PyYAML, not by the code under test).
fn manifest_documents() -> Vec<serde_json::Value> {
    let o = Command::new(common::client_python())
        .args([
            "-c",
            "import json, sys, yaml; print(json.dumps(list(yaml.safe_load_all(open(sys.argv[1])))))",
        ])
        .arg(common::root().join("deploy/kubernetes/wavestrike-indexed-job.yaml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Run a Job's container as a local process: its exact command line, `wavestrike` on PATH being
/// the binary under test, each volume's mount path mapped to a local directory, and `env`.
fn run_container(job: &serde_json::Value, mounts: &[(&str, &Path)], env: &[(&str, String)]) {
    let spec = &job["spec"]["template"]["spec"];
    let container = &spec["containers"][0];
    let words: Vec<String> = container["command"]
        .as_array()
        .expect("the container names its command")
        .iter()
        .chain(container["args"].as_array().unwrap())
        .map(|w| {
            let w = w.as_str().expect("string arguments").to_string();
            mounts
                .iter()
                .fold(w, |w, (mount, local)| match w.strip_prefix(mount) {
                    Some(rest) if rest.is_empty() || rest.starts_with('/') => {
                        format!("{}{rest}", local.display())
                    }
                    _ => w,
                })
        })
        .collect();
    assert_eq!(words[0], "wavestrike");
    for m in container["volumeMounts"].as_array().unwrap() {
        let path = m["mountPath"].as_str().unwrap();
        assert!(
            mounts.iter().any(|(p, _)| *p == path),
            "unmapped mount {path}"
        );
    }
    let o = Command::new(env!("CARGO_BIN_EXE_wavestrike"))
        .args(&words[1..])
        .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}: {words:?} {env:?}: {}",
        job["metadata"]["name"],
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn kubernetes_command_lines_as_local_processes_equal_a_single_run() {
    let docs = manifest_documents();
    let [shards, stats] = &docs[..] else {
        panic!("two documents expected, got {}", docs.len());
    };
    assert_eq!(shards["spec"]["completionMode"], "Indexed");
    let completions = shards["spec"]["completions"].as_u64().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (data, config) = (dir.path().join("data"), dir.path().join("config"));
    std::fs::create_dir_all(&data).unwrap();
    std::fs::create_dir_all(&config).unwrap();
    // The ConfigMap holds the pipeline under the name the command line reads.
    std::fs::copy(common::smoke_pipeline(), config.join("pipeline.toml")).unwrap();
    let mounts = [("/data", data.as_path()), ("/config", config.as_path())];
    for index in 0..completions {
        run_container(
            shards,
            &mounts,
            &[("JOB_COMPLETION_INDEX", index.to_string())],
        );
    }
    run_container(stats, &mounts, &[]);
    let out = data.join("run");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["shard_count"], completions);
    assert_eq!(manifest["complete"], true);
    common::assert_equals_smoke_reference(&out, "Kubernetes Indexed Job");
}
