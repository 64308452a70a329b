//! Subject, device and robot profiles (`profiles/*/NAME.toml`).

use super::{ConfigError, Definition, Doc};
use crate::toml_path;
use serde::{Deserialize, Serialize};

/// A pseudonymous subject. No names or birth dates: `id` is the pseudonym (`S1`…).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SubjectProfile {
    pub id: String,
    pub description: String,
    /// What the clinic measured; every field may be left out (a rehearsal on a lab's recording,
    /// a subject whose scores are not at hand). The simulator reads a missing one as healthy.
    #[serde(default)]
    pub clinical: Clinical,
    /// Parameters of the simulated subject; ignored with real devices.
    #[serde(default)]
    pub sim: SimSubjectParams,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Clinical {
    /// Fugl-Meyer upper-extremity score (0–66); absent for healthy subjects.
    #[serde(default)]
    pub fm_ue: Option<u32>,
    /// Modified Ashworth scale of the finger flexors (0–4, 1+ written 1.5).
    #[serde(default)]
    pub mas: Option<f64>,
    #[serde(default)]
    pub handedness: Option<Side>,
    /// The side wearing the orthosis.
    #[serde(default)]
    pub affected_side: Option<Side>,
    /// Absent: unknown, simulated as present.
    #[serde(default)]
    pub active_finger_extension: Option<bool>,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    Left,
    Right,
}

/// Knobs of the simulated subject. Everything not set here is derived from the clinical
/// descriptors (FM-UE, MAS, active finger extension) and the subject id; see `docs/simulator.md`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimSubjectParams {
    /// Seconds from a cue to the start of the muscle response (jittered ±0.15 s per cue).
    pub reaction_delay_s: f64,
    /// Time constant of the activation ramp, seconds.
    pub ramp_s: f64,
    /// Mean EMG level at rest, 0–1000 scale.
    pub rest_level: f64,
    /// Extra level of the most active channel at full effort, 0–1000 scale.
    pub peak_level: f64,
    /// Relative noise: standard deviation as a fraction of the level.
    pub noise: f64,
    /// Fraction of the flexor pattern that fires when trying to open (abnormal coactivation);
    /// unset: grows as FM-UE falls.
    pub coactivation: Option<f64>,
    /// How fast practice with feedback makes patterns more separable (per second of practice);
    /// unset: a small default. S1 and S4 learn, S2, S3 and S5 barely.
    pub learning_rate: Option<f64>,
    /// The most practice can achieve, 0..1; unset: bounded by impairment. The thesis's learners
    /// (S1, S4) improved far beyond what their FM-UE would suggest.
    pub skill_max: Option<f64>,
}

impl Default for SimSubjectParams {
    fn default() -> Self {
        Self {
            reaction_delay_s: 0.5,
            ramp_s: 0.3,
            rest_level: 45.0,
            peak_level: 380.0,
            noise: 0.12,
            coactivation: None,
            learning_rate: None,
            skill_max: None,
        }
    }
}

