//! The device check before a session: the devices of a profile running without recording, with
//! live levels, the measured rate, and a test of the orthosis through the safety layer.
//! A session may start only when every required stream is alive.

use super::Rig;
use super::armband::{ArmbandHealth, ArmbandInfo, EmgSample};
use super::orthosis::OrthosisStatus;
use crate::clock::{NANOS_PER_SEC, Nanos, SharedClock, as_secs};
use crate::vocab::{CHANNELS, MotorCommand, Verdict};
use std::collections::VecDeque;

/// The armband counts as silent after this long without a sample.
const SILENT: Nanos = NANOS_PER_SEC;

#[derive(Debug, Clone)]
pub struct CheckSnapshot {
    pub armband: ArmbandInfo,
    pub health: ArmbandHealth,
    /// Samples per second over the last second.
    pub measured_rate: f64,
    /// Mean level of each channel over the last second (the stream's own scale).
    pub levels: [f32; CHANNELS],
    pub orthosis: Option<OrthosisStatus>,
    pub orthosis_name: String,
    pub last_test: Option<String>,
    /// What stops a session from starting now; empty when it may start.
    pub problems: Vec<String>,
}

pub struct DeviceCheck {
    rig: Rig,
    clock: SharedClock,
    started: Nanos,
    recent: VecDeque<EmgSample>,
    buf: Vec<EmgSample>,
    last_error: Option<String>,
    last_test: Option<String>,
    orthosis_name: String,
}

impl DeviceCheck {
    pub fn start(mut rig: Rig, clock: SharedClock) -> anyhow::Result<DeviceCheck> {
        let now = clock.now();
        let orthosis_name = rig.orthosis.name();
        rig.armband.start(now)?;
        Ok(DeviceCheck {
            rig,
            clock,
            started: now,
            recent: VecDeque::new(),
            buf: Vec::new(),
            last_error: None,
            last_test: None,
            orthosis_name,
        })
    }

    pub fn tick(&mut self) {
        let now = self.clock.now();
        self.buf.clear();
        let polled = self.rig.pump(now).and_then(|_| self.rig.armband.poll(now, &mut self.buf));
        self.last_error =
            polled.err().map(|e| e.to_string()).or(self.last_error.take().filter(|_| self.buf.is_empty()));
        for s in &self.buf {
            self.rig.orthosis.armband_alive(s.t);
        }
        self.recent.extend(self.buf.drain(..));
        while self.recent.front().is_some_and(|s| s.t + NANOS_PER_SEC < now) {
            self.recent.pop_front();
        }
        self.rig.orthosis.tick(now);
    }

    /// Moves the orthosis (through the safety layer) so the OT sees it respond.
    pub fn test(&mut self, cmd: MotorCommand) {
        let now = self.clock.now();
        self.last_test = Some(match self.rig.orthosis.command(cmd, now) {
            Ok(Verdict::Sent { command }) => format!(
                "{}: sent",
                serde_json::to_value(command).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
            ),
            Ok(Verdict::Blocked { hazard }) => format!("refused: {}", hazard.describe()),
            Ok(other) => format!("{other:?}"),
            Err(e) => format!("failed: {e}"),
        });
    }

    /// Re-enables the motor after an emergency stop during the check.
    pub fn release(&mut self) {
        let now = self.clock.now();
        if let Err(e) = self.rig.orthosis.release(now) {
            self.last_test = Some(format!("failed: {e}"));
        }
    }

    pub fn snapshot(&self) -> CheckSnapshot {
        let now = self.clock.now();
        let n = self.recent.len().max(1) as f32;
        let mut levels = [0.0f32; CHANNELS];
        for s in &self.recent {
            for (l, v) in levels.iter_mut().zip(s.emg) {
                *l += v.abs() / n;
            }
        }
        let window = as_secs(now.saturating_sub(self.started).min(NANOS_PER_SEC)).max(1e-3);
        let info = self.rig.armband.info();
        let mut problems = Vec::new();
        let last = self.recent.back().map(|s| s.t);
        if last.is_none_or(|t| now.saturating_sub(t) > SILENT) {
            problems.push(format!("no data from the {} yet: check it is on, charged and in range", info.name));
        }
        if let Some(e) = &self.last_error {
            problems.push(e.clone());
        }
        for h in self.rig.orthosis.hazards() {
            problems.push(h.describe().to_owned());
        }
        CheckSnapshot {
            health: self.rig.armband.health(),
            measured_rate: self.recent.len() as f64 / window,
            levels,
            orthosis: self.rig.orthosis.status(),
            orthosis_name: self.orthosis_name.clone(),
            last_test: self.last_test.clone(),
            problems,
            armband: info,
        }
    }

    /// Ends the check, leaving the tendon where it is (a moving one is held).
    pub fn finish(mut self) {
        let now = self.clock.now();
        if self.rig.orthosis.status().is_some_and(|s| s.tendon.is_moving()) {
            let _ = self.rig.orthosis.command(MotorCommand::Hold, now);
        }
        let _ = self.rig.armband.stop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::VirtualClock;
    use crate::config::Library;
    use std::sync::Arc;

    fn check(devices: &str) -> (DeviceCheck, Arc<VirtualClock>) {
        let lib = Library::load(None).unwrap();
        let rig =
            Rig::from_profile(&lib.device(devices).unwrap().value, &lib.subject("S4").unwrap().value, 1, 1).unwrap();
        let clock = Arc::new(VirtualClock::new());
        (DeviceCheck::start(rig, clock.clone()).unwrap(), clock)
    }

    #[test]
    fn a_live_stream_may_start_a_session_and_the_rate_is_measured() {
        let (mut c, clock) = check("sim");
        for _ in 0..150 {
            clock.advance(NANOS_PER_SEC / 100);
            c.tick();
        }
        let s = c.snapshot();
        assert!(s.problems.is_empty(), "{:?}", s.problems);
        assert!((s.measured_rate - 100.0).abs() <= 2.0, "{}", s.measured_rate);
        assert!(s.levels.iter().all(|l| *l > 0.0));
    }

    #[test]
    fn the_myo_path_is_silent_until_it_streams() {
        let (mut c, clock) = check("myo-sim");
        c.tick();
        assert!(!c.snapshot().problems.is_empty(), "no session before the first sample");
        for _ in 0..150 {
            clock.advance(NANOS_PER_SEC / 100);
            c.tick();
        }
        let s = c.snapshot();
        assert!(s.problems.is_empty(), "{:?}", s.problems);
        assert_eq!((s.health.battery_percent, s.health.state.as_deref()), (Some(87), Some("streaming")));
        assert!((s.measured_rate - 100.0).abs() <= 5.0, "{}", s.measured_rate);
    }

    #[test]
    fn test_open_moves_the_orthosis_through_the_safety_layer() {
        let (mut c, clock) = check("sim");
        for _ in 0..10 {
            clock.advance(NANOS_PER_SEC / 100);
            c.tick();
        }
        c.test(MotorCommand::Open);
        for _ in 0..200 {
            clock.advance(NANOS_PER_SEC / 100);
            c.tick();
        }
        let s = c.snapshot();
        assert_eq!(s.last_test.as_deref(), Some("open: sent"));
        assert_eq!(s.orthosis.unwrap().motor_position, 1.0);
    }
}
