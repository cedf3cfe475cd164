//! The MCAP container layer: maps a log file, walks its records and hands each message to the
//! caller, surviving what real recordings do to files.
//!
//! Two ways through a file, chosen per file and reported as [`ReadMode`]:
//! - **indexed**: the summary section (footer, chunk indexes, message indexes) is intact, so chunks
//!   are visited through their index. A chunk whose messages all belong to channels the caller only
//!   wants *located* (depth images, typically) is not decompressed at all: its message index gives
//!   every message's time and position.
//! - **linear**: no summary, or a summary that does not parse (a recording that crashed, a file cut
//!   short in a copy). Records are walked from the start; every complete chunk and message is
//!   recovered, and what was lost (a truncated tail, a corrupt chunk) becomes a warning with its byte
//!   offset.
//!
//! Every length is checked before it is used: record lengths against [`Limits`] and against the
//! bytes left in the file or chunk, a chunk's claimed uncompressed size against
//! [`Limits::max_chunk_bytes`] before its buffer is allocated (the decompressor may not produce
//! more, the result must be exactly that size and match its CRC). Chunks are decompressed here,
//! not by the `mcap` crate, whose decompression allocates the claimed size unchecked. So a crafted
//! length cannot make the reader allocate beyond the mapped file plus one bounded chunk.

use std::{
    borrow::Cow,
    collections::{BTreeMap, HashMap},
    fs::File,
    path::{Path, PathBuf},
};

use mcap::records::{self, Record, op};
use memmap2::Mmap;

use crate::log::types::{self, ChannelInfo, DecodeError, Locator, LogError, MessageMeta};

/// Bounds on what a file may make the reader do.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Largest file accepted, in bytes.
    pub max_file_bytes: u64,
    /// Largest single record, in bytes (records are read in place from the mapped file).
    pub max_record_bytes: u64,
    /// Largest decompressed chunk, in bytes: the one buffer a file can make the reader allocate,
    /// so it bounds the reader's memory beyond the mapped file. Writers use chunks of a few MiB.
    pub max_chunk_bytes: u64,
    /// Decompressed chunk bytes a scan holds at once (in flight or waiting to be delivered)
    /// while it works on several chunks in parallel; a chunk over it is worked on alone (up to
    /// `max_chunk_bytes`). Enough for every core to take a few chunks of the usual size
    /// (writers use 1-4 MiB). A log with at most a sixteenth of it in chunks is read on the
    /// calling thread alone.
    pub parallel_bytes: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_file_bytes: 64 << 30,
            max_record_bytes: 512 << 20,
            max_chunk_bytes: 128 << 20,
            parallel_bytes: 64 << 20,
        }
    }
}

/// How a file was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReadMode {
    Indexed,
    Linear,
}

impl std::fmt::Display for ReadMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ReadMode::Indexed => "indexed (through the summary)",
            ReadMode::Linear => "linear scan",
        })
    }
}

/// Why a record could not be read: its description, and whether the file merely ends inside
/// it (truncated, or not yet wholly written by a recorder) rather than it being corrupt.
#[derive(Debug)]
struct RecordError {
    problem: String,
    cut_short: bool,
}

impl RecordError {
    fn cut_short(problem: String) -> Self {
        RecordError {
            problem,
            cut_short: true,
        }
    }
}

/// Where a scan of a growing log stopped ([`McapFile::scan_growing`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Growing {
    pub resume: u64,
    /// Nothing more will be read: the footer was reached, or a record is corrupt beyond reading.
    pub finished: bool,
    pub footer: bool,
}

/// What a scan found besides the messages.
#[derive(Debug, Clone, Default)]
pub struct ScanReport {
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub warnings: Vec<String>,
    pub chunks_read: u64,
    pub chunks_skipped_by_index: u64,
    /// Schemas seen so far (id -> name, encoding), for channels declared after their schema.
    schemas: HashMap<u16, (String, String)>,
}

/// A memory-mapped MCAP file.
pub struct McapFile {
    path: PathBuf,
    map: Mmap,
    limits: Limits,
    summary: Option<mcap::Summary>,
    mode: ReadMode,
    summary_warning: Option<String>,
}

/// Called for every message found: the channel, the message's metadata, and its payload when the
/// caller asked for it (`None` when the message was only located).
pub type Visitor<'v> = dyn FnMut(&ChannelInfo, &MessageMeta, Option<&[u8]>) + 'v;

