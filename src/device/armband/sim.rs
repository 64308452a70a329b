//! Minimal simulated subject and armband: per-intent amplitude patterns over 8 channels, reached
//! after a reaction delay through a first-order ramp, with multiplicative noise. Deterministic for
//! a seed. (The realistic simulator replaces the subject model, not this interface.)

use super::{Armband, ArmbandInfo, CHANNELS, EmgSample};
use crate::clock::{NANOS_PER_SEC, Nanos, as_secs, secs};
use crate::config::profile::{EmgMode, SimSubjectParams};
use crate::device::{CueListener, DeviceError};
use crate::intent::Intent;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, Mutex};

pub struct SimSubject {
    params: SimSubjectParams,
    rng: ChaCha8Rng,
    /// (intent, time the muscles start responding)
    target: (Intent, Nanos),
    previous: Intent,
    /// Activation of open / close at the last sample, 0..1.
    activation: [f64; 2],
    last_t: Nanos,
}

impl SimSubject {
    pub fn new(params: &SimSubjectParams, seed: u64) -> Self {
        SimSubject {
            params: params.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            target: (Intent::Relax, 0),
            previous: Intent::Relax,
            activation: [0.0; 2],
            last_t: 0,
        }
    }

    /// EMG on the 0–1000 scale at time `t` (called with increasing `t`).
    pub fn sample(&mut self, t: Nanos) -> [f32; CHANNELS] {
        let dt = as_secs(t.saturating_sub(self.last_t));
        self.last_t = t;
        let intent = if t >= self.target.1 { self.target.0 } else { self.previous };
        let goal = match intent {
            Intent::Relax => [0.0, 0.0],
            Intent::Open => [1.0, 0.0],
            Intent::Close => [0.0, 1.0],
        };
        let k = 1.0 - (-dt / self.params.ramp_s).exp();
        for (a, g) in self.activation.iter_mut().zip(goal) {
            *a += (g - *a) * k;
        }
        let mut out = [0.0f32; CHANNELS];
        for (ch, v) in out.iter_mut().enumerate() {
            let level = self.params.rest_level
                + self.activation[0] * self.params.open_pattern[ch]
                + self.activation[1] * self.params.close_pattern[ch];
            let noisy = level * (1.0 + self.params.noise * self.rng.random_range(-1.0..1.0));
            *v = noisy.clamp(0.0, 1000.0).round() as f32;
        }
        out
    }
}

impl CueListener for SimSubject {
    fn on_cue(&mut self, intent: Intent, at: Nanos) {
        self.previous = if self.last_t >= self.target.1 { self.target.0 } else { self.previous };
        self.target = (intent, at + secs(self.params.reaction_delay_s));
    }
}

pub struct SimArmband {
    subject: Arc<Mutex<SimSubject>>,
    mode: EmgMode,
    next: Option<Nanos>,
    period: Nanos,
}

impl SimArmband {
    pub fn new(subject: Arc<Mutex<SimSubject>>, mode: EmgMode) -> Self {
        let period = NANOS_PER_SEC / mode.rate_hz() as u64;
        SimArmband { subject, mode, next: None, period }
    }
}

impl Armband for SimArmband {
    fn info(&self) -> ArmbandInfo {
        ArmbandInfo { name: "simulated armband".into(), mode: self.mode, rate_hz: self.mode.rate_hz() }
    }

    fn start(&mut self, now: Nanos) -> Result<(), DeviceError> {
        self.next = Some(now);
        Ok(())
    }

    fn poll(&mut self, now: Nanos, out: &mut Vec<EmgSample>) -> Result<(), DeviceError> {
        let Some(mut t) = self.next else {
            return Ok(());
        };
        let mut subject = self.subject.lock().expect("subject lock");
        // A sample due exactly at `now` is left for the next poll, after whatever the engine does
        // at `now` (a recording that starts at `now` then includes it).
        while t < now {
            let scaled = subject.sample(t);
            let emg = match self.mode {
                EmgMode::Scaled100hz | EmgMode::Rectified50hz => scaled,
                // Raw int8: a zero-mean signal whose envelope follows the scaled level.
                EmgMode::Raw200hz => scaled.map(|v| {
                    let sign = if (t / self.period) % 2 == 0 { 1.0 } else { -1.0 };
                    (sign * v * 0.127).clamp(-128.0, 127.0).round()
                }),
            };
            out.push(EmgSample { t, emg });
            t += self.period;
        }
        self.next = Some(t);
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.next = None;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn band(seed: u64) -> (Arc<Mutex<SimSubject>>, SimArmband) {
        let s = Arc::new(Mutex::new(SimSubject::new(&SimSubjectParams::default(), seed)));
        let b = SimArmband::new(s.clone(), EmgMode::Scaled100hz);
        (s, b)
    }

    fn mean(samples: &[EmgSample], ch: usize) -> f32 {
        samples.iter().map(|s| s.emg[ch]).sum::<f32>() / samples.len() as f32
    }

    #[test]
    fn streams_100hz_and_responds_to_cues_after_the_reaction_delay() {
        let (subject, mut band) = band(7);
        band.start(0).unwrap();
        let mut rest = Vec::new();
        band.poll(secs(2.0), &mut rest).unwrap();
        assert_eq!(rest.len(), 200);
        subject.lock().unwrap().on_cue(Intent::Open, secs(2.0));
        let mut early = Vec::new();
        band.poll(secs(2.4), &mut early).unwrap(); // within the 0.5 s delay
        let mut open = Vec::new();
        band.poll(secs(5.0), &mut open).unwrap();
        // Channel 2 carries the open pattern (220 above rest).
        assert!(mean(&early, 2) < 45.0, "no response before the delay: {}", mean(&early, 2));
        assert!(mean(&open[100..], 2) > 200.0, "open raises the extensor channel: {}", mean(&open[100..], 2));
        assert!(mean(&open[100..], 2) > 2.5 * mean(&open[100..], 5), "far more than the flexor channel");
    }

    #[test]
    fn is_deterministic_for_a_seed() {
        let run = |seed| {
            let (_, mut b) = band(seed);
            b.start(0).unwrap();
            let mut v = Vec::new();
            b.poll(secs(1.0), &mut v).unwrap();
            v
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
