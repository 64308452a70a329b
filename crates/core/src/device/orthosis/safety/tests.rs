use super::*;
use crate::device::orthosis::TendonState;
use crate::device::orthosis::sim::SimOrthosis;
use std::sync::{Arc, Mutex};

const MS: Nanos = 1_000_000;

/// Wraps the simulated tendon and records every command; can fall silent or fail.
#[derive(Clone, Default)]
struct Probe {
    commands: Arc<Mutex<Vec<(MotorCommand, Nanos)>>>,
    silent_from: Arc<Mutex<Option<Nanos>>>,
    failing: Arc<Mutex<bool>>,
    /// The device misses stop commands (a lost line, a busy controller).
    deaf_to_stop: Arc<Mutex<bool>>,
}

struct Probed {
    inner: SimOrthosis,
    probe: Probe,
}

impl Orthosis for Probed {
    fn name(&self) -> String {
        "probe".into()
    }
    fn command(&mut self, cmd: MotorCommand, now: Nanos) -> Result<(), DeviceError> {
        if *self.probe.failing.lock().unwrap() {
            return Err(DeviceError::Disconnected { device: "orthosis", detail: "unplugged".into() });
        }
        self.probe.commands.lock().unwrap().push((cmd, now));
        if cmd == MotorCommand::Stop && *self.probe.deaf_to_stop.lock().unwrap() {
            return Ok(());
        }
        self.inner.command(cmd, now)
    }
    fn set_motor_enabled(&mut self, enabled: bool, now: Nanos) -> Result<(), DeviceError> {
        self.inner.set_motor_enabled(enabled, now)
    }
    fn set_feedback(&mut self, open: f32, close: f32, now: Nanos) -> Result<(), DeviceError> {
        self.inner.set_feedback(open, close, now)
    }
    fn poll(&mut self, now: Nanos) -> Result<OrthosisStatus, DeviceError> {
        if *self.probe.failing.lock().unwrap() {
            return Err(DeviceError::Disconnected { device: "orthosis", detail: "unplugged".into() });
        }
        let mut s = self.inner.poll(now)?;
        if let Some(t) = *self.probe.silent_from.lock().unwrap() {
            s.last_report = t.min(now); // the device stopped reporting at t
        }
        Ok(s)
    }
}

fn guard() -> (SafetyGuard, Probe) {
    let probe = Probe::default();
    let o = Probed { inner: SimOrthosis::new(1.0), probe: probe.clone() };
    (SafetyGuard::new(Box::new(o), SafetyConfig::default()), probe)
}

fn sent(p: &Probe) -> Vec<MotorCommand> {
    p.commands.lock().unwrap().iter().map(|(c, _)| *c).collect()
}

#[test]
fn a_hold_follows_a_motion_whatever_the_last_status_said() {
    let (mut g, p) = guard();
    assert_eq!(g.hold(0).unwrap(), None, "nothing moved: nothing to hold");
    g.poll(10 * MS).unwrap();
    g.decide(Intent::Open, 20 * MS).unwrap();
    // The status polled before the decision says still; the open just sent may be under way.
    assert!(!g.status().unwrap().tendon.is_moving());
    assert_eq!(g.hold(30 * MS).unwrap(), Some(Verdict::Sent { command: MotorCommand::Hold }));
    assert_eq!(g.hold(40 * MS).unwrap(), None, "held already");
    assert_eq!(sent(&p), vec![MotorCommand::Open, MotorCommand::Hold]);
}

#[test]
fn relax_never_moves_the_motor() {
    let (mut g, p) = guard();
    for i in 0..50 {
        assert_eq!(g.decide(Intent::Relax, i * 200 * MS).unwrap(), Verdict::NoChange);
    }
    assert!(sent(&p).is_empty());
    g.decide(Intent::Open, 10_000 * MS).unwrap();
    g.decide(Intent::Relax, 10_200 * MS).unwrap();
    assert_eq!(sent(&p), vec![MotorCommand::Open], "relax after open sends nothing");
}

