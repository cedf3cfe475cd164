//! The operator's labels: an append-only JSON-lines journal next to the log
//! (`LOG.mcap.labels.jsonl`), one line per change holding the attempt's whole label after it,
//! flushed and fsynced before the change counts. Replaying the journal in order gives the labels
//! (the last line per attempt wins). A torn last line (a crash mid-write) is reported and skipped;
//! any other bad line is reported with its number and skipped; nothing else is lost.
//!
//! One writer per log: `LOG.mcap.labels.lock` names the holder (pid, host, start time). A second
//! review finds it and opens the journal read-only; a lock left by a process that no longer runs
//! on this host is taken over, with a warning.

use std::{
    collections::BTreeMap,
    fs::{File, OpenOptions},
    io::Write,
    path::{Path, PathBuf},
};

use serde::{Deserialize, Serialize};

use crate::log::{Outcome, TrialLog};

/// A journal or its lock that cannot be read or written: which file, and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct JournalError {
    pub path: PathBuf,
    pub problem: String,
}

impl JournalError {
    fn at(path: &Path, problem: impl Into<String>) -> Self {
        JournalError {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}

/// The operator's verdict on an attempt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Success,
    Failure,
    /// Looked at, deliberately not counted.
    Skip,
}

impl Verdict {
    pub fn outcome(self) -> Option<Outcome> {
        match self {
            Verdict::Success => Some(Outcome::Success),
            Verdict::Failure => Some(Outcome::Failure),
            Verdict::Skip => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Success => "success",
            Verdict::Failure => "failure",
            Verdict::Skip => "skip",
        }
    }
}

/// An attempt's label.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Label {
    pub verdict: Option<Verdict>,
    pub true_class: Option<String>,
    pub note: Option<String>,
}

impl Label {
    pub fn is_empty(&self) -> bool {
        self.verdict.is_none()
            && self.true_class.is_none()
            && self.note.as_deref().is_none_or(str::is_empty)
    }
}

/// One journal line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Fingerprint of the log the label belongs to.
    pub log: String,
    pub attempt: u32,
    pub label: Label,
    /// Unix time in milliseconds.
    pub time_ms: u64,
    /// The log file's length when labelled. A log that was appended to since (one followed
    /// while it was recorded) keeps the label when its first `log_len` bytes still have the
    /// fingerprint `log`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_len: Option<u64>,
}

/// Labels by attempt, replayed from a journal, with what was wrong with it.
#[derive(Debug, Clone, Default)]
pub struct Loaded {
    pub labels: BTreeMap<u32, Label>,
    pub warnings: Vec<String>,
    pub entries: usize,
}

pub fn journal_path(log: &Path) -> PathBuf {
    suffixed(log, ".labels.jsonl")
}

pub fn lock_path(log: &Path) -> PathBuf {
    suffixed(log, ".labels.lock")
}

fn suffixed(log: &Path, suffix: &str) -> PathBuf {
    let mut name = log
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(suffix);
    log.with_file_name(name)
}

/// Replays journal text. `fingerprint` selects the lines of this log; lines of another (the log
/// was re-recorded under the same name) are counted in a warning and ignored.
pub fn replay(text: &str, fingerprint: &str, path: &Path) -> Loaded {
    replay_with(text, fingerprint, &|_| None, path)
}

/// [`replay`], also taking the lines of an earlier length of this log: `prefix(n)` is the
/// fingerprint of the log's first `n` bytes (`None` where it has no such prefix).
pub fn replay_with(
    text: &str,
    fingerprint: &str,
    prefix: &dyn Fn(u64) -> Option<String>,
    path: &Path,
) -> Loaded {
    let mut prefixes: BTreeMap<u64, Option<String>> = BTreeMap::new();
    let mut ours = |e: &Entry| {
        e.log == fingerprint
            || e.log_len.is_some_and(|n| {
                prefixes.entry(n).or_insert_with(|| prefix(n)).as_deref() == Some(e.log.as_str())
            })
    };
    let mut out = Loaded::default();
    let torn_tail = !text.is_empty() && !text.ends_with('\n');
    let lines: Vec<&str> = text.split('\n').collect();
    let mut foreign = 0;
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let last = i == lines.len() - 1;
        match serde_json::from_str::<Entry>(line) {
            Ok(e) if ours(&e) => {
                out.labels.insert(e.attempt, e.label);
                out.entries += 1;
            }
            Ok(_) => foreign += 1,
            Err(e) if last && torn_tail => out.warnings.push(format!(
                "{}: the last line ({} bytes) was cut off mid-write ({e}); it is skipped, every earlier label is kept",
                path.display(),
                line.len()
            )),
            Err(e) => out.warnings.push(format!("{}: line {} is not a label entry ({e}); skipped", path.display(), i + 1)),
        }
    }
    if foreign > 0 {
        out.warnings.push(format!(
            "{}: {foreign} entries belong to another recording of this log name; ignored",
            path.display()
        ));
    }
    out.labels.retain(|_, l| !l.is_empty());
    out
}

