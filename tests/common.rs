//! What the test modules share: where the checkout is, and the `graspcaps` binary.

use std::{path::PathBuf, process::Command};

/// The checkout's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `graspcaps` binary this build made.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_graspcaps"))
}