#[test]
fn emergency_stop_cuts_the_motor_at_once_and_latches() {
    let (mut g, p) = guard();
    g.decide(Intent::Open, 0).unwrap();
    g.emergency_stop(100 * MS).unwrap();
    assert_eq!(sent(&p).last(), Some(&MotorCommand::Stop));
    let (status, _) = g.tick(100 * MS);
    assert_eq!(status.unwrap().tendon, TendonState::Stopped);
    // Nothing gets through while latched: neither decisions nor protocol commands.
    assert_eq!(g.decide(Intent::Close, 1000 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::EmergencyStop });
    assert_eq!(g.command(MotorCommand::Open, 1000 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::EmergencyStop });
    assert_eq!(sent(&p), vec![MotorCommand::Open, MotorCommand::Stop]);
    assert!(g.release(2000 * MS).unwrap());
    assert_eq!(g.decide(Intent::Close, 2200 * MS).unwrap(), Verdict::Sent { command: MotorCommand::Close });
}

#[test]
fn commands_are_rate_limited_and_an_opposing_intent_countermands() {
    let (mut g, p) = guard();
    assert_eq!(g.decide(Intent::Open, 0).unwrap(), Verdict::Sent { command: MotorCommand::Open });
    assert_eq!(g.decide(Intent::Open, 200 * MS).unwrap(), Verdict::NoChange, "the same intent again is not re-sent");
    assert_eq!(g.decide(Intent::Close, 100 * MS).unwrap(), Verdict::RateLimited, "faster than 5 Hz");
    assert_eq!(g.decide(Intent::Close, 200 * MS).unwrap(), Verdict::Sent { command: MotorCommand::Close });
    let (status, _) = g.tick(300 * MS);
    assert_eq!(status.unwrap().tendon, TendonState::Releasing, "the close countermanded the opening mid-way");
    assert_eq!(sent(&p), vec![MotorCommand::Open, MotorCommand::Close]);
}

#[test]
fn a_silent_armband_holds_the_motor_and_raises_one_alarm() {
    let (mut g, p) = guard();
    g.armband_alive(0);
    g.decide(Intent::Open, 0).unwrap();
    let mut raised = Vec::new();
    for t in (10..1000).step_by(10) {
        if t < 400 {
            g.armband_alive(t * MS);
        }
        raised.extend(g.tick(t * MS).1);
    }
    assert_eq!(raised, vec![AlarmChange { hazard: Hazard::ArmbandStale, raised: true }], "raised once");
    let held_at = p.commands.lock().unwrap().iter().find(|(c, _)| *c == MotorCommand::Hold).map(|(_, t)| *t).unwrap();
    assert!(held_at <= 400 * MS + 500 * MS + 10 * MS, "held within a tick of the 500 ms timeout: {held_at}");
    let (status, _) = g.tick(1000 * MS);
    assert_eq!(status.unwrap().tendon, TendonState::Holding);
    assert_eq!(g.decide(Intent::Close, 1000 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::ArmbandStale });
    // Fresh data clears the alarm but does not restart any motion by itself.
    g.armband_alive(1010 * MS);
    let (_, changes) = g.tick(1010 * MS);
    assert_eq!(changes, vec![AlarmChange { hazard: Hazard::ArmbandStale, raised: false }]);
    assert_eq!(sent(&p).last(), Some(&MotorCommand::Hold));
    assert_eq!(g.decide(Intent::Close, 1200 * MS).unwrap(), Verdict::Sent { command: MotorCommand::Close });
}

#[test]
fn stale_decisions_hold_the_motor_only_in_closed_loop() {
    let (mut g, p) = guard();
    for t in (0..3000).step_by(10) {
        g.armband_alive(t * MS);
        g.tick(t * MS);
    }
    assert!(g.hazards().is_empty(), "without closed loop no decisions are expected");
    g.set_closed_loop(true, 3000 * MS);
    g.decide(Intent::Open, 3000 * MS).unwrap();
    let mut changes = Vec::new();
    for t in (3010..4000).step_by(10) {
        g.armband_alive(t * MS);
        changes.extend(g.tick(t * MS).1);
    }
    assert_eq!(changes, vec![AlarmChange { hazard: Hazard::DecisionsStale, raised: true }]);
    assert_eq!(sent(&p), vec![MotorCommand::Open, MotorCommand::Hold]);
    g.set_closed_loop(false, 4000 * MS);
    assert!(g.hazards().is_empty());
}

