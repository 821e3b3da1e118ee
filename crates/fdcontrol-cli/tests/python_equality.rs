//! The replay equals the Python batch run of the same controller on the same data to 1e-12.
//!
//! `tests/support/reference.py` writes the controller file with fdcontrol's
//! `save_controller`, the sensor CSV, and the expected output from an independent numpy
//! recursion of the documented equations (controller and CUSUM). Needs `python3` with
//! fdcontrol installed (`pip install '.[test]'`, as CI does before `cargo test`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::Path;
use std::process::Command;

use common::{Table, run};

/// Largest accepted difference, relative to the largest magnitude of the column (or 1).
const TOLERANCE: f64 = 1e-12;

fn python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".to_owned())
}

/// Runs the reference script for `case` into `dir`; fails clearly without Python/fdcontrol.
fn reference(dir: &Path, case: &str) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/support/reference.py");
    let out = Command::new(python())
        .arg(script)
        .arg(dir)
        .arg(case)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run `{}` ({e}): this test needs Python 3 with fdcontrol installed \
                 (pip install '.[test]'); set PYTHON to choose the interpreter",
                python()
            )
        });
    assert!(
        out.status.success(),
        "the Python reference failed; this test needs Python 3 with fdcontrol installed \
         (pip install '.[test]'):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn compare(case: &str, extra: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    reference(dir.path(), case);
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let (controller, input) = (path("controller.json"), path("input.csv"));
    let mut args = vec!["--controller", &controller, "--input", &input, "--quiet"];
    args.extend_from_slice(extra);
    let got = run(&args, b"");
    assert_eq!(got.code, 0, "{}", got.stderr);
    assert!(
        got.stderr.is_empty(),
        "unexpected warnings:\n{}",
        got.stderr
    );
    let got = Table::parse(&got.stdout);
    let want = Table::parse(&std::fs::read_to_string(path("expected.csv")).unwrap());
    assert_eq!(got.header, want.header);
    assert_eq!(got.rows.len(), want.rows.len());
    for name in &want.header {
        let (g, w) = (got.column(name), want.column(name));
        let scale = w.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for (k, (a, b)) in g.iter().zip(&w).enumerate() {
            assert!(
                (a - b).abs() <= TOLERANCE * scale,
                "{case}: column {name}, row {k}: replay {a} vs Python {b}"
            );
        }
    }
    let alarms: f64 = got.column("alarm").iter().sum();
    assert!(alarms > 0.0, "the data should raise alarms");
    let t = got.column("t");
    assert_eq!(t, want.column("t"), "times are written exactly");
}

#[test]
fn replay_of_the_discrete_form_equals_the_python_batch_run() {
    compare("discrete", &[]);
}

#[test]
fn replay_discretising_the_continuous_form_by_zoh_equals_the_python_batch_run() {
    compare("continuous", &[]);
}

#[test]
fn replay_discretising_by_rk4_equals_the_python_batch_run() {
    compare("rk4", &["--method", "rk4"]);
}
