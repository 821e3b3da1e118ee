//! The validated model of a controller file: the runtime forms of the controller, the
//! signals, the CUSUM settings and the provenance, with every check that spans them.

use std::collections::HashSet;

use fdcontrol_core::{
    AfterAlarm, Controller, ControllerMatrices, CoreError, Cusum, CusumChannel, DiscreteController,
    Discretization,
};
use serde_json::{Map, Value};

use crate::origin::{DISCRETE_DESIGN, DiscreteOrigin};
use crate::schedule::Schedule;
use crate::signals::{Signals, signal_name_problem};
use crate::{DT_MATCH_RTOL, FileError, SCHEDULE_VERSION, VERSION};

/// CUSUM settings of one residual channel (see [`fdcontrol_core::Cusum`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CusumSettings {
    /// Fault-free mean of the residual (units of the residual).
    pub mu0: f64,
    /// Fault-free standard deviation (units of the residual), `> 0`.
    pub sigma: f64,
    /// Drift in units of `sigma`, `>= 0`.
    pub k: f64,
    /// Threshold in units of `sigma`, `> 0`.
    pub h: f64,
    /// Restart the statistic after an alarm (`true`) or alarm once per crossing (`false`).
    pub reset: bool,
    /// Start value of both statistics, `0 <= head_start < h`.
    pub head_start: f64,
}

impl CusumSettings {
    /// The channel parameters of the runtime.
    pub fn channel(&self) -> CusumChannel {
        CusumChannel {
            k: self.k,
            h: self.h,
            mu0: self.mu0,
            sigma: self.sigma,
            head_start: self.head_start,
        }
    }

    /// What the runtime does after an alarm.
    pub fn after_alarm(&self) -> AfterAlarm {
        if self.reset {
            AfterAlarm::Reset
        } else {
            AfterAlarm::Continue
        }
    }
}

/// The discretised form stored in a file: a validated runtime (state zero) and how it was
/// obtained.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteForm {
    controller: DiscreteController,
    method: DiscreteOrigin,
}

impl DiscreteForm {
    /// Validates discrete matrices (`m.a = Ad`, `m.b_u = Bud`, `m.b_y = Byd`) at sample time
    /// `dt` seconds.
    pub fn new(m: ControllerMatrices, dt: f64, method: DiscreteOrigin) -> Result<Self, FileError> {
        let controller =
            DiscreteController::new(m, dt).map_err(|e| FileError::from_core("discrete", e))?;
        Ok(DiscreteForm { controller, method })
    }

    /// The runtime, state zero.
    pub fn controller(&self) -> &DiscreteController {
        &self.controller
    }

    /// Sample time in seconds.
    pub fn dt(&self) -> f64 {
        self.controller.dt()
    }

    /// How the form was obtained: from the continuous one, or designed in discrete time.
    pub fn method(&self) -> DiscreteOrigin {
        self.method
    }
}

/// Validates the continuous matrices of eq. (4) as the file's `continuous` form (errors name
/// `continuous.<matrix>`).
pub fn continuous_form(m: ControllerMatrices) -> Result<Controller, FileError> {
    Controller::new(m).map_err(|e| FileError::from_core("continuous", e))
}

/// Where the runtime chosen by [`ControllerFile::runtime`] came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RuntimeSource {
    /// The file's discrete form, obtained by `method` at the file's `dt`.
    FileDiscrete {
        /// The method stored in the file.
        method: DiscreteOrigin,
    },
    /// The continuous form, discretised here by `method` at the requested sample time.
    Discretized {
        /// The method used.
        method: Discretization,
    },
}

/// Free-form provenance (γ, plant name, creation time, ...): never used by a runtime. Its
/// keys keep their order.
pub type Provenance = Map<String, Value>;

/// Deepest nesting of arrays and objects in the provenance, the provenance object itself
/// being depth 1. The reader (serde_json) reads at most 127 levels in the whole file, and the
/// provenance object is the second level: 126 is what a reader can read, so the writer
/// refuses deeper provenance, and what it writes always reads back.
pub const MAX_PROVENANCE_DEPTH: usize = 126;

/// Checks that `provenance` nests at most [`MAX_PROVENANCE_DEPTH`] levels deep (without
/// recursion, so that any value can be checked).
fn check_provenance(provenance: &Provenance) -> Result<(), FileError> {
    let mut stack: Vec<(&Value, usize)> = provenance.values().map(|v| (v, 2)).collect();
    while let Some((value, depth)) = stack.pop() {
        let children: Vec<&Value> = match value {
            Value::Array(items) => items.iter().collect(),
            Value::Object(map) => map.values().collect(),
            _ => continue,
        };
        if depth > MAX_PROVENANCE_DEPTH {
            return Err(FileError::invalid(
                "provenance",
                format!("nests arrays and objects deeper than {MAX_PROVENANCE_DEPTH} levels"),
            ));
        }
        stack.extend(children.into_iter().map(|v| (v, depth + 1)));
    }
    Ok(())
}

