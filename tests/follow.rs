//! Following a log while it is recorded: a recorder is imitated by appending a finished log's
//! bytes to a file piece by piece (cut anywhere, mid-record included), and the follower must see
//! what a reader of the whole file sees once all of it is there, with the attempt not yet ended
//! marked in progress meanwhile.

use std::io::Write;

use graspcaps::log::{
    ReadOptions, TrialLog,
    follow::Follower,
    rig::{
        synthetic::{self, Spec},
        writer::WriterOptions,
    },
};

/// A summary-less log (as a recorder writes it until it closes) in small chunks.
fn recording() -> Vec<u8> {
    synthetic::to_vec(&Spec {
        attempts: 6,
        writer: WriterOptions {
            compression: None,
            chunk_size: 16 << 10,
            summary: false,
        },
        ..Default::default()
    })
}

#[test]
fn a_growing_log_gains_its_attempts_as_they_are_written() {
    let bytes = recording();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let whole = {
        std::fs::write(dir.path().join("whole.mcap"), &bytes).unwrap();
        TrialLog::open(&dir.path().join("whole.mcap"), &ReadOptions::default()).unwrap()
    };
    assert_eq!(whole.attempts.len(), 6);

    // The first 40 %: the header and some chunks, cut in the middle of a record.
    let cut = bytes.len() * 2 / 5;
    std::fs::write(&path, &bytes[..cut]).unwrap();
    let (mut follower, first) = Follower::open(&path, &ReadOptions::default()).unwrap();
    assert!(!follower.finished);
    let seen = first.attempts.len();
    assert!((1..6).contains(&seen), "{seen} attempts in 40 %");
    assert!(first.attempts.last().unwrap().in_progress);
    assert!(first.attempts[..seen - 1].iter().all(|a| !a.in_progress));
    // Nothing new: nothing to do.
    assert!(follower.poll().unwrap().is_none());

    // The rest, in uneven pieces; every look sees at least as many attempts as the one before.
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .unwrap();
    let mut at = cut;
    let mut counts = vec![seen];
    let mut last = None;
    for step in [1usize, 7, 5000, 31, 20_000, usize::MAX] {
        let to = at.saturating_add(step).min(bytes.len());
        file.write_all(&bytes[at..to]).unwrap();
        file.flush().unwrap();
        at = to;
        if let Some(log) = follower.poll().unwrap() {
            counts.push(log.attempts.len());
            last = Some(log);
        }
        if at == bytes.len() {
            break;
        }
    }
    assert!(counts.windows(2).all(|w| w[0] <= w[1]), "{counts:?}");
    assert!(follower.finished, "the footer was written");
    let last = last.unwrap();
    assert_eq!(last.attempts.len(), whole.attempts.len());
    for (a, b) in last.attempts.iter().zip(&whole.attempts) {
        assert!(!a.in_progress);
        assert_eq!(
            (a.attempt, a.start_ns, a.end_ns, a.grasp_ns, a.depth_time_ns),
            (b.attempt, b.start_ns, b.end_ns, b.grasp_ns, b.depth_time_ns)
        );
        // The same frame, bit for bit (NaN holes included).
        let bits = |log: &TrialLog, a| -> Vec<u32> {
            let d = log.depth_image(a).unwrap();
            d.depth_m.iter().map(|v| v.to_bits()).collect()
        };
        assert!(bits(&last, a) == bits(&whole, b), "attempt {}", a.attempt);
    }
    // The same warnings, but for the missing summary, which a followed log is expected to lack.
    let whole_warnings: Vec<&String> = whole
        .warnings
        .iter()
        .filter(|w| !w.starts_with("no summary section"))
        .collect();
    assert_eq!(last.warnings.iter().collect::<Vec<_>>(), whole_warnings);
}

#[test]
fn a_log_that_shrinks_while_followed_is_an_error_naming_it() {
    let bytes = recording();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let (mut follower, _) = Follower::open(&path, &ReadOptions::default()).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 4]).unwrap();
    let Err(e) = follower.poll() else {
        panic!("a shrunk log was taken")
    };
    let e = e.to_string();
    assert!(e.contains("live.mcap") && e.contains("shrank"), "{e}");
}
