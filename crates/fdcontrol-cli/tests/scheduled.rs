//! A scheduled controller file (format version 2) through the binary: the parameter read from
//! its column, at or beyond a breakpoint the output of that breakpoint's controller replayed
//! alone, byte for byte; clamps in the summary; a missing column named. (The interpolation
//! itself is checked against numpy in `tests/test_replay_scheduled.py`.)
#![allow(clippy::unwrap_used)]

mod common;

use common::{run, small_controller, write};

/// The discrete form of `small_controller` with state gain `a` (eight matrices, no dt).
fn form(a: &str) -> String {
    let m =
        |r: usize, c: usize, data: &str| format!(r#"{{"shape": [{r}, {c}], "data": [{data}]}}"#);
    format!(
        r#"{{"a": {}, "b_u": {}, "b_y": {}, "c": {}, "d": {}, "c_r": {}, "d_ru": {}, "d_ry": {}}}"#,
        m(1, 1, a),
        m(1, 1, "0.0"),
        m(1, 2, "0.009900663346622374, 0.0"),
        m(1, 1, "-0.5"),
        m(1, 2, "0.1, 0.0"),
        m(1, 1, "1.0"),
        m(1, 1, "0.0"),
        m(1, 2, "0.25, -1.0")
    )
}

/// The schedule on `load` over `[0, 1]`: `small_controller`'s discrete form at 0, a slower one
/// at 1.
fn scheduled() -> String {
    let plain = small_controller(true);
    let signals = &plain[plain.find("\"signals\"").unwrap()..];
    format!(
        r#"{{"format": "fdcontrol-controller", "version": 2,
  "schedule": {{"parameter": "load", "signal": "load", "unit": "1", "breakpoints": [0.0, 1.0],
    "dt": 0.01, "method": "zoh", "discrete": [{}, {}]}},
  {signals}"#,
        form("0.9801986733067553"),
        form("0.9")
    )
}

/// The controller `small_controller(true)` with its discrete `a` replaced.
fn plain_with(a: &str) -> String {
    small_controller(true).replacen("0.9801986733067553", a, 1)
}

/// Sensor CSV with a `load` column of the constant `load`.
fn csv(rows: usize, load: &str) -> String {
    let mut s = String::from("t,y1,load,y2\n");
    for k in 0..rows {
        let y1 = (0.3 * k as f64).sin();
        s.push_str(&format!(
            "{},{y1},{load},{}\n",
            k as f64 * 0.01,
            (k % 7) as f64
        ));
    }
    s
}

#[test]
fn at_and_beyond_a_breakpoint_the_replay_is_that_controller_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let sched = write(dir.path(), "sched.json", &scheduled());
    for (load, a, clamped) in [
        ("0", "0.9801986733067553", "0 rows below, 0 above"),
        ("-3.5", "0.9801986733067553", "200 rows below, 0 above"),
        ("1", "0.9", "0 rows below, 0 above"),
        ("7", "0.9", "0 rows below, 200 above"),
    ] {
        let input = write(dir.path(), "in.csv", &csv(200, load));
        let plain = write(dir.path(), "plain.csv.json", &plain_with(a));
        let got = run(&["-c", &sched, "-i", &input], b"");
        let want = run(&["-c", &plain, "-i", &input], b"");
        assert_eq!(
            (got.code, want.code),
            (0, 0),
            "{}\n{}",
            got.stderr,
            want.stderr
        );
        assert_eq!(got.stdout, want.stdout, "load = {load}");
        assert!(
            got.stderr.contains(&format!(
                "parameter load (column load): {load} .. {load} 1; breakpoints 0 .. 1 1; \
                 clamped: {clamped}"
            )),
            "{}",
            got.stderr
        );
        assert!(
            got.stderr.contains(
                "controller: the file's schedule on load (column load, 2 breakpoints 0 .. 1 1, \
                 zoh, dt = 0.01 s)"
            ),
            "{}",
            got.stderr
        );
    }
}

#[test]
fn between_the_breakpoints_the_output_differs_from_both_breakpoints() {
    let dir = tempfile::tempdir().unwrap();
    let sched = write(dir.path(), "sched.json", &scheduled());
    let out = |load: &str| {
        let input = write(dir.path(), "in.csv", &csv(50, load));
        let r = run(&["-c", &sched, "-i", &input], b"");
        assert_eq!(r.code, 0, "{}", r.stderr);
        common::Table::parse(&r.stdout).column("u1")
    };
    let (lo, mid, hi) = (out("0"), out("0.5"), out("1"));
    assert_ne!(mid, lo);
    assert_ne!(mid, hi);
    // The first sample has state zero, where the forms agree (they differ in `a` only).
    assert_eq!((mid[0], mid[1]), (lo[0], lo[1]));
}

#[test]
fn a_missing_parameter_column_and_a_version_1_schedule_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let sched = write(dir.path(), "sched.json", &scheduled());
    let input = write(dir.path(), "in.csv", &common::sensor_csv(10));
    let r = run(&["-c", &sched, "-i", &input], b"");
    assert_eq!(r.code, 2);
    assert!(
        r.error_line().ends_with(
            "line 1: no column `load` (the scheduling parameter load) in the header [t, y1, \
             y2] (read it from another column with --map load=COLUMN)"
        ),
        "{}",
        r.stderr
    );
    assert!(r.stdout.is_empty());
    let v1 = write(
        dir.path(),
        "v1.json",
        &scheduled().replacen("\"version\": 2", "\"version\": 1", 1),
    );
    let r = run(&["-c", &v1, "-i", &input], b"");
    assert_eq!(r.code, 2);
    assert!(
        r.error_line().ends_with(
            "`schedule`: a scheduled controller needs format version 2; the file says version 1"
        ),
        "{}",
        r.stderr
    );
    // The dump writes the normalised version-2 file.
    let r = run(&["-c", &sched, "--dump-controller", "-"], b"");
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stdout.contains("\"version\": 2,\n  \"schedule\": {"),
        "{}",
        r.stdout
    );
}

#[test]
fn an_unstable_breakpoint_is_a_warning_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let text = scheduled().replacen("\"data\": [0.9]", "\"data\": [1.5]", 1);
    let sched = write(dir.path(), "sched.json", &text);
    let input = write(dir.path(), "in.csv", &csv(20, "0"));
    let r = run(&["-c", &sched, "-i", &input], b"");
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains(
            "warning: at the breakpoint load = 1 1: the discrete controller is unstable \
             (spectral radius 1.500000 > 1 at dt = 0.01 s)"
        ),
        "{}",
        r.stderr
    );
    assert!(!r.stderr.contains("load = 0 1:"), "{}", r.stderr);
}
