//! What a model sees of one time step. Training (from recordings) and the live pipeline (from the
//! armband) both build their rows here, so a model never meets an input it was not trained on.

use crate::model_spec::InputSpec;
use crate::session::Recording;
use crate::signal::clip_scale;
use crate::signal::features::Params;
use crate::signal::sliding::SlidingFeatures;
use crate::vocab::{CHANNELS, Ipsilateral};

/// Builds rows one time step at a time; keeps the previous roll for its derivative.
#[derive(Debug, Clone)]
pub struct InputBuilder {
    spec: InputSpec,
    last_roll: Option<(f64, f64)>,
    /// The window inputs' recent scaled samples, oldest first.
    recent: std::collections::VecDeque<[f64; CHANNELS]>,
    /// The feature inputs' sliding window.
    sliding: Option<SlidingFeatures>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum InputError {
    #[error("the model needs the ipsilateral sensors (multimodal input), but the recording or armband has none")]
    NoIpsilateral,
}

impl InputBuilder {
    pub fn new(spec: InputSpec) -> Self {
        let sliding = match spec {
            // A spec that fails `check` (validated where configs are read) gets no window and
            // gives empty rows, which every model refuses by width.
            InputSpec::Features { samples, set } => {
                SlidingFeatures::new(&set.features(), samples as usize, Params::default()).ok()
            }
            _ => None,
        };
        InputBuilder { spec, last_roll: None, recent: Default::default(), sliding }
    }

    pub fn spec(&self) -> InputSpec {
        self.spec
    }

    /// The row for a sample taken at `t_s` seconds.
    pub fn row(
        &mut self,
        t_s: f64,
        emg: &[f32; CHANNELS],
        ipsilateral: Option<&Ipsilateral>,
    ) -> Result<Vec<f64>, InputError> {
        let mut row = Vec::with_capacity(self.spec.width());
        if let Some(sliding) = &mut self.sliding {
            sliding.push(emg);
            sliding.values_into(&mut row);
            return Ok(row);
        }
        if let InputSpec::Window { samples, pool } = self.spec {
            let (samples, pool) = (samples as usize, pool.max(1) as usize);
            if self.recent.len() == samples {
                self.recent.pop_front();
            }
            self.recent.push_back(emg.map(|v| clip_scale(v) as f64));
            let missing = samples - self.recent.len();
            let at = |i: usize| &self.recent[i.saturating_sub(missing)];
            for block in 0..samples / pool {
                for c in 0..CHANNELS {
                    row.push((0..pool).map(|k| at(block * pool + k)[c]).sum::<f64>() / pool as f64);
                }
            }
            return Ok(row);
        }
        row.extend(emg.iter().map(|v| clip_scale(*v) as f64));
        if self.spec == InputSpec::Multimodal {
            let s = ipsilateral.ok_or(InputError::NoIpsilateral)?;
            let roll = s.imu_roll as f64;
            let rate = match self.last_roll {
                Some((t0, r0)) if t_s > t0 => (roll - r0) / (t_s - t0),
                _ => 0.0,
            };
            self.last_roll = Some((t_s, roll));
            row.extend([s.pressure[0] as f64, s.pressure[1] as f64, roll, rate, s.shoulder_tension as f64]);
        }
        Ok(row)
    }
}

/// Labelled rows of a whole recording.
#[derive(Debug, Clone, Default)]
pub struct Rows {
    pub x: Vec<Vec<f64>>,
    pub y: Vec<usize>,
}

impl Rows {
    /// Why these rows cannot train a model of `input` (none, or of another width).
    pub fn check(&self, input: InputSpec) -> anyhow::Result<()> {
        input.check().map_err(|e| anyhow::anyhow!(e))?;
        if self.is_empty() {
            anyhow::bail!("no training rows");
        }
        if let Some(bad) = self.x.iter().find(|r| r.len() != input.width()) {
            anyhow::bail!("a row has {} values where the {input:?} input has {}", bad.len(), input.width());
        }
        Ok(())
    }

    pub fn from_recording(rec: &Recording, spec: InputSpec) -> Result<Rows, InputError> {
        let mut b = InputBuilder::new(spec);
        let mut rows = Rows::default();
        for s in &rec.samples {
            rows.x.push(b.row(s.t, &s.emg, s.ipsilateral.as_ref())?);
            rows.y.push(s.gt as usize);
        }
        Ok(rows)
    }

    pub fn extend(&mut self, other: Rows) {
        self.x.extend(other.x);
        self.y.extend(other.y);
    }

