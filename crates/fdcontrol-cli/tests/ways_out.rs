//! Every way out of a replay leaves a complete output and an honest exit status (issue 19):
//! SIGINT and SIGTERM mid-stream (130, 143, every replayed row flushed and counted), a
//! closed standard output (an error, 1), a failing write (1), a reader that goes away
//! (`| head`: quiet, 0), and a last line without a terminator (replayed with a warning when
//! complete, an error when cut, an error under `--strict-eof`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{BIN, Table, run, small_controller, write};

/// `rows` data rows `t, y1, y2` at dt = 0.01 s, from row `from` on.
fn rows(from: usize, count: usize) -> String {
    (from..from + count)
        .map(|i| {
            format!(
                "{},{},{}\n",
                i as f64 * 0.01,
                (i % 7) as f64 * 0.1,
                (i % 3) as f64
            )
        })
        .collect()
}

/// Streams rows into the binary's stdin until it stops reading, sends `signal` once the
/// output file has data, and returns (exit status, stderr, output text).
fn interrupted_mid_stream(signal: &str) -> (i32, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    let out = dir.path().join("out.csv");
    let mut child = Command::new(BIN)
        .args(["-c", &ctl, "-i", "-", "-o", out.to_str().unwrap(), "-q"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        // An endless stream: it ends when the binary stops reading (a broken pipe).
        let _ = stdin.write_all(b"t,y1,y2\n");
        for block in 0.. {
            if stdin
                .write_all(rows(block * 1000, 1000).as_bytes())
                .is_err()
            {
                break;
            }
        }
    });
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::metadata(&out).map_or(0, |m| m.len()) == 0 {
        assert!(Instant::now() < deadline, "no output after 60 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    let killed = Command::new("kill").args([signal, &pid]).status().unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    feeder.join().unwrap();
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    (
        status.code().unwrap_or(-1),
        stderr,
        std::fs::read_to_string(&out).unwrap(),
    )
}

/// The number of rows the interruption message reports.
fn reported_rows(stderr: &str, signal: &str) -> usize {
    let prefix = format!("error: interrupted by {signal}: ");
    let line = stderr
        .lines()
        .find_map(|l| l.strip_prefix(&prefix))
        .unwrap_or_else(|| panic!("no interruption message in {stderr:?}"));
    line.split(' ').next().unwrap().parse().unwrap()
}

fn check_interrupted(signal: &str, name: &str, code: i32) {
    let (status, stderr, output) = interrupted_mid_stream(signal);
    assert_eq!(status, code, "{stderr}");
    let replayed = reported_rows(&stderr, name);
    assert!(output.ends_with('\n'), "the last row is cut: {output:?}");
    let table = Table::parse(&output);
    assert_eq!(table.rows.len(), replayed, "{stderr}");
    assert!(replayed > 0);
    // Every row is the replay of its input row: the times are the input's, in order.
    for (i, t) in table.column("t").iter().enumerate() {
        assert_eq!(*t, i as f64 * 0.01);
    }
    // And the values are those of an uninterrupted replay of the same rows.
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    let input = format!("t,y1,y2\n{}", rows(0, replayed));
    let full = run(&["-c", &ctl, "-i", "-", "-q"], input.as_bytes());
    assert_eq!(full.code, 0, "{}", full.stderr);
    assert_eq!(full.stdout, output);
}

#[test]
fn sigint_mid_stream_flushes_and_counts_every_replayed_row() {
    check_interrupted("-INT", "SIGINT", 130);
}

#[test]
fn sigterm_mid_stream_flushes_and_counts_every_replayed_row() {
    check_interrupted("-TERM", "SIGTERM", 143);
}

/// Runs the binary under `sh -c SCRIPT` with the binary as `$0` and `args` as `$@`.
fn shell(script: &str, args: &[&str], stdin: &[u8]) -> (i32, String, String) {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(BIN)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    let data = stdin.to_vec();
    let feeder = std::thread::spawn(move || {
        let _ = input.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_closed_standard_output_is_an_error_not_a_silent_success() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    let csv = write(dir.path(), "in.csv", &format!("t,y1,y2\n{}", rows(0, 50)));
    let (code, _, stderr) = shell(r#"exec "$0" "$@" >&-"#, &["-c", &ctl, "-i", &csv], b"");
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(
        stderr,
        "error: writing <stdout>: the standard output is closed; give --output FILE or \
         redirect it\n"
    );
    let (code, _, stderr) = shell(
        r#"exec "$0" "$@" >&-"#,
        &["-c", &ctl, "--dump-controller", "-"],
        b"",
    );
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(
        stderr,
        "error: writing <stdout>: the standard output is closed; give --dump-controller FILE \
         or redirect it\n"
    );
    // With --output, a closed stdout does not matter, and no file lands on descriptor 1.
    let out = dir.path().join("out.csv");
    let (code, _, stderr) = shell(
        r#"exec "$0" "$@" >&-"#,
        &["-c", &ctl, "-i", &csv, "-o", out.to_str().unwrap(), "-q"],
        b"",
    );
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        Table::parse(&std::fs::read_to_string(&out).unwrap())
            .rows
            .len(),
        50
    );
}

#[test]
fn a_closed_standard_input_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    let (code, stdout, stderr) = shell(r#"exec "$0" "$@" <&-"#, &["-c", &ctl, "-i", "-"], b"");
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stdout, "");
    assert_eq!(
        stderr,
        "error: reading <stdin>: the standard input is closed\n"
    );
}

#[test]
fn a_failing_write_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    let csv = write(dir.path(), "in.csv", &format!("t,y1,y2\n{}", rows(0, 50)));
    let r = run(&["-c", &ctl, "-i", &csv, "-o", "/dev/full"], b"");
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.error_line()
            .starts_with("error: writing /dev/full: No space left on device"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_reader_that_goes_away_ends_the_replay_quietly_with_success() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    // 3 MB of output: far more than a pipe holds, so writes fail once `head` has exited.
    let csv = write(
        dir.path(),
        "in.csv",
        &format!("t,y1,y2\n{}", rows(0, 100_000)),
    );
    let (code, stdout, stderr) = shell(r#""$0" "$@" | head -n 3"#, &["-c", &ctl, "-i", &csv], b"");
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(stdout.lines().count(), 3);
    assert_eq!(stderr, "");
    // The replay's own status, not head's: bash's pipefail reports the first failure.
    let status = Command::new("bash")
        .arg("-c")
        .arg(r#"set -o pipefail; "$0" "$@" | head -n 3 > /dev/null"#)
        .arg(BIN)
        .args(["-c", &ctl, "-i", &csv])
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert_eq!(status.status.code(), Some(0));
    assert!(status.stderr.is_empty(), "{:?}", status.stderr);
}

#[test]
fn a_complete_last_line_without_terminator_is_replayed_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    let text = "t,y1,y2\n0,1,2\n0.01,1,2\n0.02,1,2";
    let r = run(&["-c", &ctl, "-i", "-", "-q"], text.as_bytes());
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).rows.len(), 3);
    assert_eq!(
        r.stderr,
        "warning: <stdin> line 4: the last line has no line terminator; it reads as a \
         complete row and is replayed (--strict-eof refuses it)\n"
    );
    let strict = run(
        &["-c", &ctl, "-i", "-", "-q", "--strict-eof"],
        text.as_bytes(),
    );
    assert_eq!(strict.code, 2);
    assert_eq!(
        strict.error_line(),
        "error: <stdin> line 4: the last line has no line terminator (--strict-eof) [rows \
         written before it: 2]"
    );
    assert_eq!(Table::parse(&strict.stdout).rows.len(), 2);
    // With its terminator the same file is quiet under --strict-eof.
    let terminated = format!("{text}\n");
    let r = run(
        &["-c", &ctl, "-i", "-", "-q", "--strict-eof"],
        terminated.as_bytes(),
    );
    assert_eq!((r.code, r.stderr.as_str()), (0, ""));
}

#[test]
fn a_cut_last_line_is_an_error_whatever_the_bad_row_policy() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(false));
    for cut in [
        "t,y1,y2\n0,1,2\n0.01,1,2\n0.02,1,",
        "t,y1,y2\n0,1,2\n0.01,1,2\n0.02,1",
    ] {
        for policy in ["error", "skip", "hold"] {
            let r = run(
                &["-c", &ctl, "-i", "-", "-q", "--on-bad-row", policy],
                cut.as_bytes(),
            );
            assert_eq!(r.code, 2, "{policy}: {}", r.stderr);
            let line = r.error_line();
            assert!(line.starts_with("error: <stdin> line 4"), "{line}");
            assert!(
                line.ends_with(
                    "(the last line has no line terminator: the input looks cut off) [rows \
                     written before it: 2]"
                ),
                "{line}"
            );
            assert_eq!(Table::parse(&r.stdout).rows.len(), 2);
        }
    }
}

#[test]
fn the_controller_file_can_come_from_stdin() {
    let dir = tempfile::tempdir().unwrap();
    let ctl_text = small_controller(false);
    let ctl = write(dir.path(), "ctl.json", &ctl_text);
    let csv = write(dir.path(), "in.csv", &format!("t,y1,y2\n{}", rows(0, 20)));
    let from_file = run(&["-c", &ctl, "-i", &csv, "-q"], b"");
    let from_stdin = run(&["-c", "-", "-i", &csv, "-q"], ctl_text.as_bytes());
    assert_eq!(from_file.code, 0, "{}", from_file.stderr);
    assert_eq!(from_stdin.code, 0, "{}", from_stdin.stderr);
    assert_eq!(from_file.stdout, from_stdin.stdout);
    let bad = run(&["-c", "-", "-i", &csv], b"{\"format\": 1}");
    assert_eq!(bad.code, 2);
    assert!(
        bad.error_line().starts_with("error: <stdin>: "),
        "{}",
        bad.stderr
    );
    let both = run(&["-c", "-", "-i", "-"], ctl_text.as_bytes());
    assert_eq!(both.code, 2);
    assert_eq!(
        both.error_line(),
        "error: --controller - and --input - both read the standard input; give one of them \
         a file"
    );
}