impl Definition for SubjectProfile {
    const FIELDS: &'static [&'static str] = &[
        "id",
        "description",
        "clinical",
        "sim",
        "fm_ue",
        "mas",
        "handedness",
        "affected_side",
        "active_finger_extension",
        "reaction_delay_s",
        "ramp_s",
        "rest_level",
        "open_pattern",
        "close_pattern",
        "noise",
    ];
    fn check(&self, doc: &Doc) -> Result<(), ConfigError> {
        if !crate::vocab::is_valid_pseudonym(&self.id) {
            let message =
                format!("`{}` is not a pseudonym: use letters, digits, - or _ (at most 32), e.g. S1", self.id);
            return Err(doc.error(&toml_path!("id"), message));
        }
        if self.clinical.fm_ue.is_some_and(|s| s > 66) {
            return Err(doc.error(&toml_path!("clinical", "fm_ue"), "the Fugl-Meyer upper-extremity score is 0–66"));
        }
        if self.clinical.mas.is_some_and(|m| !(0.0..=4.0).contains(&m)) {
            return Err(doc.error(&toml_path!("clinical", "mas"), "the Modified Ashworth scale is 0–4"));
        }
        let sim = &self.sim;
        let ranges: [(&str, f64, f64, f64, &str); 5] = [
            ("reaction_delay_s", sim.reaction_delay_s, 0.0, 3.0, "s"),
            ("ramp_s", sim.ramp_s, 0.001, 5.0, "s"),
            ("rest_level", sim.rest_level, 0.0, 1000.0, "(0–1000 scale)"),
            ("peak_level", sim.peak_level, 1.0, 1000.0, "(0–1000 scale)"),
            ("noise", sim.noise, 0.0, 2.0, "(a fraction of the level)"),
        ];
        for (field, v, lo, hi, unit) in ranges {
            if !(lo..=hi).contains(&v) {
                return Err(doc.error(&toml_path!("sim", field), format!("{v} is outside {lo}–{hi} {unit}")));
            }
        }
        let unit_ranges =
            [("coactivation", sim.coactivation), ("learning_rate", sim.learning_rate), ("skill_max", sim.skill_max)];
        for (field, v) in unit_ranges {
            if let Some(v) = v
                && !(0.0..=1.0).contains(&v)
            {
                return Err(doc.error(&toml_path!("sim", field), format!("{v} is outside 0–1")));
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DeviceProfile {
    pub description: String,
    pub armband: ArmbandProfile,
    pub orthosis: OrthosisProfile,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArmbandProfile {
    pub kind: ArmbandKind,
    #[serde(default)]
    pub mode: EmgMode,
    /// `replay`: the recording to play (relative paths are relative to the working folder).
    pub file: Option<std::path::PathBuf>,
    /// `replay`: start over at the end instead of falling silent.
    #[serde(default, rename = "loop")]
    pub looped: bool,
    /// `myo`: the dongle's serial port; unset: found by its USB id (2458:0001).
    pub port: Option<std::path::PathBuf>,
    /// `myo`: connect only to this armband, e.g. "66:55:44:33:22:11"; unset: the first Myo heard.
    pub address: Option<String>,
    /// Vibrate the armband at each cue onset (a haptic cue beside the spoken one).
    #[serde(default)]
    pub haptic_cues: bool,
    /// `sim`: also simulate the ipsilateral sensors (finger pressure, IMU roll, shoulder tension).
    #[serde(default)]
    pub ipsilateral: bool,
    /// `sim`: slow drift of each electrode's contact; unset: none (the shipped profiles, whose
    /// tables in docs/results.md were made without it).
    #[serde(default)]
    pub contact_drift: Option<ContactDrift>,
}

/// An Ornstein–Uhlenbeck log gain per electrode: how far contact wanders, and how fast.
/// `docs/simulator.md` fits 0.22 and 120 s to the lab's recordings of healthy lab members.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ContactDrift {
    /// Stationary standard deviation of the log gain.
    pub spread: f64,
    /// Time constant, seconds.
    pub tau_s: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ArmbandKind {
    Sim,
    Replay,
    /// A Myo through a BLED112 dongle.
    Myo,
    /// The real Myo driver against a simulated dongle on a pseudo-terminal.
    MyoSim,
}

/// The armband's stream: what the Myo calls its EMG modes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EmgMode {
    /// 50 Hz filtered and rectified (reciprocal learning).
    Rectified50hz,
    /// 100 Hz, non-negative on a 0–1000 scale (the lab's 2022–2024 files).
    #[default]
    Scaled100hz,
    /// 200 Hz raw signed int8 (the lab's 2025 files).
    Raw200hz,
}

impl EmgMode {
    pub fn rate_hz(self) -> u32 {
        match self {
            EmgMode::Rectified50hz => 50,
            EmgMode::Scaled100hz => 100,
            EmgMode::Raw200hz => 200,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OrthosisProfile {
    pub kind: OrthosisKind,
    /// `serial`: the controller's port (protocol v1, docs/orthosis-protocol.md).
    pub port: Option<std::path::PathBuf>,
    #[serde(default = "baud")]
    pub baud: u32,
    /// Seconds for the tendon to travel from released to fully open.
    #[serde(default = "travel")]
    pub travel_seconds: f64,
    /// Motor stops when no heartbeat/status arrives for this long.
    #[serde(default = "heartbeat")]
    pub heartbeat_timeout_ms: u64,
}

fn travel() -> f64 {
    1.5
}
fn heartbeat() -> u64 {
    500
}
fn baud() -> u32 {
    115_200
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum OrthosisKind {
    Sim,
    Serial,
    /// The real serial driver against the simulated controller on a pseudo-terminal.
    SimSerial,
}

impl Definition for DeviceProfile {
    const FIELDS: &'static [&'static str] = &[
        "description",
        "armband",
        "orthosis",
        "kind",
        "mode",
        "file",
        "loop",
        "port",
        "address",
        "haptic_cues",
        "ipsilateral",
        "contact_drift",
        "spread",
        "tau_s",
        "baud",
        "travel_seconds",
        "heartbeat_timeout_ms",
    ];
    fn check(&self, doc: &Doc) -> Result<(), ConfigError> {
        let (a, o) = (&self.armband, &self.orthosis);
        if o.kind == OrthosisKind::Serial && o.port.is_none() {
            return Err(doc.error(&toml_path!("orthosis", "kind"), "a serial orthosis needs `port = \"/dev/ttyUSB0\"`"));
        }
        if let Some(addr) = &a.address
            && crate::vocab::BdAddr::parse(addr).is_none()
        {
            let message = format!("`{addr}` is not a Bluetooth address like 66:55:44:33:22:11");
            return Err(doc.error(&toml_path!("armband", "address"), message));
        }
        if a.kind == ArmbandKind::Replay && a.file.is_none() {
            let message = "a replay armband needs `file = \"path/to/recording.csv\"`";
            return Err(doc.error(&toml_path!("armband", "kind"), message));
        }
        if !(o.travel_seconds > 0.0 && o.travel_seconds <= 30.0) {
            return Err(doc.error(
                &toml_path!("orthosis", "travel_seconds"),
                format!("{} is outside 0 < s ≤ 30", o.travel_seconds),
            ));
        }
        if !(50..=10_000).contains(&o.heartbeat_timeout_ms) {
            let message = format!("{} is outside 50..=10000 ms", o.heartbeat_timeout_ms);
            return Err(doc.error(&toml_path!("orthosis", "heartbeat_timeout_ms"), message));
        }
        if !(1200..=4_000_000).contains(&o.baud) {
            return Err(doc.error(&toml_path!("orthosis", "baud"), format!("{} is outside 1200..=4000000", o.baud)));
        }
        if let Some(d) = a.contact_drift {
            if !(0.0..=1.0).contains(&d.spread) {
                return Err(
                    doc.error(&toml_path!("armband", "contact_drift", "spread"), "must be within 0–1 (a log gain)")
                );
            }
            if !(d.tau_s > 0.0 && d.tau_s <= 86_400.0) {
                return Err(doc.error(&toml_path!("armband", "contact_drift", "tau_s"), "must be within 0 < s ≤ 86400"));
            }
        }
        Ok(())
    }
}

/// A tactile robot set-up (used by the tactile trials).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotProfile {
    pub description: String,
    pub kind: RobotKind,
    pub task: String,
    pub workspace_cm: f64,
    pub step_mm: f64,
    pub finger_diameter_mm: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum RobotKind {
    Sim,
}

impl Definition for RobotProfile {
    const FIELDS: &'static [&'static str] =
        &["description", "kind", "task", "workspace_cm", "step_mm", "finger_diameter_mm"];
    fn check(&self, doc: &Doc) -> Result<(), ConfigError> {
        for (field, v, hi) in [
            ("workspace_cm", self.workspace_cm, 200.0),
            ("step_mm", self.step_mm, 100.0),
            ("finger_diameter_mm", self.finger_diameter_mm, 200.0),
        ] {
            if !(v > 0.0 && v <= hi) {
                return Err(doc.error(&toml_path!(field), format!("{v} is outside 0 < x ≤ {hi}")));
            }
        }
        Ok(())
    }
}