    pub fn len(&self) -> usize {
        self.y.len()
    }

    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    pub fn labels_u8(&self) -> Vec<u8> {
        self.y.iter().map(|l| *l as u8).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::features::Feature;
    use crate::signal::sliding::FeatureSet;

    #[test]
    fn emg_rows_use_the_thesis_scaling() {
        let mut b = InputBuilder::new(InputSpec::Emg);
        let row = b.row(0.0, &[0.0, 250.0, 500.0, 750.0, 1000.0, 1500.0, -3.0, 500.0], None).unwrap();
        assert_eq!(row, vec![-1.0, -0.5, 0.0, 0.5, 1.0, 1.0, -1.0, 0.0]);
    }

    #[test]
    fn window_rows_hold_the_last_samples_pooled_in_time() {
        let spec = InputSpec::Window { samples: 4, pool: 2 };
        assert_eq!((spec.width(), spec.shape()), (16, (2, 8)));
        assert_eq!(spec.names()[8], "e1@1");
        let mut b = InputBuilder::new(spec);
        // Samples 0, 250, 500, 750, 1000 on every channel: −1, −0.5, 0, 0.5, 1 scaled.
        let rows: Vec<Vec<f64>> =
            (0..5).map(|i| b.row(i as f64 * 0.01, &[i as f32 * 250.0; 8], None).unwrap()).collect();
        assert_eq!(rows[0], vec![-1.0; 16], "the first sample stands in for the unfilled window");
        assert_eq!(&rows[1][..8], &[-1.0; 8], "oldest block: the padding");
        assert_eq!(&rows[1][8..], &[-0.75; 8], "newest block: samples 0 and 1");
        assert_eq!(&rows[4][..8], &[-0.25; 8], "samples 1 and 2");
        assert_eq!(&rows[4][8..], &[0.75; 8], "samples 3 and 4: the window slid");
        assert!(InputSpec::Window { samples: 4, pool: 0 }.check().is_err());
        assert!(InputSpec::Window { samples: 256, pool: 8 }.check().is_ok());
    }

    #[test]
    fn multimodal_rows_add_the_roll_rate_and_need_the_sensors() {
        let mut b = InputBuilder::new(InputSpec::Multimodal);
        let s = |roll| Ipsilateral { pressure: [1.0, 2.0], imu_roll: roll, shoulder_tension: 7.0 };
        let first = b.row(0.0, &[500.0; 8], Some(&s(10.0))).unwrap();
        let second = b.row(0.5, &[500.0; 8], Some(&s(12.0))).unwrap();
        assert_eq!(first.len(), InputSpec::Multimodal.width());
        assert_eq!(&first[8..], &[1.0, 2.0, 10.0, 0.0, 7.0]);
        assert_eq!(second[11], 4.0, "2 degrees in 0.5 s");
        assert_eq!(b.row(1.0, &[0.0; 8], None), Err(InputError::NoIpsilateral));
        assert_eq!(InputSpec::Multimodal.names().len(), InputSpec::Multimodal.width());
    }

    #[test]
    fn feature_rows_slide_over_the_raw_values() {
        let spec = InputSpec::Features { samples: 4, set: FeatureSet::HUDGINS };
        assert_eq!((spec.width(), spec.shape()), (32, (1, 32)));
        assert_eq!(spec.names()[0], "MAV(e1)");
        assert_eq!(spec.names()[31], "SSC(e8)");
        let mut b = InputBuilder::new(spec);
        // Raw signed values: −4, 4, −4, 4, 0 on every channel.
        let rows: Vec<Vec<f64>> =
            [-4.0, 4.0, -4.0, 4.0, 0.0].iter().map(|v| b.row(0.0, &[*v; CHANNELS], None).unwrap()).collect();
        assert_eq!(rows[0][..CHANNELS * 3], [4.0; 8].into_iter().chain([0.0; 16]).collect::<Vec<_>>()[..]);
        // Full window −4, 4, −4, 4: MAV 4, WL 24, ZC 3, SSC 2.
        assert_eq!([rows[3][0], rows[3][8], rows[3][16], rows[3][24]], [4.0, 24.0, 3.0, 2.0]);
        // Slid to 4, −4, 4, 0: MAV 3, WL 20, ZC 2 (4 → 0 is not a crossing), SSC 2.
        assert_eq!([rows[4][0], rows[4][8], rows[4][16], rows[4][24]], [3.0, 20.0, 2.0, 2.0]);
        let mfl = InputSpec::Features { samples: 200, set: FeatureSet::new(&[Feature::Mfl]).unwrap() };
        assert!(mfl.check().unwrap_err().contains("MFL"));
        assert!(InputSpec::Features { samples: 2, set: FeatureSet::HUDGINS }.check().is_err());
        assert!(InputSpec::Features { samples: 2001, set: FeatureSet::HUDGINS }.check().is_err());
        let toml: InputSpec = serde_json::from_str(r#"{"features": {"samples": 200, "set": ["MAV", "WL"]}}"#).unwrap();
        assert_eq!(toml.width(), 16);
    }
}
