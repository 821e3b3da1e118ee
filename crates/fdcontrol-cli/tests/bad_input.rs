//! Bad input never panics and never loses data: each case gives one `error: ` line naming
//! the position, exit status 2 (1 for I/O), and every row written before it is complete.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{Table, run, sensor_csv, small_controller, write};

struct Case {
    _dir: tempfile::TempDir,
    controller: String,
}

fn case(controller_text: &str) -> Case {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "c.json", controller_text);
    Case {
        _dir: dir,
        controller,
    }
}

/// Replays `csv` from stdin with `extra` arguments.
fn replay(c: &Case, csv: &str, extra: &[&str]) -> common::Run {
    let mut args = vec!["--controller", c.controller.as_str(), "--input", "-"];
    args.extend_from_slice(extra);
    run(&args, csv.as_bytes())
}

/// Asserts a bad-input failure whose error line contains every one of `parts`, and that
/// the output holds exactly `rows` complete rows.
fn assert_bad(r: &common::Run, parts: &[&str], rows: usize) {
    assert_eq!(r.code, 2, "exit status; stderr:\n{}", r.stderr);
    let line = r.error_line();
    for p in parts {
        assert!(line.contains(p), "{p:?} not in {line:?}");
    }
    assert!(
        r.stdout.is_empty() || r.stdout.ends_with('\n'),
        "partial last row"
    );
    if r.stdout.is_empty() {
        assert_eq!(rows, 0);
    } else {
        assert_eq!(Table::parse(&r.stdout).rows.len(), rows, "rows written");
    }
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
}