#[test]
fn a_missed_heartbeat_holds_the_motor() {
    let (mut g, p) = guard();
    g.decide(Intent::Open, 0).unwrap();
    *p.silent_from.lock().unwrap() = Some(100 * MS);
    let mut changes = Vec::new();
    for t in (10..700).step_by(10) {
        g.armband_alive(t * MS); // only the orthosis falls silent
        changes.extend(g.tick(t * MS).1);
    }
    assert_eq!(changes, vec![AlarmChange { hazard: Hazard::HeartbeatLost, raised: true }]);
    let hold = p.commands.lock().unwrap().iter().find(|(c, _)| *c == MotorCommand::Hold).map(|(_, t)| *t);
    assert_eq!(hold, Some(610 * MS), "the first tick after 500 ms of silence");
}

#[test]
fn a_device_error_is_an_alarm_and_blocks_commands() {
    let (mut g, p) = guard();
    *p.failing.lock().unwrap() = true;
    assert!(g.decide(Intent::Open, 0).is_err());
    let (_, changes) = g.tick(10 * MS);
    assert!(
        changes.contains(&AlarmChange { hazard: Hazard::DeviceError, raised: true })
            || g.hazards().contains(&Hazard::DeviceError)
    );
    assert_eq!(g.command(MotorCommand::Open, 20 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::DeviceError });
    *p.failing.lock().unwrap() = false;
    g.tick(30 * MS);
    assert!(!g.hazards().contains(&Hazard::DeviceError), "reconnected");
}

#[test]
fn a_stop_the_device_missed_is_sent_again_until_the_motor_is_off() {
    let (mut g, p) = guard();
    g.decide(Intent::Open, 0).unwrap();
    *p.deaf_to_stop.lock().unwrap() = true;
    g.emergency_stop(10 * MS).unwrap();
    for t in (20..500).step_by(10) {
        g.tick(t * MS);
    }
    let stops = sent(&p).iter().filter(|c| **c == MotorCommand::Stop).count();
    assert!(stops >= 4, "resent about every 100 ms while the device still reports the motor on: {stops}");
    *p.deaf_to_stop.lock().unwrap() = false;
    for t in (500..1000).step_by(10) {
        g.tick(t * MS);
    }
    let after = sent(&p).iter().filter(|c| **c == MotorCommand::Stop).count();
    assert!(after <= stops + 1, "no more once it took");
    assert!(!g.status().unwrap().motor_enabled);
}

#[test]
fn a_motor_found_disabled_blocks_commands_until_enabled() {
    // As after a stop in another session: the device is latched, this guard never stopped it.
    let mut inner = SimOrthosis::new(1.0);
    inner.set_motor_enabled(false, 0).unwrap();
    let mut g = SafetyGuard::new(Box::new(Probed { inner, probe: Probe::default() }), SafetyConfig::default());
    let (_, changes) = g.tick(10 * MS);
    assert_eq!(changes, vec![AlarmChange { hazard: Hazard::MotorDisabled, raised: true }]);
    assert_eq!(g.decide(Intent::Open, 20 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::MotorDisabled });
    assert!(g.release(30 * MS).unwrap(), "enable clears it");
    g.tick(40 * MS);
    assert_eq!(g.decide(Intent::Open, 50 * MS).unwrap(), Verdict::Sent { command: MotorCommand::Open });
}

#[test]
fn a_heartbeat_timeout_beyond_the_clock_saturates() {
    let c = SafetyConfig::new(u64::MAX, 5.0);
    assert_eq!(c.heartbeat_timeout, Nanos::MAX);
    assert_eq!(SafetyConfig::new(500, 5.0).heartbeat_timeout, 500 * MS);
}

