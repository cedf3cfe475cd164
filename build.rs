//! Records the SHA-256 of the model the binary embeds (models/graspcaps.onnx), for `--version`.

use sha2::{Digest, Sha256};

fn main() {
    let model = "models/graspcaps.onnx";
    println!("cargo:rerun-if-changed={model}");
    let bytes = std::fs::read(model).expect("models/graspcaps.onnx is part of the source tree");
    let sha = format!("{:x}", Sha256::digest(&bytes));
    println!("cargo:rustc-env=GRASPCAPS_MODEL_SHA256={sha}");
}
