//! Electrode shift at donning: the armband put on turned by some electrodes against the session
//! a model was trained on. From a short labelled calibration (one relax–open–relax–close round)
//! the rotation is estimated against the reference's activity patterns, as a circular shift of
//! the channels that may be fractional (the band between two electrodes), and undone before any
//! model reads the signal.
//!
//! A pattern is each intent's mean level per channel above the relax level, so the estimate
//! reads where open and close activity lies around the band, not how strong it is. The
//! estimate is the shift whose rotated calibration patterns correlate best with the reference's,
//! tried every tenth of an electrode.

use crate::vocab::CHANNELS;

/// Intents whose patterns the estimate compares (open and close; relax is the baseline).
const ACTIVE: [u8; 2] = [1, 2];

/// Each intent's mean level per channel (rectified), from labelled rows.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Patterns {
    /// Mean per label (0 relax, 1 open, 2 close), `None` where the rows hold no such label.
    pub means: [Option<[f64; CHANNELS]>; 3],
}

impl Patterns {
    pub fn of<'a>(rows: impl IntoIterator<Item = (&'a [f32; CHANNELS], u8)>) -> Patterns {
        let mut sums = [[0.0f64; CHANNELS]; 3];
        let mut counts = [0usize; 3];
        for (emg, label) in rows {
            let Some(sum) = sums.get_mut(label as usize) else { continue };
            for (s, v) in sum.iter_mut().zip(emg) {
                *s += f64::from(v.abs());
            }
            counts[label as usize] += 1;
        }
        let means = std::array::from_fn(|k| (counts[k] > 0).then(|| sums[k].map(|s| s / counts[k] as f64)));
        Patterns { means }
    }

    /// The open and close patterns above relax, side by side (`None` without relax or either).
    fn active(&self) -> Option<Vec<f64>> {
        let rest = self.means[0]?;
        let mut out = Vec::with_capacity(2 * CHANNELS);
        for k in ACTIVE {
            let m = self.means[k as usize]?;
            out.extend(m.iter().zip(&rest).map(|(a, r)| a - r));
        }
        Some(out)
    }
}

/// An estimated rotation of the band.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rotation {
    /// Electrodes the calibration's channels sit from the reference's: channel `c` of the
    /// reference reads as channel `c + electrodes` (mod 8) now. Within −4 … +4.
    pub electrodes: f64,
    /// The correlation of the patterns once undone (1 = the same patterns).
    pub score: f64,
}

impl Rotation {
    /// "band turned about 1 electrode clockwise", as the device check says it.
    pub fn describe(&self) -> String {
        let n = self.electrodes.abs();
        if n < 0.25 {
            return "band where it was (no turn)".into();
        }
        let way = if self.electrodes > 0.0 { "clockwise" } else { "anticlockwise" };
        let count = if (n - 1.0).abs() < 0.05 { "1 electrode".to_owned() } else { format!("{n:.1} electrodes") };
        format!("band turned about {count} {way}")
    }
}

/// The band's check at donning, stored with the session: the calibration round's patterns (the
/// next session's reference) and, when an earlier session gave a reference, the turn found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BandCheck {
    pub patterns: Patterns,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<Rotation>,
    /// What the device check said, e.g. "band turned about 1 electrode clockwise".
    pub said: String,
    /// The session the reference came from, e.g. `S1/2026-12-20_1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<String>,
}

impl BandCheck {
    /// The check of a calibration round against the subject's reference, if any.
    pub fn of(patterns: Patterns, reference: Option<(&Patterns, &str)>) -> BandCheck {
        let rotation = reference.and_then(|(r, _)| estimate(r, &patterns));
        let said = match (&rotation, reference) {
            (Some(r), Some((_, from))) => {
                format!("{} (against {from}, pattern correlation {:.2})", r.describe(), r.score)
            }
            (None, Some(_)) => "the round lacked relax, open or close: no estimate".into(),
            (_, None) => "no earlier check of this subject to compare with: this round is the reference".into(),
        };
        BandCheck { patterns, rotation, said, reference: reference.map(|(_, from)| from.to_owned()) }
    }
}