impl McapFile {
    /// Maps `path`, checks its magic and size, and reads the summary when there is one.
    pub fn open(path: &Path, limits: Limits) -> Result<Self, LogError> {
        let err = |problem: String| LogError::new(path, problem);
        let file = File::open(path).map_err(|e| err(format!("cannot open: {e}")))?;
        let len = file
            .metadata()
            .map_err(|e| err(format!("cannot stat: {e}")))?
            .len();
        if len > limits.max_file_bytes {
            return Err(err(format!(
                "file is {len} bytes, over the limit of {} bytes",
                limits.max_file_bytes
            )));
        }
        if len < mcap::MAGIC.len() as u64 {
            return Err(err(format!(
                "not an MCAP file: only {len} bytes, no MCAP magic"
            )));
        }
        // SAFETY: the map is read-only; a log being rewritten while it is reviewed is not supported
        // (the docs say so), and every read below is bounds-checked against the map's length.
        let map = unsafe { Mmap::map(&file) }.map_err(|e| err(format!("cannot map: {e}")))?;
        if &map[..8] != mcap::MAGIC {
            return Err(err("not an MCAP file: bad magic at byte 0".into()));
        }
        let (summary, summary_warning) = match mcap::Summary::read(&map) {
            Ok(Some(s)) if !s.chunk_indexes.is_empty() => (Some(s), None),
            Ok(Some(_)) => (
                None,
                Some("summary has no chunk indexes; read linearly".to_string()),
            ),
            Ok(None) => (None, Some("no summary section; read linearly".to_string())),
            Err(e) => (
                None,
                Some(format!("summary unreadable ({e}); read linearly")),
            ),
        };
        let mode = if summary.is_some() {
            ReadMode::Indexed
        } else {
            ReadMode::Linear
        };
        Ok(McapFile {
            path: path.to_path_buf(),
            map,
            limits,
            summary,
            mode,
            summary_warning,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
    pub fn mode(&self) -> ReadMode {
        self.mode
    }
    pub fn len(&self) -> u64 {
        self.map.len() as u64
    }
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// The fingerprint of the file's bytes.
    pub fn fingerprint(&self) -> String {
        types::fingerprint(&self.map)
    }

    /// The quick fingerprint the attempt index checks the file by.
    pub fn quick_fingerprint(&self) -> String {
        types::quick_fingerprint(&self.map)
    }

    /// Gives the file's pages that were read back to the page cache, so that a log kept open
    /// (an archive under review) does not keep its bytes resident; they are read again when
    /// next needed.
    pub fn release(&self) {
        #[cfg(unix)]
        // SAFETY: the map is a read-only shared mapping of a file: after MADV_DONTNEED its pages
        // are read from the file again when touched, nothing is lost, and no slice into the map
        // outlives this call's caller holding `&self` with changed contents.
        let _ = unsafe {
            self.map
                .unchecked_advise(memmap2::UncheckedAdvice::DontNeed)
        };
    }

    /// The fingerprint the file had when it was `n` bytes long (`None` when it is shorter).
    pub fn fingerprint_prefix(&self, n: u64) -> Option<String> {
        (n <= self.len()).then(|| types::fingerprint(&self.map[..n as usize]))
    }

    /// The Statistics record, when the file has one.
    pub fn statistics(&self) -> Option<&records::Statistics> {
        self.summary.as_ref().and_then(|s| s.stats.as_ref())
    }

    fn err(&self, problem: String) -> LogError {
        LogError::new(&self.path, problem)
    }

    /// Forces a linear scan even when a summary exists (used by benchmarks and tests).
    pub fn force_linear(&mut self) {
        self.summary = None;
        self.mode = ReadMode::Linear;
        self.summary_warning = None;
    }

    /// Walks every message. `wants_data(channel)` says whether the visitor needs a channel's
    /// payloads; channels it declines may be only located (their payload is `None`).
    pub fn scan(
        &self,
        wants_data: &dyn Fn(&ChannelInfo) -> bool,
        visit: &mut Visitor<'_>,
    ) -> Result<ScanReport, LogError> {
        let mut report = ScanReport::default();
        if let Some(w) = &self.summary_warning {
            report.warnings.push(w.clone());
        }
        match &self.summary {
            Some(summary) => self.scan_indexed(summary, wants_data, visit, &mut report)?,
            None => self.scan_linear(wants_data, visit, &mut report)?,
        }
        if let Some(stats) = self.statistics() {
            for (id, expected) in &stats.channel_message_counts {
                let found = report.channels.get(id).map_or(0, |c| c.message_count);
                if found != *expected {
                    let topic = report.channels.get(id).map_or("?", |c| c.topic.as_str());
                    report.warnings.push(format!(
                        "Statistics record says {expected} messages on channel {id} ({topic}), {found} were read"
                    ));
                }
            }
        } else if self.summary.is_some() {
            report
                .warnings
                .push("no Statistics record in the summary".into());
        }
        Ok(report)
    }

    fn scan_indexed<'s>(
        &'s self,
        summary: &'s mcap::Summary,
        wants_data: &dyn Fn(&ChannelInfo) -> bool,
        visit: &mut Visitor<'_>,
        report: &mut ScanReport,
    ) -> Result<(), LogError> {
        for (id, ch) in &summary.channels {
            report.channels.insert(*id, channel_info_from(ch));
        }
        let mut chunks: Vec<&'s records::ChunkIndex> = summary.chunk_indexes.iter().collect();
        chunks.sort_by_key(|c| c.chunk_start_offset);
        // Which chunks need decompressing is decided here, from the summary's channels, so the
        // work below needs nothing of the caller's and can run on every core.
        let jobs: Vec<Job<'s>> = chunks
            .into_iter()
            .map(|index| {
                let located_only = !index.message_index_offsets.is_empty()
                    && index
                        .message_index_offsets
                        .keys()
                        .all(|id| report.channels.get(id).is_some_and(|c| !wants_data(c)));
                Job::Indexed {
                    index,
                    located_only,
                }
            })
            .collect();
        self.run_jobs(Some(summary), &jobs, wants_data, visit, report);
        Ok(())
    }

    /// Does `jobs` in file order: the chunks decompressed and checked on every core (workers
    /// take the next job as soon as they are free, while at most [`Limits::parallel_bytes`] of
    /// claimed chunk bytes are in flight or waiting), their messages and the records between
    /// them delivered in order on this thread as each is ready.
    fn run_jobs<'s>(
        &'s self,
        summary: Option<&'s mcap::Summary>,
        jobs: &[Job<'s>],
        wants_data: &dyn Fn(&ChannelInfo) -> bool,
        visit: &mut Visitor<'_>,
        report: &mut ScanReport,
    ) {
        let buffers = Buffers::default();
        let claimed: Vec<u64> = jobs.iter().map(Job::claimed).collect();
        // Claimed sizes come from the file: added without overflowing.
        let total = claimed.iter().fold(0u64, |t, b| t.saturating_add(*b));
        if total <= self.limits.parallel_bytes / 16 {
            // A small log (4 MiB of chunks by default): starting workers would cost more than
            // they save.
            for j in jobs {
                let p = self.prepare(summary, j, &buffers);
                self.deliver(p, wants_data, visit, report, &buffers);
            }
            return;
        }
        let window = Window::new(claimed, self.limits.parallel_bytes);
        let workers = rayon::current_num_threads().clamp(1, jobs.len().max(1));
        std::thread::scope(|s| {
            for _ in 0..workers {
                s.spawn(|| {
                    while let Some(k) = window.claim() {
                        let p = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            self.prepare(summary, &jobs[k], &buffers)
                        }));
                        window.finish(k, p);
                    }
                });
            }
            for k in 0..jobs.len() {
                match window.take(k) {
                    Ok(p) => self.deliver(p, wants_data, visit, report, &buffers),
                    Err(panic) => {
                        window.abandon();
                        std::panic::resume_unwind(panic)
                    }
                }
                window.release(k);
            }
        });
    }

    /// The work on one chunk that needs nothing but the file: its message index read, or it
    /// decompressed and every record checked.
    fn prepare<'s>(
        &'s self,
        summary: Option<&mcap::Summary>,
        job: &Job<'s>,
        buffers: &Buffers,
    ) -> Prepared<'s> {
        let (ci, located_only) = match *job {
            Job::Indexed {
                index,
                located_only,
            } => (index, located_only),
            Job::Walked { offset, body, .. } => {
                return Prepared::Chunk {
                    offset,
                    warning: None,
                    records: self.checked_chunk(offset, body, buffers.take()),
                };
            }
            Job::Record {
                offset,
                opcode,
                body,
            } => {
                return Prepared::Record {
                    offset,
                    opcode,
                    body,
                };
            }
        };
        let mut warning = None;
        if let (true, Some(summary)) = (located_only, summary) {
            match summary.read_message_indexes(&self.map, ci) {
                Ok(indexes) => {
                    let mut metas = Vec::new();
                    for (channel, entries) in indexes {
                        for e in entries {
                            metas.push(MessageMeta {
                                file: 0,
                                channel: channel.id,
                                log_time: e.log_time,
                                publish_time: e.log_time,
                                at: Locator::Indexed {
                                    chunk_offset: ci.chunk_start_offset,
                                    offset: e.offset,
                                },
                            });
                        }
                    }
                    metas.sort_by_key(|m| (m.log_time, m.channel));
                    return Prepared::Located(metas);
                }
                Err(e) => {
                    warning = Some(format!(
                        "message index of the chunk at byte {} unreadable ({e}); chunk decompressed instead",
                        ci.chunk_start_offset
                    ))
                }
            }
        }
        let records = match self.read_record_at(ci.chunk_start_offset) {
            Ok(Some((op::CHUNK, body))) => {
                self.checked_chunk(ci.chunk_start_offset, body, buffers.take())
            }
            Ok(_) => Err(DecodeError::Invalid(format!(
                "chunk index points at byte {} where there is no chunk record; skipped",
                ci.chunk_start_offset
            ))),
            Err(e) => Err(DecodeError::Invalid(e.problem)),
        };
        Prepared::Chunk {
            offset: ci.chunk_start_offset,
            warning,
            records,
        }
    }

    /// Hands a prepared job's messages to the visitor, in file order.
    fn deliver(
        &self,
        p: Prepared<'_>,
        wants_data: &dyn Fn(&ChannelInfo) -> bool,
        visit: &mut Visitor<'_>,
        report: &mut ScanReport,
        buffers: &Buffers,
    ) {
        match p {
            Prepared::Located(metas) => {
                for m in &metas {
                    if let Some(c) = report.channels.get_mut(&m.channel) {
                        c.message_count += 1;
                        visit(c, m, None);
                    }
                }
                report.chunks_skipped_by_index += 1;
            }
            Prepared::Chunk {
                offset,
                warning,
                records,
            } => {
                report.warnings.extend(warning);
                match records {
                    Ok(data) => {
                        deliver_records(&data, &mut |ordinal, record| {
                            let loc = Locator::InChunk {
                                chunk_offset: offset,
                                ordinal,
                            };
                            handle_record(record, loc, wants_data, visit, report);
                        });
                        report.chunks_read += 1;
                        buffers.give(data);
                    }
                    Err(problem) => report.warnings.push(problem.to_string()),
                }
            }
            Prepared::Record {
                offset,
                opcode,
                body,
            } => match mcap::parse_record(opcode, body) {
                Ok(record) => {
                    let loc = Locator::Record { offset };
                    handle_record(record, loc, wants_data, visit, report)
                }
                Err(e) => report.warnings.push(format!(
                    "record (opcode 0x{opcode:02x}) at byte {offset} is corrupt ({e}); skipped"
                )),
            },
        }
    }

    /// Reads the record at `offset`: `Ok(None)` at a clean end of file, `Err` with a description
    /// when the record is cut short or over the length limit.
    fn read_record_at(&self, offset: u64) -> Result<Option<(u8, &[u8])>, RecordError> {
        let len = self.len();
        if offset == len {
            return Ok(None);
        }
        let left = len.saturating_sub(offset);
        if left < 9 {
            return Err(RecordError::cut_short(format!(
                "file ends {left} bytes into a record header at byte {offset}: truncated, the last {left} bytes are lost"
            )));
        }
        let o = offset as usize;
        let opcode = self.map[o];
        let rec_len = u64::from_le_bytes(self.map[o + 1..o + 9].try_into().expect("8 bytes"));
        if rec_len > self.limits.max_record_bytes {
            return Err(RecordError {
                problem: format!(
                    "record (opcode 0x{opcode:02x}) at byte {offset} claims {rec_len} bytes, over the limit of {} bytes: corrupt; the rest of the file ({left} bytes) is lost",
                    self.limits.max_record_bytes
                ),
                cut_short: false,
            });
        }
        if rec_len > left - 9 {
            return Err(RecordError::cut_short(format!(
                "file truncated: record (opcode 0x{opcode:02x}) at byte {offset} needs {rec_len} bytes, only {} remain; the last {left} bytes are lost",
                left - 9
            )));
        }
        let body = &self.map[o + 9..o + 9 + rec_len as usize];
        Ok(Some((opcode, body)))
    }

    fn scan_linear(
        &self,
        wants_data: &dyn Fn(&ChannelInfo) -> bool,
        visit: &mut Visitor<'_>,
        report: &mut ScanReport,
    ) -> Result<(), LogError> {
        let end = self.walk_linear(mcap::MAGIC.len() as u64, false, wants_data, visit, report);
        if !end.footer && !report.warnings.iter().any(|w| w.contains("truncated")) {
            report.warnings.push(format!(
                "no footer record: the file ends at byte {} without one (recording cut short?)",
                end.resume
            ));
        }
        Ok(())
    }

    /// Scans a log that a recorder is still appending to, from byte `from` (the magic's end at
    /// first, then the `resume` of the last call), with `report` kept between calls. A record
    /// not yet wholly written ends the scan quietly: `resume` is where it starts, to be read
    /// once it is. `finished` once the footer is there (or the file is corrupt beyond reading).
    pub fn scan_growing(
        &self,
        from: u64,
        wants_data: &dyn Fn(&ChannelInfo) -> bool,
        visit: &mut Visitor<'_>,
        report: &mut ScanReport,
    ) -> Growing {
        self.walk_linear(
            from.max(mcap::MAGIC.len() as u64),
            true,
            wants_data,
            visit,
            report,
        )
    }

    /// Walks the records from `from`: the chunks and the schema, channel and message records
    /// outside them are gathered first (nothing decompressed), then done by [`Self::run_jobs`];
    /// where the walk ended, and why, is reported after their messages.
    fn walk_linear(
        &self,
        from: u64,
        growing: bool,
        wants_data: &dyn Fn(&ChannelInfo) -> bool,
        visit: &mut Visitor<'_>,
        report: &mut ScanReport,
    ) -> Growing {
        let mut jobs = Vec::new();
        let mut end_warning = None;
        let mut offset = from;
        let end = loop {
            let here = offset;
            let (opcode, body) = match self.read_record_at(offset) {
                Ok(Some(r)) => r,
                Ok(None) => {
                    break Growing {
                        resume: here,
                        finished: false,
                        footer: false,
                    };
                }
                Err(e) => {
                    // Still being written: wait for the rest. Over the limit: corrupt for good.
                    if growing && e.cut_short {
                        break Growing {
                            resume: here,
                            finished: false,
                            footer: false,
                        };
                    }
                    end_warning = Some(e.problem);
                    break Growing {
                        resume: here,
                        finished: true,
                        footer: false,
                    };
                }
            };
            offset += 9 + body.len() as u64;
            match opcode {
                op::FOOTER => {
                    let tail = &self.map[offset as usize..];
                    if tail != mcap::MAGIC && !(growing && mcap::MAGIC.starts_with(tail)) {
                        end_warning = Some(format!(
                            "file truncated after the footer at byte {here}: {} of the 8 closing magic bytes present",
                            tail.len().min(8)
                        ));
                    }
                    break Growing {
                        resume: offset,
                        finished: true,
                        footer: true,
                    };
                }
                op::CHUNK => {
                    // The claimed size only (the header parses without decompressing); a chunk
                    // whose header does not parse is reported when it is prepared.
                    let size = match mcap::parse_record(op::CHUNK, body) {
                        Ok(Record::Chunk { header, .. }) => header.uncompressed_size,
                        _ => 0,
                    };
                    jobs.push(Job::Walked {
                        offset: here,
                        body,
                        size,
                    });
                }
                op::SCHEMA | op::CHANNEL | op::MESSAGE => jobs.push(Job::Record {
                    offset: here,
                    opcode,
                    body,
                }),
                _ => {}
            }
        };
        self.run_jobs(None, &jobs, wants_data, visit, report);
        report.warnings.extend(end_warning);
        end
    }

    /// Decompresses the chunk record `body` at `chunk_offset` into its records' bytes, with every
    /// size checked before anything is allocated (module doc), or a description of what is wrong.
    /// A compressed chunk is decompressed into `buffer` (one from [`Buffers`], or a new one).
    fn chunk_data<'a>(
        &self,
        chunk_offset: u64,
        body: &'a [u8],
        buffer: Vec<u8>,
    ) -> Result<Cow<'a, [u8]>, DecodeError> {
        let bad = |e: String| chunk_corrupt(chunk_offset, e);
        let Record::Chunk { header, data } =
            mcap::parse_record(op::CHUNK, body).map_err(|e| bad(e.to_string()))?
        else {
            return Err(bad("not a chunk".into()));
        };
        let data: &'a [u8] = match data {
            Cow::Borrowed(d) => d,
            Cow::Owned(_) => return Err(bad("chunk data not borrowed".into())),
        };
        decompress_chunk(&header, data, self.limits.max_chunk_bytes, buffer)
            .map_err(|e| bad(e.to_string()))
    }

    /// The chunk record `body` at `chunk_offset` decompressed, with every record in it checked
    /// to parse (a chunk contributes all of its messages or none); or a description of what is
    /// wrong.
    fn checked_chunk<'a>(
        &self,
        chunk_offset: u64,
        body: &'a [u8],
        buffer: Vec<u8>,
    ) -> Result<Cow<'a, [u8]>, DecodeError> {
        let data = self.chunk_data(chunk_offset, body, buffer)?;
        for r in RecordIter::new(&data) {
            let (at, opcode, body) = r.map_err(|e| chunk_corrupt(chunk_offset, e))?;
            mcap::parse_record(opcode, body).map_err(|e| {
                chunk_corrupt(
                    chunk_offset,
                    format!("record (opcode 0x{opcode:02x}) at offset {at}: {e}"),
                )
            })?;
        }
        Ok(data)
    }

    /// All records of a chunk, each message with its ordinal, handed to `deliver` once the whole
    /// chunk has decoded and its CRC matched; or a description of what is wrong.
    fn chunk_records(
        &self,
        chunk_offset: u64,
        body: &[u8],
        deliver: &mut dyn FnMut(u32, Record<'_>),
    ) -> Result<(), DecodeError> {
        let data = self.checked_chunk(chunk_offset, body, Vec::new())?;
        deliver_records(&data, deliver);
        Ok(())
    }

    /// Fetches one message's payload again.
    pub fn fetch(&self, meta: &MessageMeta) -> Result<Vec<u8>, LogError> {
        match meta.at {
            Locator::Record { offset } => match self.read_record_at(offset) {
                Ok(Some((op::MESSAGE, body))) => match mcap::parse_record(op::MESSAGE, body) {
                    Ok(Record::Message { data, .. }) => Ok(data.into_owned()),
                    Ok(_) => Err(self.err(format!("no message at byte {offset}"))),
                    Err(e) => Err(self.err(format!("message at byte {offset} is corrupt: {e}"))),
                },
                Ok(_) => Err(self.err(format!("no message record at byte {offset}"))),
                Err(e) => Err(self.err(e.problem)),
            },
            Locator::InChunk {
                chunk_offset,
                ordinal,
            } => {
                let body = match self.read_record_at(chunk_offset) {
                    Ok(Some((op::CHUNK, body))) => body,
                    Ok(_) => return Err(self.err(format!("no chunk at byte {chunk_offset}"))),
                    Err(e) => return Err(self.err(e.problem)),
                };
                let mut found = None;
                self.chunk_records(chunk_offset, body, &mut |n, r| {
                    if let Record::Message { data, .. } = r
                        && n == ordinal
                    {
                        found = Some(data.into_owned());
                    }
                })
                .map_err(|p| self.err(p.to_string()))?;
                found.ok_or_else(|| {
                    self.err(format!(
                        "chunk at byte {chunk_offset} has no message #{ordinal}"
                    ))
                })
            }
            Locator::Indexed {
                chunk_offset,
                offset,
            } => {
                let body = match self.read_record_at(chunk_offset) {
                    Ok(Some((op::CHUNK, body))) => body,
                    Ok(_) => return Err(self.err(format!("no chunk at byte {chunk_offset}"))),
                    Err(e) => return Err(self.err(e.problem)),
                };
                let data = self
                    .chunk_data(chunk_offset, body, Vec::new())
                    .map_err(|p| self.err(p.to_string()))?;
                let missing = || {
                    self.err(format!(
                        "no message at offset {offset} of the chunk at byte {chunk_offset}"
                    ))
                };
                let (_, opcode, body) = usize::try_from(offset)
                    .ok()
                    .and_then(|o| RecordIter::at(&data, o).next())
                    .ok_or_else(missing)?
                    .map_err(|p| self.err(format!("chunk at byte {chunk_offset}: {p}")))?;
                match mcap::parse_record(opcode, body) {
                    Ok(Record::Message { data, .. }) => Ok(data.into_owned()),
                    _ => Err(missing()),
                }
            }
        }
    }
}

