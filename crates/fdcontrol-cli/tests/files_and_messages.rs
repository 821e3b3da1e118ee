//! The output file (never the input, created only once the replay can start, write failures
//! reported as such), the sample time from the first readable rows, and messages that stay
//! one short line whatever the input holds.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::Path;

use common::{Run, Table, run, sensor_csv, small_controller, write};

struct Case {
    dir: tempfile::TempDir,
    controller: String,
}

fn case(controller_text: &str) -> Case {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "c.json", controller_text);
    Case { dir, controller }
}

impl Case {
    fn path(&self, name: &str) -> String {
        self.dir.path().join(name).to_str().unwrap().to_owned()
    }

    /// Replays `csv` from stdin with `extra` arguments.
    fn replay(&self, csv: &str, extra: &[&str]) -> Run {
        let mut args = vec!["--controller", self.controller.as_str(), "--input", "-"];
        args.extend_from_slice(extra);
        run(&args, csv.as_bytes())
    }
}

/// The one line of stderr, which is an error; checks the exit status.
fn only_error(r: &Run, code: i32) -> &str {
    assert_eq!(r.code, code, "exit status; stderr:\n{}", r.stderr);
    assert_eq!(r.stderr.lines().count(), 1, "one line:\n{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    r.error_line()
}

/// Writes `in.csv` (20 rows) and its hard link `hard.csv`; returns path, text and link.
fn linked_input(c: &Case) -> (String, String, String) {
    let csv = sensor_csv(20);
    let input = write(c.dir.path(), "in.csv", &csv);
    let linked = c.path("hard.csv");
    std::fs::hard_link(&input, &linked).unwrap();
    (input, csv, linked)
}

#[test]
fn the_output_may_not_be_the_input_by_any_path() {
    let c = case(&small_controller(true));
    let (input, csv, linked) = linked_input(&c);
    std::fs::create_dir(c.path("sub")).unwrap();
    let dotted = format!("{}/sub/../in.csv", c.dir.path().display());
    let mut others = vec![input.clone(), dotted, linked];
    #[cfg(unix)]
    {
        let symlink = c.path("sym.csv");
        std::os::unix::fs::symlink(&input, &symlink).unwrap();
        others.push(symlink);
    }
    for output in &others {
        let r = run(&["-c", &c.controller, "-i", &input, "-o", output], b"");
        let line = only_error(&r, 2);
        assert!(
            line.contains(&format!("--output {output} is the input file {input}")),
            "{line}"
        );
        assert_eq!(std::fs::read_to_string(&input).unwrap(), csv, "{output}");
    }
    // Through a hard link the other way round, too.
    let linked = c.path("hard.csv");
    let r = run(&["-c", &c.controller, "-i", &linked, "-o", &input], b"");
    only_error(&r, 2);
    assert_eq!(std::fs::read_to_string(&input).unwrap(), csv);
}

#[test]
fn the_output_may_not_be_the_controller_file() {
    let c = case(&small_controller(true));
    let (input, _, _) = linked_input(&c);
    let text = std::fs::read_to_string(&c.controller).unwrap();
    let r = run(
        &["-c", &c.controller, "-i", &input, "-o", &c.controller],
        b"",
    );
    assert!(
        only_error(&r, 2).contains("is the controller file"),
        "{}",
        r.stderr
    );
    assert_eq!(std::fs::read_to_string(&c.controller).unwrap(), text);
}

#[test]
fn standard_output_may_not_be_the_input_nor_standard_input_the_output() {
    let c = case(&small_controller(true));
    let (input, csv, linked) = linked_input(&c);
    // Standard output redirected to the input (`>>`), or the input as standard input.
    let append = std::fs::OpenOptions::new()
        .append(true)
        .open(&input)
        .unwrap();
    let out = std::process::Command::new(common::BIN)
        .args(["-c", &c.controller, "-i", &input])
        .stdout(append)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!(
            "error: the standard output is the input file {input}"
        )),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&input).unwrap(), csv);
    let out = std::process::Command::new(common::BIN)
        .args(["-c", &c.controller, "-i", "-", "-o", &linked])
        .stdin(std::fs::File::open(&input).unwrap())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("is the input file (the standard input)"),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&input).unwrap(), csv);
}

