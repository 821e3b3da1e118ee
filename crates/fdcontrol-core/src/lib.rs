//! fdcontrol-core: everything of fdcontrol that runs in time.
//!
//! Pure Rust on nalgebra; no I/O and no Python. The design side (Python) produces
//! an observer-based controller, eq. (4) of Li, Zolotas, Jaimoukha & Grigoriadis,
//! "Integrated Design of Dynamic Controller with Fault Diagnosis and Tolerance";
//! this crate discretises and runs it.
//!
//! One job per module (all private, their public items listed below): `discretize` (ZOH or
//! one RK4 step of a held-input ODE), `rk4` (the stage-by-stage integrator), `controller`
//! (eq. (4), continuous and sampled), `open_loop` (the sampled controller's observer driven
//! by a given control, the recorded one), `scheduled` (the sampled controller interpolated in a
//! measured parameter), `scheduled_open_loop` (the two together: a schedule's observer driven
//! by the recorded control), `plant` (eqs. (1)-(3)), `closed_loop` (both together,
//! the algebraic loop solved), `sensor_faults` (what faulty sensors report in
//! the loop), `cusum` (residual evaluation), `error` (the error type),
//! `linalg`, `matvec` and `series` (checks and kernels shared by the others).
//!
//! Conventions: SI units; matrices are `nalgebra::DMatrix<f64>` (column-major);
//! every fallible call returns [`Result`] with a [`CoreError`] naming the argument.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod closed_loop;
mod controller;
mod cusum;
mod discretize;
mod error;
mod linalg;
mod matvec;
mod open_loop;
mod plant;
mod rk4;
mod scheduled;
mod scheduled_open_loop;
mod sensor_faults;
mod series;

pub use closed_loop::{ALGEBRAIC_LOOP_RCOND, ClosedLoop, LoopSeries, LoopTrace};
pub use controller::{CONTROLLER_MATRIX_NAMES, Controller, ControllerMatrices, DiscreteController};
pub use cusum::{AfterAlarm, Alarm, Calibration, Cusum, CusumChannel, Direction, calibrate};
pub use discretize::{
    Discretization, METHODS, SAMPLES_RULE, check_discretization_work, check_dt, discretize,
};
pub use error::{Compact, CoreError, Result};
pub use linalg::{MAX_EXPM_ORDER, MAX_WORK_ENTRIES, norm1};
pub use open_loop::OpenLoopController;
pub use plant::{Plant, PlantMatrices, PlantSeries, PlantSimulator};
pub use rk4::Rk4;
pub use scheduled::{Clamp, ClampCounts, ScheduledController};
pub use scheduled_open_loop::ScheduledOpenLoopController;
pub use sensor_faults::{NormalStream, SensorFault, SensorFaultKind, SensorFaults};