#[test]
fn a_band_that_never_sends_a_sample_raises_the_stale_alarm_and_blocks_motion() {
    let (mut g, p) = guard();
    let mut raised = Vec::new();
    for t in (0..800).step_by(10) {
        raised.extend(g.tick(t * MS).1);
    }
    assert_eq!(raised, vec![AlarmChange { hazard: Hazard::ArmbandStale, raised: true }]);
    assert_eq!(g.decide(Intent::Open, 800 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::ArmbandStale });
    assert_eq!(g.command(MotorCommand::Close, 800 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::ArmbandStale });
    assert!(!sent(&p).iter().any(|c| matches!(c, MotorCommand::Open | MotorCommand::Close)), "{:?}", sent(&p));
    // The first sample clears the alarm; it never restarts a motion by itself.
    g.armband_alive(810 * MS);
    let (_, changes) = g.tick(820 * MS);
    assert_eq!(changes, vec![AlarmChange { hazard: Hazard::ArmbandStale, raised: false }]);
    assert!(!sent(&p).iter().any(|c| matches!(c, MotorCommand::Open | MotorCommand::Close)));
}

#[test]
fn a_hold_that_fails_after_an_alarm_is_an_alarm_and_the_motion_still_counts_as_moving() {
    let (mut g, p) = guard();
    g.armband_alive(0);
    g.decide(Intent::Open, 0).unwrap();
    g.tick(10 * MS);
    *p.failing.lock().unwrap() = true;
    let mut raised = Vec::new();
    for t in (20..700).step_by(10) {
        raised.extend(g.tick(t * MS).1.into_iter().filter(|c| c.raised).map(|c| c.hazard));
    }
    assert!(raised.contains(&Hazard::ArmbandStale) && raised.contains(&Hazard::DeviceError), "{raised:?}");
    assert_eq!(g.last_command().map(|(c, _)| c), Some(MotorCommand::Open), "no hold reached the device");
    // When the device answers again, the next hold is sent: the open was never held.
    *p.failing.lock().unwrap() = false;
    g.tick(700 * MS);
    assert_eq!(
        g.hold(710 * MS).unwrap(),
        Some(Verdict::Sent { command: MotorCommand::Hold }),
        "a hold passes any hazard"
    );
    assert_eq!(g.decide(Intent::Close, 720 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::ArmbandStale });
}

#[test]
fn an_emergency_stop_that_does_not_reach_the_orthosis_stays_latched_and_nothing_moves_until_release() {
    let (mut g, p) = guard();
    g.armband_alive(0);
    g.decide(Intent::Open, 0).unwrap();
    *p.failing.lock().unwrap() = true;
    assert!(g.emergency_stop(50 * MS).is_err(), "the failure is reported to the caller");
    assert!(g.emergency_stopped(), "latched all the same");
    *p.failing.lock().unwrap() = false;
    for t in (60..400).step_by(10) {
        g.armband_alive(t * MS);
        g.tick(t * MS);
    }
    assert_eq!(sent(&p).last(), Some(&MotorCommand::Stop), "the stop is sent again once the device answers");
    assert_eq!(g.decide(Intent::Close, 400 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::EmergencyStop });
    assert_eq!(g.command(MotorCommand::Open, 400 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::EmergencyStop });
    assert!(g.release(500 * MS).unwrap());
    assert_eq!(g.decide(Intent::Close, 700 * MS).unwrap(), Verdict::Sent { command: MotorCommand::Close });
}

