//! Command-line arguments of `fdcontrol-replay`.

use clap::builder::PossibleValue;
use clap::{Parser, ValueEnum};
use fdcontrol_core::SAMPLES_RULE;
use fdcontrol_file::DT_MATCH_RTOL;

use crate::settings::{BadRow, Irregular, Method, PRIMING_MAX, Settings};

/// Replays a sensor CSV through a saved fdcontrol controller and its CUSUM residual
/// evaluator, writing the controls, residuals, CUSUM statistics and alarms per row.
#[derive(Debug, Clone, Parser)]
#[command(name = "fdcontrol-replay", version, about, long_about = LONG_ABOUT, after_help = after_help())]
pub(crate) struct Args {
    /// Controller file (JSON, format version 1, docs/controller-format.md); `-` reads
    /// stdin.
    #[arg(long, short, value_name = "FILE|-")]
    pub(crate) controller: String,

    /// Sensor CSV: a header line, then one row per sample with a time column (seconds) and
    /// one column per controller measurement, matched by header name. `-` reads stdin.
    #[arg(
        long,
        short,
        value_name = "CSV|-",
        required_unless_present = "dump_controller"
    )]
    pub(crate) input: Option<String>,

    /// Where to write the replay CSV; `-` is stdout.
    #[arg(long, short, value_name = "CSV|-", default_value = "-")]
    pub(crate) output: String,

    /// Read the controller measurement Y from the CSV column COLUMN instead of the column
    /// named Y (repeatable, once per Y).
    #[arg(long = "map", value_name = "Y=COLUMN", value_parser = parse_map)]
    pub(crate) map: Vec<(String, String)>,

    /// Name of the time column (seconds) [default: `t`, else `time`].
    #[arg(long, value_name = "NAME")]
    pub(crate) time_column: Option<String>,

    /// Nominal sample time in seconds, instead of the step between the first two rows.
    #[arg(long, value_name = "SECONDS", value_parser = parse_positive, allow_negative_numbers = true)]
    pub(crate) dt: Option<f64>,

    /// How to discretise the continuous controller when the file has no discrete form at
    /// the data's sample time.
    #[arg(long, value_enum, default_value_t = Method::Zoh)]
    pub(crate) method: Method,

    /// Largest accepted deviation of a time step from the nominal sample time, relative
    /// to it.
    #[arg(
        long,
        value_name = "REL",
        default_value_t = 1e-6,
        value_parser = parse_tolerance,
        allow_negative_numbers = true
    )]
    pub(crate) time_tolerance: f64,

    /// What to do with a time step that deviates from the nominal sample time by more than
    /// the tolerance: `error` stops, `nominal` replays at the nominal sample time and counts
    /// the deviations. A time that does not increase is always an error.
    #[arg(long, value_enum, default_value_t = Irregular::Error)]
    pub(crate) irregular: Irregular,

    /// What to do with a row that has an empty, non-numeric, NaN or infinite cell in the
    /// time or a measurement column, or the wrong number of fields: `error` stops; `skip`
    /// drops the row (no output, the controller does not advance); `hold` replaces each bad
    /// measurement by the last good value of its column and a bad time by the nominal next
    /// sample time (a row with nothing to hold yet is skipped). Counts go to the summary.
    #[arg(long, value_enum, default_value_t = BadRow::Error)]
    pub(crate) on_bad_row: BadRow,

    /// Refuse a last line without a line terminator, even one that reads as a complete row
    /// (by default such a line is replayed, with a warning; an incomplete one is an error).
    #[arg(long)]
    pub(crate) strict_eof: bool,

    /// No progress bar and no summary (warnings and errors are still printed).
    #[arg(long, short)]
    pub(crate) quiet: bool,

    /// Benchmark aid: parse and format only. Writes the same columns with the controller
    /// and the CUSUM replaced by copies of the measurements (alarm 0).
    #[arg(long)]
    pub(crate) passthrough: bool,

    /// Benchmark aid (not in --help): read and parse every row, replay none (the
    /// --on-bad-row policy is not applied; a read failure or a cut last line still stops
    /// it); writes the header only. The cost of reading alone, the floor of a replay.
    #[arg(long, hide = true)]
    pub(crate) parse_only: bool,

    /// Write the parsed controller file as normalised JSON to FILE (`-`: stdout) and exit.
    #[arg(long, value_name = "FILE|-")]
    pub(crate) dump_controller: Option<String>,
}

const LONG_ABOUT: &str = "\
Replays a sensor CSV through a saved fdcontrol controller and its CUSUM residual evaluator, \
writing the controls, residuals, CUSUM statistics and alarms per row. Streams in constant \
memory.";

