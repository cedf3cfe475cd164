//! Unix manners: a command whose reader stops early (`graspcaps replay LOG --json | head -c 100`)
//! ends quietly with status 0, never a panic or an error message.

use std::process::Stdio;

use crate::common::{bin, root};

/// Runs `graspcaps args` with its stdout a pipe whose reading end is closed before the command
/// writes; returns its stderr after checking that it ended well.
fn into_a_closed_pipe(args: &[&str]) -> String {
    let mut child = bin()
        .args(args)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "graspcaps {}: {:?}\n{stderr}",
        args.join(" "),
        out.status
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!stderr.contains("error"), "{stderr}");
    stderr
}

#[test]
fn every_command_that_prints_ends_quietly_when_its_reader_goes() {
    let dir = tempfile::tempdir().unwrap();
    // A copy of a sample log, so that the replay cache and the index are written there.
    let log = dir.path().join("pile.mcap");
    std::fs::copy(root().join("trials/pile.mcap"), &log).unwrap();
    let log = log.to_str().unwrap();
    let sim = dir.path().join("sim.mcap");
    let report = dir.path().join("report");
    for args in [
        vec!["man"],
        vec!["completions", "bash"],
        vec!["--help"],
        vec!["info", log],
        vec!["info", "--json", log],
        vec!["replay", log, "--json", "--no-cache"],
        vec!["replay", log],
        vec![
            "simulate",
            "--scenario",
            "isolated",
            "--attempts",
            "2",
            "--seed",
            "1",
            "--json",
            "--out",
            sim.to_str().unwrap(),
        ],
        vec![
            "report",
            log,
            "--no-model",
            "--out",
            report.to_str().unwrap(),
        ],
        vec!["evaluate", "--views", "1", "--json"],
    ] {
        into_a_closed_pipe(&args);
    }
}
