//! The column replay (`fdcontrol_cli::replay_columns`) gives what the binary gives on the same
//! data written as CSV: every output row bit for bit, the alarms where the `alarm` column has
//! them, the summary text, and the same error message; whatever the batches' sizes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::ffi::OsString;
use std::io;

use common::{Table, run, small_controller, write};
use fdcontrol_cli::{Batch, Batches, Block, Outputs, Raised, replay_columns};

/// One measurement cell of the test data.
#[derive(Clone, Copy)]
enum Cell {
    Value(f64),
    Missing,
}

impl Cell {
    fn csv(self) -> String {
        match self {
            Cell::Value(v) => format!("{v}"),
            Cell::Missing => String::new(),
        }
    }
}

/// Rows `(t, y1, y2)` at `dt = 0.01` s: a sine and a step (an alarm train after row 150).
fn rows(n: usize) -> Vec<Vec<Cell>> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.01;
            let step = if k > 150 { 6.0 } else { 0.0 };
            vec![
                Cell::Value(t),
                Cell::Value((0.3 * k as f64).sin() + step),
                Cell::Value(0.5 * (k % 7) as f64),
            ]
        })
        .collect()
}

/// The CSV of `rows` under the header `header`.
fn csv_of(header: &str, rows: &[Vec<Cell>]) -> String {
    let mut s = format!("{header}\n");
    for r in rows {
        let cells: Vec<String> = r.iter().map(|c| c.csv()).collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// The rows cut into batches of the sizes `sizes` (cycled; 0 gives an empty batch).
struct Cut {
    rows: Vec<Vec<Cell>>,
    sizes: Vec<usize>,
    at: usize,
    i: usize,
}

impl Batches for Cut {
    fn next_batch(&mut self) -> io::Result<Option<Batch>> {
        if self.at >= self.rows.len() {
            return Ok(None);
        }
        let size = self.sizes[self.i % self.sizes.len()];
        self.i += 1;
        let end = (self.at + size).min(self.rows.len());
        let part = &self.rows[self.at..end];
        self.at = end;
        let value = |c: &Cell| match c {
            Cell::Value(v) => *v,
            Cell::Missing => 0.0,
        };
        let missing = |c: &Cell| matches!(c, Cell::Missing);
        let width = part.first().map_or(3, Vec::len);
        Ok(Some(Batch {
            t: part.iter().map(|r| value(&r[0])).collect(),
            t_missing: part.iter().map(|r| missing(&r[0])).collect(),
            y: (1..width)
                .map(|j| part.iter().map(|r| value(&r[j])).collect())
                .collect(),
            y_missing: (1..width)
                .map(|j| part.iter().map(|r| missing(&r[j])).collect())
                .collect(),
        }))
    }
}

#[derive(Default)]
struct Collected {
    names: Vec<String>,
    values: Vec<Vec<f64>>,
    alarm: Vec<bool>,
    alarms: Vec<Raised>,
}

impl Outputs for Collected {
    fn wants_rows(&self) -> bool {
        true
    }

    fn rows(&mut self, block: &Block) -> io::Result<()> {
        self.names.clone_from(&block.names);
        self.values.resize(block.values.len(), Vec::new());
        for (all, part) in self.values.iter_mut().zip(&block.values) {
            all.extend_from_slice(part);
        }
        self.alarm.extend_from_slice(&block.alarm);
        Ok(())
    }

    fn alarms(&mut self, alarms: &[Raised]) -> io::Result<()> {
        self.alarms.extend_from_slice(alarms);
        Ok(())
    }
}

/// Replays `data` (columns `t, y1, y2`) through the small controller both ways with
/// `options` and checks that they agree; returns the column replay's outputs.
fn both_ways(data: &[Vec<Cell>], options: &[&str], sizes: &[usize]) -> Collected {
    both_ways_with(&small_controller(true), "t,y1,y2", data, options, sizes)
}

/// Replays `data` (columns `header`: the time, the measurements, then the extra columns the
/// replay reads) through the controller file `controller` both ways with `options` and checks
/// that they agree; returns the column replay's outputs.
fn both_ways_with(
    controller: &str,
    header: &str,
    data: &[Vec<Cell>],
    options: &[&str],
    sizes: &[usize],
) -> Collected {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "c.json", controller);
    let input = write(dir.path(), "in.csv", &csv_of(header, data));
    let mut args = vec!["--controller", &controller, "--input", &input];
    args.extend_from_slice(options);
    let binary = run(&args, b"");
    let mut cut = Cut {
        rows: data.to_vec(),
        sizes: sizes.to_vec(),
        at: 0,
        i: 0,
    };
    let mut out = Collected::default();
    let options: Vec<OsString> = options.iter().map(OsString::from).collect();
    let result = replay_columns(&controller, &input, &options, &mut cut, &mut out);
    match result {
        Ok(report) => {
            assert_eq!(binary.code, 0, "{}", binary.stderr);
            let table = Table::parse(&binary.stdout);
            assert_eq!(table.header, report.columns);
            if !table.rows.is_empty() {
                assert_eq!(out.names, table.header[..table.header.len() - 1]);
            }
            assert_eq!(out.alarm.len(), table.rows.len());
            for (i, row) in table.rows.iter().enumerate() {
                for (j, v) in row[..row.len() - 1].iter().enumerate() {
                    assert_eq!(
                        v.to_bits(),
                        out.values[j][i].to_bits(),
                        "row {i} column {j}"
                    );
                }
                assert_eq!(row[row.len() - 1] == 1.0, out.alarm[i], "alarm of row {i}");
            }
            // The summary is the binary's stderr, warnings apart.
            let text: String = binary
                .stderr
                .lines()
                .filter(|l| !l.starts_with("warning: "))
                .map(|l| format!("{l}\n"))
                .collect();
            assert_eq!(report.text, text);
            let raised: u64 = report.channels.iter().map(|c| c.up + c.down).sum();
            assert_eq!(out.alarms.len() as u64, raised);
            let alarm_rows: Vec<u64> = table
                .rows
                .iter()
                .enumerate()
                .filter(|(_, r)| r[r.len() - 1] == 1.0)
                .map(|(i, _)| i as u64)
                .collect();
            let mut samples: Vec<u64> = out.alarms.iter().map(|a| a.sample).collect();
            samples.dedup();
            assert_eq!(samples, alarm_rows);
            assert_eq!(report.channels[0].first, out.alarms.first().copied());
        }
        Err(failure) => {
            assert_eq!(i32::from(failure.status), binary.code, "{}", binary.stderr);
            assert_eq!(
                format!("error: {}", failure.message),
                binary.error_line(),
                "{}",
                binary.stderr
            );
        }
    }
    out
}

#[test]
fn clean_data_replays_as_the_csv_does_in_any_batches() {
    let data = rows(400);
    for sizes in [&[400][..], &[1], &[7, 0, 64], &[3, 1000]] {
        let out = both_ways(&data, &[], sizes);
        assert!(out.alarms.len() > 10, "the step raises alarms");
        assert_eq!(out.values[0].len(), 400);
    }
}

#[test]
fn bad_cells_follow_the_policies_as_in_the_csv() {
    let mut data = rows(300);
    data[0][2] = Cell::Missing;
    data[5][1] = Cell::Value(f64::NAN);
    data[6][0] = Cell::Missing;
    data[40][2] = Cell::Value(f64::INFINITY);
    data[41][1] = Cell::Missing;
    data[41][2] = Cell::Value(f64::NEG_INFINITY);
    for policy in ["skip", "hold", "error"] {
        both_ways(&data, &["--on-bad-row", policy], &[16, 5]);
    }
}

#[test]
fn time_rules_and_their_errors_are_those_of_the_csv() {
    let mut jitter = rows(200);
    jitter[50][0] = Cell::Value(0.503);
    both_ways(&jitter, &["--irregular", "nominal"], &[33]);
    both_ways(&jitter, &[], &[33]);
    let mut back = rows(100);
    back[60][0] = Cell::Value(0.1);
    both_ways(&back, &[], &[10]);
    // The data's rate (100 Hz) is not the discrete form's: given --dt, the continuous form is
    // discretised at it; and a single row cannot give a sample time.
    both_ways(&rows(120), &["--dt", "0.01", "--method", "rk4"], &[50]);
    both_ways(&rows(1), &[], &[1]);
    both_ways(&rows(0), &[], &[1]);
}

#[test]
fn options_that_concern_no_row_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "c.json", &small_controller(true));
    for option in [
        &["--map", "y1=a"][..],
        &["--strict-eof"],
        &["--output", "x.csv"],
        &["--passthrough"],
    ] {
        let mut cut = Cut {
            rows: rows(10),
            sizes: vec![10],
            at: 0,
            i: 0,
        };
        let options: Vec<OsString> = option.iter().map(OsString::from).collect();
        let mut out = Collected::default();
        let err = replay_columns(&controller, "p", &options, &mut cut, &mut out).unwrap_err();
        assert_eq!(err.status, 2);
        assert!(
            err.message.contains("not an option of a column replay"),
            "{}",
            err.message
        );
    }
    let mut cut = Cut {
        rows: rows(10),
        sizes: vec![10],
        at: 0,
        i: 0,
    };
    let options = [OsString::from("--on-bad-row"), OsString::from("sometimes")];
    let err = replay_columns(
        &controller,
        "p",
        &options,
        &mut cut,
        &mut Collected::default(),
    )
    .unwrap_err();
    assert!(err.message.contains("sometimes"), "{}", err.message);
}

