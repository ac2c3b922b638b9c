//! Waypoint controller: sensors → observation → actor (or fallback) → limits → capture.

mod assurance;
mod controller;
mod limits;
mod record;
mod sensors;

pub use assurance::{DisturbanceObserver, ObserverSettings};
pub use controller::{
    ActionRequest, Command, ConfigProblem, Controller, ControllerConfig, Failsafe, FailsafeFlags,
    Mode, Phase, SetupError, StepRequest,
};
pub use limits::{LimitFlags, apply_limits};
pub use record::{COMMAND_RECORD_LEN, SENSOR_RECORD_LEN};
pub use sensors::{Fix, Sensors};
