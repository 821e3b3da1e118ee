//! Text of messages: names escaped onto one line and shortened, numbers in compact form.
//!
//! Every name from the input or the command line goes through [`name`], every number
//! through [`num`] or [`approx`], so that a message is one line of bounded length whatever
//! the input holds.

use std::fmt::{self, Write as _};
use std::io::Write as _;

/// Writes `text` to stderr, best effort: a message that cannot be written (stderr closed,
/// full, or a pipe whose reader went away) is dropped, never a panic or a failure: the data
/// path alone decides the exit status. Every message of the replay goes through here.
pub(crate) fn to_stderr(text: &str) {
    let _ = std::io::stderr().lock().write_all(text.as_bytes());
}

/// Most characters of a cell or name quoted in a message.
pub(crate) const QUOTE_MAX: usize = 40;

/// `text` on one line: control characters and `\` escaped as Rust does (`\n`, `\u{1b}`),
/// everything else as it is.
pub(crate) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() || c == '\\' {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

/// `text` with its control characters escaped (`\n`, `\u{1b}`): the last guard of the
/// one-line rule of messages, for text already escaped where it came from.
pub(crate) fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

/// `text` cut to [`QUOTE_MAX`] characters (with `...` when cut), then escaped onto one line.
pub(crate) fn name(text: &str) -> String {
    if text.chars().count() <= QUOTE_MAX {
        escape(text)
    } else {
        let cut: String = text.chars().take(QUOTE_MAX).collect();
        escape(&cut) + "..."
    }
}

/// A number in the shortest form that reads back to the same double, without a trailing
/// `.0`, and in exponent form when large or small: `0.01`, `3`, `1e308`, `-2.5e-7`, `inf`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v.is_nan() {
            return f.write_str("NaN");
        }
        if v.is_infinite() {
            return f.write_str(if v > 0.0 { "inf" } else { "-inf" });
        }
        let text = crate::numbers::shortest(v);
        f.write_str(text.strip_suffix(".0").unwrap_or(&text))
    }
}

/// [`Num`] of `v`.
pub(crate) fn num(v: f64) -> Num {
    Num(v)
}

/// `v` rounded to `decimals` decimals (`{:.N}`) when `1e-3 <= |v| < 1e9` or `v` is zero,
/// else in exponent form with as many decimals (`{:.Ne}`); `inf`/`NaN` as such.
pub(crate) fn approx(v: f64, decimals: usize) -> String {
    let mut s = String::new();
    let a = v.abs();
    if !v.is_finite() {
        let _ = write!(s, "{}", Num(v));
    } else if a == 0.0 || (1e-3..1e9).contains(&a) {
        let _ = write!(s, "{v:.decimals$}");
    } else {
        let _ = write!(s, "{v:.decimals$e}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_one_line_and_bounded() {
        assert_eq!(escape("a\nb\r\t\\c\u{1b}"), "a\\nb\\r\\t\\\\c\\u{1b}");
        assert_eq!(escape("y \"1\" é"), "y \"1\" é");
        assert_eq!(one_line("a\\n\nb"), "a\\n\\nb");
        let long = "é\n".repeat(50);
        let shown = name(&long);
        assert!(!shown.contains('\n'));
        assert!(shown.ends_with("..."));
        assert_eq!(shown.matches('é').count(), QUOTE_MAX / 2);
    }

    #[test]
    fn numbers_are_compact() {
        for (v, text) in [
            (0.01, "0.01"),
            (3.0, "3"),
            (-0.0, "-0"),
            (1e308, "1e308"),
            (-1e308, "-1e308"),
            (-2.5e-7, "-2.5e-7"),
            (1.0 / 3.0, "0.3333333333333333"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::NAN, "NaN"),
            (f64::MIN_POSITIVE / 4.0, "5.562684646268003e-309"),
        ] {
            assert_eq!(num(v).to_string(), text, "{v:e}");
            if v.is_finite() {
                assert_eq!(
                    text.parse::<f64>().unwrap().to_bits(),
                    v.to_bits(),
                    "{text}"
                );
            }
        }
        assert!(num(f64::MAX).to_string().len() < 30);
        assert_eq!(approx(20.0, 4), "20.0000");
        assert_eq!(approx(0.2, 3), "0.200");
        assert_eq!(approx(0.0, 2), "0.00");
        assert_eq!(approx(1e300, 4), "1.0000e300");
        assert_eq!(approx(-1e-9, 3), "-1.000e-9");
        assert_eq!(approx(f64::INFINITY, 3), "inf");
    }
}
