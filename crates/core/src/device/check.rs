//! The device check before a session: the devices of a profile running without recording, with
//! live levels, the measured rate, and a test of the orthosis through the safety layer.
//! A session may start only when every required stream is alive.

use super::Rig;
use super::armband::{ArmbandHealth, ArmbandInfo, EmgSample};
use super::orthosis::OrthosisStatus;
use crate::clock::{NANOS_PER_SEC, Nanos, SharedClock, as_secs};
use crate::signal::shift::{BandCheck, Patterns};
use crate::vocab::{CHANNELS, Intent, MotorCommand, Verdict};
use std::collections::VecDeque;

/// The armband counts as silent after this long without a sample.
const SILENT: Nanos = NANOS_PER_SEC;

/// The band's calibration round: one relax–open–relax–close round, 3 s a cue, cued on the
/// screen. The first second of each cue is left out of the patterns (the subject's reaction).
pub const CALIBRATION: [Intent; 4] = [Intent::Relax, Intent::Open, Intent::Relax, Intent::Close];
pub const CALIBRATION_CUE_S: f64 = 3.0;
const REACTION_S: f64 = 1.0;

/// What the screen tells the subject during a cue of the round.
pub fn calibration_instruction(intent: Intent) -> &'static str {
    match intent {
        Intent::Relax => "RELAX",
        Intent::Open => "OPEN your hand",
        Intent::Close => "CLOSE your hand",
    }
}

/// A calibration round in progress.
struct Round {
    started: Nanos,
    rows: Vec<([f32; CHANNELS], u8)>,
    cue: Option<usize>,
}

