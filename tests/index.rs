//! The attempt index kept between runs (issue 16): a second open of an unchanged log comes from
//! the index; any change to the log, a corrupt index or one that cannot be written beside the
//! log are detected, and the log is read afresh.

use std::path::Path;

use graspcaps::log::{
    ReadOptions, TrialLog, index,
    rig::synthetic::{self, Spec},
};

fn indexed() -> ReadOptions {
    ReadOptions {
        index: true,
        ..Default::default()
    }
}

fn write_log(path: &Path, attempts: u32) {
    std::fs::write(
        path,
        synthetic::to_vec(&Spec {
            attempts,
            ..Default::default()
        }),
    )
    .unwrap();
}

/// Puts a marker into every cached warning list, to see whether an open used the index.
fn mark(index_file: &Path) {
    let text = std::fs::read_to_string(index_file).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for e in v["entries"].as_array_mut().unwrap() {
        e["log"]["warnings"] = serde_json::json!(["MARK: from the index"]);
    }
    std::fs::write(index_file, v.to_string()).unwrap();
}

#[test]
fn a_second_open_comes_from_the_index_until_the_log_changes() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.mcap");
    write_log(&log, 3);
    let first = TrialLog::open(&log, &indexed()).unwrap();
    let beside = &index::places(&log)[0];
    assert!(beside.is_file(), "no index beside the log");
    mark(beside);
    let second = TrialLog::open(&log, &indexed()).unwrap();
    assert_eq!(second.warnings, ["MARK: from the index"]);
    // The same log otherwise: attempts whole, depth frames decodable from the cached locators.
    assert_eq!(second.attempts.len(), first.attempts.len());
    for (a, b) in second.attempts.iter().zip(&first.attempts) {
        assert_eq!(
            (a.attempt, a.start_ns, a.end_ns, a.depth, &a.gripper_trace),
            (b.attempt, b.start_ns, b.end_ns, b.depth, &b.gripper_trace)
        );
        assert_eq!(
            a.camera_pose.map(|p| p.translation),
            b.camera_pose.map(|p| p.translation)
        );
        assert_eq!(
            second.depth_image(a).unwrap().width,
            first.depth_image(b).unwrap().width
        );
    }
    // Without the index option the log is read afresh.
    let fresh = TrialLog::open(&log, &ReadOptions::default()).unwrap();
    assert!(fresh.warnings.iter().all(|w| !w.contains("MARK")));
    // Other reading options are another entry, not this one.
    let validating = ReadOptions {
        validate_all: true,
        ..indexed()
    };
    assert!(
        TrialLog::open(&log, &validating)
            .unwrap()
            .warnings
            .iter()
            .all(|w| !w.contains("MARK"))
    );
    // The log rewritten (another recording under the name): the index is not trusted.
    write_log(&log, 4);
    let changed = TrialLog::open(&log, &indexed()).unwrap();
    assert_eq!(changed.attempts.len(), 4);
    assert!(changed.warnings.iter().all(|w| !w.contains("MARK")));
    assert!(
        changed
            .warnings
            .iter()
            .any(|w| w.contains("another state of the log")),
        "{:?}",
        changed.warnings
    );
    // Rebuilt: the next open is clean.
    assert!(
        TrialLog::open(&log, &indexed())
            .unwrap()
            .warnings
            .is_empty()
    );
}

#[test]
fn a_corrupt_index_is_reported_and_rebuilt() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.mcap");
    write_log(&log, 2);
    TrialLog::open(&log, &indexed()).unwrap();
    let beside = &index::places(&log)[0];
    let text = std::fs::read(beside).unwrap();
    std::fs::write(beside, &text[..text.len() / 2]).unwrap();
    let reopened = TrialLog::open(&log, &indexed()).unwrap();
    assert_eq!(reopened.attempts.len(), 2);
    assert!(
        reopened
            .warnings
            .iter()
            .any(|w| w.contains("corrupt attempt index") && w.contains("trial.mcap")),
        "{:?}",
        reopened.warnings
    );
    // Rebuilt: whole again, and the next open has no warning.
    serde_json::from_slice::<serde_json::Value>(&std::fs::read(beside).unwrap()).unwrap();
    assert!(
        TrialLog::open(&log, &indexed())
            .unwrap()
            .warnings
            .is_empty()
    );
}

