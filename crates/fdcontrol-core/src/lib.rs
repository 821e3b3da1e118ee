//! fdcontrol-core: everything of fdcontrol that runs in time.
//!
//! Pure Rust on nalgebra; no I/O and no Python. The design side (Python) produces
//! an observer-based controller, eq. (4) of Li, Zolotas, Jaimoukha & Grigoriadis,
//! "Integrated Design of Dynamic Controller with Fault Diagnosis and Tolerance";
//! this crate discretises and runs it.
//!
//! Conventions: SI units; matrices are `nalgebra::DMatrix<f64>` (column-major);
//! every fallible call returns [`Result`] with a [`CoreError`] naming the argument.
#![forbid(unsafe_code)]

pub mod closed_loop;
pub mod controller;
pub mod cusum;
pub mod error;
pub mod file;
pub mod linalg;
mod matvec;
pub mod plant;
pub mod rk4;
mod series;
pub mod state_space;

pub use closed_loop::{ClosedLoop, LoopSeries, LoopTrace};
pub use controller::{Controller, ControllerMatrices, DiscreteController};
pub use cusum::{AfterAlarm, Alarm, Calibration, Cusum, CusumChannel, Direction, calibrate};
pub use error::{Compact, CoreError, Result};
pub use file::{ControllerFile, FileError};
pub use plant::{Plant, PlantMatrices, PlantSeries, PlantSimulator};
pub use rk4::{Rk4, rk4_matrices};
pub use state_space::{DiscreteStateSpace, Discretization, StateSpace, check_dt, zoh_matrices};
