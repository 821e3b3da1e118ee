//! The replay equals the Python batch run of the same controller on the same data to 1e-12.
//!
//! The golden files in `tests/golden/` (committed; no Python needed here) were written by
//! `tests/support/reference.py`: the controller files with fdcontrol's `save_controller`, the
//! sensor CSV, and the expected outputs from an independent numpy recursion of the documented
//! equations (controller and CUSUM; ZOH by scipy's matrix exponential, RK4 by its closed
//! form). `tests/test_replay_golden.py` (pytest) checks that the script still writes them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{Table, run};

/// Largest accepted difference, relative to the largest magnitude of the column (or 1).
const TOLERANCE: f64 = 1e-12;

/// The golden file `name`.
fn golden(name: &str) -> String {
    format!("{}/tests/golden/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Replays the golden input through the golden controller `controller` with `extra`
/// arguments and compares with the golden output `expected`.
fn compare(controller: &str, expected: &str, extra: &[&str]) {
    let (controller, input) = (golden(controller), golden("input.csv"));
    let case = expected;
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
    let want = Table::parse(&std::fs::read_to_string(golden(expected)).unwrap());
    assert_eq!(got.header, want.header);
    assert_eq!(got.rows.len(), want.rows.len());
    assert!(got.rows.len() >= 1000, "the golden input has 1000 rows");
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
    compare("controller_discrete.json", "expected_zoh.csv", &[]);
}

#[test]
fn replay_discretising_the_continuous_form_by_zoh_equals_the_python_batch_run() {
    compare("controller_continuous.json", "expected_zoh.csv", &[]);
}

#[test]
fn replay_discretising_by_rk4_equals_the_python_batch_run() {
    compare(
        "controller_continuous.json",
        "expected_rk4.csv",
        &["--method", "rk4"],
    );
}
