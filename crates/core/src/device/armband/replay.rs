//! Replays a recording (orthotact's or the lab's CSVs, any rate) as a live armband, in real or
//! virtual time: rehearsals without a subject, and tests on real data.

use super::{Armband, ArmbandInfo, EmgSample, Replayed};
use crate::clock::{Nanos, secs};
use crate::config::profile::EmgMode;
use crate::device::DeviceError;
use crate::session::Recording;

pub struct ReplayArmband {
    recording: Recording,
    name: String,
    looped: bool,
    /// Session time the current pass started at, while streaming.
    started: Option<Nanos>,
    next: usize,
    /// Length of one pass, so loops do not overlap.
    pass: Nanos,
    /// Passes completed: 0 while the file plays the first time.
    passes: u32,
}

impl ReplayArmband {
    pub fn new(recording: Recording, name: impl Into<String>, looped: bool) -> Self {
        let last = recording.samples.last().map(|s| s.t).unwrap_or(0.0);
        let pass = secs(last + 1.0 / recording.rate_hz);
        ReplayArmband { recording, name: name.into(), looped, started: None, next: 0, pass, passes: 0 }
    }

    /// True when a non-looping replay has played every sample.
    pub fn finished(&self) -> bool {
        !self.looped && self.next >= self.recording.samples.len()
    }
}

impl Armband for ReplayArmband {
    fn info(&self) -> ArmbandInfo {
        let rate_hz = self.recording.rate_hz.round() as u32;
        let mode = match rate_hz {
            r if r <= 60 => EmgMode::Rectified50hz,
            r if r <= 150 => EmgMode::Scaled100hz,
            _ => EmgMode::Raw200hz,
        };
        let ipsilateral = self.recording.samples.first().is_some_and(|s| s.ipsilateral.is_some());
        ArmbandInfo { name: format!("replay of {}", self.name), mode, rate_hz, ipsilateral }
    }

    fn start(&mut self, now: Nanos) -> Result<(), DeviceError> {
        self.started = Some(now);
        self.next = 0;
        self.passes = 0;
        Ok(())
    }

    fn poll(&mut self, now: Nanos, out: &mut Vec<EmgSample>) -> Result<(), DeviceError> {
        let Some(mut start) = self.started else { return Ok(()) };
        let first = out.len();
        loop {
            let Some(s) = self.recording.samples.get(self.next) else {
                if self.looped && self.pass > 0 {
                    start += self.pass;
                    self.started = Some(start);
                    self.next = 0;
                    self.passes += 1;
                    continue;
                }
                // The file is played: from now on the stream is over, which is a fault to show,
                // not a silent armband.
                if out.len() == first {
                    return Err(DeviceError::Disconnected {
                        device: "armband",
                        detail: format!("the replay of {} reached its end", self.name),
                    });
                }
                return Ok(());
            };
            let t = start + secs(s.t);
            if t >= now {
                return Ok(()); // as the simulator: a sample due exactly at `now` comes next poll
            }
            let truth = crate::vocab::Intent::from_label(s.gt);
            out.push(EmgSample {
                t,
                emg: s.emg,
                ipsilateral: s.ipsilateral,
                replayed: Some(Replayed { truth, pass: self.passes }),
            });
            self.next += 1;
        }
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.started = None;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recording(n: usize) -> Recording {
        let rows = (0..n).map(|i| (((i / 25) % 3) as u8, 5.0 + i as f64 * 0.01, [i, 0, 0, 0, 0, 0, 0, 0]));
        Recording::parse(&crate::session::minimal_csv(rows)).unwrap()
    }

    #[test]
    fn plays_samples_at_their_recorded_times() {
        let mut band = ReplayArmband::new(recording(300), "r.csv", false);
        assert_eq!(band.info().rate_hz, 100);
        band.start(secs(10.0)).unwrap();
        let mut out = Vec::new();
        band.poll(secs(11.0), &mut out).unwrap();
        assert_eq!(out.len(), 100);
        assert_eq!(out[0].t, secs(10.0));
        assert_eq!(out[99].emg[0], 99.0);
        band.poll(secs(100.0), &mut out).unwrap();
        assert_eq!(out.len(), 300);
        assert!(band.finished());
        let err = band.poll(secs(101.0), &mut out).unwrap_err();
        assert!(err.to_string().contains("reached its end"), "the end of the file is said: {err}");
    }

    #[test]
    fn a_looped_replay_starts_over_without_overlap() {
        let mut band = ReplayArmband::new(recording(100), "r.csv", true);
        band.start(0).unwrap();
        let mut out = Vec::new();
        band.poll(secs(2.5), &mut out).unwrap();
        assert_eq!(out.len(), 250);
        assert!(out.windows(2).all(|w| w[1].t - w[0].t == secs(0.01)), "evenly spaced across the loop");
        assert_eq!(out[100].emg[0], 0.0, "the second pass starts with the first sample");
        let passes: Vec<u32> = [0, 99, 100, 199, 200, 249].iter().map(|i| out[*i].replayed.unwrap().pass).collect();
        assert_eq!(passes, [0, 0, 1, 1, 2, 2], "each sample says which pass it came from");
        let truth: Vec<u8> =
            [0, 25, 50, 75, 125].iter().map(|i| out[*i].replayed.unwrap().truth.unwrap().label()).collect();
        assert_eq!(truth, [0, 1, 2, 0, 1], "the file's own labels");
    }

    #[test]
    fn replays_a_real_lab_recording_when_the_shared_data_is_present() {
        let Some(path) = crate::files::shared_data("myhand/2023/2023_03_28_p7/p7_131.csv") else { return };
        let rec = Recording::read(&path).unwrap();
        assert!(rec.bad_rows.is_empty(), "{:?}", &rec.bad_rows[..rec.bad_rows.len().min(3)]);
        assert!((rec.rate_hz - 100.0).abs() < 1.0, "{}", rec.rate_hz);
        let n = rec.samples.len();
        let mut band = ReplayArmband::new(rec, "p7_131.csv", false);
        band.start(0).unwrap();
        let mut out = Vec::new();
        band.poll(secs(3600.0), &mut out).unwrap();
        assert_eq!(out.len(), n);
        assert!(out.iter().all(|s| s.emg.iter().all(|v| (0.0..=1000.0).contains(v))), "0–1000 scale");
    }
}
