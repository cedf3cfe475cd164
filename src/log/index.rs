//! The attempt index kept between runs: what opening a log found (its channels, attempts and
//! warnings), stored next to the log as `LOG.graspcaps-index.json`, or in the cache folder
//! (`$XDG_CACHE_HOME/graspcaps/index/` or `~/.cache/graspcaps/index/`) when the log's folder
//! cannot be written. It is used only while the log's files have the size, modification time
//! (ns) and quick fingerprint (of their first and last 64 KiB, see [`crate::log::quick_fingerprint`])
//! it was made from, and was made with the same reading options; otherwise the log is read afresh
//! and the index rewritten. The log's full fingerprint, which labels are keyed by, is stored in
//! the index, so a log opened from it is not hashed again: opening an indexed archive of
//! thousands of logs reads little more than their index files. (A file rewritten in its middle
//! only, keeping its size, its time to the nanosecond and both ends, would go unnoticed.) An index that does not parse is reported and rebuilt,
//! never trusted; one that cannot be written anywhere is only a warning.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{
    found::{Found, ReadOptions},
    types::LogError,
};

/// Bumped whenever what the index holds, or how a log is read, changes.
const VERSION: u32 = 2;
/// Entries per index file (one per set of reading options: `info` validates, `replay` not).
const MAX_ENTRIES: usize = 4;

/// What an index entry was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Key {
    /// Per file: length and modification time (ns since the epoch).
    pub files: Vec<(u64, i128)>,
    /// Each file's [`crate::log::quick_fingerprint`].
    pub fingerprint: String,
    pub options: String,
}

#[derive(Debug, Serialize, Deserialize)]
struct Entry {
    key: Key,
    log: Found,
}

#[derive(Debug, Serialize, Deserialize)]
struct IndexFile {
    version: u32,
    entries: Vec<Entry>,
}

/// The key of `paths` as they are now, with their quick fingerprints, for `options`.
pub fn key(paths: &[PathBuf], fingerprint: &str, options: &ReadOptions) -> Option<Key> {
    let mut files = Vec::new();
    for p in paths {
        let m = std::fs::metadata(p).ok()?;
        let mtime = m
            .modified()
            .ok()?
            .duration_since(std::time::UNIX_EPOCH)
            .ok()?
            .as_nanos() as i128;
        files.push((m.len(), mtime));
    }
    Some(Key {
        files,
        fingerprint: fingerprint.to_string(),
        options: format!(
            "{} v{VERSION} {:?} validate_all={} linear={} {:?}",
            env!("CARGO_PKG_VERSION"),
            options.topics,
            options.validate_all,
            options.force_linear,
            options.limits
        ),
    })
}

/// Where the index of the log at `path` is kept: beside it, then in the cache folder.
pub fn places(path: &Path) -> Vec<PathBuf> {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".graspcaps-index.json");
    let mut out = vec![path.with_file_name(name)];
    if let Some(c) = crate::cache::dirs().into_iter().next() {
        use sha2::Digest;
        let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        let h = sha2::Sha256::digest(abs.to_string_lossy().as_bytes());
        let hex = format!("{h:x}");
        out.push(c.join("index").join(format!("{}.json", &hex[..16])));
    }
    out
}

/// The index of `path` at `place`: entries, or a warning when it is there but broken. An index
/// far larger than its log is not read.
fn read(place: &Path, limit: u64) -> Result<Option<IndexFile>, LogError> {
    let Ok(meta) = std::fs::metadata(place) else {
        return Ok(None);
    };
    if !meta.is_file() || meta.len() > limit {
        return Err(LogError::new(
            place,
            "not a regular file of a plausible size; ignored, the log is read afresh",
        ));
    }
    let text = std::fs::read(place).map_err(|e| LogError::new(place, e.to_string()))?;
    match serde_json::from_slice::<IndexFile>(&text) {
        Ok(f) if f.version == VERSION => Ok(Some(f)),
        Ok(_) => Ok(None),
        Err(e) => Err(LogError::new(
            place,
            format!("corrupt attempt index ({e}); rebuilt from the log"),
        )),
    }
}

/// The cached log for `key`, with warnings about indexes that were stale or broken.
pub fn load(path: &Path, key: &Key, log_bytes: u64) -> (Option<Found>, Vec<String>) {
    let mut warnings = Vec::new();
    // An index holds a few hundred bytes per attempt; 64 MiB plus the log's size is generous.
    let limit = log_bytes + (64 << 20);
    for place in places(path) {
        match read(&place, limit) {
            Ok(Some(f)) => {
                if f.entries
                    .iter()
                    .any(|e| e.key.options == key.options && e.key != *key)
                {
                    warnings.push(format!(
                        "{}: the attempt index was made from another state of the log (its size, time or content changed); rebuilt from the log",
                        place.display()
                    ));
                }
                if let Some(e) = f.entries.into_iter().find(|e| e.key == *key) {
                    return (Some(e.log), warnings);
                }
            }
            Ok(None) => {}
            Err(w) => warnings.push(w.to_string()),
        }
    }
    (None, warnings)
}

/// Stores `log` under `key` in the first place that can be written (temporary name, then
/// renamed); the warning to give when none can.
pub fn store(path: &Path, key: &Key, log: &Found, log_bytes: u64) -> Option<String> {
    let mut why = Vec::new();
    for place in places(path) {
        let mut entries = match read(&place, log_bytes + (64 << 20)) {
            Ok(Some(f)) => f.entries,
            _ => Vec::new(),
        };
        entries.retain(|e| e.key.options != key.options);
        entries.insert(
            0,
            Entry {
                key: key.clone(),
                log: log.clone(),
            },
        );
        entries.truncate(MAX_ENTRIES);
        let file = IndexFile {
            version: VERSION,
            entries,
        };
        let text = serde_json::to_vec(&file).expect("the index serialises");
        let tmp = place.with_extension(format!("json.{}.tmp", std::process::id()));
        let written = place
            .parent()
            .map_or(Ok(()), std::fs::create_dir_all)
            .and_then(|_| std::fs::write(&tmp, &text))
            .and_then(|_| std::fs::rename(&tmp, &place));
        match written {
            Ok(()) => return None,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                why.push(format!("{}: {e}", place.display()));
            }
        }
    }
    Some(format!(
        "the attempt index could not be written ({}); the log will be read afresh next time",
        why.join("; ")
    ))
}
