//! Labels into a copy of the log: every message of the original re-written to a new MCAP file,
//! plus one metadata record `graspcaps.labels` with an entry per labelled attempt (its label as
//! JSON) and the original's fingerprint. The original is never touched.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use super::ReviewError;
use crate::labels::journal::Label;

/// `trial.mcap` -> `trial.labelled.mcap`.
pub fn default_path(log: &Path) -> PathBuf {
    let stem = log
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    log.with_file_name(format!("{stem}.labelled.mcap"))
}

/// Writes the copy; returns the number of labels written.
pub fn write(
    log: &Path,
    labels: &BTreeMap<u32, Label>,
    fingerprint: &str,
    out: &Path,
) -> Result<usize, ReviewError> {
    let at = |e: String| ReviewError::file(log, e);
    let bytes = std::fs::read(log).map_err(|e| at(format!("cannot read: {e}")))?;
    // Written under a temporary name and renamed when complete, so a crash or a full disk never
    // leaves half a copy under the final name.
    let mut tmp_name = out.as_os_str().to_owned();
    tmp_name.push(".tmp");
    let tmp = PathBuf::from(tmp_name);
    let result = copy_with_labels(&bytes, labels, fingerprint, &tmp, &at);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, out).map_err(|e| ReviewError::file(out, format!("cannot write: {e}")))?;
    Ok(labels.len())
}

fn copy_with_labels(
    bytes: &[u8],
    labels: &BTreeMap<u32, Label>,
    fingerprint: &str,
    out: &Path,
    at: &dyn Fn(String) -> ReviewError,
) -> Result<(), ReviewError> {
    let file = std::fs::File::create(out)
        .map_err(|e| ReviewError::file(out, format!("cannot create: {e}")))?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .map_err(|e| ReviewError::file(out, e.to_string()))?;
    let stream = mcap::MessageStream::new(bytes).map_err(|e| at(e.to_string()))?;
    for m in stream {
        let m = m.map_err(|e| {
            at(format!(
                "cannot copy (the log is damaged; labels stay in the journal): {e}"
            ))
        })?;
        w.write(&m)
            .map_err(|e| ReviewError::file(out, e.to_string()))?;
    }
    let mut entries = BTreeMap::new();
    entries.insert("source_fingerprint".to_string(), fingerprint.to_string());
    for (attempt, label) in labels {
        entries.insert(
            format!("attempt.{attempt}"),
            serde_json::to_string(label).expect("json"),
        );
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "graspcaps.labels".into(),
        metadata: entries,
    })
    .map_err(|e| ReviewError::file(out, e.to_string()))?;
    w.finish()
        .map_err(|e| ReviewError::file(out, e.to_string()))?;
    drop(w);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{labels::journal::Verdict, log::rig::synthetic};

    #[test]
    fn copy_has_every_message_and_the_labels() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("t.mcap");
        std::fs::write(&log, synthetic::to_vec(&synthetic::Spec::default())).unwrap();
        let mut labels = BTreeMap::new();
        labels.insert(
            2,
            Label {
                verdict: Some(Verdict::Failure),
                true_class: Some("mug".into()),
                note: Some("slid".into()),
            },
        );
        let out = default_path(&log);
        assert_eq!(out.file_name().unwrap(), "t.labelled.mcap");
        assert_eq!(write(&log, &labels, "fp", &out).unwrap(), 1);
        let orig = std::fs::read(&log).unwrap();
        let copy = std::fs::read(&out).unwrap();
        let count = |b: &[u8]| mcap::MessageStream::new(b).unwrap().count();
        assert_eq!(count(&orig), count(&copy));
        let summary = mcap::Summary::read(&copy).unwrap().unwrap();
        let idx = summary
            .metadata_indexes
            .iter()
            .find(|m| m.name == "graspcaps.labels")
            .unwrap();
        let meta = mcap::read::metadata(&copy, idx).unwrap();
        let l: Label = serde_json::from_str(&meta.metadata["attempt.2"]).unwrap();
        assert_eq!(l, labels[&2]);
        assert_eq!(meta.metadata["source_fingerprint"], "fp");
    }
}
