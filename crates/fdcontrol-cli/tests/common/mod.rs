//! Helpers of the `fdcontrol-replay` integration tests: running the binary, small controller
//! files, and reading the CSV it writes.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_fdcontrol-replay");

/// What one run of the binary produced.
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    fn from(out: Output) -> Self {
        Run {
            code: out.status.code().unwrap_or(-1),
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        }
    }

    /// The single `error: ` line of stderr.
    pub fn error_line(&self) -> &str {
        let errors: Vec<&str> = self
            .stderr
            .lines()
            .filter(|l| l.starts_with("error: "))
            .collect();
        assert_eq!(
            errors.len(),
            1,
            "expected one error line in:\n{}",
            self.stderr
        );
        errors[0]
    }
}

/// Runs the binary with `args` and `stdin` as standard input.
pub fn run(args: &[&str], stdin: &[u8]) -> Run {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let mut input = child.stdin.take().unwrap();
    let data = stdin.to_vec();
    let writer = std::thread::spawn(move || {
        // The binary may stop reading early (on an error); a broken pipe is fine here.
        let _ = input.write_all(&data);
    });
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap();
    Run::from(out)
}

/// A 1-state controller with 2 measurements `y1`, `y2`, one control `u1` and one residual
/// `r1` (continuous form, and a discrete form at `dt = 0.01` when `with_discrete`), CUSUM
/// settings `sigma = 1, k = 0.5, h = 4` with reset.
pub fn small_controller(with_discrete: bool) -> String {
    let m =
        |r: usize, c: usize, data: &str| format!(r#"{{"shape": [{r}, {c}], "data": [{data}]}}"#);
    let form = |a: &str, b_y: &str| {
        format!(
            r#""a": {}, "b_u": {}, "b_y": {}, "c": {}, "d": {}, "c_r": {}, "d_ru": {}, "d_ry": {}"#,
            m(1, 1, a),
            m(1, 1, "0.0"),
            m(1, 2, b_y),
            m(1, 1, "-0.5"),
            m(1, 2, "0.1, 0.0"),
            m(1, 1, "1.0"),
            m(1, 1, "0.0"),
            m(1, 2, "0.25, -1.0")
        )
    };
    let discrete = if with_discrete {
        format!(
            r#""discrete": {{"dt": 0.01, "method": "zoh", {}}},"#,
            form("0.9801986733067553", "0.009900663346622374, 0.0")
        )
    } else {
        String::new()
    };
    format!(
        r#"{{"format": "fdcontrol-controller", "version": 1,
  "continuous": {{{}}},
  {discrete}
  "signals": {{"y": [{{"name": "y1", "unit": "m"}}, {{"name": "y2", "unit": "m"}}],
              "u": [{{"name": "u1", "unit": "N"}}], "r": [{{"name": "r1", "unit": "m"}}]}},
  "cusum": [{{"mu0": 0.0, "sigma": 1.0, "k": 0.5, "h": 4.0, "reset": true, "head_start": 0.0}}]
}}"#,
        form("-2.0", "1.0, 0.0")
    )
}

/// Writes `text` to `dir/name` and returns the path as a string.
pub fn write(dir: &Path, name: &str, text: &str) -> String {
    let path: PathBuf = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_owned()
}

/// A parsed CSV: header and rows of numbers.
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    pub fn parse(text: &str) -> Table {
        let mut lines = text.lines();
        let header = lines
            .next()
            .expect("a header")
            .split(',')
            .map(str::to_owned)
            .collect::<Vec<_>>();
        let rows = lines
            .map(|l| {
                let row: Vec<f64> = l
                    .split(',')
                    .map(|v| v.parse().unwrap_or_else(|_| panic!("{v:?} in {l:?}")))
                    .collect();
                assert_eq!(row.len(), header.len(), "incomplete row {l:?}");
                row
            })
            .collect();
        Table { header, rows }
    }

    pub fn column(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

/// Sensor CSV `t,y1,y2` of `rows` rows at `dt = 0.01` s.
pub fn sensor_csv(rows: usize) -> String {
    let mut s = String::from("t,y1,y2\n");
    for k in 0..rows {
        let t = k as f64 * 0.01;
        s.push_str(&format!(
            "{t},{},{}\n",
            (0.3 * k as f64).sin(),
            0.5 * (k % 7) as f64
        ));
    }
    s
}
