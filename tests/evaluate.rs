//! `graspcaps evaluate`: simulated grasp success on held-out dataset views, through the binary.

use std::process::Command;

#[test]
fn evaluate_scores_every_view_and_its_rates_follow_from_them() {
    let out = Command::new(env!("CARGO_BIN_EXE_graspcaps"))
        .args(["evaluate", "--views", "3", "--permutations", "2", "--json"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let views = e["views"].as_array().unwrap();
    assert_eq!(views.len(), 3);
    let classes = graspcaps::sim::objects::CLASSES;
    let q = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(0.0);
    for v in views {
        assert!(classes.contains(&v["class"].as_str().unwrap()), "{v}");
        assert!(
            classes.contains(&v["predicted_class"].as_str().unwrap()),
            "{v}"
        );
        for k in ["model_quality", "guess_quality", "annealed_quality"] {
            assert!((0.0..=1.0).contains(&q(v, k)), "{k} in {v}");
        }
    }
    for (rate, k) in [
        ("model_rate", "model_quality"),
        ("guess_rate", "guess_quality"),
        ("annealed_rate", "annealed_quality"),
    ] {
        let success = views.iter().filter(|v| q(v, k) >= 0.3).count() as f64 / 3.0;
        let mean = views.iter().map(|v| q(v, k)).sum::<f64>() / 3.0;
        assert!(
            (e[rate]["success"].as_f64().unwrap() - success).abs() < 1e-9,
            "{rate}"
        );
        assert!(
            (e[rate]["mean_quality"].as_f64().unwrap() - mean).abs() < 1e-6,
            "{rate}"
        );
    }
    let correct = views
        .iter()
        .filter(|v| v["class"] == v["predicted_class"])
        .count() as f64
        / 3.0;
    assert!((e["class_accuracy"].as_f64().unwrap() - correct).abs() < 1e-9);
}

#[test]
fn evaluate_names_a_broken_model() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.onnx");
    std::fs::write(&bad, b"not a model").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_graspcaps"))
        .args(["evaluate", "--views", "1", "--model"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.onnx") && err.contains("not an ONNX model"),
        "{err}"
    );
}
