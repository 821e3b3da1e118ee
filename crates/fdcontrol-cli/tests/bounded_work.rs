//! Work bounded by what a file can justify (issue 19): a controller with thousands of
//! measurements is discretised by ZOH through the state-sized exponential (it took 20 s and
//! 863 MB at ny = 4000, and aborted at ny = 16000, through the (n + nu + ny)-sized one), and
//! a controller whose exponential would exceed the budget is refused with a message.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{Table, run, write};

/// A matrix of the controller file, `rows x cols`, entries from `f(i, j)`.
fn matrix(rows: usize, cols: usize, f: impl Fn(usize, usize) -> f64) -> String {
    let data: Vec<String> = (0..rows * cols)
        .map(|k| format!("{:?}", f(k / cols, k % cols)))
        .collect();
    format!(
        r#"{{"shape": [{rows}, {cols}], "data": [{}]}}"#,
        data.join(", ")
    )
}

/// A continuous controller file of `n` states, one control, `ny` measurements and one
/// residual: `a` stable (diagonal -1 - i/n), small couplings.
fn wide_controller(n: usize, ny: usize) -> String {
    let names = |prefix: &str, count: usize| {
        (1..=count)
            .map(|i| format!(r#"{{"name": "{prefix}{i}", "unit": ""}}"#))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let small = |i: usize, j: usize| ((i * 31 + j * 17) % 13) as f64 / 13e3 - 5e-4;
    format!(
        r#"{{"format": "fdcontrol-controller", "version": 1, "continuous": {{
  "a": {}, "b_u": {}, "b_y": {}, "c": {}, "d": {}, "c_r": {}, "d_ru": {}, "d_ry": {}}},
  "signals": {{"y": [{}], "u": [{}], "r": [{}]}}}}"#,
        matrix(n, n, |i, j| if i == j {
            -1.0 - i as f64 / n as f64
        } else {
            0.0
        }),
        matrix(n, 1, small),
        matrix(n, ny, small),
        matrix(1, n, small),
        matrix(1, ny, small),
        matrix(1, n, small),
        matrix(1, 1, small),
        matrix(1, ny, small),
        names("y", ny),
        names("u", 1),
        names("r", 1),
    )
}

/// `rows` rows of the CSV for `ny` measurements, at dt = 0.01 s.
fn wide_csv(ny: usize, rows: usize) -> String {
    let header: Vec<String> = (1..=ny).map(|i| format!("y{i}")).collect();
    let mut text = format!("t,{}\n", header.join(","));
    for k in 0..rows {
        let cells: Vec<String> = (0..ny).map(|j| ((j + k) % 5).to_string()).collect();
        text.push_str(&format!("{},{}\n", k as f64 * 0.01, cells.join(",")));
    }
    text
}

fn replays_wide(ny: usize) {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &wide_controller(4, ny));
    let csv = write(dir.path(), "in.csv", &wide_csv(ny, 5));
    let zoh = run(&["-c", &ctl, "-i", &csv, "-q"], b"");
    assert_eq!(zoh.code, 0, "{}", zoh.stderr);
    let rk4 = run(&["-c", &ctl, "-i", &csv, "-q", "--method", "rk4"], b"");
    assert_eq!(rk4.code, 0, "{}", rk4.stderr);
    let (zoh, rk4) = (Table::parse(&zoh.stdout), Table::parse(&rk4.stdout));
    assert_eq!(zoh.rows.len(), 5);
    // The two discretisations of this slow controller (|poles| <= 2 rad/s at dt = 0.01 s)
    // agree to RK4's local error.
    for (a, b) in zoh.column("u1").iter().zip(rk4.column("u1")) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

#[test]
fn a_controller_with_4000_measurements_replays_by_zoh() {
    replays_wide(4000);
}

#[test]
fn a_controller_with_16000_measurements_replays_by_zoh() {
    replays_wide(16_000);
}

