//! Devices behind traits: the armband that streams EMG and the orthosis that moves the hand.
//! Simulated devices are first-class and deterministic for a seed.

pub mod armband;
pub mod orthosis;

use crate::clock::Nanos;
use crate::config::profile::{ArmbandKind, DeviceProfile, OrthosisKind, SubjectProfile};
use crate::intent::Intent;
use crate::protocol::Condition;
use std::sync::{Arc, Mutex};

#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    #[error("{device} disconnected: {detail}")]
    Disconnected { device: &'static str, detail: String },
    #[error("{device}: {detail}")]
    Io { device: &'static str, detail: String },
}

/// What the session does to the person in the chair: the cues the OT reads aloud, the condition,
/// the orthosis moving the hand, the feedback bars. A real subject needs nothing from orthotact
/// here; a simulated one changes its muscle activity.
pub trait SubjectLink: Send {
    fn on_cue(&mut self, intent: Intent, at: Nanos);
    fn on_condition(&mut self, _condition: Condition) {}
    fn on_tendon(&mut self, _status: &orthosis::OrthosisStatus, _at: Nanos) {}
    /// The probability bars shown during practice (each 0..=1).
    fn on_feedback(&mut self, _open: f32, _close: f32, _at: Nanos) {}
}

/// Motor decisions per second (the thesis's live pipeline decides at 5 Hz).
pub const DECISION_RATE_HZ: f64 = 5.0;

/// The devices of one session, built from a device profile.
pub struct Rig {
    pub armband: Box<dyn armband::Armband>,
    /// The orthosis, reachable only through the safety layer.
    pub orthosis: orthosis::safety::SafetyGuard,
    /// The simulated subject, when the armband is simulated.
    pub subject: Option<Arc<Mutex<dyn SubjectLink>>>,
}

impl Rig {
    /// `day` is the subject's session index (1 = first visit), which places the simulated band.
    pub fn from_profile(devices: &DeviceProfile, subject: &SubjectProfile, day: u32, seed: u64) -> anyhow::Result<Rig> {
        let (armband, listener): (Box<dyn armband::Armband>, Option<Arc<Mutex<dyn SubjectLink>>>) =
            match devices.armband.kind {
                ArmbandKind::Sim => {
                    let sim_subject = Arc::new(Mutex::new(armband::sim::SimSubject::new(subject, day, seed)));
                    let band = armband::sim::SimArmband::new(sim_subject.clone(), devices.armband.mode);
                    (Box::new(band), Some(sim_subject))
                }
                ArmbandKind::Replay => {
                    let path = devices.armband.file.as_deref().expect("checked when the profile was loaded");
                    let recording = crate::session::Recording::read(path)?;
                    let name = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
                    (Box::new(armband::replay::ReplayArmband::new(recording, name, devices.armband.looped)), None)
                }
            };
        let orthosis: Box<dyn orthosis::Orthosis> = match devices.orthosis.kind {
            OrthosisKind::Sim => Box::new(orthosis::sim::SimOrthosis::new(devices.orthosis.travel_seconds)),
        };
        let safety = orthosis::safety::SafetyConfig::new(devices.orthosis.heartbeat_timeout_ms, DECISION_RATE_HZ);
        Ok(Rig { armband, orthosis: orthosis::safety::SafetyGuard::new(orthosis, safety), subject: listener })
    }

    /// Tells the subject (when simulated) what the session does to them.
    pub fn subject(&self, f: impl FnOnce(&mut dyn SubjectLink)) {
        if let Some(s) = &self.subject {
            f(&mut *s.lock().expect("subject lock"));
        }
    }
}