#[test]
fn a_missing_column_names_the_column_and_the_header_found() {
    let c = case(&small_controller(true));
    let r = replay(&c, "t,y1,acc\n0,1,2\n", &[]);
    assert_bad(
        &r,
        &[
            "<stdin> line 1",
            "no column `y2`",
            "measurement 2 of 2",
            "[t, y1, acc]",
            "--map y2=COLUMN",
        ],
        0,
    );
    let r = replay(
        &c,
        "t,y1,acc\n0,1,2\n0.01,1,2\n",
        &["--map", "y2=acc", "--quiet"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).rows.len(), 2);
    let r = replay(&c, "t,y1,y2\n", &["--map", "y3=acc"]);
    assert_bad(&r, &["`y3` is not a measurement"], 0);
    let r = replay(&c, "when,y1,y2\n0,1,2\n", &[]);
    assert_bad(&r, &["no column `time`", "--time-column"], 0);
    let r = replay(
        &c,
        "when,y1,y2\n0,1,2\n0.01,1,2\n",
        &["--time-column", "when", "-q"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn a_controller_of_other_dimensions_than_the_file_is_named() {
    // The file has one measurement column; the controller needs two.
    let c = case(&small_controller(true));
    let r = replay(&c, "t,y1\n0,1\n0.01,2\n", &[]);
    assert_bad(&r, &["no column `y2`", "measurement 2 of 2", "[t, y1]"], 0);
}

#[test]
fn non_numeric_empty_and_non_finite_cells_name_line_and_column() {
    let c = case(&small_controller(true));
    let good = sensor_csv(40);
    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    for (cell, message) in [
        ("abc", "non-numeric value \"abc\""),
        ("", "empty cell"),
        ("NaN", "non-finite value NaN"),
        ("-inf", "non-finite value -inf"),
        ("1e999", "the value \"1e999\" overflows a double"),
        ("-Infinity", "non-finite value -inf"),
    ] {
        let keep = lines[20].clone();
        let t = keep.split(',').next().unwrap().to_owned();
        lines[20] = format!("{t},0.5,{cell}");
        let r = replay(&c, &(lines.join("\n") + "\n"), &[]);
        assert_bad(&r, &["<stdin> line 21, column `y2` (3)", message], 19);
        lines[20] = keep;
    }
    lines[5] = "0.04,,1".to_owned();
    let r = replay(&c, &(lines.join("\n") + "\n"), &[]);
    assert_bad(&r, &["line 6, column `y1` (2): empty cell"], 4);
    lines[5] = "x,1,1".to_owned();
    let r = replay(&c, &(lines.join("\n") + "\n"), &[]);
    assert_bad(&r, &["line 6, column `t` (1): non-numeric"], 4);
    lines[5] = "0.04,1".to_owned();
    let r = replay(&c, &(lines.join("\n") + "\n"), &[]);
    assert_bad(&r, &["line 6: the row has 2 fields, the header 3"], 4);
    lines[5] = "0.04,\"1\"x,1".to_owned();
    let r = replay(&c, &(lines.join("\n") + "\n"), &[]);
    assert_bad(&r, &["line 6: malformed CSV"], 4);
}

#[test]
fn every_row_before_an_error_is_complete_and_flushed_to_a_file() {
    let c = case(&small_controller(true));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let out = out.to_str().unwrap();
    let mut csv = sensor_csv(5000);
    csv.push_str("50,bad,1\n");
    let r = replay(&c, &csv, &["--output", out]);
    assert_bad(
        &r,
        &["line 5002, column `y1`", "rows written before it: 5000"],
        0,
    );
    let written = std::fs::read_to_string(out).unwrap();
    assert!(written.ends_with('\n'));
    let table = Table::parse(&written);
    assert_eq!(table.rows.len(), 5000);
    let full = replay(&c, &sensor_csv(5000), &["--quiet"]);
    assert_eq!(
        written, full.stdout,
        "the rows before the error are those of a clean run"
    );
}

#[test]
fn time_must_increase_and_be_uniform_unless_told_otherwise() {
    let c = case(&small_controller(true));
    let r = replay(&c, "t,y1,y2\n0,1,1\n0.01,1,1\n0.01,1,1\n", &[]);
    assert_bad(&r, &["line 4: the time does not increase", "at line 3"], 2);
    let r = replay(&c, "t,y1,y2\n0.01,1,1\n0,1,1\n", &[]);
    assert_bad(&r, &["line 3: the time does not increase"], 0);
    let r = replay(&c, "t,y1,y2\n0,1,1\n0.01,1,1\n0.025,1,1\n0.035,1,1\n", &[]);
    assert_bad(
        &r,
        &["line 4: irregular sampling", "0.015", "--irregular nominal"],
        2,
    );
    let r = replay(
        &c,
        "t,y1,y2\n0,1,1\n0.01,1,1\n0.025,1,1\n0.035,1,1\n",
        &["--irregular", "nominal"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).rows.len(), 4);
    assert!(
        r.stderr.contains("irregular steps: 1 (first at line 4"),
        "{}",
        r.stderr
    );
    // A looser tolerance accepts the jitter.
    let jitter = "t,y1,y2\n0,1,1\n0.01,1,1\n0.0201,1,1\n";
    assert_bad(&replay(&c, jitter, &[]), &["line 4: irregular"], 2);
    let r = replay(&c, jitter, &["--time-tolerance", "0.02", "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn the_sample_time_needs_two_rows_or_dt() {
    let c = case(&small_controller(true));
    let r = replay(&c, "t,y1,y2\n0,1,1\n", &[]);
    assert_bad(&r, &["only one data row", "--dt"], 0);
    let r = replay(&c, "t,y1,y2\n0,1,1\n", &["--dt", "0.01", "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).rows.len(), 1);
    let r = replay(&c, "t,y1,y2\n", &["-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.stdout, "t,u1,r1,gpos_r1,gneg_r1,alarm\n");
    let r = replay(&c, "", &[]);
    assert_bad(&r, &["<stdin>: the input is empty"], 0);
}

#[test]
fn a_discrete_only_controller_at_another_sample_time_is_an_error_naming_both() {
    let text = small_controller(true);
    let start = text.find(r#""continuous""#).unwrap();
    let end = text.find(r#""discrete""#).unwrap();
    let c = case(&format!("{}{}", &text[..start], &text[end..]));
    let csv = "t,y1,y2\n0,1,1\n0.02,1,1\n";
    let r = replay(&c, csv, &[]);
    assert_bad(
        &r,
        &["dt = 0.01 s", "sample time 0.02 s", "no continuous form"],
        0,
    );
    // The continuous form is discretised at the data's sample time instead.
    let c = case(&small_controller(true));
    let r = replay(&c, csv, &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("discretised here (zoh) at dt = 0.02 s"),
        "{}",
        r.stderr
    );
}

#[test]
fn malformed_and_wrong_version_controller_files_are_one_line_errors() {
    let good = small_controller(true);
    for (text, parts) in [
        (
            good.replacen("\"version\": 1,", "\"version\": 1,,", 1),
            vec!["invalid JSON at line 1, column"],
        ),
        (
            good.replacen("\"version\": 1", "\"version\": 3", 1),
            vec!["unsupported format version 3", "supports versions 1 and 2"],
        ),
        (
            good.replacen(
                "\"format\": \"fdcontrol-controller\"",
                "\"format\": \"x\"",
                1,
            ),
            vec!["`format` is \"x\""],
        ),
        (
            good.replacen("\"version\": 1,", "\"version\": 1, \"colour\": 3,", 1),
            vec!["`colour`", "unknown field"],
        ),
        (
            good.replacen("\"sigma\": 1.0", "\"sigma\": -1.0", 1),
            vec!["`cusum[0].sigma`"],
        ),
        (
            good.replacen("[1, 2], \"data\": [1.0, 0.0]", "[1, 2], \"data\": [1.0]", 1),
            vec!["`continuous.b_y.data`: has 1 entries"],
        ),
        (
            good[..good.len() / 2].to_owned(),
            vec!["invalid JSON", "EOF"],
        ),
    ] {
        let c = case(&text);
        let r = replay(&c, &sensor_csv(3), &[]);
        let mut want = vec!["c.json: "];
        want.extend(parts);
        assert_bad(&r, &want, 0);
    }
    let c = case("");
    std::fs::write(&c.controller, [0xff, 0xfe, b'{']).unwrap();
    assert_bad(&replay(&c, "", &[]), &["not UTF-8"], 0);
}

#[test]
fn missing_files_are_io_failures() {
    let c = case(&small_controller(true));
    let r = run(
        &["--controller", "/nonexistent/c.json", "--input", "-"],
        b"",
    );
    assert_eq!(r.code, 1);
    assert!(
        r.error_line()
            .contains("cannot read controller file /nonexistent/c.json")
    );
    let r = run(
        &[
            "--controller",
            &c.controller,
            "--input",
            "/nonexistent/in.csv",
        ],
        b"",
    );
    assert_eq!(r.code, 1);
    assert!(r.error_line().contains("cannot open /nonexistent/in.csv"));
    let r = run(
        &[
            "--controller",
            &c.controller,
            "--input",
            "-",
            "--output",
            "/nonexistent/o.csv",
        ],
        sensor_csv(3).as_bytes(),
    );
    assert_eq!(r.code, 1);
    assert!(r.error_line().contains("cannot create /nonexistent/o.csv"));
}

#[test]
fn bad_arguments_exit_with_status_2() {
    let c = case(&small_controller(true));
    for args in [
        vec!["--controller", c.controller.as_str()],
        vec!["--input", "-"],
        vec![
            "--controller",
            c.controller.as_str(),
            "-i",
            "-",
            "--contoller",
        ],
        vec![
            "--controller",
            c.controller.as_str(),
            "-i",
            "-",
            "--dt",
            "-1",
        ],
        vec![
            "--controller",
            c.controller.as_str(),
            "-i",
            "-",
            "--map",
            "y1",
        ],
        vec![
            "--controller",
            c.controller.as_str(),
            "-i",
            "-",
            "--on-bad-row",
            "ignore",
        ],
    ] {
        let r = run(&args, b"");
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(r.stderr.starts_with("error: "), "{}", r.stderr);
        assert_eq!(r.stderr.lines().count(), 1, "one line: {}", r.stderr);
        assert!(r.stderr.ends_with("(see --help)\n"), "{}", r.stderr);
        assert!(!r.stderr.contains("Usage:"), "{}", r.stderr);
    }
}

#[test]
fn bad_argument_messages_say_what_is_wrong() {
    let c = case(&small_controller(true));
    let r = run(&["--controller", &c.controller], b"");
    assert!(
        r.stderr
            .contains("required arguments were not provided: --input <CSV|->"),
        "{}",
        r.stderr
    );
    let r = run(&["-c", &c.controller, "-i", "-", "--dt", "-1"], b"");
    assert!(
        r.stderr.contains("`-1` is not a finite number > 0"),
        "{}",
        r.stderr
    );
    let r = run(&["-c", &c.controller, "-i", "-", "--contoller"], b"");
    assert!(
        r.stderr
            .contains("found; tip: a similar argument exists: '--controller'"),
        "{}",
        r.stderr
    );
}

#[test]
fn help_and_version_print_normally_and_succeed() {
    for flag in ["--help", "-h", "--version", "-V"] {
        let r = run(&[flag], b"");
        assert_eq!(r.code, 0, "{flag}: {}", r.stderr);
        assert!(r.stderr.is_empty(), "{flag}: {}", r.stderr);
        assert!(
            r.stdout.contains("fdcontrol-replay"),
            "{flag}: {}",
            r.stdout
        );
    }
    let r = run(&["--help"], b"");
    assert!(r.stdout.contains("Usage:") && r.stdout.contains("Output file: created once"));
}

#[test]
fn skip_and_hold_report_their_counts_and_hold_repeats_the_last_good_value() {
    let c = case(&small_controller(true));
    let clean = sensor_csv(30);
    let mut lines: Vec<String> = clean.lines().map(str::to_owned).collect();
    let previous_y2 = lines[10].split(',').nth(2).unwrap().to_owned();
    let t = lines[11].split(',').next().unwrap().to_owned();
    let y1 = lines[11].split(',').nth(1).unwrap().to_owned();
    lines[11] = format!("{t},{y1},NaN");
    let bad = lines.join("\n") + "\n";

    let r = replay(&c, &bad, &["--on-bad-row", "skip"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).rows.len(), 29);
    assert!(
        r.stderr.contains("bad rows: 1 skipped, 0 held"),
        "{}",
        r.stderr
    );

    let r = replay(&c, &bad, &["--on-bad-row", "hold"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("bad rows: 0 skipped, 1 held"),
        "{}",
        r.stderr
    );
    lines[11] = format!("{t},{y1},{previous_y2}");
    let held_by_hand = replay(&c, &(lines.join("\n") + "\n"), &["-q"]);
    assert_eq!(r.stdout, held_by_hand.stdout);

    // A bad time is held at the nominal next sample time; nothing to hold yet: skipped.
    let r = replay(
        &c,
        "t,y1,y2\n0,1,1\n0.01,1,1\n,1,1\n0.03,1,1\n",
        &["--on-bad-row", "hold"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        Table::parse(&r.stdout).column("t"),
        vec![0.0, 0.01, 0.02, 0.03]
    );
    let r = replay(&c, "t,y1,y2\n0,1,\n0.01,1,1\n", &["--on-bad-row", "hold"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("bad rows: 1 skipped, 0 held"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_diverging_replay_stops_at_the_row_where_it_overflows() {
    let text = small_controller(false).replacen("\"data\": [-2.0]", "\"data\": [800.0]", 1);
    let c = case(&text);
    let r = replay(&c, &sensor_csv(400), &[]);
    assert!(
        r.stderr
            .contains("warning: the discrete controller is unstable"),
        "{}",
        r.stderr
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    let line = r.error_line();
    assert!(
        line.contains("the controller's output is not finite"),
        "{line}"
    );
    let rows = Table::parse(&r.stdout).rows.len();
    assert!(rows > 10 && rows < 400, "{rows}");
    assert!(line.contains(&format!("line {}", rows + 2)), "{line}");
}

#[test]
fn a_sample_time_too_slow_for_the_fastest_mode_is_warned_with_the_rule() {
    let text = small_controller(false).replacen("\"data\": [-2.0]", "\"data\": [-20.0]", 1);
    let c = case(&text);
    let r = replay(&c, &sensor_csv(10), &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let warning = r
        .stderr
        .lines()
        .find(|l| l.starts_with("warning: "))
        .unwrap();
    // a + b_u c = -20: w_fast = 20 rad/s, w_fast dt = 0.2 > 0.05.
    assert!(warning.contains("fastest mode 20.0000 rad/s"), "{warning}");
    assert!(warning.contains("w_fast*dt = 0.200 > 0.05"), "{warning}");
    let r = replay(&c, &sensor_csv(10), &["--dt", "0.01"]);
    assert!(r.stderr.contains("warning: "), "{}", r.stderr);
    let quick = small_controller(false);
    let r = replay(&case(&quick), &sensor_csv(10), &[]);
    assert!(!r.stderr.contains("warning: "), "{}", r.stderr);
}
