//! The scheduler files in deploy/ are valid: the Slurm scripts pass `bash -n` and shellcheck, the
//! Kubernetes manifest validates against the Kubernetes schemas (kubernetes-validate, strict), and
//! the validator does reject a broken copy (so the check can fail).

mod common;

use std::process::Command;

fn venv_tool(name: &str) -> std::path::PathBuf {
    common::client_python().parent().unwrap().join(name)
}

#[test]
fn slurm_scripts_pass_bash_n_and_shellcheck() {
    for script in [
        "deploy/slurm/wavestrike-array.sh",
        "deploy/slurm/wavestrike-stats.sh",
    ] {
        let path = common::root().join(script);
        let o = Command::new("bash").arg("-n").arg(&path).output().unwrap();
        assert!(
            o.status.success(),
            "bash -n {script}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let o = Command::new(venv_tool("shellcheck"))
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
