//! Bounded memory (issue 15): crafted logs of a few KB whose chunks decompress to the chunk limit
//! keep `info`, `replay` and `review` within the file's size plus 256 MiB.
//!
//! Each test runs alone in a fresh process of the test binary ([`alone`]), so that the process
//! that spawns the commands stays small: a spawned child's peak memory (getrusage) includes its
//! parent's until it execs, and the other tests of this binary (`hostile`'s hundreds of mutated
//! logs, the models) would count.

use crate::common::root;
use std::{
    io::Write,
    path::{Path, PathBuf},
    process::Command,
};

/// Counts what goes through to the zstd encoder: the chunk's uncompressed size.
struct Counting<W> {
    inner: W,
    bytes: u64,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// An MCAP string: u32 length, then the bytes.
fn string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// An MCAP record: opcode, u64 length, body.
fn record(out: &mut Vec<u8>, op: u8, body: &[u8]) {
    out.push(op);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

/// An MCAP with one zstd chunk of the records `fill` writes (no summary): a few kilobytes that
/// decompress to as much as `fill` wrote. Streamed, so this process stays small (a spawned
/// child's peak memory includes its parent's until it execs).
fn bomb(fill: impl FnOnce(&mut dyn Write)) -> Vec<u8> {
    let mut out = b"\x89MCAP0\r\n".to_vec();
    let mut header = Vec::new();
    string(&mut header, "ros2");
    string(&mut header, "crafted");
    record(&mut out, 0x01, &header);
    let mut w = Counting {
        inner: zstd::stream::Encoder::new(Vec::new(), 19).unwrap(),
        bytes: 0,
    };
    fill(&mut w);
    let size = w.bytes;
    let compressed = w.inner.finish().unwrap();
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&u64::MAX.to_le_bytes());
    chunk.extend_from_slice(&size.to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes());
    string(&mut chunk, "zstd");
    chunk.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&compressed);
    record(&mut out, 0x06, &chunk);
    record(&mut out, 0x0f, &0u32.to_le_bytes());
    record(&mut out, 0x02, &[0u8; 20]);
    out.extend_from_slice(b"\x89MCAP0\r\n");
    out
}

/// `size` zero bytes: records of opcode 0 and length 0, 9 bytes each.
fn zeros(size: usize) -> impl FnOnce(&mut dyn Write) {
    move |w| {
        let block = vec![0u8; 1 << 20];
        let mut left = size;
        while left > 0 {
            let n = left.min(block.len());
            w.write_all(&block[..n]).unwrap();
            left -= n;
        }
    }
}

/// Up to `size` bytes of records: a schema and a channel for `topic`, then empty messages.
fn tiny_messages(
    size: usize,
    topic: &'static str,
    schema: &'static str,
) -> impl FnOnce(&mut dyn Write) {
    move |w| {
        let mut head = Vec::new();
        let mut schema_body = 1u16.to_le_bytes().to_vec();
        string(&mut schema_body, schema);
        string(&mut schema_body, "ros2msg");
        schema_body.extend_from_slice(&0u32.to_le_bytes());
        record(&mut head, 0x03, &schema_body);
        let mut channel = [1u16.to_le_bytes(), 1u16.to_le_bytes()].concat();
        string(&mut channel, topic);
        string(&mut channel, "cdr");
        channel.extend_from_slice(&0u32.to_le_bytes());
        record(&mut head, 0x04, &channel);
        w.write_all(&head).unwrap();
        let mut msg = Vec::new();
        record(
            &mut msg,
            0x05,
            &[1u16.to_le_bytes().as_slice(), &[0u8; 20]].concat(),
        );
        let block: Vec<u8> = msg
            .iter()
            .copied()
            .cycle()
            .take(msg.len() * 32768)
            .collect();
        let mut left = (size - head.len()) / msg.len();
        while left > 0 {
            let n = left.min(32768);
            w.write_all(&block[..n * msg.len()]).unwrap();
            left -= n;
        }
    }
}

/// Peak resident memory, in bytes, of the children this process has waited for.
fn children_peak_rss() -> u64 {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage fills the struct it is given.
    let usage = unsafe {
        assert_eq!(
            libc::getrusage(libc::RUSAGE_CHILDREN, usage.as_mut_ptr()),
            0
        );
        usage.assume_init()
    };
    usage.ru_maxrss as u64 * 1024
}

/// Logs of a few KB whose zstd chunks decompress to the chunk limit.
fn crafted_logs(dir: &Path) -> Vec<(PathBuf, u64)> {
    let limit = 128usize << 20; // Limits::default().max_chunk_bytes
    let cases = [
        // A zero-filled chunk is 14 million empty records of opcode 0.
        ("zeros.mcap", bomb(zeros(limit))),
        // 4 million empty messages of a topic nobody reads, and of one that is decoded.
        (
            "unknown.mcap",
            bomb(tiny_messages(limit, "/unknown", "x/msg/Unknown")),
        ),
        (
            "joints.mcap",
            bomb(tiny_messages(
                limit,
                "/joint_states",
                "sensor_msgs/msg/JointState",
            )),
        ),
    ];
    cases
        .into_iter()
        .map(|(name, bytes)| {
            let path = dir.join(name);
            std::fs::write(&path, &bytes).unwrap();
            (path, bytes.len() as u64)
        })
        .collect()
}

/// Runs the ignored test `name` (its path in this binary) alone in a fresh process of this test
/// binary, and checks that it passed.
fn alone(name: &str) {
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            name,
            "--ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{name}:\n{text}");
    assert!(text.contains("1 passed"), "{name} did not run:\n{text}");
    eprintln!("{text}");
}

#[test]
fn crafted_logs_stay_within_their_size_plus_256_mib() {
    alone("memory::info_and_replay_of_crafted_logs");
}

