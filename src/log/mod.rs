//! Trial logs: reading a recorded MCAP trial (ROS 2 CDR or ROS 1 messages) into its grasp
//! attempts, and writing logs to the same contract.
//!
//! This module owns everything between the bytes of a log file and a list of [`Attempt`]s, in
//! three concerns below the reader itself:
//! - [`mod@file`]: the files: the MCAP container and rosbag2 bag folders;
//! - [`ros`]: the ROS wire formats (ROS 2 CDR, ROS 1) into one set of message types, and depth
//!   images (raw or compressed) into metres;
//! - [`rig`]: the rig's contract: the topic map, the events, transforms, the attempt split, and
//!   the writers of contract logs (the simulator's recorder, the synthetic test logs).
//!
//! [`found`] is what reading a log takes and finds, [`index`] keeps that beside the log between
//! runs, [`scan`] gathers it from a log's messages, and [`TrialLog`] is the opened log;
//! [`follow`] reads a log while it is recorded; [`types`] holds what all of them share. The
//! contract is written down in `docs/trial-log.md`. Depth images are located during the scan and
//! decoded only when an attempt's frame is asked for, so opening a large log stays cheap.

pub mod file;
pub mod follow;
pub mod found;
pub mod index;
pub mod rig;
pub mod ros;
pub mod scan;
pub mod types;

use std::path::{Path, PathBuf};

use file::{bag, container};
use scan::Scan;

pub use file::container::{Limits, ReadMode};
pub use found::{Attempt, Found, ReadOptions};
pub use rig::topics::TopicMap;
pub use types::{
    ChannelInfo, DecodeError, DepthImage, ExecutedGrasp, Intrinsics, LogError, MessageMeta,
    ObjectTruth, Outcome, RobotLink, SegmentedBy, fingerprint, quick_fingerprint,
};

/// An opened trial log: its channels, attempts and what went wrong reading it ([`Found`], which
/// it dereferences to), and the mapped files to fetch its messages from. One MCAP file, or the
/// files of a rosbag2 bag folder ([`bag`]) read as one time line.
pub struct TrialLog {
    path: PathBuf,
    files: Vec<container::McapFile>,
    pub topics: TopicMap,
    found: Found,
}

impl std::ops::Deref for TrialLog {
    type Target = Found;
    fn deref(&self) -> &Found {
        &self.found
    }
}

impl std::ops::DerefMut for TrialLog {
    fn deref_mut(&mut self) -> &mut Found {
        &mut self.found
    }
}

impl TrialLog {
    /// The log's file, or its bag folder: what labels, caches and reports are keyed by.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// How the (first) file was read.
    pub fn mode(&self) -> ReadMode {
        self.files[0].mode()
    }
    /// The file's length, for a log of one file.
    pub fn file_len(&self) -> Option<u64> {
        (self.files.len() == 1).then(|| self.files[0].len())
    }
    /// The fingerprint of the log's first `n` bytes, for a log of one file at least `n` long:
    /// what [`fingerprint`] was when the file was that long.
    pub fn prefix_fingerprint(&self, n: u64) -> Option<String> {
        (self.files.len() == 1)
            .then(|| self.files[0].fingerprint_prefix(n))
            .flatten()
    }
    /// The MCAP files the log was read from, in order.
    pub fn files(&self) -> Vec<&Path> {
        self.files.iter().map(|f| f.path()).collect()
    }