impl Round {
    /// The cue at `t` and how far into it, `None` once the round is over.
    fn cue_at(&self, t: Nanos) -> Option<(usize, f64)> {
        let s = as_secs(t.saturating_sub(self.started));
        let k = (s / CALIBRATION_CUE_S) as usize;
        (k < CALIBRATION.len()).then_some((k, s - k as f64 * CALIBRATION_CUE_S))
    }
}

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
    /// The motor is held: the stop latched in the safety layer (at once, before the device's
    /// next status says so), or the device reports it disabled.
    pub motor_held: bool,
    /// What stops a session from starting now; empty when it may start.
    pub problems: Vec<String>,
    /// The calibration round's cue now and the seconds left in it, while one runs.
    pub calibration: Option<(Intent, f64)>,
    /// What the last calibration round found ("band turned about 1 electrode clockwise").
    pub band: Option<String>,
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
    /// The subject's band reference (an earlier session's round) and where it came from.
    reference: Option<(Patterns, String)>,
    round: Option<Round>,
    band: Option<BandCheck>,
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
            reference: None,
            round: None,
            band: None,
        })
    }

    /// The subject's band reference, for the calibration round to compare with.
    pub fn with_reference(mut self, reference: Option<(Patterns, String)>) -> DeviceCheck {
        self.reference = reference;
        self
    }

    /// Starts the band's calibration round (again, if one ran).
    pub fn calibrate(&mut self) {
        self.round = Some(Round { started: self.clock.now(), rows: Vec::new(), cue: None });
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
        self.calibration_tick(now);
        self.recent.extend(self.buf.drain(..));
        while self.recent.front().is_some_and(|s| s.t + NANOS_PER_SEC < now) {
            self.recent.pop_front();
        }
        self.rig.orthosis.tick(now);
    }

    /// Labels this tick's samples by the round's cue, cues the (simulated) subject, and ends the
    /// round with its estimate.
    fn calibration_tick(&mut self, now: Nanos) {
        let Some(round) = self.round.as_mut() else { return };
        for s in &self.buf {
            if let Some((k, into)) = round.cue_at(s.t)
                && into >= REACTION_S
            {
                round.rows.push((s.emg, CALIBRATION[k].label()));
            }
        }
        match round.cue_at(now) {
            Some((k, _)) if round.cue != Some(k) => {
                round.cue = Some(k);
                self.rig.subject(|s| s.on_cue(CALIBRATION[k], now));
            }
            Some(_) => {}
            None => {
                let round = self.round.take().expect("a round");
                self.rig.subject(|s| s.on_cue(Intent::Relax, now));
                let patterns = Patterns::of(round.rows.iter().map(|(e, l)| (e, *l)));
                let reference = self.reference.as_ref().map(|(p, from)| (p, from.as_str()));
                self.band = Some(BandCheck::of(patterns, reference));
            }
        }
    }

    /// What the last calibration round found, to store with the session.
    pub fn band(&self) -> Option<&BandCheck> {
        self.band.as_ref()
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
        // Said once it did something: a refusal from before the release no longer holds.
        match self.rig.orthosis.release(now) {
            Ok(true) => self.last_test = Some("released: the motor is enabled again".into()),
            Ok(false) => {}
            Err(e) => self.last_test = Some(format!("failed: {e}")),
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
        let orthosis = self.rig.orthosis.status();
        CheckSnapshot {
            motor_held: self.rig.orthosis.emergency_stopped() || orthosis.is_some_and(|o| !o.motor_enabled),
            health: self.rig.armband.health(),
            measured_rate: self.recent.len() as f64 / window,
            levels,
            orthosis,
            orthosis_name: self.orthosis_name.clone(),
            last_test: self.last_test.clone(),
            problems,
            armband: info,
            calibration: self
                .round
                .as_ref()
                .and_then(|r| r.cue_at(now))
                .map(|(k, into)| (CALIBRATION[k], (CALIBRATION_CUE_S - into).max(0.0))),
            band: self.band.as_ref().map(|b| b.said.clone()),
        }
    }

    /// Ends the check, leaving the tendon where it is (a moving one is held); the band's check
    /// for the session, if a round ran.
    pub fn finish(mut self) -> Option<BandCheck> {
        let now = self.clock.now();
        if self.rig.orthosis.status().is_some_and(|s| s.tendon.is_moving()) {
            let _ = self.rig.orthosis.command(MotorCommand::Hold, now);
        }
        let _ = self.rig.armband.stop();
        self.band.take()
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

    fn run(c: &mut DeviceCheck, clock: &VirtualClock, seconds: f64) {
        for _ in 0..(seconds * 100.0) as usize {
            clock.advance(NANOS_PER_SEC / 100);
            c.tick();
        }
    }

    #[test]
    fn a_calibration_round_cues_the_subject_and_finds_a_turned_band_against_the_reference() {
        let (mut c, clock) = check("sim");
        run(&mut c, &clock, 1.0);
        c.calibrate();
        run(&mut c, &clock, 4.0);
        assert_eq!(c.snapshot().calibration.map(|(i, _)| i), Some(Intent::Open), "the second cue");
        run(&mut c, &clock, 9.0);
        let first = c.snapshot();
        assert_eq!(first.calibration, None, "the round is over");
        assert!(first.band.as_deref().is_some_and(|b| b.contains("this round is the reference")), "{:?}", first.band);
        let reference = c.band().unwrap().patterns.clone();
        assert!(reference.means.iter().all(Option::is_some), "every intent seen");

        // The same band against its own round: where it was.
        let mut c = c.with_reference(Some((reference.clone(), "S4/2026-12-20_1".into())));
        c.calibrate();
        run(&mut c, &clock, 12.5);
        let same = c.band().unwrap().clone();
        assert!(same.said.starts_with("band where it was"), "{}", same.said);
        assert!(same.said.contains("S4/2026-12-20_1"));

        // A reference taken with the band two electrodes the other way: turned by two now.
        let turned = Patterns {
            means: reference.means.map(|m| {
                m.map(|m| {
                    let f: [f32; CHANNELS] = std::array::from_fn(|c| m[c] as f32);
                    crate::signal::shift::rotate(&f, -2.0).map(f64::from)
                })
            }),
        };
        let mut c = c.with_reference(Some((turned, "S4/2026-12-20_1".into())));
        c.calibrate();
        run(&mut c, &clock, 12.5);
        let band = c.finish().expect("stored with the session");
        let r = band.rotation.expect("estimated");
        assert!((r.electrodes - 2.0).abs() <= 0.3, "{r:?}");
        assert!(band.said.contains("clockwise"), "{}", band.said);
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

    #[test]
    fn a_release_in_the_check_replaces_the_refusal_said_while_stopped() {
        let (mut c, clock) = check("sim");
        run(&mut c, &clock, 0.1);
        c.test(MotorCommand::Stop);
        c.test(MotorCommand::Open);
        let stopped = c.snapshot();
        assert!(stopped.last_test.as_deref().is_some_and(|t| t.starts_with("refused")), "{:?}", stopped.last_test);
        assert!(stopped.motor_held);
        c.release();
        let released = c.snapshot();
        assert_eq!(released.last_test.as_deref(), Some("released: the motor is enabled again"));
        assert!(!released.motor_held);
        c.test(MotorCommand::Open);
        assert_eq!(c.snapshot().last_test.as_deref(), Some("open: sent"));
    }
}
