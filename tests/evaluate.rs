//! `graspcaps evaluate`: simulated grasp success on held-out dataset views, through the binary.

use crate::common::{bin, json};

#[test]
fn evaluate_scores_every_view_and_its_rates_follow_from_them() {
    let e = json(
        bin()
            .args(["evaluate", "--views", "3", "--permutations", "2", "--json"])
            .current_dir(env!("CARGO_MANIFEST_DIR")),
    );
    let views = e["views"].as_array().unwrap();
    assert_eq!(views.len(), 3);
    let classes = graspcaps::classes::CLASSES;
    let models = e["models"].as_array().unwrap();
    assert_eq!(models.len(), 2, "both bundled models by default");
    for v in views {
        assert!(classes.contains(&v["class"].as_str().unwrap()), "{v}");
        for m in v["models"].as_array().unwrap() {
            assert!(
                classes.contains(&m["predicted_class"].as_str().unwrap()),
                "{v}"
            );
        }
    }
    let held = |v: &serde_json::Value, f: &dyn Fn(&serde_json::Value) -> &serde_json::Value| {
        f(v).as_bool() == Some(true)
    };
    for (m, summary) in models.iter().enumerate() {
        let k = views
            .iter()
            .filter(|v| held(v, &|v| &v["models"][m]["held"]))
            .count() as u64;
        assert_eq!(summary["success"]["successes"].as_u64(), Some(k));
        assert_eq!(summary["success"]["attempts"].as_u64(), Some(3));
        let lo = summary["success"]["low"].as_f64().unwrap();
        let hi = summary["success"]["high"].as_f64().unwrap();
        assert!(lo <= k as f64 / 3.0 && k as f64 / 3.0 <= hi);
        let correct = views
            .iter()
            .filter(|v| v["class"] == v["models"][m]["predicted_class"])
            .count() as f64
            / 3.0;
        assert!((summary["class_accuracy"].as_f64().unwrap() - correct).abs() < 1e-9);
    }
    let planner = views.iter().filter(|v| held(v, &|v| &v["planner"])).count() as u64;
    assert_eq!(e["planner"]["successes"].as_u64(), Some(planner));
    let oracle = views.iter().filter(|v| held(v, &|v| &v["oracle"])).count() as u64;
    assert_eq!(e["oracle"]["successes"].as_u64(), Some(oracle));
    let c = &e["comparison"];
    let total: u64 = ["both", "only_a", "only_b", "neither"]
        .iter()
        .map(|k| c[k].as_u64().unwrap())
        .sum();
    assert_eq!(total, 3);
    assert!((0.0..=1.0).contains(&c["p_value"].as_f64().unwrap()));
}

#[test]
fn evaluate_names_a_broken_model() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.onnx");
    std::fs::write(&bad, b"not a model").unwrap();
    let out = bin()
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
