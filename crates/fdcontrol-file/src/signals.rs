//! The named signals of a file (`y`, `u`, `r` with units) and the rule for a signal name.

/// A named signal with its unit (SI, spelled as in the plant model, e.g. `"m/s^2"`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signal {
    /// Name, unique across `y`, `u` and `r` of one file.
    pub name: String,
    /// Unit; may be empty (unspecified).
    pub unit: String,
}

impl Signal {
    /// Signal `name` in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Signal {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// Names and units of the measurements `y` (ny), controls `u` (nu) and residuals `r` (nr).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signals {
    /// Measurements, in the order of the columns of `b_y`.
    pub y: Vec<Signal>,
    /// Controls, in the order of the rows of `c`.
    pub u: Vec<Signal>,
    /// Residuals, in the order of the rows of `c_r`.
    pub r: Vec<Signal>,
}

/// Why `name` is not a valid signal name, if it is not: it must be non-empty, without
/// leading or trailing whitespace, and free of control characters, commas and double quotes
/// (it becomes a CSV header cell).
pub fn signal_name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("is empty")
    } else if name.trim() != name {
        Some("has leading or trailing whitespace")
    } else if name.chars().any(char::is_control) {
        Some("contains a control character")
    } else if name.contains(',') || name.contains('"') {
        Some("contains a comma or a double quote")
    } else {
        None
    }
}