/// `emg` turned by `electrodes` around the band: output channel `c` reads input channel
/// `c − electrodes`, between two electrodes linearly.
pub fn rotate(emg: &[f32; CHANNELS], electrodes: f64) -> [f32; CHANNELS] {
    let n = CHANNELS as f64;
    std::array::from_fn(|c| {
        let from = (c as f64 - electrodes).rem_euclid(n);
        let lo = from.floor() as usize % CHANNELS;
        let hi = (lo + 1) % CHANNELS;
        let w = (from - from.floor()) as f32;
        emg[lo] * (1.0 - w) + emg[hi] * w
    })
}

fn rotate_pattern(p: &[f64], electrodes: f64) -> Vec<f64> {
    p.chunks_exact(CHANNELS)
        .flat_map(|chunk| {
            let a: [f32; CHANNELS] = std::array::from_fn(|c| chunk[c] as f32);
            rotate(&a, electrodes).map(f64::from)
        })
        .collect()
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    if saa <= 0.0 || sbb <= 0.0 { 0.0 } else { sab / (saa * sbb).sqrt() }
}

/// The rotation of `calibration` against `reference`; `None` when either lacks relax, open or
/// close.
pub fn estimate(reference: &Patterns, calibration: &Patterns) -> Option<Rotation> {
    let (want, have) = (reference.active()?, calibration.active()?);
    let mut best = Rotation { electrodes: 0.0, score: f64::NEG_INFINITY };
    for tenth in -40..40 {
        let electrodes = f64::from(tenth) / 10.0;
        // Undo the candidate turn and compare.
        let score = correlation(&want, &rotate_pattern(&have, -electrodes));
        // Ties go to the smaller turn: a flat pattern should not invent one.
        if score > best.score + 1e-9 || (score > best.score - 1e-9 && electrodes.abs() < best.electrodes.abs()) {
            best = Rotation { electrodes, score };
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Open on channels 1–2, close on 5–6, noise elsewhere.
    fn rows(turn: f64) -> Vec<([f32; CHANNELS], u8)> {
        (0..600)
            .map(|i| {
                let label = [0u8, 1, 0, 2][(i / 150) % 4];
                let mut e = [10.0f32; CHANNELS];
                match label {
                    1 => (e[1], e[2]) = (80.0, 60.0),
                    2 => (e[5], e[6]) = (70.0, 90.0),
                    _ => {}
                }
                e[i % CHANNELS] += 3.0;
                (rotate(&e, turn), label)
            })
            .collect()
    }

    fn patterns(rows: &[([f32; CHANNELS], u8)]) -> Patterns {
        Patterns::of(rows.iter().map(|(e, l)| (e, *l)))
    }

    #[test]
    fn rotation_by_whole_and_fractional_electrodes_is_undone() {
        let e: [f32; CHANNELS] = std::array::from_fn(|c| c as f32);
        assert_eq!(rotate(&e, 1.0), [7.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(rotate(&rotate(&e, 3.0), -3.0), e);
        let half = rotate(&e, 0.5);
        assert!((half[1] - 0.5).abs() < 1e-6, "{half:?}");
    }

    #[test]
    fn a_turned_band_is_found_from_one_round() {
        let reference = patterns(&rows(0.0));
        for turn in [0.0, 1.0, -2.0, 3.0, 1.5] {
            let r = estimate(&reference, &patterns(&rows(turn))).unwrap();
            assert!((r.electrodes - turn).abs() < 0.15, "turned {turn}: {r:?}");
            assert!(r.score > 0.9, "{r:?}"); // a fractional turn smooths the patterns a little
        }
        assert_eq!(Rotation { electrodes: 1.0, score: 1.0 }.describe(), "band turned about 1 electrode clockwise");
        assert_eq!(
            Rotation { electrodes: -2.0, score: 1.0 }.describe(),
            "band turned about 2.0 electrodes anticlockwise"
        );
    }

    #[test]
    fn a_round_without_open_or_close_gives_no_estimate() {
        let only_relax: Vec<_> = rows(0.0).into_iter().filter(|r| r.1 != 1).collect();
        assert_eq!(estimate(&patterns(&rows(0.0)), &patterns(&only_relax)), None);
    }
}