    /// Opens and indexes a log (an MCAP file or a bag folder): scans every message once and
    /// splits the attempts.
    pub fn open(path: &Path, options: &ReadOptions) -> Result<Self, LogError> {
        let (paths, mut warnings) = if path.is_dir() {
            let b = bag::files(path)?;
            (b.files, b.warnings)
        } else {
            (vec![path.to_path_buf()], Vec::new())
        };
        if paths.len() > u16::MAX as usize {
            return Err(LogError::new(
                path,
                format!("{} files are too many for one log", paths.len()),
            ));
        }
        let mut files = Vec::with_capacity(paths.len());
        for p in &paths {
            let mut file = container::McapFile::open(p, options.limits)?;
            if options.force_linear {
                file.force_linear();
            }
            files.push(file);
        }
        let key = scan::index_key(&files, options);
        let total: u64 = files.iter().map(|f| f.len()).sum();
        let mut index_warnings = Vec::new();
        if let Some(k) = &key {
            let (cached, w) = index::load(path, k, total);
            if let Some(c) = cached {
                files.iter().for_each(container::McapFile::release);
                let mut log = TrialLog::of(path, files, c, options);
                log.warnings.extend(w);
                return Ok(log);
            }
            index_warnings = w;
        }
        let mut scan = Scan::new(options);
        for (i, file) in files.iter().enumerate() {
            let report = scan.scan_file(i as u16, file, options)?;
            if files.len() > 1 {
                let name = file
                    .path()
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy();
                warnings.extend(report.warnings.iter().map(|w| format!("{name}: {w}")));
            } else {
                warnings.extend(report.warnings.iter().cloned());
            }
            scan.file_channels.push(report.channels);
            file.release();
        }
        let found = scan.build(&files, warnings, options, false);
        let mut log = TrialLog::of(path, files, found, options);
        // The fingerprint was read after the scan.
        log.files.iter().for_each(container::McapFile::release);
        if let Some(k) = key {
            index_warnings.extend(index::store(path, &k, &log.found, total));
        }
        log.warnings.extend(index_warnings);
        Ok(log)
    }

    /// Stores the attempt index of a log read by other means than [`TrialLog::open`] (a followed
    /// log once its recording ended), so that opening it next comes from the index; the
    /// warning to give when it cannot be written.
    pub fn store_index(&self, options: &ReadOptions) -> Option<String> {
        let key = scan::index_key(&self.files, options)?;
        let total = self.files.iter().map(|f| f.len()).sum();
        index::store(&self.path, &key, &self.found, total)
    }

    /// The log of `files` at `path` as `found` (by a scan, or in the attempt index).
    pub(in crate::log) fn of(
        path: &Path,
        files: Vec<container::McapFile>,
        found: Found,
        options: &ReadOptions,
    ) -> TrialLog {
        TrialLog {
            path: path.to_path_buf(),
            files,
            topics: options.topics.clone(),
            found,
        }
    }

    /// Decodes an attempt's depth frame.
    pub fn depth_image(&self, attempt: &Attempt) -> Result<DepthImage, LogError> {
        let meta = attempt.depth.ok_or_else(|| {
            LogError::new(
                self.path(),
                format!("attempt {} has no depth frame", attempt.attempt),
            )
        })?;
        let file = self.files.get(meta.file as usize).ok_or_else(|| {
            LogError::new(self.path(), format!("no file {} in this log", meta.file))
        })?;
        let bytes = file.fetch(&meta);
        // The frame's pages go back to the page cache: replaying every attempt of an archive
        // would otherwise keep all of it resident.
        file.release();
        let bytes = bytes?;
        let channel = self
            .file_channels
            .get(meta.file as usize)
            .and_then(|c| c.get(&meta.channel));
        let topic = channel.map_or(self.topics.topics.depth.as_str(), |c| c.topic.as_str());
        let err = |e: DecodeError| {
            LogError::new(
                self.path(),
                format!("{topic} at log time {} ns: {e}", meta.log_time),
            )
        };
        let wire = channel
            .and_then(|c| ros::Wire::of(&c.message_encoding))
            .unwrap_or(ros::Wire::Cdr);
        let compressed = channel
            .is_some_and(|c| ros::schema::canonical(&c.schema) == ros::schema::COMPRESSED_IMAGE);
        if compressed {
            let img = ros::decode_wire::<ros::CompressedImage>(wire, &bytes).map_err(err)?;
            DepthImage::from_compressed(&img, meta.log_time).map_err(err)
        } else {
            let img = ros::decode_wire::<ros::Image>(wire, &bytes).map_err(err)?;
            DepthImage::from_ros(&img, meta.log_time).map_err(err)
        }
    }
}