/// Reads an opened log's journal: the labels of this log, and of its earlier lengths when it
/// was appended to since ([`Entry::log_len`]).
pub fn load_log(log: &TrialLog) -> Result<Loaded, JournalError> {
    read(log.path(), &|text, path| {
        replay_with(text, &log.fingerprint, &|n| log.prefix_fingerprint(n), path)
    })
}

/// Reads a log's journal (empty when there is none).
pub fn load(log: &Path, fingerprint: &str) -> Result<Loaded, JournalError> {
    read(log, &|text, path| replay(text, fingerprint, path))
}

fn read(log: &Path, replay: &dyn Fn(&str, &Path) -> Loaded) -> Result<Loaded, JournalError> {
    let path = journal_path(log);
    // Only a regular file is read: a device or a folder in the journal's place (a `/dev/zero`
    // link reads without end) is refused, so the log opens read-only.
    match std::fs::metadata(&path) {
        Ok(m) if !m.is_file() => {
            return Err(JournalError::at(&path, "not a regular file"));
        }
        _ => {}
    }
    match std::fs::read(&path) {
        Ok(bytes) => Ok(replay(&String::from_utf8_lossy(&bytes), &path)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Loaded::default()),
        Err(e) => Err(JournalError::at(&path, format!("cannot read: {e}"))),
    }
}

/// Who holds a lock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Holder {
    pub pid: u32,
    pub host: String,
    pub since_ms: u64,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "process {} on {} (since unix time {} s)",
            self.pid,
            self.host,
            self.since_ms / 1000
        )
    }
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// A journal open for writing, holding the log's lock.
#[derive(Debug)]
pub struct Writer {
    file: File,
    path: PathBuf,
    lock: PathBuf,
    fingerprint: String,
    log_len: Option<u64>,
}

/// How a journal was opened.
#[derive(Debug)]
pub enum Opened {
    Writable(Writer),
    /// Another process holds the lock.
    ReadOnly(Holder),
}

