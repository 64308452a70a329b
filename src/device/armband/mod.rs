//! Armbands: anything that streams 8-channel EMG samples.

pub mod bgapi;
pub mod dongle;
pub mod myo;
pub mod replay;
pub mod sim;

use super::DeviceError;
use crate::clock::Nanos;
use crate::config::profile::EmgMode;

pub const CHANNELS: usize = 8;

/// One 8-channel sample, timestamped on arrival (the Myo has no sequence numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmgSample {
    pub t: Nanos,
    pub emg: [f32; CHANNELS],
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct ArmbandHealth {
    pub battery_percent: Option<u8>,
    pub firmware: Option<String>,
    /// Samples the rate says were lost since streaming started.
    pub lost_samples: u64,
    /// Where the driver is, e.g. "scanning", "streaming".
    pub state: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ArmbandInfo {
    pub name: String,
    pub mode: EmgMode,
    pub rate_hz: u32,
}

pub trait Armband: Send {
    fn info(&self) -> ArmbandInfo;
    /// Starts streaming at session time `now`.
    fn start(&mut self, now: Nanos) -> Result<(), DeviceError>;
    /// Appends every sample that arrived before `now`, oldest first.
    fn poll(&mut self, now: Nanos, out: &mut Vec<EmgSample>) -> Result<(), DeviceError>;
    fn stop(&mut self) -> Result<(), DeviceError>;
    /// What the armband knows of itself beyond the samples (for the device check).
    fn health(&self) -> ArmbandHealth {
        ArmbandHealth::default()
    }
    /// A short vibration at cue onset, where the armband has a motor (haptic cue).
    fn haptic_cue(&mut self) -> Result<(), DeviceError> {
        Ok(())
    }
}
