//! Streaming in constant memory: the peak resident memory of a replay does not grow with the
//! input, and a file larger than the replay's whole address-space limit streams through.
//!
//! The peak (`VmHWM` of `/proc/<pid>/status`, Linux) is read while the replay is still
//! alive: the test writes the whole input to its stdin, waits until the replay has read it
//! all (`rchar` of `/proc/<pid>/io`), reads the peak, and only then closes stdin.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::fmt::Write as _;
use std::io::Write as _;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{BIN, small_controller, write};

/// Rows `first..first + count` of a sensor CSV `t,y1,y2` at 0.01 s.
fn rows(first: usize, count: usize) -> String {
    let mut text = String::with_capacity(count * 64);
    for k in first..first + count {
        let x = k as f64;
        let _ = writeln!(
            text,
            "{},{},{}",
            x * 0.01,
            (0.37 * x).sin(),
            (0.011 * x).cos() * 1e-3
        );
    }
    text
}

/// A `/proc/<pid>/<file>` field such as `VmHWM:` or `rchar:`, as a number (kB for VmHWM).
fn proc_field(pid: u32, file: &str, key: &str) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/{file}")).unwrap();
    let line = text.lines().find(|l| l.starts_with(key)).unwrap();
    line[key.len()..]
        .trim()
        .trim_end_matches(" kB")
        .parse()
        .unwrap()
}

/// Streams `n_rows` rows through the replay's stdin; returns (peak resident KiB, bytes sent,
/// stderr).
fn peak_of_streaming(controller: &str, n_rows: usize) -> (u64, u64, String) {
    let mut child = Command::new(BIN)
        .args([
            "--controller",
            controller,
            "--input",
            "-",
            "--output",
            "/dev/null",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let mut stdin = child.stdin.take().unwrap();
    let mut sent = 0u64;
    let header = "t,y1,y2\n";
    stdin.write_all(header.as_bytes()).unwrap();
    sent += header.len() as u64;
    let chunk = 10_000;
    for first in (0..n_rows).step_by(chunk) {
        let text = rows(first, chunk.min(n_rows - first));
        stdin.write_all(text.as_bytes()).unwrap();
        sent += text.len() as u64;
    }
    let deadline = Instant::now() + Duration::from_secs(120);
    while proc_field(pid, "io", "rchar:") < sent {
        assert!(
            Instant::now() < deadline,
            "the replay did not read its input"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    let peak = proc_field(pid, "status", "VmHWM:");
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    (
        peak,
        sent,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn peak_memory_stays_flat_as_the_input_grows() {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "c.json", &small_controller(true));
    let (small_peak, small_bytes, stderr) = peak_of_streaming(&controller, 10_000);
    assert!(stderr.contains("10000 rows"), "{stderr}");
    let (large_peak, large_bytes, stderr) = peak_of_streaming(&controller, 400_000);
    assert!(stderr.contains("400000 rows"), "{stderr}");
    eprintln!(
        "peak RSS: {small_peak} KiB streaming {small_bytes} bytes, {large_peak} KiB streaming \
         {large_bytes} bytes"
    );
    assert!(large_bytes > 40 * small_bytes);
    assert!(
        large_peak <= small_peak + 512,
        "peak memory grew from {small_peak} KiB to {large_peak} KiB with a {}x larger input",
        large_bytes / small_bytes
    );
}

#[test]
fn a_file_larger_than_the_address_space_limit_streams_through() {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "c.json", &small_controller(true));
    let path = dir.path().join("large.csv");
    let mut file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    file.write_all(b"t,y1,y2\n").unwrap();
    let n_rows = 600_000;
    for first in (0..n_rows).step_by(10_000) {
        file.write_all(rows(first, 10_000).as_bytes()).unwrap();
    }
    file.flush().unwrap();
    drop(file);
    let bytes = std::fs::metadata(&path).unwrap().len();
    // 12 MiB of address space for the whole process, code and stack included.
    let limit_kib = 12 * 1024;
    assert!(bytes > 2 * limit_kib * 1024, "{bytes}");
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {limit_kib} && exec \"$0\" --controller \"$1\" --input \"$2\" --output \
             /dev/null"
        ))
        .arg(BIN)
        .arg(&controller)
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "under ulimit -v {limit_kib}: {stderr}"
    );
    assert!(stderr.contains(&format!("{n_rows} rows")), "{stderr}");
}