mod property {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug, Clone)]
    enum Op {
        Decide(u8),
        Command(u8),
        Tick,
        Stop,
        Release,
        Band,
        Fail(bool),
        Silence,
        ClosedLoop(bool),
        Hold,
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            3 => (0u8..3).prop_map(Op::Decide),
            2 => (0u8..4).prop_map(Op::Command),
            4 => Just(Op::Tick),
            1 => Just(Op::Stop),
            1 => Just(Op::Release),
            4 => Just(Op::Band),
            1 => any::<bool>().prop_map(Op::Fail),
            1 => Just(Op::Silence),
            1 => any::<bool>().prop_map(Op::ClosedLoop),
            1 => Just(Op::Hold),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        /// Random decide / command / tick / stop / release sequences on a device that fails and
        /// falls silent, with gaps of up to a second: no open or close reaches the device while a
        /// hazard or the emergency stop is in force.
        #[test]
        fn no_motion_reaches_the_device_while_a_hazard_or_the_stop_is_active(
            steps in proptest::collection::vec((op(), 1u64..1000), 1..200)
        ) {
            let (mut g, p) = guard();
            let mut now: Nanos = 0;
            for (op, gap_ms) in steps {
                now += gap_ms * MS;
                let before = p.commands.lock().unwrap().len();
                let mut blocking: Vec<Hazard> = g.hazards().to_vec();
                if matches!(op, Op::Decide(_)) {
                    // A fresh decision is what ends stale decisions.
                    blocking.retain(|h| *h != Hazard::DecisionsStale);
                }
                let stopped = g.emergency_stopped();
                let intent = |k: u8| Intent::ALL[k as usize];
                let command = |k: u8| [MotorCommand::Open, MotorCommand::Close, MotorCommand::Hold, MotorCommand::Stop][k as usize];
                match op {
                    Op::Decide(k) => { let _ = g.decide(intent(k), now); }
                    Op::Command(k) => { let _ = g.command(command(k), now); }
                    Op::Tick => { g.tick(now); }
                    Op::Stop => { let _ = g.emergency_stop(now); }
                    Op::Release => { let _ = g.release(now); }
                    Op::Band => g.armband_alive(now),
                    Op::Fail(on) => *p.failing.lock().unwrap() = on,
                    Op::Silence => *p.silent_from.lock().unwrap() = Some(now),
                    Op::ClosedLoop(on) => g.set_closed_loop(on, now),
                    Op::Hold => { let _ = g.hold(now); }
                }
                let new: Vec<MotorCommand> = p.commands.lock().unwrap()[before..].iter().map(|(c, _)| *c).collect();
                let moved = new.iter().any(|c| matches!(c, MotorCommand::Open | MotorCommand::Close));
                prop_assert!(!(moved && (stopped || !blocking.is_empty())),
                    "{op:?} at {now} sent {new:?} with the stop {stopped} and hazards {blocking:?}");
                prop_assert!(!(moved && matches!(op, Op::Tick | Op::Release | Op::Hold | Op::Band)), "{op:?} sent {new:?}");
                if let Op::Decide(0) = op {
                    prop_assert!(new.is_empty(), "relax sent {new:?}");
                }
            }
        }
    }
}

#[test]
fn rest_releases_the_tendon_and_a_silent_armband_no_longer_holds_it_half_way() {
    let (mut g, p) = guard();
    g.armband_alive(0);
    g.decide(Intent::Open, 0).unwrap();
    for t in (10..1200).step_by(10) {
        g.armband_alive(t * MS);
        g.tick(t * MS);
    }
    assert_eq!(g.status().unwrap().tendon, TendonState::Open);
    // The session ends: the armband is stopped, the hand goes to rest.
    assert_eq!(g.rest(1200 * MS).unwrap(), Verdict::Sent { command: MotorCommand::Close });
    let mut raised = Vec::new();
    for t in (1210..3000).step_by(10) {
        raised.extend(g.tick(t * MS).1);
    }
    assert!(raised.is_empty(), "no alarm after the end: {raised:?}");
    assert_eq!(g.status().unwrap().tendon, TendonState::Released, "released all the way");
    assert_eq!(g.status().unwrap().motor_position, 0.0);
    assert_eq!(sent(&p), vec![MotorCommand::Open, MotorCommand::Close]);
    assert_eq!(g.rest(3000 * MS).unwrap(), Verdict::NoChange, "at rest already");
}

#[test]
fn rest_never_moves_a_stopped_or_silent_orthosis() {
    let (mut g, p) = guard();
    g.decide(Intent::Open, 0).unwrap();
    g.emergency_stop(300 * MS).unwrap();
    assert_eq!(g.rest(400 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::EmergencyStop });
    assert_eq!(sent(&p), vec![MotorCommand::Open, MotorCommand::Stop]);

    let (mut g, p) = guard();
    g.decide(Intent::Open, 0).unwrap();
    *p.silent_from.lock().unwrap() = Some(100 * MS);
    for t in (10..1000).step_by(10) {
        g.armband_alive(t * MS);
        g.tick(t * MS);
    }
    assert_eq!(g.rest(1000 * MS).unwrap(), Verdict::Blocked { hazard: Hazard::HeartbeatLost });
    assert!(!sent(&p).contains(&MotorCommand::Close), "{:?}", sent(&p));
}
