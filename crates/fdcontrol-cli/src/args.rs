//! Command-line arguments of `fdcontrol-replay`.

use clap::builder::PossibleValue;
use clap::{Parser, ValueEnum};
use fdcontrol_core::SAMPLES_RULE;
use fdcontrol_file::DT_MATCH_RTOL;

use crate::settings::{BadRow, Irregular, Method, PRIMING_MAX, Settings};

// The help is written wrapped at 80 columns (clap is built without its terminal-width
// wrapping): option help at most 70 characters a line (clap indents it by 10), the text
// after the options at most 80. `the_help_fits_80_columns` checks it.

/// Replays a sensor CSV through a saved fdcontrol controller and its CUSUM residual
/// evaluator, writing the controls, residuals, CUSUM statistics and alarms per row.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "fdcontrol-replay",
    version,
    about = ABOUT,
    long_about = None,
    after_help = after_help(),
    next_line_help = true
)]
pub(crate) struct Args {
    #[arg(
        long,
        short,
        value_name = "FILE|-",
        help = "Controller file (JSON, version 1, or 2 for one scheduled on a measured\n\
                parameter read from its CSV column; docs/controller-format.md);\n\
                `-` reads stdin"
    )]
    pub(crate) controller: String,

    #[arg(
        long,
        short,
        value_name = "CSV|-",
        required_unless_present = "dump_controller",
        help = "Sensor CSV: a header, then one row per sample: the time (s) and one\n\
                column per controller measurement, by header name; `-` reads stdin"
    )]
    pub(crate) input: Option<String>,

    #[arg(
        long,
        short,
        value_name = "CSV|-",
        default_value = "-",
        help = "Where to write the replay CSV; `-` is stdout"
    )]
    pub(crate) output: String,

    #[arg(
        long = "map",
        value_name = "Y=COLUMN",
        value_parser = parse_map,
        help = "Read Y (a measurement, schedule signal or u) from COLUMN (repeatable)"
    )]
    pub(crate) map: Vec<(String, String)>,

    #[arg(
        long,
        value_name = "NAME",
        help = "Name of the time column (s) [default: `t`, else `time`]"
    )]
    pub(crate) time_column: Option<String>,

    #[arg(
        long,
        value_name = "SECONDS",
        value_parser = parse_positive,
        allow_negative_numbers = true,
        help = "Nominal sample time (s) [default: the step between the first two rows]"
    )]
    pub(crate) dt: Option<f64>,

    #[arg(
        long,
        value_enum,
        default_value_t = Method::Zoh,
        hide_possible_values = true,
        help = "Discretisation of the continuous controller when the file has no\n\
                discrete form at the data's sample time: zoh (exact zero-order\n\
                hold) or rk4 (one Runge-Kutta step of the held-input ODE)\n\
                [possible values: zoh, rk4]"
    )]
    pub(crate) method: Method,

    #[arg(
        long,
        value_name = "REL",
        default_value_t = 1e-6,
        value_parser = parse_tolerance,
        allow_negative_numbers = true,
        help = "Largest deviation of a time step from the sample time, relative to\n\
                it"
    )]
    pub(crate) time_tolerance: f64,

    #[arg(
        long,
        value_enum,
        default_value_t = Irregular::Error,
        hide_possible_values = true,
        help = "A step off by more than the tolerance: error stops; nominal replays\n\
                at the sample time and counts it (a time that does not increase\n\
                is always an error) [possible values: error, nominal]"
    )]
    pub(crate) irregular: Irregular,

    #[arg(
        long,
        value_enum,
        default_value_t = BadRow::Error,
        hide_possible_values = true,
        help = "A row with an empty, non-numeric, NaN or infinite time or\n\
                measurement, or the wrong number of fields: error stops; skip drops\n\
                it (the controller does not advance); hold repeats each bad\n\
                measurement's last good value and takes the next sample time for a\n\
                bad time [possible values: error, skip, hold]"
    )]
    pub(crate) on_bad_row: BadRow,

    #[arg(
        long,
        help = "Refuse a last line without a line terminator even when it is complete"
    )]
    pub(crate) strict_eof: bool,

    #[arg(
        long,
        short,
        help = "No progress bar and no summary (warnings and errors still print)"
    )]
    pub(crate) quiet: bool,

    #[arg(
        long,
        help = "The recorded u columns drive the observer (docs/replay.md)"
    )]
    pub(crate) open_loop: bool,

    #[arg(
        long,
        help = "Benchmark aid: parse and format only (measurements copied, alarm 0)"
    )]
    pub(crate) passthrough: bool,

    /// Benchmark aid (not in --help): read and parse every row, replay none (the
    /// --on-bad-row policy is not applied; a read failure or a cut last line still stops
    /// it); writes the header only. The cost of reading alone, the floor of a replay.
    #[arg(long, hide = true)]
    pub(crate) parse_only: bool,

    #[arg(
        long,
        value_name = "FILE|-",
        help = "Write the parsed controller file as normalised JSON and exit"
    )]
    pub(crate) dump_controller: Option<String>,
}