/// Where the index cannot be written beside the log, it goes to the cache folder; where it can be
/// written nowhere, that is a warning and the log still opens.
#[test]
fn an_index_that_cannot_be_written_beside_the_log_goes_to_the_cache_folder() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.mcap");
    write_log(&log, 2);
    // A folder where the index would go (root can write anywhere, so chmod would not do).
    std::fs::create_dir(dir.path().join("trial.mcap.graspcaps-index.json")).unwrap();
    let cache = dir.path().join("cache");
    let info = |cache: &Path| {
        crate::common::bin()
            .args(["info", "--json"])
            .arg(&log)
            .env("XDG_CACHE_HOME", cache)
            .output()
            .unwrap()
    };
    let out = info(&cache);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let in_cache: Vec<_> = std::fs::read_dir(cache.join("graspcaps/index"))
        .unwrap()
        .flatten()
        .collect();
    assert_eq!(in_cache.len(), 1);
    // Nowhere to write: a warning, and the same attempts.
    let blocked = dir.path().join("blocked");
    std::fs::write(&blocked, b"a file, not a folder").unwrap();
    let out = info(&blocked);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["attempts"].as_array().unwrap().len(), 2);
    let w = v["warnings"].to_string();
    assert!(w.contains("could not be written"), "{w}");
}

/// The index is checked by each file's size, time and quick fingerprint (its first and last
/// 64 KiB), and a log opened from it carries the full fingerprint labels are keyed by: the same
/// as a fresh read's. A rewrite that keeps the size and the time but changes the summary at the
/// end is still caught.
#[test]
fn the_index_keeps_the_full_fingerprint_and_catches_a_same_size_rewrite() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("trial.mcap");
    write_log(&log, 3);
    let fresh = TrialLog::open(&log, &ReadOptions::default()).unwrap();
    TrialLog::open(&log, &indexed()).unwrap();
    let beside = &index::places(&log)[0];
    mark(beside);
    let cached = TrialLog::open(&log, &indexed()).unwrap();
    assert_eq!(cached.warnings, ["MARK: from the index"]);
    assert_eq!(cached.fingerprint, fresh.fingerprint);

    let mtime = std::fs::metadata(&log).unwrap().modified().unwrap();
    let mut bytes = std::fs::read(&log).unwrap();
    let n = bytes.len();
    bytes[n - 30] ^= 0x01; // in the footer's summary CRC area
    std::fs::write(&log, &bytes).unwrap();
    std::fs::File::options()
        .write(true)
        .open(&log)
        .unwrap()
        .set_modified(mtime)
        .unwrap();
    assert_eq!(std::fs::metadata(&log).unwrap().len() as usize, n);
    let reread = TrialLog::open(&log, &indexed()).unwrap();
    assert!(
        reread.warnings.iter().all(|w| !w.contains("MARK")),
        "{:?}",
        reread.warnings
    );
}

/// A log followed while it is recorded becomes indexed once its footer arrives: the next open of
/// the finished log comes from the index, with what following found.
#[test]
fn a_followed_log_is_indexed_when_its_recording_ends() {
    use std::io::Write;
    let bytes = synthetic::to_vec(&Spec {
        attempts: 4,
        ..Default::default()
    });
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("live.mcap");
    let cut = bytes.len() / 2;
    std::fs::write(&log, &bytes[..cut]).unwrap();
    let (mut follower, _) = graspcaps::log::follow::Follower::open(&log, &indexed()).unwrap();
    let beside = &index::places(&log)[0];
    assert!(!beside.exists(), "no index while the log is recorded");
    let mut file = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
    file.write_all(&bytes[cut..]).unwrap();
    file.flush().unwrap();
    let followed = follower.poll().unwrap().unwrap();
    assert!(follower.finished);
    assert!(beside.is_file(), "indexed once the footer arrived");
    mark(beside);
    let next = TrialLog::open(&log, &indexed()).unwrap();
    assert_eq!(next.warnings, ["MARK: from the index"]);
    assert_eq!(next.attempts.len(), 4);
    assert_eq!(next.fingerprint, followed.fingerprint);
    let fresh = TrialLog::open(&log, &ReadOptions::default()).unwrap();
    for (a, b) in next.attempts.iter().zip(&fresh.attempts) {
        assert_eq!(
            (
                a.attempt,
                a.start_ns,
                a.end_ns,
                a.depth_time_ns,
                &a.gripper_trace
            ),
            (
                b.attempt,
                b.start_ns,
                b.end_ns,
                b.depth_time_ns,
                &b.gripper_trace
            )
        );
        assert_eq!(
            next.depth_image(a).unwrap().depth_m.len(),
            fresh.depth_image(b).unwrap().depth_m.len()
        );
    }
}