/// A controller of `small_controller`'s signals scheduled on `load` (column `load_m`) with
/// two different breakpoint controllers (`b_u` nonzero, so the recorded control matters).
fn scheduled_controller() -> String {
    let plain = small_controller(true);
    let signals = &plain[plain.find("\"signals\"").unwrap()..];
    let m =
        |r: usize, c: usize, data: &str| format!(r#"{{"shape": [{r}, {c}], "data": [{data}]}}"#);
    let form = |a: &str, b_u: &str, c: &str| {
        format!(
            r#"{{"a": {}, "b_u": {}, "b_y": {}, "c": {}, "d": {}, "c_r": {}, "d_ru": {}, "d_ry": {}}}"#,
            m(1, 1, a),
            m(1, 1, b_u),
            m(1, 2, "0.01, 0.0"),
            m(1, 1, c),
            m(1, 2, "0.1, 0.0"),
            m(1, 1, "1.0"),
            m(1, 1, "0.05"),
            m(1, 2, "0.25, -1.0")
        )
    };
    format!(
        r#"{{"format": "fdcontrol-controller", "version": 2,
  "schedule": {{"parameter": "load", "signal": "load_m", "unit": "1", "breakpoints": [0.0, 1.0],
    "dt": 0.01, "method": "zoh", "discrete": [{}, {}]}},
  {signals}"#,
        form("0.9", "0.02", "-0.5"),
        form("0.7", "-0.03", "-0.2")
    )
}

/// `rows(n)` with the parameter column `load_m` (sweeping past both breakpoints), then,
/// when `recorded`, the recorded control `u1`.
fn scheduled_rows(n: usize, recorded: bool) -> Vec<Vec<Cell>> {
    let mut data = rows(n);
    for (k, row) in data.iter_mut().enumerate() {
        row.push(Cell::Value(-0.2 + 1.4 * (0.02 * k as f64).sin().abs()));
        if recorded {
            row.push(Cell::Value((0.11 * k as f64).cos()));
        }
    }
    data
}

#[test]
fn a_scheduled_controller_replays_as_the_csv_does_closed_and_open_loop() {
    let controller = scheduled_controller();
    let mut data = scheduled_rows(300, false);
    let out = both_ways_with(&controller, "t,y1,y2,load_m", &data, &[], &[64, 7]);
    assert_eq!(out.values[0].len(), 300);
    let mut open = scheduled_rows(300, true);
    let out = both_ways_with(
        &controller,
        "t,y1,y2,load_m,u1",
        &open,
        &["--open-loop"],
        &[50, 1],
    );
    assert_eq!(out.values[0].len(), 300);
    // Bad parameter and control cells follow the policies as in the CSV.
    data[10][3] = Cell::Missing;
    data[20][3] = Cell::Value(f64::NAN);
    open[30][4] = Cell::Missing;
    open[31][3] = Cell::Value(f64::INFINITY);
    for policy in ["skip", "hold", "error"] {
        both_ways_with(
            &controller,
            "t,y1,y2,load_m",
            &data,
            &["--on-bad-row", policy],
            &[16],
        );
        both_ways_with(
            &controller,
            "t,y1,y2,load_m,u1",
            &open,
            &["--open-loop", "--on-bad-row", policy],
            &[16],
        );
    }
    // An unscheduled controller open loop reads the recorded control alone.
    let mut plain = rows(200);
    for (k, row) in plain.iter_mut().enumerate() {
        row.push(Cell::Value(0.01 * k as f64));
    }
    both_ways_with(
        &small_controller(true),
        "t,y1,y2,u1",
        &plain,
        &["--open-loop"],
        &[33],
    );
}

#[test]
fn a_batch_without_the_extra_columns_is_refused_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "sched.json", &scheduled_controller());
    let mut cut = Cut {
        rows: rows(10),
        sizes: vec![10],
        at: 0,
        i: 0,
    };
    let err =
        replay_columns(&controller, "p", &[], &mut cut, &mut Collected::default()).unwrap_err();
    assert_eq!(err.status, 2);
    assert!(
        err.message
            .contains("2 measurement and extra columns, the replay reads 3 (y1, y2, load_m)"),
        "{}",
        err.message
    );
}

/// Batches whose columns disagree in length.
struct Ragged;

impl Batches for Ragged {
    fn next_batch(&mut self) -> io::Result<Option<Batch>> {
        Ok(Some(Batch {
            t: vec![0.0, 0.01],
            y: vec![vec![1.0, 2.0], vec![1.0]],
            ..Batch::default()
        }))
    }
}

#[test]
fn ragged_batches_and_failing_readers_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let controller = write(dir.path(), "c.json", &small_controller(true));
    let err = replay_columns(
        &controller,
        "p",
        &[],
        &mut Ragged,
        &mut Collected::default(),
    )
    .unwrap_err();
    assert_eq!(err.status, 2);
    assert!(
        err.message
            .contains("a measurement column has 1 rows, the time 2"),
        "{}",
        err.message
    );
    struct Failing;
    impl Batches for Failing {
        fn next_batch(&mut self) -> io::Result<Option<Batch>> {
            Err(io::Error::other("disk gone"))
        }
    }
    let err = replay_columns(
        &controller,
        "p",
        &[],
        &mut Failing,
        &mut Collected::default(),
    )
    .unwrap_err();
    assert_eq!(
        (err.status, err.message.as_str()),
        (1, "reading p: disk gone [no output written]")
    );
}