thread_local! {
    /// Each thread's zstd decompression context, made once.
    static ZSTD: std::cell::RefCell<Option<zstd::bulk::Decompressor<'static>>> =
        const { std::cell::RefCell::new(None) };
}

/// Chunk buffers given back after their messages were delivered, for the next chunks: a scan
/// holds no more of them than it had chunks in flight at once.
#[derive(Default)]
struct Buffers(std::sync::Mutex<Vec<Vec<u8>>>);

impl Buffers {
    fn take(&self) -> Vec<u8> {
        self.0
            .lock()
            .map(|mut b| b.pop())
            .ok()
            .flatten()
            .unwrap_or_default()
    }
    fn give(&self, data: Cow<'_, [u8]>) {
        if let (Cow::Owned(v), Ok(mut b)) = (data, self.0.lock()) {
            b.push(v);
        }
    }
}

/// One piece of a scan, in file order.
enum Job<'a> {
    /// A chunk through its chunk index, and whether its message index is enough (every channel
    /// in it only located).
    Indexed {
        index: &'a records::ChunkIndex,
        located_only: bool,
    },
    /// A chunk record met in a linear walk: its body, and the size it claims uncompressed.
    Walked {
        offset: u64,
        body: &'a [u8],
        size: u64,
    },
    /// A schema, channel or message record outside any chunk (linear walk).
    Record {
        offset: u64,
        opcode: u8,
        body: &'a [u8],
    },
}

