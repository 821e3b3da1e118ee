//! How a discrete form was obtained: discretised by a method, or designed in discrete time.

use fdcontrol_core::{Discretization, METHODS};

/// The `discrete.method` of a controller designed in discrete time (not discretised).
pub const DISCRETE_DESIGN: &str = "discrete-design";

/// How a file's discrete form was obtained (its `discrete.method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DiscreteOrigin {
    /// Discretised from the continuous form by this method (`"zoh"`, `"rk4"`).
    Discretized(Discretization),
    /// Designed in discrete time ([`DISCRETE_DESIGN`]): there is no continuous form.
    DiscreteDesign,
}

impl DiscreteOrigin {
    /// The names a file may give, in the order `"zoh"`, `"rk4"`, [`DISCRETE_DESIGN`].
    pub const NAMES: [&'static str; 3] = [METHODS[0], METHODS[1], DISCRETE_DESIGN];

    /// The name written in the file.
    pub fn name(self) -> &'static str {
        match self {
            DiscreteOrigin::Discretized(m) => m.name(),
            DiscreteOrigin::DiscreteDesign => DISCRETE_DESIGN,
        }
    }

    /// The origin named `name` (one of [`DiscreteOrigin::NAMES`]), `None` for any other.
    pub fn from_name(name: &str) -> Option<Self> {
        if name == DISCRETE_DESIGN {
            return Some(DiscreteOrigin::DiscreteDesign);
        }
        Discretization::from_name(name).map(DiscreteOrigin::Discretized)
    }
}