#[test]
fn another_output_file_is_fine() {
    let c = case(&small_controller(true));
    let (input, _, _) = linked_input(&c);
    let out = c.path("out.csv");
    let r = run(&["-c", &c.controller, "-i", &input, "-o", &out, "-q"], b"");
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        Table::parse(&std::fs::read_to_string(&out).unwrap())
            .rows
            .len(),
        20
    );
}

#[test]
fn an_error_before_the_replay_starts_leaves_no_output_file() {
    let c = case(&small_controller(true));
    let out = c.path("out.csv");
    // One data row without --dt: the sample time is unknown.
    let r = c.replay("t,y1,y2\n0,1,1\n", &["-o", &out]);
    let line = only_error(&r, 2);
    assert!(
        line.contains("only one data row") && line.contains("[no output written]"),
        "{line}"
    );
    assert!(!Path::new(&out).exists(), "an output file was created");
    // An existing file is left as it was.
    std::fs::write(&out, "keep me\n").unwrap();
    for csv in [
        "t,y1,y2\n0,1,1\n",
        "t,y1\n0,1\n0.01,1\n",
        "t,y1,y2\n0,1,1\n-1,1,1\n",
    ] {
        let r = c.replay(csv, &["-o", &out]);
        only_error(&r, 2);
        assert_eq!(
            std::fs::read_to_string(&out).unwrap(),
            "keep me\n",
            "{csv:?}"
        );
    }
    // A header without data rows gives a header-only output.
    let r = c.replay("t,y1,y2\n", &["-o", &out, "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "t,u1,r1,gpos_r1,gneg_r1,alarm\n"
    );
    // Once the replay has started, the header and every row before the error are there.
    let r = c.replay("t,y1,y2\n0,1,1\n0.01,1,1\n0.02,x,1\n", &["-o", &out]);
    assert!(
        only_error(&r, 2).contains("[rows written before it: 2]"),
        "{}",
        r.stderr
    );
    let table = Table::parse(&std::fs::read_to_string(&out).unwrap());
    assert_eq!(table.rows.len(), 2);
}

#[cfg(target_os = "linux")]
#[test]
fn a_failing_write_is_an_io_error_that_does_not_claim_rows_were_written() {
    if !Path::new("/dev/full").exists() {
        eprintln!("no /dev/full: skipped");
        return;
    }
    let c = case(&small_controller(true));
    // Everything fits the buffer: the final flush fails.
    let r = c.replay(&sensor_csv(10), &["-o", "/dev/full"]);
    let line = only_error(&r, 1);
    assert!(line.contains("writing /dev/full: "), "{line}");
    assert!(
        line.contains("[rows replayed: 10; the output may hold fewer]"),
        "{line}"
    );
    assert!(!line.contains("written"), "{line}");
    // Bad input, then the flush of the rows before it fails: the I/O error is the error.
    let mut csv = sensor_csv(10);
    csv.push_str("0.1,x,1\n");
    let r = c.replay(&csv, &["-o", "/dev/full"]);
    let line = only_error(&r, 1);
    assert!(line.contains("writing /dev/full: "), "{line}");
    assert!(
        line.contains("stopped after 10 rows on: <stdin> line 12, column `y1`"),
        "{line}"
    );
    assert!(!line.contains("rows written"), "{line}");
    // More than the buffer holds: a write fails during the replay.
    let r = c.replay(&sensor_csv(20_000), &["-o", "/dev/full"]);
    let line = only_error(&r, 1);
    assert!(line.contains("writing /dev/full: "), "{line}");
    assert!(line.contains("rows replayed before it: "), "{line}");
    assert!(!line.contains("written"), "{line}");
}

#[test]
fn a_quoted_field_over_200k_lines_is_read_in_one_pass() {
    let c = case(&small_controller(true));
    let lines = 200_000;
    let mut csv = String::from("t,y1,y2,note\n0,1,1,\"");
    for _ in 0..lines {
        csv.push_str("n\n");
    }
    csv.push_str("\"\n0.01,2,1,x\n0.02,x,1,y\n");
    assert!(csv.len() < 1 << 20);
    let r = c.replay(&csv, &[]);
    // The line of the bad row counts every line of the quoted field.
    let line = only_error(&r, 2);
    assert!(
        line.contains(&format!("<stdin> line {}, column `y1` (2)", lines + 4)),
        "{line}"
    );
    assert!(line.contains("[rows written before it: 2]"), "{line}");
    let table = Table::parse(&r.stdout);
    assert_eq!(table.column("t"), vec![0.0, 0.01]);
}

#[test]
fn a_header_after_blank_lines_is_named_at_its_line() {
    let c = case(&small_controller(true));
    let r = c.replay("\n\r\n  \nt,y1,acc\n0,1,2\n", &[]);
    assert!(
        only_error(&r, 2).contains("<stdin> line 4: no column `y2`"),
        "{}",
        r.stderr
    );
    let r = c.replay("\n\nt,y1,y2,y2\n", &[]);
    assert!(
        only_error(&r, 2).contains("<stdin> line 3: column `y2`"),
        "{}",
        r.stderr
    );
}

#[test]
fn names_with_line_breaks_stay_on_one_line() {
    let c = case(&small_controller(true));
    let r = c.replay("\"t\nx\",\"y1\r\nz\",acc\n", &[]);
    let line = only_error(&r, 2);
    assert!(line.contains(r"[t\nx, y1\r\nz, acc]"), "{line}");
    let r = c.replay(
        "t,y1,y2,\"a\nb\"\n0,1,1,2\n",
        &["--map", "y1=a\nb", "--dt", "1"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = c.replay(
        "t,y1,\"y\n2\"\n0,1,1\n",
        &["--map", "y2=y\n2", "--dt", "0.01"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = c.replay(
        "t,y1,\"y\n2\"\n0,1,x\n",
        &["--map", "y2=y\n2", "--dt", "0.01"],
    );
    assert!(
        only_error(&r, 2).contains(r"line 3, column `y\n2` (3)"),
        "{}",
        r.stderr
    );
    let r = c.replay("t,y1,y2\n0,1,1\n", &["--time-column", "a\nb"]);
    assert!(
        only_error(&r, 2).contains(r"no column `a\nb`"),
        "{}",
        r.stderr
    );
    // A file name too.
    let r = run(&["-c", &c.controller, "-i", "/nonexistent/a\nb.csv"], b"");
    assert!(
        only_error(&r, 1).contains(r"cannot open /nonexistent/a\nb.csv"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_byte_order_mark_before_a_quoted_header_is_dropped() {
    let c = case(&small_controller(true));
    let plain = c.replay("t,y1,y2\n0,1,1\n0.01,2,1\n", &["-q"]);
    assert_eq!(plain.code, 0, "{}", plain.stderr);
    for csv in [
        "\u{feff}\"t\",\"y1\",\"y2\"\n0,1,1\n0.01,2,1\n",
        "\u{feff}t,y1,y2\n0,1,1\n0.01,2,1\n",
        "\u{feff}\n\"t\",y1,y2\n0,1,1\n0.01,2,1\n",
    ] {
        let r = c.replay(csv, &["-q"]);
        assert_eq!(r.code, 0, "{csv:?}: {}", r.stderr);
        assert_eq!(r.stdout, plain.stdout);
    }
}

#[test]
fn a_time_step_that_overflows_has_its_own_message() {
    let c = case(&small_controller(true));
    for extra in [&[][..], &["--dt", "0.01"][..]] {
        let r = c.replay("t,y1,y2\n-1e308,1,1\n1e308,1,1\n", extra);
        let line = only_error(&r, 2);
        assert!(
            line.contains(
                "<stdin> line 3: the time step overflows a double: t = 1e308 s after t = -1e308 \
                 s at line 2"
            ),
            "{extra:?}: {line}"
        );
        assert!(!line.contains("does not increase"), "{line}");
    }
}

#[test]
fn numbers_in_messages_are_short() {
    let c = case(&small_controller(true));
    let r = c.replay("t,y1,y2\n1e308,1,1\n1e307,1,1\n", &[]);
    let line = only_error(&r, 2);
    assert!(line.contains("t = 1e307 s after t = 1e308 s"), "{line}");
    assert!(line.len() < 200, "{line}");
    let r = c.replay("t,y1,y2\n0,1,1\n1e300,1,1\n3e300,1,1\n", &["--passthrough"]);
    let line = only_error(&r, 2);
    assert!(
        line.contains("is 2e300 s, expected 1e300 s within a relative 1e-6"),
        "{line}"
    );
    let r = c.replay(
        "t,y1,y2\n0,1,1\n1e200,1,1\n2e200,1,1\n",
        &["--passthrough", "--time-tolerance", "0.5"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("t = 0 .. 2e200 s, dt = 1e200 s"),
        "{}",
        r.stderr
    );
}

#[test]
fn under_error_a_bad_row_among_the_first_rows_is_the_error() {
    let c = case(&small_controller(true));
    // Under `error` the bad row itself is the error, without a --dt hint.
    for (csv, want) in [
        (
            "t,y1,y2\n\"0\"x,1,1\n0.01,1,1\n",
            "<stdin> line 2: malformed CSV",
        ),
        (
            "t,y1,y2\n0,1,1\n0.01,1\n",
            "<stdin> line 3: the row has 2 fields, the header 3",
        ),
        (
            "t,y1,y2\n0,1,x\n0.01,1,1\n",
            "<stdin> line 2, column `y2` (3): non-numeric",
        ),
        (
            "t,y1,y2\n,1,1\n0.01,1,1\n",
            "<stdin> line 2, column `t` (1): empty cell",
        ),
    ] {
        let r = c.replay(csv, &[]);
        let line = only_error(&r, 2);
        assert!(line.contains(want), "{csv:?}: {line}");
        assert!(!line.contains("--dt"), "{csv:?}: {line}");
    }
}

#[test]
fn the_sample_time_comes_from_the_first_rows_with_readable_times() {
    let c = case(&small_controller(true));
    // Under skip: the first two readable times, here lines 3 and 4.
    let csv = "t,y1,y2\n\"0\"x,1,1\n0.01,1,1\n0.02,1,1\n0.03,1,1\n";
    let r = c.replay(csv, &["--on-bad-row", "skip"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).column("t"), vec![0.01, 0.02, 0.03]);
    assert!(r.stderr.contains("dt = 0.01 s"), "{}", r.stderr);
    assert!(r.stderr.contains("1 skipped"), "{}", r.stderr);
    // A readable time in a row skipped for another cell still gives the sample time.
    let r = c.replay(
        "t,y1,y2\n0,x,1\n0.5,1,1\n1,1,1\n",
        &["--on-bad-row", "skip", "-q"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).column("t"), vec![0.5, 1.0]);
    // Under hold: a row between them with an unreadable time is held at the nominal time,
    // and the step is divided by the rows from one readable time to the next.
    let csv = "t,y1,y2\n,1,1\n0,1,1\nbad,2,1\n0.02,1,1\n0.03,1,1\n";
    let r = c.replay(csv, &["--on-bad-row", "hold"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        Table::parse(&r.stdout).column("t"),
        vec![0.0, 0.01, 0.02, 0.03]
    );
    assert!(r.stderr.contains("dt = 0.01 s"), "{}", r.stderr);
    assert!(r.stderr.contains("1 skipped, 1 held"), "{}", r.stderr);
    let same = c.replay("t,y1,y2\n0,1,1\n0.01,2,1\n0.02,1,1\n0.03,1,1\n", &["-q"]);
    assert_eq!(r.stdout, same.stdout);
}

#[test]
fn too_few_readable_times_are_an_error_that_asks_for_dt() {
    let c = case(&small_controller(true));
    let r = c.replay("t,y1,y2\n,1,1\n0,1,1\nx,1,1\n", &["--on-bad-row", "skip"]);
    let line = only_error(&r, 2);
    assert!(
        line.contains("1 of the 3 data rows has a readable time"),
        "{line}"
    );
    assert!(
        line.contains("give --dt") && line.contains("[no output written]"),
        "{line}"
    );
    let mut csv = String::from("t,y1,y2\n0,1,1\n");
    for _ in 0..300 {
        csv.push_str(",1,1\n");
    }
    csv.push_str("3.01,1,1\n");
    let r = c.replay(&csv, &["--on-bad-row", "hold"]);
    let line = only_error(&r, 2);
    assert!(
        line.contains("lines 2-257: fewer than two of the first 256 data rows"),
        "{line}"
    );
    let r = c.replay(&csv, &["--on-bad-row", "hold", "--dt", "0.01", "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(Table::parse(&r.stdout).rows.len(), 302);
}

#[test]
fn cusum_overflows_name_the_residual_and_what_overflowed() {
    let text = small_controller(true).replacen("\"sigma\": 1.0", "\"sigma\": 1e-300", 1);
    let c = case(&text);
    let r = c.replay("t,y1,y2\n0,0,0\n0.01,0,1e10\n", &[]);
    let line = only_error(&r, 2);
    assert!(
        line.contains(
            "<stdin> line 3: the standardised residual (r - mu0)/sigma of `r1` overflows a \
             double: r = -10000000000, mu0 = 0, sigma = 1e-300"
        ),
        "{line}"
    );
    assert!(line.contains("[rows written before it: 1]"), "{line}");
    assert!(!line.contains("[0, 0]"), "{line}");
    // Without reset, g- sums 1e308 twice.
    let text = small_controller(true).replacen("\"reset\": true", "\"reset\": false", 1);
    let c = case(&text);
    let r = c.replay("t,y1,y2\n0,0,1e308\n0.01,0,1e308\n", &[]);
    let line = only_error(&r, 2);
    assert!(
        line.contains("<stdin> line 3: the CUSUM statistic g- of residual `r1` overflows a double"),
        "{line}"
    );
    assert_eq!(Table::parse(&r.stdout).rows.len(), 1);
}

#[test]
fn a_measurement_mapped_twice_or_read_from_the_time_column_is_an_error() {
    let c = case(&small_controller(true));
    let r = c.replay("t,y1,a,b\n", &["--map", "y2=a", "--map", "y2=b"]);
    assert!(
        only_error(&r, 2).contains("--map is given twice for the measurement `y2` (y2=a and y2=b)"),
        "{}",
        r.stderr
    );
    let r = c.replay("t,y1,y2\n", &["--map", "y2=t"]);
    assert!(
        only_error(&r, 2)
            .contains("the measurement `y2` and the time would both be read from column `t` (1)"),
        "{}",
        r.stderr
    );
    let named_t = small_controller(true).replacen("\"name\": \"y1\"", "\"name\": \"t\"", 1);
    let c = case(&named_t);
    let r = c.replay("t,y2\n0,1\n0.01,1\n", &[]);
    assert!(
        only_error(&r, 2)
            .contains("measurement `t` and the time would both be read from column `t`"),
        "{}",
        r.stderr
    );
    let r = c.replay(
        "time,t,y2\n0,1,1\n0.01,1,1\n",
        &["--time-column", "time", "-q"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = c.replay("t,y2,x\n0,1,1\n0.01,1,1\n", &["--map", "t=x", "-q"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}
