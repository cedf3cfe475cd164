//! `graspcaps info` as a user runs it: text, `--json`, and errors with exit codes.

use crate::common::{bin, json};
use std::io::Write;

use graspcaps::log::rig::synthetic::{self, Spec};

fn fixture(name: &str) -> String {
    format!("{}/tests/data/mcap/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn json_has_the_documented_shape() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.mcap");
    std::fs::write(&log, synthetic::to_vec(&Spec::default())).unwrap();
    let v = json(bin().args(["info", "--json"]).arg(&log));
    let channels = v["channels"].as_array().unwrap();
    let depth = channels
        .iter()
        .find(|c| c["topic"] == "/camera/depth/image_raw")
        .unwrap();
    assert_eq!(depth["schema"], "sensor_msgs/msg/Image");
    assert_eq!(depth["message_encoding"], "cdr");
    assert_eq!(depth["message_count"], 9);
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts.len(), 3);
    assert_eq!(attempts[0]["attempt"], 1);
    assert_eq!(attempts[0]["scenario"], "isolated");
    assert_eq!(attempts[1]["classes"][0], "mug");
    assert_eq!(attempts[2]["outcome"], "failure");
    assert_eq!(attempts[0]["segmented_by"], "events");
    assert!(attempts[0]["depth_time_ns"].as_u64().unwrap() > synthetic::T0);
    assert_eq!(v["warnings"].as_array().unwrap().len(), 0);

    // A directory expands to its logs.
    let text = bin().arg("info").arg(dir.path()).output().unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("attempts (3, split by events)"), "{text}");
}

#[test]
fn real_file_text_lists_channels_and_warnings() {
    let out = bin()
        .args(["info", &fixture("rosbags-rs_test_bag_mcap.mcap")])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("channels (94)"), "{text}");
    assert!(text.contains("image data has 30 bytes"), "{text}");
}

#[test]
fn bad_input_fails_with_the_file_named() {
    let mut f = tempfile::Builder::new().suffix(".mcap").tempfile().unwrap();
    f.write_all(b"definitely not mcap").unwrap();
    let out = bin().arg("info").arg(f.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains(&f.path().display().to_string()) && err.contains("bad magic"),
        "{err}"
    );

    let out = bin()
        .args(["info", "/nonexistent/x.mcap"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/x.mcap: cannot open"));

    let mut map = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    map.write_all(b"[topics]\nnot_a_topic = 1\n").unwrap();
    let out = bin()
        .args(["info", "--topics"])
        .arg(map.path())
        .arg(fixture("rosbag2_talker.mcap"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("invalid topic map"));
}

#[cfg(not(feature = "rerun"))]
#[test]
fn replay_to_rerun_without_the_feature_says_how_to_get_it() {
    let out = bin()
        .args(["replay", "trials/isolated.mcap", "--rerun", "x.rrd"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--features rerun"));
}

#[test]
fn a_urdf_sizes_the_robot_links_info_lists_and_a_broken_one_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("rig.toml");
    std::fs::write(
        &map,
        "[robot]\nurdf = \"arm.urdf\"\nradii = { tool0 = 0.03 }\n",
    )
    .unwrap();
    let urdf = dir.path().join("arm.urdf");
    std::fs::write(
        &urdf,
        "<robot name=\"arm\"><link name=\"base_link\"><collision><geometry>\
         <box size=\"0.3 0.2 0.1\"/></geometry></collision></link></robot>",
    )
    .unwrap();
    let trial = format!("{}/trials/isolated.mcap", env!("CARGO_MANIFEST_DIR"));
    let v = json(
        bin()
            .args(["info", "--json", "--topics"])
            .arg(&map)
            .arg(&trial),
    );
    let radius = |name: &str| {
        v["robot_links"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| l["name"] == name)
            .unwrap_or_else(|| panic!("{name}: {}", v["robot_links"]))["radius_m"]
            .as_f64()
            .unwrap()
    };
    // The box's two smaller sides, 0.1 and 0.2: half their diagonal.
    assert!((radius("base_link") - 0.05f64.hypot(0.1)).abs() < 1e-9);
    assert_eq!(radius("tool0"), 0.03);
    let text = bin()
        .args(["info", "--topics"])
        .arg(&map)
        .arg(&trial)
        .output()
        .unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("tool0 0.030 m") && text.contains("base_link 0.112 m"),
        "{text}"
    );
    // A URDF cut off mid-write: an error naming it.
    std::fs::write(&urdf, "<robot name=\"arm\"><link name=\"base_link\">").unwrap();
    let out = bin()
        .args(["info", "--topics"])
        .arg(&map)
        .arg(&trial)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("arm.urdf") && err.contains("invalid URDF"),
        "{err}"
    );
}