const ABOUT: &str = "\
Replays a sensor CSV through a saved fdcontrol controller and its CUSUM residual
evaluator, writing the controls, residuals, CUSUM statistics and alarms per row,
in constant memory. The rules in full: docs/replay.md.";

/// The text after the options of `--help`, its numbers taken from the constants they
/// describe; wrapped at 80 columns.
fn after_help() -> String {
    format!(
        "\
Sample time: the step between the first two rows (or --dt); under --on-bad-row
skip or hold, between the first two readable times (within the first {PRIMING_MAX} rows).
Every later step is within --time-tolerance of it. The file's discrete form runs
when its dt matches (relative {DT_MATCH_RTOL:e}); else the continuous form is
discretised (--method). A schedule (version 2) runs at its own dt, its parameter
read from its column per row, clamped to its breakpoints (counted in summary).

Output columns: t, the controls u, the residuals r, then per residual gpos_<r>
and gneg_<r> (the CUSUM statistics after that row) and alarm (1 when one
alarmed); the CUSUM columns only when the file has CUSUM settings.

Output file: created once the header, sample time and controller are known, so
an earlier error leaves no output. An --output that is the input or the
controller file is an error.

Warnings: a sample time too slow (w_fast * dt > {SAMPLES_RULE}, w_fast the largest
controller |pole| in rad/s; not for a design made in discrete time) and an
unstable discrete controller.

Last line without a terminator: replayed, with a warning, only when every field
is present and numeric; else an error (--strict-eof: always an error).

Exit status: 0 success (also a reader that goes away, as with | head), 1 I/O
failure, 2 bad input (CSV, controller file, arguments), 130 and 143 on SIGINT
and SIGTERM (also while waiting for input): every replayed row is flushed first."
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
            open_loop: a.open_loop,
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
            Method::Zoh => PossibleValue::new("zoh"),
            Method::Rk4 => PossibleValue::new("rk4"),
        })
    }
}

impl ValueEnum for Irregular {
    fn value_variants<'a>() -> &'a [Self] {
        &[Irregular::Error, Irregular::Nominal]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            Irregular::Error => PossibleValue::new("error"),
            Irregular::Nominal => PossibleValue::new("nominal"),
        })
    }
}

impl ValueEnum for BadRow {
    fn value_variants<'a>() -> &'a [Self] {
        &[BadRow::Error, BadRow::Skip, BadRow::Hold]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            BadRow::Error => PossibleValue::new("error"),
            BadRow::Skip => PossibleValue::new("skip"),
            BadRow::Hold => PossibleValue::new("hold"),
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
    fn the_help_fits_80_columns() {
        use clap::CommandFactory;
        // What `--help` prints (clap's long form only when some help has a long form).
        let help = Args::command()
            .try_get_matches_from(["fdcontrol-replay", "--help"])
            .expect_err("--help stops the parse")
            .to_string();
        for line in help.lines() {
            assert!(
                line.chars().count() <= 80,
                "{} chars: {line}",
                line.chars().count()
            );
        }
        assert!(help.lines().count() <= 80, "{} lines", help.lines().count());
    }

    #[test]
    fn the_command_is_well_formed() {
        use clap::CommandFactory;
        Args::command().debug_assert();
    }
}
