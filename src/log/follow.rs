//! Following a log while it is recorded (`review --follow`): the log is scanned once, then only
//! what the recorder appends is read, each time the file grows; the attempts are split again from
//! the time lines gathered so far. An attempt that has not ended yet is marked in progress.
//!
//! Recorders append whole chunks (and, at close, the summary and footer): a record not yet wholly
//! on disk is left for the next look. A file that shrinks was rewritten, which is an error. When
//! the footer arrives, the log as followed is stored as its attempt index (with the reading's
//! options), so the finished log opens next without a scan.

use std::path::{Path, PathBuf};

use super::{LogError, ReadOptions, TrialLog, file::container, scan::Scan};

/// A log being followed.
pub struct Follower {
    path: PathBuf,
    options: ReadOptions,
    scan: Scan,
    report: container::ScanReport,
    /// Where the next look starts reading.
    resume: u64,
    len: u64,
    /// The footer has been written (or the file broke off for good): nothing more will come.
    pub finished: bool,
}

impl Follower {
    /// Opens `path` and reads what is there so far.
    pub fn open(path: &Path, options: &ReadOptions) -> Result<(Follower, TrialLog), LogError> {
        if path.is_dir() {
            return Err(LogError::new(
                path,
                "--follow takes the .mcap file being recorded, not a folder",
            ));
        }
        let file = container::McapFile::open(path, options.limits)?;
        let mut f = Follower {
            path: path.to_path_buf(),
            options: options.clone(),
            scan: Scan::new(options),
            report: container::ScanReport::default(),
            resume: 0,
            len: file.len(),
            finished: false,
        };
        f.ingest(&file);
        let log = f.build(file);
        Ok((f, log))
    }

    fn ingest(&mut self, file: &container::McapFile) {
        let (scan, options) = (&mut self.scan, &self.options);
        let g = file.scan_growing(
            self.resume,
            &|c| Scan::wants_data(options, c),
            &mut |c, m, d| scan.visit(options, 0, c, m, d),
            &mut self.report,
        );
        self.resume = g.resume;
        self.finished = g.finished;
    }

    fn build(&mut self, file: container::McapFile) -> TrialLog {
        self.scan.file_channels = vec![self.report.channels.clone()];
        let warnings = self.report.warnings.clone();
        let growing = !self.finished;
        let files = vec![file];
        let found = self.scan.build(&files, warnings, &self.options, growing);
        let mut log = TrialLog::of(&self.path, files, found, &self.options);
        // Once the recording has ended, what was gathered while following becomes the log's
        // attempt index: opening it next is not a scan.
        if self.finished
            && let Some(w) = log.store_index(&self.options)
        {
            log.warnings.push(w);
        }
        log
    }

    /// Looks at the file again: the log as it now is when it grew, `None` when it did not.
    pub fn poll(&mut self) -> Result<Option<TrialLog>, LogError> {
        if self.finished {
            return Ok(None);
        }
        let len = std::fs::metadata(&self.path)
            .map_err(|e| LogError::new(&self.path, format!("cannot read: {e}")))?
            .len();
        if len == self.len {
            return Ok(None);
        }
        if len < self.len {
            self.finished = true;
            return Err(LogError::new(
                &self.path,
                format!(
                    "shrank from {} to {len} bytes while followed: it was rewritten; open it again",
                    self.len
                ),
            ));
        }
        let file = container::McapFile::open(&self.path, self.options.limits)?;
        self.len = len;
        self.ingest(&file);
        Ok(Some(self.build(file)))
    }
}
