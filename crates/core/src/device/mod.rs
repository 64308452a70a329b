//! Devices behind traits: the armband that streams EMG and the orthosis that moves the hand.
//! Simulated devices are first-class and deterministic for a seed.

pub mod armband;
pub mod check;
pub mod loopback;
pub mod orthosis;
pub mod pty;

use crate::clock::Nanos;
use crate::config::profile::{ArmbandKind, DeviceProfile, OrthosisKind, SubjectProfile};
use crate::protocol::Condition;
use crate::vocab::Intent;
use std::sync::{Arc, Mutex};

/// Opens a serial port for non-blocking use (reads return at once when nothing waits).
fn open_port(path: &std::path::Path, baud: u32) -> anyhow::Result<serialport::TTYPort> {
    serialport::new(path.to_string_lossy(), baud)
        .timeout(std::time::Duration::ZERO)
        .open_native()
        .map_err(|e| anyhow::anyhow!("opening {}: {e}", path.display()))
}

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

/// How long a simulated armband's link stays down in the link-loss drill.
pub const ARMBAND_DRILL_SECONDS: f64 = 3.0;
/// How long a simulated orthosis stays unplugged in the unplug drill.
pub const ORTHOSIS_DRILL_SECONDS: f64 = 2.0;

/// The devices of one session, built from a device profile.
pub struct Rig {
    pub armband: Box<dyn armband::Armband>,
    /// The orthosis, reachable only through the safety layer.
    pub orthosis: orthosis::safety::SafetyGuard,
    /// The simulated subject, when the armband is simulated.
    pub subject: Option<Arc<Mutex<dyn SubjectLink>>>,
    /// A simulated dongle the engine steps before each armband poll (`myo-sim`).
    pub dongle: Option<pty::Pump<armband::dongle::SimDongle>>,
    /// A simulated orthosis controller behind a pty (`sim-serial`).
    pub controller: Option<pty::Pump<orthosis::firmware::Firmware>>,
    /// Vibrate the armband at each cue onset.
    pub haptic_cues: bool,
    /// What setting the devices up found wrong but survivable (a replayed file's bad rows),
    /// for the session's faults.
    pub notices: Vec<String>,
}

type Subject = Option<Arc<Mutex<dyn SubjectLink>>>;