/// The text after the options of `--help`, its numbers taken from the constants they
/// describe.
fn after_help() -> String {
    format!(
        "\
Sample time: the step between the first two rows (or --dt). Under --on-bad-row error, a bad \
row among them is the error; under skip and hold, it is the step between the first two rows \
whose times are readable, divided by the number of rows from one to the other (they must be \
within the first {PRIMING_MAX} rows). Every later step must be within --time-tolerance (relative) of \
it. The controller's discrete form runs when its dt matches the sample time (relative \
{DT_MATCH_RTOL:e}); otherwise its continuous form is discretised at the sample time (--method).

Output columns: t, the controls u, the residuals r, then per residual gpos_<r> and \
gneg_<r> (the two-sided CUSUM statistics g+ and g-, after the update at that row) and \
`alarm` (1 when any statistic raised an alarm at that row, else 0). The CUSUM columns and \
`alarm` are absent when the controller file has no CUSUM settings. Numbers are written in \
the shortest form that reads back to the same double.

Warnings: the sample time is too slow when w_fast * dt > {SAMPLES_RULE} (fdcontrol's SAMPLES_RULE), \
w_fast the largest |pole| of the controller (rad/s), except for a controller designed in \
discrete time (it runs at its own dt only); the discrete controller is unstable when its \
spectral radius exceeds 1.

Output file: created once the header, the sample time and the controller are known, so an \
error before that (a missing column, too few rows for the sample time) leaves no output \
and an existing file untouched; an input without data rows gives the header alone. An \
--output that is the input or the controller file (by path or hard link) is an error.

Last line: a last line without a line terminator (a file cut off, or written without a \
final newline) is replayed only when it reads as a complete row (every field, read or not, present and \
numeric), with a warning, as a cut cannot be seen inside a number; any problem in it is an \
error whatever --on-bad-row says. --strict-eof makes every such line an error.

Exit status: 0 success, 1 I/O failure (a missing file, a failing write, a closed standard \
output), 2 bad input (CSV, controller file or arguments), 130 and 143 when SIGINT and \
SIGTERM stop the replay, also while it waits for input or for a full output: it stops \
between two rows, flushes every replayed row and says how many on stderr. A reader of the output that goes away (`fdcontrol-replay ... | head`, \
a closed pipe) ends the replay quietly with status 0, as grep does; a closed or failing \
standard output or file is an error. On an error every row written before it is complete \
and flushed; a failing write is reported as such (the rows replayed before it may not all \
have reached the output)."
    )
}

impl From<Args> for Settings {
    fn from(a: Args) -> Self {
        Settings {
            controller: a.controller,
            input: a.input.unwrap_or_else(|| "-".to_owned()),
            output: a.output,
            map: a.map,
            time_column: a.time_column,
            dt: a.dt,
            method: a.method,
            time_tolerance: a.time_tolerance,
            irregular: a.irregular,
            on_bad_row: a.on_bad_row,
            strict_eof: a.strict_eof,
            quiet: a.quiet,
            passthrough: a.passthrough,
            parse_only: a.parse_only,
            dump_controller: a.dump_controller,
        }
    }
}

// The policies are the replay's types (`crate::settings`, which knows nothing of clap); their
// command-line names and help are given here.

impl ValueEnum for Method {
    fn value_variants<'a>() -> &'a [Self] {
        &[Method::Zoh, Method::Rk4]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            Method::Zoh => PossibleValue::new("zoh").help("Exact zero-order hold"),
            Method::Rk4 => PossibleValue::new("rk4")
                .help("One classical Runge-Kutta step of the held-input ODE"),
        })
    }
}

impl ValueEnum for Irregular {
    fn value_variants<'a>() -> &'a [Self] {
        &[Irregular::Error, Irregular::Nominal]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            Irregular::Error => {
                PossibleValue::new("error").help("Stop with an error at the first deviating step")
            }
            Irregular::Nominal => PossibleValue::new("nominal")
                .help("Replay at the nominal sample time and count the deviating steps"),
        })
    }
}

impl ValueEnum for BadRow {
    fn value_variants<'a>() -> &'a [Self] {
        &[BadRow::Error, BadRow::Skip, BadRow::Hold]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            BadRow::Error => {
                PossibleValue::new("error").help("Stop with an error naming the line and column")
            }
            BadRow::Skip => PossibleValue::new("skip").help("Drop the row"),
            BadRow::Hold => PossibleValue::new("hold")
                .help("Hold the last good value of each bad cell's column"),
        })
    }
}

/// A command-line error of clap as one line, without the `error: ` prefix: the headline,
/// then its details (`tip: ...`, the missing arguments, the possible values), then a pointer
/// to `--help`; the usage lines clap adds are left out.
pub(crate) fn one_line_error(e: &clap::Error) -> String {
    let rendered = e.to_string();
    let mut lines = rendered
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty());
    let headline = lines.next().unwrap_or("invalid arguments");
    let headline = headline.strip_prefix("error: ").unwrap_or(headline);
    let details: Vec<&str> = lines.collect();
    let mut out = headline.to_owned();
    if !details.is_empty() {
        if headline.ends_with(':') {
            out.push(' ');
            out.push_str(&details.join(", "));
        } else {
            out.push_str("; ");
            out.push_str(&details.join("; "));
        }
    }
    out.push_str(" (see --help)");
    out
}

fn parse_map(text: &str) -> Result<(String, String), String> {
    match text.split_once('=') {
        Some((y, column)) if !y.trim().is_empty() && !column.trim().is_empty() => {
            Ok((y.trim().to_owned(), column.trim().to_owned()))
        }
        _ => Err(format!("`{}` is not Y=COLUMN", crate::text::name(text))),
    }
}

fn parse_positive(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!(
            "`{}` is not a finite number > 0",
            crate::text::name(text)
        )),
    }
}

fn parse_tolerance(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "`{}` is not a finite number >= 0",
            crate::text::name(text)
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_and_numbers_are_checked() {
        assert_eq!(parse_map("y1=acc"), Ok(("y1".into(), "acc".into())));
        assert_eq!(parse_map("y1=a=b"), Ok(("y1".into(), "a=b".into())));
        assert!(parse_map("y1").is_err());
        assert!(parse_map("=acc").is_err());
        assert_eq!(parse_positive("1e-3"), Ok(1e-3));
        assert!(parse_positive("0").is_err());
        assert!(parse_positive("nan").is_err());
        assert_eq!(parse_tolerance("0"), Ok(0.0));
        assert!(parse_tolerance("-1").is_err());
    }

    #[test]
    fn the_help_states_the_priming_limit() {
        let limit = format!("first {PRIMING_MAX} rows");
        assert!(after_help().contains(&limit), "{limit}");
    }

    #[test]
    fn the_command_is_well_formed() {
        use clap::CommandFactory;
        Args::command().debug_assert();
    }
}