impl Writer {
    /// Takes the lock and opens the journal for appending. Returns `ReadOnly` with the holder when
    /// another live process has it; `warnings` receives a note when a stale lock is taken over.
    pub fn open(
        log: &Path,
        fingerprint: &str,
        warnings: &mut Vec<String>,
    ) -> Result<Opened, JournalError> {
        let lock = lock_path(log);
        let me = Holder {
            pid: std::process::id(),
            host: host(),
            since_ms: now_ms(),
        };
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&lock) {
                Ok(mut f) => {
                    f.write_all(serde_json::to_string(&me).expect("json").as_bytes())
                        .map_err(|e| JournalError::at(&lock, e.to_string()))?;
                    f.sync_all()
                        .map_err(|e| JournalError::at(&lock, e.to_string()))?;
                    let path = journal_path(log);
                    let file = OpenOptions::new()
                        .create(true)
                        .append(true)
                        .open(&path)
                        .map_err(|e| {
                            JournalError::at(&path, format!("cannot open for appending: {e}"))
                        })?;
                    return Ok(Opened::Writable(Writer {
                        file,
                        path,
                        lock,
                        fingerprint: fingerprint.to_string(),
                        log_len: None,
                    }));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&lock).unwrap_or_default();
                    match serde_json::from_str::<Holder>(&text) {
                        Ok(h) if h.host != me.host || alive(h.pid) => {
                            return Ok(Opened::ReadOnly(h));
                        }
                        Ok(h) => {
                            warnings.push(format!(
                                "{}: took over a stale lock of {h} (no longer running)",
                                lock.display()
                            ));
                            let _ = std::fs::remove_file(&lock);
                        }
                        Err(_) => {
                            warnings.push(format!(
                                "{}: took over an unreadable lock file",
                                lock.display()
                            ));
                            let _ = std::fs::remove_file(&lock);
                        }
                    }
                }
                Err(e) => {
                    return Err(JournalError::at(
                        &lock,
                        format!("cannot create the lock: {e}"),
                    ));
                }
            }
        }
        Err(JournalError::at(&lock, "could not take the lock"))
    }

    /// Labels from now on belong to the log as it now is: its fingerprint, and its file's length
    /// (a followed log grows; see [`Entry::log_len`]).
    pub fn rekey(&mut self, fingerprint: &str, log_len: Option<u64>) {
        self.fingerprint = fingerprint.to_string();
        self.log_len = log_len;
    }

    /// Appends one label and makes it durable (fsync) before returning.
    pub fn append(&mut self, attempt: u32, label: &Label) -> Result<(), JournalError> {
        let entry = Entry {
            log: self.fingerprint.clone(),
            attempt,
            label: label.clone(),
            time_ms: now_ms(),
            log_len: self.log_len,
        };
        let mut line = serde_json::to_string(&entry).expect("json");
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .and_then(|_| self.file.sync_data())
            .map_err(|e| JournalError::at(&self.path, format!("the label was not saved: {e}")))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.lock);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label(v: Verdict) -> Label {
        Label {
            verdict: Some(v),
            ..Default::default()
        }
    }

    #[test]
    fn journal_replays_in_order_and_survives_a_torn_line() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("t.mcap");
        let mut w = match Writer::open(&log, "fp", &mut Vec::new()).unwrap() {
            Opened::Writable(w) => w,
            Opened::ReadOnly(h) => panic!("locked by {h}"),
        };
        w.append(1, &label(Verdict::Success)).unwrap();
        w.append(2, &label(Verdict::Failure)).unwrap();
        w.append(
            1,
            &Label {
                verdict: Some(Verdict::Failure),
                true_class: Some("mug".into()),
                note: Some("slipped".into()),
            },
        )
        .unwrap();
        drop(w);
        let loaded = load(&log, "fp").unwrap();
        assert_eq!(loaded.labels[&1].verdict, Some(Verdict::Failure));
        assert_eq!(loaded.labels[&1].true_class.as_deref(), Some("mug"));
        assert_eq!(loaded.labels[&2].verdict, Some(Verdict::Failure));
        assert!(loaded.warnings.is_empty());

        // A crash mid-write leaves half a line: reported, skipped, nothing earlier lost.
        let path = journal_path(&log);
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(br#"{"log":"fp","attempt":2,"label":{"verd"#)
            .unwrap();
        drop(f);
        let loaded = load(&log, "fp").unwrap();
        assert_eq!(loaded.labels.len(), 2);
        assert_eq!(loaded.labels[&2].verdict, Some(Verdict::Failure));
        assert_eq!(loaded.warnings.len(), 1);
        assert!(
            loaded.warnings[0].contains("cut off mid-write")
                && loaded.warnings[0].contains("t.mcap.labels.jsonl"),
            "{:?}",
            loaded.warnings
        );

        // Appending after the torn line still works once the torn line is followed by a newline:
        // the next writer starts a fresh line.
        let text = std::fs::read_to_string(&path).unwrap();
        let replayed = replay(
            &format!(
                "{text}\n{}\n",
                serde_json::to_string(&Entry {
                    log: "fp".into(),
                    attempt: 3,
                    label: label(Verdict::Skip),
                    time_ms: 0,
                    log_len: None,
                })
                .unwrap()
            ),
            "fp",
            &path,
        );
        assert_eq!(replayed.labels[&3].verdict, Some(Verdict::Skip));
        assert!(
            replayed.warnings[0].contains("line 4"),
            "{:?}",
            replayed.warnings
        );
    }

    /// A label made while the log was shorter (followed while recorded) is kept when the log's
    /// first `log_len` bytes still have its fingerprint; a rewritten log's is not.
    #[test]
    fn labels_of_an_earlier_length_of_the_log_are_kept() {
        let line = |fp: &str, n: u64| {
            serde_json::to_string(&Entry {
                log: fp.into(),
                attempt: 2,
                label: label(Verdict::Failure),
                time_ms: 0,
                log_len: Some(n),
            })
            .unwrap()
        };
        let prefix = |n: u64| (n == 100).then(|| "fp@100".to_string());
        let text = format!("{}\n", line("fp@100", 100));
        let kept = replay_with(&text, "fp-now", &prefix, Path::new("x"));
        assert_eq!(kept.labels[&2].verdict, Some(Verdict::Failure));
        let text = format!("{}\n", line("other", 100));
        let dropped = replay_with(&text, "fp-now", &prefix, Path::new("x"));
        assert!(dropped.labels.is_empty());
        assert!(dropped.warnings[0].contains("another recording"));
        // Without a length, only the exact fingerprint counts (the plain replay).
        assert!(
            replay(
                &format!("{}\n", line("fp@100", 100)),
                "fp-now",
                Path::new("x")
            )
            .labels
            .is_empty()
        );
    }

    #[test]
    fn entries_of_another_recording_are_ignored() {
        let e = |fp: &str| {
            serde_json::to_string(&Entry {
                log: fp.into(),
                attempt: 1,
                label: label(Verdict::Success),
                time_ms: 0,
                log_len: None,
            })
            .unwrap()
        };
        let r = replay(
            &format!("{}\n{}\n", e("old"), e("new")),
            "new",
            Path::new("x"),
        );
        assert_eq!(r.labels.len(), 1);
        assert!(r.warnings[0].contains("another recording"));
    }

    #[test]
    fn a_second_writer_is_refused_and_a_stale_lock_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("t.mcap");
        let first = Writer::open(&log, "fp", &mut Vec::new()).unwrap();
        assert!(matches!(first, Opened::Writable(_)));
        match Writer::open(&log, "fp", &mut Vec::new()).unwrap() {
            Opened::ReadOnly(h) => assert_eq!(h.pid, std::process::id()),
            Opened::Writable(_) => panic!("two writers"),
        }
        drop(first);
        assert!(!lock_path(&log).exists(), "lock released");
        // A lock from a process that is gone.
        let stale = Holder {
            pid: u32::MAX - 7,
            host: host(),
            since_ms: 0,
        };
        std::fs::write(lock_path(&log), serde_json::to_string(&stale).unwrap()).unwrap();
        let mut warnings = Vec::new();
        assert!(matches!(
            Writer::open(&log, "fp", &mut warnings).unwrap(),
            Opened::Writable(_)
        ));
        assert!(warnings[0].contains("stale lock"));
    }
}