#[test]
fn an_exponential_over_the_budget_is_refused_with_a_message() {
    // 520 states and 511 inputs: the ZOH exponential would be of order 1031 > 1024.
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &wide_controller(520, 510));
    let csv = write(dir.path(), "in.csv", &wide_csv(510, 3));
    let r = run(&["-c", &ctl, "-i", &csv, "-q"], b"");
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_eq!(
        r.error_line(),
        format!(
            "error: {ctl}: `continuous`: `[[A, B], [0, 0]]*dt` = 1031 is invalid: the matrix exponential of \
             order 1031 exceeds the budget of order 1024 (its cost grows as the cube of the \
             order) [no output written]"
        )
    );
}

/// A discrete-only controller file (`dt = 0.01`) of `n` states, one control, one measurement
/// `y1` and one residual: `a = diag * I` plus a small coupling, the rest small.
fn discrete_controller(n: usize, diag: f64) -> String {
    let small = |i: usize, j: usize| ((i * 31 + j * 17) % 13) as f64 / 13e4 - 5e-5;
    format!(
        r#"{{"format": "fdcontrol-controller", "version": 1, "discrete": {{"dt": 0.01,
  "method": "zoh", "a": {}, "b_u": {}, "b_y": {}, "c": {}, "d": {}, "c_r": {}, "d_ru": {},
  "d_ry": {}}},
  "signals": {{"y": [{{"name": "y1", "unit": ""}}], "u": [{{"name": "u1", "unit": ""}}],
  "r": [{{"name": "r1", "unit": ""}}]}}}}"#,
        matrix(n, n, |i, j| if i == j {
            diag
        } else {
            small(i, j) / n as f64
        }),
        matrix(n, 1, small),
        matrix(n, 1, small),
        matrix(1, n, small),
        matrix(1, 1, small),
        matrix(1, n, small),
        matrix(1, 1, small),
        matrix(1, 1, small),
    )
}

/// The warnings of replaying a discrete controller of `n` states with diagonal `diag`.
fn warnings_at(n: usize, diag: f64) -> Vec<String> {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &discrete_controller(n, diag));
    let r = run(
        &["-c", &ctl, "-i", "-", "-q"],
        b"t,y1\n0,1\n0.01,2\n0.02,3\n",
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).rows.len(), 3);
    r.stderr.lines().map(str::to_owned).collect()
}

#[test]
fn the_poles_of_a_controller_above_the_budget_are_not_computed_and_the_warning_says_so() {
    // 513 > MAX_POLE_ORDER = 512 states: no Schur decomposition (n = 2000 took 48 s before the
    // first row). A norm bound below 1 shows the controller stable: no stability warning.
    let stable = warnings_at(513, 0.5);
    assert_eq!(
        stable,
        [
            "warning: the controller has 513 states, more than the 512 whose poles are computed \
          before a replay (fdcontrol_cli::MAX_POLE_ORDER), so the sample time is not checked"
        ]
    );
    // A norm bound above 1 proves nothing: the check is said not to be made.
    let unclear = warnings_at(513, 1.5);
    assert_eq!(unclear.len(), 2, "{unclear:?}");
    assert!(
        unclear[1].starts_with(
            "warning: the controller has 513 states, more than the 512 whose poles are computed \
             before a replay (fdcontrol_cli::MAX_POLE_ORDER) and the norm bound 1.5"
        ),
        "{unclear:?}"
    );
    assert!(
        unclear[1].ends_with("so the stability of the discrete controller is not checked"),
        "{unclear:?}"
    );
}

#[test]
fn the_poles_of_a_controller_within_the_budget_are_computed() {
    // 40 states, |z| = 1.5: unstable, found by the eigenvalues.
    let warnings = warnings_at(40, 1.5);
    assert!(
        warnings
            .iter()
            .any(|w| w
                .starts_with("warning: the discrete controller is unstable (spectral radius 1.5")),
        "{warnings:?}"
    );
}
