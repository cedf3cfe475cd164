//! What the test modules share: where the checkout is, the `graspcaps` binary, and its JSON output.

use std::{path::PathBuf, process::Command};

/// The checkout's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `graspcaps` binary this build made.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_graspcaps"))
}

/// Runs `cmd`, asserts that it succeeded (showing its stderr when not), and parses its stdout as
/// JSON.
pub fn json(cmd: &mut Command) -> serde_json::Value {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}