impl Job<'_> {
    /// Bytes the job's preparation may hold (a chunk's claimed uncompressed size, when it is
    /// decompressed).
    fn claimed(&self) -> u64 {
        match self {
            Job::Indexed {
                located_only: true, ..
            }
            | Job::Record { .. } => 0,
            Job::Indexed { index, .. } => index.uncompressed_size,
            Job::Walked { size, .. } => *size,
        }
    }
}

/// A chunk after the work that can run in parallel.
enum Prepared<'a> {
    /// Its messages, located through the message index.
    Located(Vec<MessageMeta>),
    /// Its records decompressed and checked, or why not; `warning` when its message index was
    /// unreadable.
    Chunk {
        offset: u64,
        warning: Option<String>,
        records: Result<Cow<'a, [u8]>, DecodeError>,
    },
    /// A record outside chunks, to be parsed and delivered in order.
    Record {
        offset: u64,
        opcode: u8,
        body: &'a [u8],
    },
}

/// The jobs of a scan shared between the workers that prepare them and the thread that
/// delivers them: workers claim jobs in file order while the claimed bytes of the jobs in flight
/// or waiting stay within the budget (a job over it alone); the deliverer takes each in turn and
/// releases its bytes once delivered.
struct Window<T> {
    state: std::sync::Mutex<WindowState<T>>,
    changed: std::sync::Condvar,
    claimed: Vec<u64>,
    budget: u64,
}

