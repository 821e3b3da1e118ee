//! The `schedule` of a file (format version 2): a discrete controller scheduled on a measured
//! parameter, one discrete form per breakpoint, validated into the runtime
//! [`ScheduledController`] with every error at its JSON path.

use fdcontrol_core::{ControllerMatrices, CoreError, DiscreteController, ScheduledController};

use crate::origin::DiscreteOrigin;
use crate::signals::{Signals, signal_name_problem};
use crate::{DT_MATCH_RTOL, FileError};

/// A controller scheduled on a measured parameter: `parameter` (its name), read from the input
/// column `signal`, in `unit`; breakpoints `θ_0 < … < θ_m` and the discrete controller at
/// each, interpolated entry by entry between them (see [`ScheduledController`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    parameter: String,
    signal: String,
    unit: String,
    method: DiscreteOrigin,
    controller: ScheduledController,
}

/// The path of the `j`-th form, `schedule.discrete[j]`.
fn form_path(j: usize) -> String {
    format!("schedule.discrete[{j}]")
}

/// A core error of [`ScheduledController::new`] at its path in the file: `breakpoints[j]` and
/// `controllers[j]` are `schedule.breakpoints[j]` and `schedule.discrete[j]`.
fn at_path(e: &CoreError) -> FileError {
    let path = match e.argument() {
        Some(name) if name.starts_with("breakpoints") => format!("schedule.{name}"),
        Some(name) if name.starts_with("controllers[") => {
            let rest = &name["controllers".len()..];
            let index = rest
                .split(']')
                .next()
                .unwrap_or("[")
                .trim_start_matches('[');
            format!("schedule.discrete[{index}]")
        }
        _ => "schedule".to_owned(),
    };
    FileError::invalid(path, e.to_string())
}

impl Schedule {
    /// Validates a schedule: `parameter` and `signal` valid names (the signal becomes an input
    /// column name), `unit` free of control characters, at least one breakpoint, finite and
    /// strictly increasing, one form per breakpoint (`forms[j]` the discrete matrices at
    /// `breakpoints[j]`), all of the dimensions of the first, at sample time `dt` seconds
    /// obtained by `method`. Errors name `schedule.<field>`.
    pub fn new(
        (parameter, signal, unit): (String, String, String),
        breakpoints: Vec<f64>,
        forms: Vec<ControllerMatrices>,
        dt: f64,
        method: DiscreteOrigin,
    ) -> Result<Self, FileError> {
        for (key, value) in [("parameter", &parameter), ("signal", &signal)] {
            if let Some(problem) = signal_name_problem(value) {
                return Err(FileError::invalid(
                    format!("schedule.{key}"),
                    format!("{value:?} {problem}"),
                ));
            }
        }
        if unit.chars().any(char::is_control) {
            return Err(FileError::invalid(
                "schedule.unit",
                format!("{unit:?} contains a control character"),
            ));
        }
        check_breakpoints(&breakpoints, forms.len())?;
        fdcontrol_core::check_dt(dt).map_err(|e| FileError::from_core("schedule", e))?;
        let mut controllers: Vec<DiscreteController> = Vec::with_capacity(forms.len());
        for (j, m) in forms.into_iter().enumerate() {
            let k = DiscreteController::new(m, dt)
                .map_err(|e| FileError::from_core(&form_path(j), e))?;
            if let Some(first) = controllers.first() {
                let want = (first.n(), first.nu(), first.ny(), first.nr());
                let found = (k.n(), k.nu(), k.ny(), k.nr());
                if found != want {
                    return Err(FileError::invalid(
                        form_path(j),
                        format!(
                            "dimensions (n, nu, ny, nr) = {found:?} differ from those of \
                             `schedule.discrete[0]`, {want:?} (one realisation for every \
                             breakpoint)"
                        ),
                    ));
                }
            }
            controllers.push(k);
        }
        let controller =
            ScheduledController::new(breakpoints, controllers).map_err(|e| at_path(&e))?;
        Ok(Schedule {
            parameter,
            signal,
            unit,
            method,
            controller,
        })
    }

    /// The parameter's name.
    pub fn parameter(&self) -> &str {
        &self.parameter
    }

    /// The input column the parameter is read from.
    pub fn signal(&self) -> &str {
        &self.signal
    }

    /// The parameter's unit (`""`: unspecified).
    pub fn unit(&self) -> &str {
        &self.unit
    }

    /// How the forms were obtained (`zoh`/`rk4`: each breakpoint's continuous controller
    /// discretised; `discrete-design`: designed in discrete time).
    pub fn method(&self) -> DiscreteOrigin {
        self.method
    }

    /// The runtime, state zero (its breakpoints and its controller at each).
    pub fn controller(&self) -> &ScheduledController {
        &self.controller
    }

    /// Sample time in seconds.
    pub fn dt(&self) -> f64 {
        self.controller.dt()
    }

    /// The runtime at sample time `dt` seconds: the schedule's own when `dt` matches its
    /// sample time (relative [`DT_MATCH_RTOL`]), else [`FileError::SampleTime`] (a schedule
    /// has no continuous form to discretise).
    pub fn runtime(&self, dt: f64) -> Result<ScheduledController, FileError> {
        let own = self.dt();
        if (own - dt).abs() <= DT_MATCH_RTOL * own {
            Ok(self.controller.clone())
        } else {
            Err(FileError::SampleTime {
                file_dt: own,
                requested_dt: dt,
            })
        }
    }

    /// Checks the signal against the file's signals: it is an input column, so it may be a
    /// measurement's (the parameter is then that measurement) but not a control's or a
    /// residual's name.
    pub(crate) fn check_signal(&self, signals: &Signals) -> Result<(), FileError> {
        for (what, list) in [("control", &signals.u), ("residual", &signals.r)] {
            if list.iter().any(|s| s.name == self.signal) {
                return Err(FileError::invalid(
                    "schedule.signal",
                    format!(
                        "{:?} is the name of a {what}, an output of the controller; the \
                         parameter is read from an input column",
                        self.signal
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// At least one breakpoint, as many as forms (`forms`), finite and strictly increasing.
fn check_breakpoints(breakpoints: &[f64], forms: usize) -> Result<(), FileError> {
    if breakpoints.is_empty() {
        return Err(FileError::invalid(
            "schedule.breakpoints",
            "is empty: a schedule needs at least one breakpoint",
        ));
    }
    if breakpoints.len() != forms {
        return Err(FileError::invalid(
            "schedule.discrete",
            format!(
                "has {forms} forms, expected one per breakpoint ({} breakpoints)",
                breakpoints.len()
            ),
        ));
    }
    for (j, &b) in breakpoints.iter().enumerate() {
        let path = format!("schedule.breakpoints[{j}]");
        if !b.is_finite() {
            return Err(FileError::invalid(
                path,
                format!("is {b}, breakpoints must be finite"),
            ));
        }
        if j > 0 && b <= breakpoints[j - 1] {
            return Err(FileError::invalid(
                path,
                format!(
                    "is {b}, not greater than breakpoints[{}] = {} (breakpoints increase \
                     strictly)",
                    j - 1,
                    breakpoints[j - 1]
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
