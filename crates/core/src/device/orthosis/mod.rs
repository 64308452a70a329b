//! The powered hand orthosis: a tendon that opens the hand and releases it.

pub mod firmware;
pub mod protocol;
pub mod safety;
pub mod serial;
pub mod sim;

use super::DeviceError;
use crate::clock::Nanos;
use crate::vocab::MotorCommand;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TendonState {
    Released,
    Opening,
    Open,
    Releasing,
    Holding,
    Stopped,
}

impl TendonState {
    pub fn name(self) -> &'static str {
        match self {
            TendonState::Released => "released",
            TendonState::Opening => "opening",
            TendonState::Open => "open",
            TendonState::Releasing => "releasing",
            TendonState::Holding => "holding",
            TendonState::Stopped => "stopped",
        }
    }

    pub fn is_moving(self) -> bool {
        matches!(self, TendonState::Opening | TendonState::Releasing)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrthosisStatus {
    pub tendon: TendonState,
    /// 0 = released, 1 = fully open.
    pub motor_position: f32,
    pub motor_enabled: bool,
    /// When the device last reported (heartbeat), session time.
    pub last_report: Nanos,
}

pub trait Orthosis: Send {
    fn name(&self) -> String;
    fn command(&mut self, cmd: MotorCommand, now: Nanos) -> Result<(), DeviceError>;
    fn set_motor_enabled(&mut self, enabled: bool, now: Nanos) -> Result<(), DeviceError>;
    /// LED bar levels of the augmented feedback, each 0..=1.
    fn set_feedback(&mut self, open: f32, close: f32, now: Nanos) -> Result<(), DeviceError>;
    /// Brings the status up to `now` (moves the simulated tendon, reads the serial link).
    fn poll(&mut self, now: Nanos) -> Result<OrthosisStatus, DeviceError>;
    /// Refusals and faults the device reported since the last call, for the alarm list.
    fn take_reports(&mut self) -> Vec<String> {
        Vec::new()
    }
    /// Fault drill: the device is unplugged for `seconds` from `now`. Only simulated devices
    /// can; false for the others.
    fn simulate_unplug(&mut self, _now: Nanos, _seconds: f64) -> bool {
        false
    }
}