impl Rig {
    /// `day` is the subject's session index (1 = first visit), which places the simulated band.
    pub fn from_profile(devices: &DeviceProfile, subject: &SubjectProfile, day: u32, seed: u64) -> anyhow::Result<Rig> {
        let a = &devices.armband;
        let (mut dongle, mut controller) = (None, None);
        let mut notices = Vec::new();
        let (armband, listener): (Box<dyn armband::Armband>, Subject) = match a.kind {
            ArmbandKind::Sim => {
                let sim_subject = Arc::new(Mutex::new(
                    armband::sim::SimSubject::new(subject, day, seed).with_contact_drift(a.contact_drift),
                ));
                let band = armband::sim::SimArmband::new(sim_subject.clone(), a.mode).with_ipsilateral(a.ipsilateral);
                (Box::new(band), Some(sim_subject))
            }
            ArmbandKind::Replay => {
                let path = a.file.as_deref().expect("checked when the profile was loaded");
                let recording = crate::session::Recording::read(path)?;
                let name = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
                // A replay's labels are its truth: a class that is no intent (a LibEMG data set's
                // pinch, say) would otherwise be recorded under the protocol's cue.
                if let Some(s) = recording.samples.iter().find(|s| crate::vocab::Intent::from_label(s.gt).is_none()) {
                    anyhow::bail!(
                        "{}: label {} is not relax, open or close (0, 1, 2): a replay rehearses the three intents; \
                         evaluate a data set's other classes with `orthotact evaluate`",
                        path.display(),
                        s.gt
                    );
                }
                if let Some(summary) = recording.bad_rows_summary() {
                    notices.push(format!("replay of {name}: {summary}"));
                }
                (Box::new(armband::replay::ReplayArmband::new(recording, name, a.looped)), None)
            }
            ArmbandKind::MyoSim => {
                let sim_subject = Arc::new(Mutex::new(
                    armband::sim::SimSubject::new(subject, day, seed).with_contact_drift(a.contact_drift),
                ));
                let s = sim_subject.clone();
                let source = Box::new(move |t| s.lock().expect("subject lock").raw_for_dongle(t));
                let (port, pump) = pty::pair(armband::dongle::SimDongle::new(source))
                    .map_err(|e| anyhow::anyhow!("opening a pseudo-terminal for the simulated dongle: {e}"))?;
                dongle = Some(pump);
                (Box::new(armband::myo::MyoArmband::new(port, "simulated BLED112", a.mode, None)), Some(sim_subject))
            }
            ArmbandKind::Myo => {
                let path = match &a.port {
                    Some(p) => p.clone(),
                    None => armband::myo::find_dongle()?,
                };
                let port = open_port(&path, 115_200)?;
                let want = a.address.as_deref().and_then(crate::vocab::BdAddr::parse);
                let again = path.clone();
                let reopen: armband::myo::Reopen<serialport::TTYPort> =
                    Box::new(move || open_port(&again, 115_200).map_err(std::io::Error::other));
                let band =
                    armband::myo::MyoArmband::new(port, path.display().to_string(), a.mode, want).with_reopen(reopen);
                (Box::new(band), None)
            }
        };
        let o = &devices.orthosis;
        let orthosis: Box<dyn orthosis::Orthosis> = match o.kind {
            OrthosisKind::Sim => Box::new(orthosis::sim::SimOrthosis::new(o.travel_seconds)),
            OrthosisKind::SimSerial => {
                let (port, pump, reopen) = pty::pluggable_pair(orthosis::firmware::Firmware::new(o.travel_seconds))
                    .map_err(|e| anyhow::anyhow!("opening a pseudo-terminal for the simulated controller: {e}"))?;
                controller = Some(pump);
                Box::new(
                    orthosis::serial::SerialOrthosis::connect(port, "simulated controller (pty)", 0)?
                        .with_reopen(Box::new(reopen)),
                )
            }
            OrthosisKind::Serial => {
                let path = o.port.as_deref().expect("checked when the profile was loaded");
                let port = open_port(path, o.baud)?;
                let (again, baud) = (path.to_path_buf(), o.baud);
                let reopen: orthosis::serial::Reopen<serialport::TTYPort> =
                    Box::new(move || open_port(&again, baud).map_err(std::io::Error::other));
                Box::new(
                    orthosis::serial::SerialOrthosis::connect(port, path.display().to_string(), 0)?.with_reopen(reopen),
                )
            }
        };
        let safety = orthosis::safety::SafetyConfig::new(o.heartbeat_timeout_ms, DECISION_RATE_HZ);
        Ok(Rig {
            armband,
            orthosis: orthosis::safety::SafetyGuard::new(orthosis, safety),
            subject: listener,
            dongle,
            controller,
            haptic_cues: a.haptic_cues,
            notices,
        })
    }

    /// Steps the simulated serial devices (if any) so their bytes are waiting when the drivers read.
    pub fn pump(&mut self, now: Nanos) -> Result<(), DeviceError> {
        if let Some(d) = &mut self.dongle {
            d.pump(now).map_err(|e| DeviceError::Io { device: "simulated dongle", detail: e.to_string() })?;
        }
        if let Some(c) = &mut self.controller {
            c.pump(now).map_err(|e| DeviceError::Io { device: "simulated controller", detail: e.to_string() })?;
        }
        Ok(())
    }

    /// Fault drill: the armband's radio link drops (the simulated dongle's, or the simulated
    /// armband's for [`ARMBAND_DRILL_SECONDS`]). False with a real armband.
    pub fn simulate_armband_link_lost(&mut self, now: Nanos) -> bool {
        match &mut self.dongle {
            Some(pump) => {
                pump.device.drop_link();
                true
            }
            None => self.armband.simulate_link_lost(now, ARMBAND_DRILL_SECONDS),
        }
    }

    /// Fault drill: the orthosis is unplugged for [`ORTHOSIS_DRILL_SECONDS`] (the simulated
    /// controller's cable, or the simulated orthosis itself). False with a real orthosis.
    pub fn simulate_orthosis_unplug(&mut self, now: Nanos) -> bool {
        match &mut self.controller {
            Some(pump) => pump.unplug(now, ORTHOSIS_DRILL_SECONDS),
            None => self.orthosis.simulate_unplug(now, ORTHOSIS_DRILL_SECONDS),
        }
    }

    /// Tells the subject (when simulated) what the session does to them.
    pub fn subject(&self, f: impl FnOnce(&mut dyn SubjectLink)) {
        if let Some(s) = &self.subject {
            f(&mut *s.lock().expect("subject lock"));
        }
    }
}