/// A validated controller file (format version 1, or 2 with a [`Schedule`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerFile {
    continuous: Option<Controller>,
    discrete: Option<DiscreteForm>,
    schedule: Option<Schedule>,
    signals: Signals,
    cusum: Option<Vec<CusumSettings>>,
    provenance: Provenance,
}

/// `(n, nu, ny, nr)`.
type Dims = (usize, usize, usize, usize);

impl ControllerFile {
    /// Assembles a file from its parts, checking what spans them: at least one form; both
    /// forms of the same dimensions; one signal per `y`, `u`, `r` channel with valid, unique
    /// names; `cusum` (when given) with one valid entry per residual.
    pub fn new(
        continuous: Option<Controller>,
        discrete: Option<DiscreteForm>,
        signals: Signals,
        cusum: Option<Vec<CusumSettings>>,
        provenance: Provenance,
    ) -> Result<Self, FileError> {
        let dims = match (&continuous, &discrete) {
            (None, None) => {
                return Err(FileError::invalid(
                    ".",
                    "the file has neither a `continuous` nor a `discrete` form (nor a \
                     `schedule`)",
                ));
            }
            (Some(c), None) => (c.n(), c.nu(), c.ny(), c.nr()),
            (None, Some(d)) => discrete_dims(d),
            (Some(_), Some(d)) if d.method == DiscreteOrigin::DiscreteDesign => {
                return Err(FileError::invalid(
                    "continuous",
                    format!(
                        "a controller designed in discrete time (`discrete.method` = \
                         \"{DISCRETE_DESIGN}\") has no continuous form: remove `continuous`"
                    ),
                ));
            }
            (Some(c), Some(d)) => {
                let cd = (c.n(), c.nu(), c.ny(), c.nr());
                let dd = discrete_dims(d);
                if cd != dd {
                    return Err(FileError::invalid(
                        "discrete",
                        format!(
                            "dimensions (n, nu, ny, nr) = {dd:?} differ from those of \
                             `continuous`, {cd:?}"
                        ),
                    ));
                }
                cd
            }
        };
        check_parts(&signals, cusum.as_deref(), &provenance, dims)?;
        Ok(ControllerFile {
            continuous,
            discrete,
            schedule: None,
            signals,
            cusum,
            provenance,
        })
    }

    /// A file of a scheduled controller (format version 2): the `schedule` is its only form;
    /// the signals, CUSUM settings and provenance are checked as by [`ControllerFile::new`],
    /// and the schedule's signal must not be a control's or a residual's name.
    pub fn scheduled(
        schedule: Schedule,
        signals: Signals,
        cusum: Option<Vec<CusumSettings>>,
        provenance: Provenance,
    ) -> Result<Self, FileError> {
        let k = schedule.controller();
        let dims = (k.n(), k.nu(), k.ny(), k.nr());
        check_parts(&signals, cusum.as_deref(), &provenance, dims)?;
        schedule.check_signal(&signals)?;
        Ok(ControllerFile {
            continuous: None,
            discrete: None,
            schedule: Some(schedule),
            signals,
            cusum,
            provenance,
        })
    }

    /// The schedule, if the file holds a scheduled controller (it then has no other form).
    pub fn schedule(&self) -> Option<&Schedule> {
        self.schedule.as_ref()
    }

    /// The format version of the file: the lowest that holds it, [`VERSION`] (1), or
    /// [`SCHEDULE_VERSION`] (2) with a schedule.
    pub fn version(&self) -> u64 {
        if self.schedule.is_some() {
            SCHEDULE_VERSION
        } else {
            VERSION
        }
    }

    /// The continuous form, if the file has one.
    pub fn continuous(&self) -> Option<&Controller> {
        self.continuous.as_ref()
    }

    /// The discrete form, if the file has one.
    pub fn discrete(&self) -> Option<&DiscreteForm> {
        self.discrete.as_ref()
    }

    /// Names and units of `y`, `u`, `r`.
    pub fn signals(&self) -> &Signals {
        &self.signals
    }

    /// CUSUM settings, one per residual, if the file has them.
    pub fn cusum(&self) -> Option<&[CusumSettings]> {
        self.cusum.as_deref()
    }

    /// Provenance (empty when the file has none).
    pub fn provenance(&self) -> &Provenance {
        &self.provenance
    }

    fn dims(&self) -> Dims {
        match (&self.continuous, &self.discrete, &self.schedule) {
            (Some(c), _, _) => (c.n(), c.nu(), c.ny(), c.nr()),
            (None, Some(d), _) => discrete_dims(d),
            (None, None, Some(s)) => {
                let k = s.controller();
                (k.n(), k.nu(), k.ny(), k.nr())
            }
            (None, None, None) => (0, 0, 0, 0),
        }
    }

    /// Number of controller states `n`.
    pub fn n(&self) -> usize {
        self.dims().0
    }
    /// Number of controls `nu`.
    pub fn nu(&self) -> usize {
        self.dims().1
    }
    /// Number of measurements `ny`.
    pub fn ny(&self) -> usize {
        self.dims().2
    }
    /// Number of residuals `nr`.
    pub fn nr(&self) -> usize {
        self.dims().3
    }

