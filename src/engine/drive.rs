//! One loop drives every session: the console's keys and headless's script are both an
//! [`ActionSource`], the console's snapshot and headless's progress lines both a [`Sink`]
//! (trippy's modes: one engine, several ways in and out).

use super::{Engine, EngineAction};
use crate::clock::{Clock, NANOS_PER_SEC};
use crate::device::Rig;
use crate::session::SessionMeta;
use std::path::PathBuf;

/// Control loop period: 10 ms, one sample at 100 Hz.
pub const TICK: u64 = NANOS_PER_SEC / 100;

/// Where the operator's actions come from.
pub trait ActionSource {
    /// The next action to take now, if any. It is asked again after each action is handled,
    /// so each decision sees the engine as the previous action left it; an action that fails
    /// leaves the rest where they were (a console's keys stay in their channel).
    fn next_action(&mut self, engine: &Engine) -> Option<EngineAction>;

    /// What to do after a tick: a script that can no longer go on ends the session here.
    fn after_tick(&mut self, _engine: &Engine) -> Vec<EngineAction> {
        Vec::new()
    }

    /// Whether actions are taken after the wait, right before the tick: a console's keys, so
    /// a stop pressed while the loop waited reaches the orthosis before that tick's commands.
    /// A script's are taken before the wait, at the instant its triggers held.
    fn right_before_tick(&self) -> bool {
        false
    }

    /// Whether a background job is waited for before time moves on. On the virtual clock a
    /// script's run is then the same every time; a console never waits (the engine thread keeps
    /// serving the emergency stop).
    fn waits_for_jobs(&self) -> bool {
        false
    }
}

/// Who watches the session as it runs.
pub trait Sink {
    /// Called after every tick.
    fn ticked(&mut self, engine: &Engine);
}

/// A session driven to its end, closed, with its devices handed back.
pub struct Driven {
    /// The closed session, or what went wrong (the session then waits for recovery).
    pub outcome: Result<SessionMeta, String>,
    /// The devices, still up: the console keeps serving the emergency stop with them.
    pub rig: Rig,
    pub dir: PathBuf,
    pub events: u64,
    pub motor_commands: u64,
    pub alarms: Vec<String>,
    /// Session time when it ended.
    pub elapsed_s: f64,
}

/// Runs `engine` until its protocol finishes or an action ends it, then closes the session.
/// An error (a write that failed) ends the loop with the motor held; the session is then left
/// as a crash leaves it, for recovery, and the error returned in [`Driven::outcome`].
pub fn drive(mut engine: Engine, source: &mut dyn ActionSource, sink: &mut dyn Sink) -> Driven {
    let result = (|| -> anyhow::Result<()> {
        let mut next = engine.clock().now();
        let late = source.right_before_tick();
        while !engine.is_finished() {
            if !late && take_actions(&mut engine, source)? {
                break;
            }
            if source.waits_for_jobs() && engine.clock().is_virtual() {
                engine.wait_for_job();
            }
            next += TICK;
            engine.clock().wait_until(next);
            if late && take_actions(&mut engine, source)? {
                break;
            }
            engine.tick()?;
            sink.ticked(&engine);
            if engine.is_finished() {
                break;
            }
            for action in source.after_tick(&engine) {
                engine.handle(action)?;
            }
        }
        Ok(())
    })();
    sink.ticked(&engine);
    let (events, motor_commands) = (engine.events_logged(), engine.motor_commands());
    let (alarms, elapsed_s) = (engine.alarms().to_vec(), engine.elapsed_s());
    let dir = engine.session_dir().to_path_buf();
    let (outcome, rig) = match result {
        Ok(()) => {
            let (closed, rig) = engine.finish_keeping_devices();
            (closed.map_err(|e| format!("{e:#}")), rig)
        }
        Err(e) => {
            tracing::error!("engine error: {e:#}");
            let rig = engine.abandon();
            (Err(format!("{e:#}; the session is kept for `orthotact sessions recover {}`", dir.display())), rig)
        }
    };
    Driven { outcome, rig, dir, events, motor_commands, alarms, elapsed_s }
}

/// Longest wait for the tendon to reach its rest position after a session (a full travel takes
/// a few seconds).
pub const SETTLE_LIMIT: u64 = 10 * NANOS_PER_SEC;

/// After a session: keeps the orthosis's link alive (its watchdog would hold the tendon half-way)
/// until the tendon rests or can not be moved, at most [`SETTLE_LIMIT`]; what became of it.
pub fn settle(rig: &mut Rig, clock: &dyn Clock) -> String {
    let start = clock.now();
    let mut t = start;
    rig.orthosis.tick(t);
    while !rig.orthosis.settled() && t < start + SETTLE_LIMIT {
        t += TICK;
        clock.wait_until(t);
        rig.orthosis.tick(t);
    }
    rig.orthosis.end_state()
}

/// Handles the source's actions one at a time; whether the session then finished.
fn take_actions(engine: &mut Engine, source: &mut dyn ActionSource) -> anyhow::Result<bool> {
    while let Some(action) = source.next_action(engine) {
        engine.handle(action)?;
        if engine.is_finished() {
            return Ok(true);
        }
    }
    Ok(false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::Clock;
    use crate::protocol::OperatorAction;
    use crate::session::SessionStatus;

    /// Aborts once the protocol is past its first prompt; counts what it saw.
    struct AbortAfter {
        ticks_before_abort: u32,
    }

    impl ActionSource for AbortAfter {
        fn next_action(&mut self, _engine: &Engine) -> Option<EngineAction> {
            if self.ticks_before_abort == 0 {
                return Some(EngineAction::Protocol(OperatorAction::Abort));
            }
            self.ticks_before_abort -= 1;
            None
        }
    }

    #[derive(Default)]
    struct Count(u32);

    impl Sink for Count {
        fn ticked(&mut self, _engine: &Engine) {
            self.0 += 1;
        }
    }

    #[test]
    fn an_aborted_session_is_closed_as_aborted_with_its_devices_handed_back() {
        let tmp = tempfile::tempdir().unwrap();
        let (engine, clock, _gate) = super::super::tests::engine(tmp.path());
        let dir = engine.session_dir().to_path_buf();
        let (mut source, mut sink) = (AbortAfter { ticks_before_abort: 300 }, Count::default());
        let mut driven = drive(engine, &mut source, &mut sink);
        let meta = driven.outcome.expect("closed");
        assert_eq!(meta.status, SessionStatus::Aborted);
        assert_eq!(driven.dir, dir);
        assert!(driven.events > 0);
        // The sink saw every tick and the closing state.
        assert!(sink.0 > 300, "{} ticks seen", sink.0);
        assert!(driven.elapsed_s >= 3.0, "{} s", driven.elapsed_s);
        // The devices are still there to take an emergency stop.
        driven.rig.orthosis.emergency_stop(clock.now()).expect("stop reaches the orthosis");
        assert!(driven.rig.orthosis.emergency_stopped());
    }
}
