//! Armbands: anything that streams 8-channel EMG samples.

pub mod bgapi;
pub mod dongle;
pub mod myo;
pub mod replay;
pub mod sim;

use super::DeviceError;
use crate::clock::Nanos;
use crate::config::profile::EmgMode;
use crate::vocab::{CHANNELS, Ipsilateral};

/// One 8-channel sample, timestamped on arrival (the Myo has no sequence numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmgSample {
    pub t: Nanos,
    pub emg: [f32; CHANNELS],
    /// The ipsilateral sensing suite, read with the sample where the rig has one.
    pub ipsilateral: Option<Ipsilateral>,
    /// Set by a replay: the file's own label of the sample, and the pass it came from.
    pub replayed: Option<Replayed>,
}

/// A replayed sample's origin. Its `truth` is the session's ground truth (not the protocol's cue
/// timing, which the file's subject never heard); a `pass` past 0 repeats data already played,
/// so a recording holding one is marked looped and never scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Replayed {
    /// `None` for a label past the intents (a data set's further class): the cue stands.
    pub truth: Option<crate::vocab::Intent>,
    pub pass: u32,
}

impl EmgSample {
    pub fn new(t: Nanos, emg: [f32; CHANNELS]) -> Self {
        EmgSample { t, emg, ipsilateral: None, replayed: None }
    }

    /// Every value a number: a NaN or an infinity is never data.
    pub fn is_finite(&self) -> bool {
        self.emg.iter().all(|v| v.is_finite())
            && self.ipsilateral.is_none_or(|s| s.values().iter().all(|v| v.is_finite()))
    }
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
    /// Samples carry ipsilateral sensor readings.
    pub ipsilateral: bool,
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
    /// Fault drill: the radio link drops for `seconds` from `now`. Only simulated armbands can;
    /// false for the others (a real link is not dropped on purpose).
    fn simulate_link_lost(&mut self, _now: Nanos, _seconds: f64) -> bool {
        false
    }
}