struct WindowState<T> {
    /// The next job to claim.
    next: usize,
    /// Claimed bytes of the jobs claimed and not yet released.
    held: u64,
    ready: Vec<Option<T>>,
    /// The deliverer gave up: workers stop claiming.
    abandoned: bool,
}

impl<T> Window<T> {
    fn new(claimed: Vec<u64>, budget: u64) -> Self {
        let n = claimed.len();
        Window {
            state: std::sync::Mutex::new(WindowState {
                next: 0,
                held: 0,
                ready: (0..n).map(|_| None).collect(),
                abandoned: false,
            }),
            changed: std::sync::Condvar::new(),
            claimed,
            budget,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, WindowState<T>> {
        // A worker that panicked hands its panic over as a result, never while holding this.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The next job for a worker, waiting while the budget is spent; `None` when none is left.
    fn claim(&self) -> Option<usize> {
        let mut s = self.lock();
        loop {
            if s.abandoned || s.next >= self.claimed.len() {
                return None;
            }
            let b = self.claimed[s.next];
            // Claimed sizes come from the file: added without overflowing.
            if s.held == 0 || s.held.saturating_add(b) <= self.budget {
                s.held = s.held.saturating_add(b);
                s.next += 1;
                return Some(s.next - 1);
            }
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn finish(&self, k: usize, done: T) {
        self.lock().ready[k] = Some(done);
        self.changed.notify_all();
    }

    /// Job `k` once it is prepared.
    fn take(&self, k: usize) -> T {
        let mut s = self.lock();
        loop {
            if let Some(done) = s.ready[k].take() {
                return done;
            }
            s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// Job `k` was delivered: its bytes are free for the next.
    fn release(&self, k: usize) {
        let mut s = self.lock();
        s.held = s.held.saturating_sub(self.claimed[k]);
        drop(s);
        self.changed.notify_all();
    }

    fn abandon(&self) {
        self.lock().abandoned = true;
        self.changed.notify_all();
    }
}

fn chunk_corrupt(chunk_offset: u64, e: impl std::fmt::Display) -> DecodeError {
    DecodeError::Invalid(format!(
        "chunk at byte {chunk_offset} is corrupt ({e}); its messages are lost"
    ))
}

/// The records of a checked chunk (see [`McapFile::checked_chunk`]), each message with its
/// ordinal among the chunk's messages.
fn deliver_records(data: &[u8], deliver: &mut dyn FnMut(u32, Record<'_>)) {
    let mut ordinal = 0u32;
    for (_, opcode, body) in RecordIter::new(data).flatten() {
        let Ok(record) = mcap::parse_record(opcode, body) else {
            continue;
        };
        let this = ordinal;
        if matches!(record, Record::Message { .. }) {
            ordinal += 1;
        }
        deliver(this, record);
    }
}

/// The records of a decompressed chunk, `(offset, opcode, body)` each, every length checked
/// against the bytes left before it is used.
struct RecordIter<'a> {
    data: &'a [u8],
    at: usize,
    failed: bool,
}

impl<'a> RecordIter<'a> {
    fn new(data: &'a [u8]) -> Self {
        Self::at(data, 0)
    }
    fn at(data: &'a [u8], at: usize) -> Self {
        RecordIter {
            data,
            at,
            failed: false,
        }
    }
}

impl<'a> Iterator for RecordIter<'a> {
    type Item = Result<(usize, u8, &'a [u8]), DecodeError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.at >= self.data.len() {
            return None;
        }
        let left = self.data.len() - self.at;
        if left < 9 {
            self.failed = true;
            return Some(Err(DecodeError::Invalid(format!(
                "{left} stray bytes at offset {} where a record header needs 9",
                self.at
            ))));
        }
        let o = self.at;
        let opcode = self.data[o];
        let len = u64::from_le_bytes(self.data[o + 1..o + 9].try_into().expect("8 bytes"));
        if len > (left - 9) as u64 {
            self.failed = true;
            return Some(Err(DecodeError::Invalid(format!(
                "record (opcode 0x{opcode:02x}) at offset {o} claims {len} bytes, only {} remain",
                left - 9
            ))));
        }
        let body = &self.data[o + 9..o + 9 + len as usize];
        self.at = o + 9 + len as usize;
        Some(Ok((o, opcode, body)))
    }
}

/// A chunk's records, decompressed: the claimed uncompressed size is checked against `limit`
/// before a buffer of it is allocated, the decompressor may not produce more than it, the result
/// must be exactly that size, and its CRC (when the writer set one) must match.
fn decompress_chunk<'a>(
    header: &records::ChunkHeader,
    data: &'a [u8],
    limit: u64,
    mut buffer: Vec<u8>,
) -> Result<Cow<'a, [u8]>, DecodeError> {
    let size = header.uncompressed_size;
    if size > limit {
        return Err(DecodeError::Invalid(format!(
            "claims {size} bytes uncompressed, over the limit of {limit}"
        )));
    }
    let size = size as usize;
    let out: Cow<'a, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            // Into the buffer's capacity (at least `size`, at most a chunk the limit allowed
            // before), with this thread's decompression context.
            buffer.clear();
            buffer.reserve(size);
            ZSTD.with(|z| {
                let mut z = z.borrow_mut();
                if z.is_none() {
                    *z = Some(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| DecodeError::Invalid(format!("zstd: {e}")))?,
                    );
                }
                let z = z.as_mut().expect("made above");
                z.decompress_to_buffer(data, &mut buffer)
                    .map_err(|e| DecodeError::Invalid(format!("zstd: {e}")))
            })?;
            Cow::Owned(buffer)
        }
        "lz4" => {
            use std::io::Read;
            let decoder =
                lz4::Decoder::new(data).map_err(|e| DecodeError::Invalid(format!("lz4: {e}")))?;
            buffer.clear();
            buffer.reserve(size);
            decoder
                .take(size as u64 + 1)
                .read_to_end(&mut buffer)
                .map_err(|e| DecodeError::Invalid(format!("lz4: {e}")))?;
            Cow::Owned(buffer)
        }
        other => {
            return Err(DecodeError::Invalid(format!(
                "unknown compression {other:?}"
            )));
        }
    };
    if out.len() != size {
        return Err(DecodeError::Invalid(format!(
            "decompresses to {} bytes, but claims {size}",
            out.len()
        )));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&out);
        if crc != header.uncompressed_crc {
            return Err(DecodeError::Invalid(format!(
                "CRC 0x{crc:08x} of its records, but it claims 0x{:08x}",
                header.uncompressed_crc
            )));
        }
    }
    Ok(out)
}

fn channel_info_from(ch: &mcap::Channel) -> ChannelInfo {
    let (schema, schema_encoding) = ch
        .schema
        .as_ref()
        .map_or((String::new(), String::new()), |s| {
            (s.name.clone(), s.encoding.clone())
        });
    ChannelInfo {
        id: ch.id,
        topic: ch.topic.clone(),
        schema,
        schema_encoding,
        message_encoding: ch.message_encoding.clone(),
        message_count: 0,
    }
}

fn handle_record(
    record: Record<'_>,
    at: Locator,
    wants_data: &dyn Fn(&ChannelInfo) -> bool,
    visit: &mut Visitor<'_>,
    report: &mut ScanReport,
) {
    match record {
        Record::Schema { header, .. } => {
            report
                .schemas
                .insert(header.id, (header.name, header.encoding));
        }
        Record::Channel(ch) => {
            let (schema, schema_encoding) = report
                .schemas
                .get(&ch.schema_id)
                .cloned()
                .unwrap_or_default();
            report.channels.entry(ch.id).or_insert(ChannelInfo {
                id: ch.id,
                topic: ch.topic,
                schema,
                schema_encoding,
                message_encoding: ch.message_encoding,
                message_count: 0,
            });
        }
        Record::Message { header, data } => {
            let meta = MessageMeta {
                file: 0,
                channel: header.channel_id,
                log_time: header.log_time,
                publish_time: header.publish_time,
                at,
            };
            match report.channels.get_mut(&header.channel_id) {
                Some(c) => {
                    c.message_count += 1;
                    let payload = if wants_data(c) { Some(&data[..]) } else { None };
                    visit(c, &meta, payload);
                }
                None => {
                    let w = format!(
                        "messages on undeclared channel id {} skipped",
                        header.channel_id
                    );
                    if !report.warnings.contains(&w) {
                        report.warnings.push(w);
                    }
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_keeps_the_claimed_bytes_within_the_budget_and_hands_jobs_over_in_order() {
        use std::sync::atomic::{AtomicU64, Ordering};
        let sizes = vec![4u64, 4, 4, 10, 1, 1, 3, 0, 2, 7, 7];
        let budget = 8;
        let window = Window::new(sizes.clone(), budget);
        let most = AtomicU64::new(0);
        let in_flight = AtomicU64::new(0);
        let over = std::sync::atomic::AtomicBool::new(false);
        let mut order = Vec::new();
        std::thread::scope(|s| {
            for _ in 0..3 {
                s.spawn(|| {
                    while let Some(k) = window.claim() {
                        let now = in_flight.fetch_add(sizes[k], Ordering::SeqCst) + sizes[k];
                        // A job over the budget goes alone (asserted below: a panic here
                        // would leave the deliverer waiting).
                        if now > budget.max(sizes[k]) {
                            over.store(true, Ordering::SeqCst);
                        }
                        most.fetch_max(now, Ordering::SeqCst);
                        window.finish(k, k);
                    }
                });
            }
            for (k, size) in sizes.iter().enumerate() {
                order.push(window.take(k));
                in_flight.fetch_sub(*size, Ordering::SeqCst);
                window.release(k);
            }
        });
        assert_eq!(order, (0..sizes.len()).collect::<Vec<_>>());
        assert!(
            !over.load(Ordering::SeqCst),
            "more than the budget in flight"
        );
        assert!(most.load(Ordering::SeqCst) <= 10);
        assert_eq!(window.claim(), None);
        // Two jobs of 4 fill a budget of 8 side by side; the third waits for a release.
        let w = Window::<()>::new(vec![4, 4, 4], 8);
        assert_eq!((w.claim(), w.claim()), (Some(0), Some(1)));
        let s = w.lock();
        assert_eq!((s.held, s.next), (8, 2));
        drop(s);
        w.release(0);
        assert_eq!(w.claim(), Some(2));
        // An abandoned window hands out nothing more.
        let w = Window::<()>::new(vec![1, 1], 8);
        w.abandon();
        assert_eq!(w.claim(), None);
    }
}