    /// The runtime at sample time `dt` seconds (state zero): the file's discrete form when
    /// its `dt` matches (relative [`DT_MATCH_RTOL`]); otherwise the continuous form
    /// discretised by `method`; otherwise [`FileError::SampleTime`] naming both sample times.
    /// A scheduled file's runtime is [`Schedule::runtime`]; here it is an error at
    /// `schedule`.
    pub fn runtime(
        &self,
        dt: f64,
        method: Discretization,
    ) -> Result<(DiscreteController, RuntimeSource), FileError> {
        if let Some(d) = &self.discrete
            && (d.dt() - dt).abs() <= DT_MATCH_RTOL * d.dt()
        {
            return Ok((
                d.controller.clone(),
                RuntimeSource::FileDiscrete { method: d.method },
            ));
        }
        match (&self.continuous, &self.discrete) {
            (Some(c), _) => {
                let runtime = c
                    .discretize(dt, method)
                    .map_err(|e| FileError::from_core("continuous", e))?;
                Ok((runtime, RuntimeSource::Discretized { method }))
            }
            (None, Some(d)) => Err(FileError::SampleTime {
                file_dt: d.dt(),
                requested_dt: dt,
            }),
            (None, None) if self.schedule.is_some() => Err(FileError::invalid(
                "schedule",
                "the controller is scheduled on a measured parameter: it runs only with that \
                 parameter (Schedule::runtime)",
            )),
            (None, None) => Err(FileError::invalid(".", "the file has no controller form")),
        }
    }

    /// One single-channel [`Cusum`] per residual (the file's `reset` is per channel, the
    /// runtime's per evaluator); empty when the file has no CUSUM settings.
    pub fn cusums(&self) -> Result<Vec<Cusum>, FileError> {
        let Some(settings) = &self.cusum else {
            return Ok(Vec::new());
        };
        settings
            .iter()
            .enumerate()
            .map(|(i, s)| {
                Cusum::new(vec![s.channel()], s.after_alarm())
                    .map_err(|e| cusum_error(i, &e.to_string(), &e))
            })
            .collect()
    }
}

/// The checks of the parts every file has: signals, CUSUM settings, provenance.
fn check_parts(
    signals: &Signals,
    cusum: Option<&[CusumSettings]>,
    provenance: &Provenance,
    dims: Dims,
) -> Result<(), FileError> {
    check_signals(signals, dims)?;
    if let Some(settings) = cusum {
        check_cusum(settings, dims.3)?;
    }
    check_provenance(provenance)
}

fn discrete_dims(d: &DiscreteForm) -> Dims {
    let c = &d.controller;
    (c.n(), c.nu(), c.ny(), c.nr())
}

/// A CUSUM parameter error of channel `i` as `cusum[i].<name>`; the core names parameters
/// `k[0]` for a single-channel evaluator.
fn cusum_error(i: usize, message: &str, e: &CoreError) -> FileError {
    let field = match e {
        CoreError::Parameter { name, .. } => name.split('[').next().unwrap_or_default(),
        _ => "",
    };
    let path = if field.is_empty() {
        format!("cusum[{i}]")
    } else {
        format!("cusum[{i}].{field}")
    };
    FileError::invalid(path, message.replace("[0]", &format!("[{i}]")))
}

fn check_cusum(settings: &[CusumSettings], nr: usize) -> Result<(), FileError> {
    if settings.len() != nr {
        return Err(FileError::invalid(
            "cusum",
            format!(
                "has {} entries, expected one per residual (nr = {nr}), or null",
                settings.len()
            ),
        ));
    }
    for (i, s) in settings.iter().enumerate() {
        Cusum::new(vec![s.channel()], s.after_alarm())
            .map_err(|e| cusum_error(i, &e.to_string(), &e))?;
    }
    Ok(())
}

fn check_signals(signals: &Signals, (_, nu, ny, nr): Dims) -> Result<(), FileError> {
    let mut seen: HashSet<&str> = HashSet::new();
    for (key, list, want, dim) in [
        ("y", &signals.y, ny, "ny"),
        ("u", &signals.u, nu, "nu"),
        ("r", &signals.r, nr, "nr"),
    ] {
        if list.len() != want {
            return Err(FileError::invalid(
                format!("signals.{key}"),
                format!(
                    "has {} entries, expected {dim} = {want} (from the matrices)",
                    list.len()
                ),
            ));
        }
        for (i, s) in list.iter().enumerate() {
            let path = format!("signals.{key}[{i}].name");
            if let Some(problem) = signal_name_problem(&s.name) {
                return Err(FileError::invalid(path, format!("{:?} {problem}", s.name)));
            }
            if !seen.insert(s.name.as_str()) {
                return Err(FileError::invalid(
                    path,
                    format!(
                        "{:?} is used twice (names are unique across y, u and r)",
                        s.name
                    ),
                ));
            }
            if s.unit.chars().any(char::is_control) {
                return Err(FileError::invalid(
                    format!("signals.{key}[{i}].unit"),
                    format!("{:?} contains a control character", s.unit),
                ));
            }
        }
    }
    Ok(())
}
