//! What a recording's EMG columns hold: the Myo's raw signed samples, or the lab's envelope.
//! Every model, statistic and figure reads envelopes; raw recordings are turned into one by the
//! transform the live driver's `scaled-100hz` mode applies, so an offline model sees what the
//! live one would.

use crate::vocab::CHANNELS;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SignalKind {
    /// Signed Myo samples (int8 range, −128..127), 200 Hz.
    Raw,
    /// Rectified and scaled onto 0–1000 (the lab's 2022–2024 files, the driver's `scaled-100hz`).
    #[default]
    Envelope,
}

impl SignalKind {
    pub fn name(self) -> &'static str {
        match self {
            SignalKind::Raw => "raw",
            SignalKind::Envelope => "envelope",
        }
    }

    /// The rate a recording of this kind is taken at.
    pub fn nominal_rate_hz(self) -> f64 {
        match self {
            SignalKind::Raw => 200.0,
            SignalKind::Envelope => 100.0,
        }
    }

    /// The kind the values say: envelopes are never negative, raw samples (centred on 0) are.
    pub fn detect(min_value: f32) -> SignalKind {
        if min_value < 0.0 { SignalKind::Raw } else { SignalKind::Envelope }
    }
}

impl std::fmt::Display for SignalKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Two consecutive 200 Hz raw samples as one 100 Hz envelope sample: rectified, averaged and
/// scaled from the int8 range onto 0–1000, rounded (the Myo driver's `scaled-100hz` mode).
pub fn envelope_pair(a: &[f32; CHANNELS], b: &[f32; CHANNELS]) -> [f32; CHANNELS] {
    std::array::from_fn(|ch| ((a[ch].abs() + b[ch].abs()) / 2.0 * (1000.0 / 128.0)).round())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_pairs_become_the_drivers_envelope() {
        let a = [-128.0, 0.0, 64.0, -64.0, 1.0, -1.0, 127.0, 10.0];
        let b = [-128.0, 0.0, -64.0, 64.0, 0.0, 0.0, 127.0, -30.0];
        assert_eq!(envelope_pair(&a, &b), [1000.0, 0.0, 500.0, 500.0, 4.0, 4.0, 992.0, 156.0]);
        assert_eq!(SignalKind::detect(-3.0), SignalKind::Raw);
        assert_eq!(SignalKind::detect(0.0), SignalKind::Envelope);
    }
}
