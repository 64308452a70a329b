//! The words every layer shares: the armband's channel count, address and ipsilateral sensors,
//! the intents and their labels, the orthosis's motor commands and the safety guard's verdicts on
//! them, and what a subject's pseudonym may be. Lowest in the module graph (it imports nothing of the crate), so
//! signal processing, protocols, devices and sessions all speak it without importing each other.

use serde::{Deserialize, Serialize};

/// EMG channels of the Myo armband.
pub const CHANNELS: usize = 8;

/// The lab's label convention, kept in every file format: `0 relax, 1 open, 2 close`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Intent {
    Relax,
    Open,
    Close,
}

impl Intent {
    pub const ALL: [Intent; 3] = [Intent::Relax, Intent::Open, Intent::Close];

    pub fn label(self) -> u8 {
        self as u8
    }

    pub fn from_label(label: u8) -> Option<Intent> {
        Intent::ALL.get(label as usize).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Intent::Relax => "relax",
            Intent::Open => "open",
            Intent::Close => "close",
        }
    }
}

impl std::fmt::Display for Intent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotorCommand {
    /// Tension the tendon: the hand opens.
    Open,
    /// Release the tendon: the hand closes.
    Close,
    /// Stay where it is, motor powered.
    Hold,
    /// Cut the motor (emergency stop); nothing moves until the motor is enabled again.
    Stop,
}

impl MotorCommand {
    /// The name the event log and exports use.
    pub fn name(self) -> &'static str {
        match self {
            MotorCommand::Open => "open",
            MotorCommand::Close => "close",
            MotorCommand::Hold => "hold",
            MotorCommand::Stop => "stop",
        }
    }
}

/// A data set's class name as tables show it: 1–32 characters, none of them a control character
/// (no escape sequence reaches a terminal, no newline a CSV).
pub fn is_valid_class_name(name: &str) -> bool {
    !name.is_empty() && name.chars().count() <= 32 && !name.chars().any(char::is_control)
}

/// Folder names the store keeps for itself, never a subject's.
pub const RESERVED_NAMES: [&str; 4] = ["trials", "exports", "models", "experiments"];

/// Subjects are pseudonyms: letters, digits, `-` and `_`, at most 32 characters. This also keeps
/// subject ids safe to use as folder names.
pub fn is_valid_pseudonym(id: &str) -> bool {
    // The store's own folders (robot trial runs, exports, models, experiments), in any case: a
    // case-insensitive file system would make `Trials` the same folder.
    !RESERVED_NAMES.iter().any(|r| r.eq_ignore_ascii_case(id))
        && !id.is_empty()
        && id.len() <= 32
        && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// A Bluetooth device address, little-endian as on the wire (so `0[5]` is the most significant
/// byte). Displays the usual way, most significant first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct BdAddr(pub [u8; 6]);

impl BdAddr {
    /// Parses the displayed form, most significant byte first: `66:55:44:33:22:11`.
    pub fn parse(text: &str) -> Option<BdAddr> {
        // Exactly two hex digits a byte: `from_str_radix` alone would take `+f` and `a`.
        let byte = |h: &str| {
            (h.len() == 2 && h.bytes().all(|b| b.is_ascii_hexdigit())).then(|| u8::from_str_radix(h, 16).ok())?
        };
        let bytes: Vec<u8> = text.split(':').map(byte).collect::<Option<_>>()?;
        let mut addr: [u8; 6] = bytes.try_into().ok()?;
        addr.reverse();
        Some(BdAddr(addr))
    }
}

impl std::fmt::Display for BdAddr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [a, b, c, d, e, g] = self.0;
        write!(f, "{g:02x}:{e:02x}:{d:02x}:{c:02x}:{b:02x}:{a:02x}")
    }
}

/// The lab's ipsilateral sensors (the `pressure0/1`, `imu_roll`, `shoulder_tension` columns of its
/// 2022 files): fingertip pressure on the 0–1000 scale, forearm roll in degrees, shoulder
/// tension in percent of maximum.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ipsilateral {
    pub pressure: [f32; 2],
    pub imu_roll: f32,
    pub shoulder_tension: f32,
}

impl Ipsilateral {
    /// Their columns, appended to a recording's when present.
    pub const COLUMNS: [&'static str; 4] = ["pressure0", "pressure1", "imu_roll", "shoulder_tension"];

    pub fn values(&self) -> [f32; 4] {
        [self.pressure[0], self.pressure[1], self.imu_roll, self.shoulder_tension]
    }
}

/// Why the motor was held or stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hazard {
    EmergencyStop,
    ArmbandStale,
    DecisionsStale,
    HeartbeatLost,
    DeviceError,
    /// The device reports its motor disabled (after a stop from another session, or at power-on).
    MotorDisabled,
}

impl Hazard {
    /// The name the event log uses.
    pub fn name(self) -> &'static str {
        match self {
            Hazard::EmergencyStop => "emergency-stop",
            Hazard::ArmbandStale => "armband-stale",
            Hazard::DecisionsStale => "decisions-stale",
            Hazard::HeartbeatLost => "heartbeat-lost",
            Hazard::DeviceError => "device-error",
            Hazard::MotorDisabled => "motor-disabled",
        }
    }

    pub fn describe(self) -> &'static str {
        match self {
            Hazard::EmergencyStop => "EMERGENCY STOP",
            Hazard::ArmbandStale => "armband stream silent: motor held",
            Hazard::DecisionsStale => "classifier decisions stale: motor held",
            Hazard::HeartbeatLost => "orthosis heartbeat lost: motor held",
            Hazard::DeviceError => "orthosis error: motor held",
            Hazard::MotorDisabled => "orthosis motor disabled: enable it (e) before it can move",
        }
    }
}

/// What the guard did with a request, for the event log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "outcome")]
pub enum Verdict {
    Sent {
        command: MotorCommand,
    },
    /// Relax, or the same intent again: nothing to send.
    NoChange,
    RateLimited,
    Blocked {
        hazard: Hazard,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_follow_the_lab_convention() {
        assert_eq!(Intent::Relax.label(), 0);
        assert_eq!(Intent::Open.label(), 1);
        assert_eq!(Intent::Close.label(), 2);
        assert_eq!(Intent::from_label(2), Some(Intent::Close));
        assert_eq!(Intent::from_label(3), None);
    }
}
