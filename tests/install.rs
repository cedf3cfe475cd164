//! The installed binary (issue 16, installable): it works from any folder with the model it
//! embeds, says which model in `--version`, and prints shell completions and its manual page.

use crate::common::{bin, json, root};

use sha2::{Digest, Sha256};

fn model_sha() -> String {
    format!(
        "{:x}",
        Sha256::digest(std::fs::read(root().join("models/graspcaps.onnx")).unwrap())
    )
}

#[test]
fn version_names_the_embedded_model_and_its_sha256() {
    let out = bin().arg("--version").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(text.contains(env!("CARGO_PKG_VERSION")), "{text}");
    assert!(text.contains(&model_sha()), "{text}");
}

#[test]
fn replay_works_from_a_folder_without_models() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("elsewhere");
    let cache = dir.path().join("cache");
    std::fs::create_dir(&work).unwrap();
    std::fs::copy(
        root().join("trials/isolated.mcap"),
        work.join("isolated.mcap"),
    )
    .unwrap();
    let replay = json(
        bin()
            .args(["replay", "--json", "--no-cache", "isolated.mcap"])
            .current_dir(&work)
            .env("XDG_CACHE_HOME", &cache),
    );
    assert_eq!(replay["attempts"].as_array().unwrap().len(), 10);
    // The embedded model, written once to the cache folder under its SHA-256.
    let sha = model_sha();
    let written = cache
        .join("graspcaps")
        .join(format!("graspcaps-{}.onnx", &sha[..16]));
    let bytes = std::fs::read(&written).unwrap();
    assert_eq!(format!("{:x}", Sha256::digest(&bytes)), sha);
}

#[test]
fn completions_and_the_manual_page() {
    let out = bin().args(["completions", "bash"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("_graspcaps") && text.contains("--follow"),
        "{text}"
    );
    let out = bin().arg("man").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains(".TH graspcaps"),
        "{}",
        &text[..200.min(text.len())]
    );
    assert!(text.contains("review"));
}