#[test]
fn review_of_crafted_logs_stays_within_their_size_plus_256_mib() {
    alone("memory::review_of_crafted_logs");
}

#[test]
#[ignore = "run alone by crafted_logs_stay_within_their_size_plus_256_mib"]
fn info_and_replay_of_crafted_logs() {
    let dir = tempfile::tempdir().unwrap();
    for (path, size) in crafted_logs(dir.path()) {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        for args in [vec!["info", "--json"], vec!["replay", "--json"]] {
            let out = crate::common::bin()
                .args(&args)
                .arg(&path)
                .current_dir(root())
                .output()
                .unwrap();
            assert!(
                out.status.code().is_some(),
                "{name} {args:?}: killed ({:?})",
                out.status
            );
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(!stderr.contains("panicked"), "{name} {args:?}: {stderr}");
            // Each child's peak; RUSAGE_CHILDREN keeps the largest so far.
            let peak = children_peak_rss();
            let bound = size + (256 << 20);
            eprintln!(
                "{name} {args:?}: {size} bytes, peak {:.0} MiB, exit {:?}",
                peak as f64 / 1048576.0,
                out.status.code()
            );
            assert!(peak <= bound, "{name} {args:?}: peak {peak} > {bound}");
        }
    }
}

/// `review` on each crafted log, for real: in a pseudo-terminal of its own (its controlling
/// terminal, as under tmux), with the bundled model. The crafted logs hold no attempts, so a copy
/// of the sample isolated trial runs too, where the model's worker replays all ten attempts
/// beside the UI. The test waits for the header to say inference is off or done, opens the first
/// attempt (its depth frame), presses `q`, and reads the child's peak RSS.
#[test]
#[ignore = "run alone by review_of_crafted_logs_stays_within_their_size_plus_256_mib"]
fn review_of_crafted_logs() {
    use std::{
        io::Read,
        os::fd::{FromRawFd, OwnedFd},
        os::unix::process::CommandExt,
        sync::{Arc, Mutex},
        time::{Duration, Instant},
    };
    let dir = tempfile::tempdir().unwrap();
    let mut logs = crafted_logs(dir.path());
    let sample = dir.path().join("isolated.mcap");
    std::fs::copy(root().join("trials/isolated.mcap"), &sample).unwrap();
    logs.push((sample.clone(), std::fs::metadata(&sample).unwrap().len()));
    for (path, size) in logs {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let (mut master, slave) = {
            let (mut m, mut s) = (0, 0);
            let size = libc::winsize {
                ws_row: 40,
                ws_col: 120,
                ws_xpixel: 0,
                ws_ypixel: 0,
            };
            // SAFETY: openpty fills two descriptors that we then own.
            unsafe {
                assert_eq!(
                    libc::openpty(
                        &mut m,
                        &mut s,
                        std::ptr::null_mut(),
                        std::ptr::null(),
                        &size
                    ),
                    0
                );
                (
                    std::fs::File::from(OwnedFd::from_raw_fd(m)),
                    OwnedFd::from_raw_fd(s),
                )
            }
        };
        let mut cmd = crate::common::bin();
        cmd.arg("review")
            .arg(&path)
            .current_dir(root())
            .env("TERM", "xterm-256color")
            .stdin(slave.try_clone().unwrap())
            .stdout(slave.try_clone().unwrap())
            .stderr(slave.try_clone().unwrap());
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                if libc::setsid() < 0 || libc::ioctl(0, libc::TIOCSCTTY, 0) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn().unwrap();
        // The terminal's last holder must be the child, so that reading it ends when it exits.
        drop(cmd);
        drop(slave);
        // What the terminal shows, drawn by an emulator of it.
        let screen = Arc::new(Mutex::new(vt100::Parser::new(
            40.try_into().unwrap(),
            120.try_into().unwrap(),
            0,
        )));
        let reader = {
            let screen = screen.clone();
            let mut master = master.try_clone().unwrap();
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                // Ends with EIO once the child has closed the terminal.
                while let Ok(n) = master.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    screen.lock().unwrap().process(&buf[..n]);
                }
            })
        };
        let shown = || screen.lock().unwrap().screen().contents();
        let header = || shown().lines().next().unwrap_or_default().to_string();
        let start = Instant::now();
        while !(header().starts_with("graspcaps review")
            && (header().contains("inference: off") || header().contains(" done")))
        {
            if let Some(status) = child.try_wait().unwrap() {
                panic!(
                    "{name}: review exited ({status}) before its list showed:\n{}",
                    shown()
                );
            }
            if start.elapsed() > Duration::from_secs(120) {
                child.kill().unwrap();
                panic!(
                    "{name}: review never showed its list with inference done:\n{}",
                    shown()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        // Where there are attempts, the first one's view with its depth frame.
        master.write_all(b"\r").unwrap();
        while !header().contains("review  0 attempts") && !shown().contains("Depth ") {
            assert!(
                start.elapsed() < Duration::from_secs(130),
                "{name}: no attempt view:\n{}",
                shown()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        master.write_all(b"q").unwrap();
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            if start.elapsed() > Duration::from_secs(150) {
                child.kill().unwrap();
                panic!("{name}: review did not quit on q");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        drop(master);
        reader.join().unwrap();
        let out = shown();
        assert!(status.success(), "{name}: review exited {status}:\n{out}");
        assert!(!out.contains("panicked"), "{name}: {out}");
        let peak = children_peak_rss();
        let bound = size + (256 << 20);
        eprintln!(
            "{name} review: {size} bytes, peak {:.0} MiB",
            peak as f64 / 1048576.0
        );
        assert!(peak <= bound, "{name} review: peak {peak} > {bound}");
    }
}
