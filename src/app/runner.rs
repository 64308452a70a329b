//! The engine on its own thread: actions in by channel, snapshots out, so drawing never waits
//! for a device or a disk.

use crate::engine::drive::{ActionSource, Driven, Sink, TICK, drive};
use crate::engine::{Engine, EngineAction, EngineConfig, EngineSnapshot};
use crate::session::SessionMeta;
use anyhow::Result;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

pub struct EngineThread {
    /// `None` once the console let go of the engine (its thread then ends).
    tx: Option<Sender<EngineAction>>,
    shared: Arc<Mutex<Shared>>,
    handle: Option<JoinHandle<()>>,
}

#[derive(Default)]
struct Shared {
    snapshot: Option<EngineSnapshot>,
    outcome: Option<Result<SessionMeta, String>>,
}

impl EngineThread {
    pub fn spawn(cfg: EngineConfig) -> Result<EngineThread> {
        let (tx, rx) = mpsc::channel();
        let shared = Arc::new(Mutex::new(Shared::default()));
        let (ready_tx, ready_rx) = mpsc::channel();
        let s = shared.clone();
        let handle = std::thread::Builder::new().name("engine".into()).spawn(move || match Engine::start(cfg) {
            Ok(engine) => {
                let _ = ready_tx.send(Ok(()));
                run(engine, rx, s);
            }
            Err(e) => {
                let _ = ready_tx.send(Err(e));
            }
        })?;
        ready_rx.recv().map_err(|_| anyhow::anyhow!("the engine thread ended during start-up"))??;
        Ok(EngineThread { tx: Some(tx), shared, handle: Some(handle) })
    }

    /// An engine's view frozen as `snapshot` (and its `outcome` once it ended), with no thread
    /// behind it: the whole-app snapshot tests draw the session screens from it.
    #[cfg(test)]
    pub fn frozen(snapshot: EngineSnapshot, outcome: Option<Result<SessionMeta, String>>) -> EngineThread {
        let shared = Arc::new(Mutex::new(Shared { snapshot: Some(snapshot), outcome }));
        EngineThread { tx: None, shared, handle: None }
    }

    pub fn send(&self, action: EngineAction) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(action);
        }
    }

    pub fn snapshot(&self) -> Option<EngineSnapshot> {
        self.shared.lock().ok()?.snapshot.clone()
    }

    pub fn is_done(&self) -> bool {
        self.shared.lock().map(|s| s.outcome.is_some()).unwrap_or(true)
    }

    pub fn outcome_message(&self) -> String {
        match self.shared.lock().ok().and_then(|s| s.outcome.clone()) {
            Some(Ok(meta)) => {
                format!("session {} {} — {}", meta.id, meta.status.name(), meta.saved_summary())
            }
            Some(Err(e)) => format!("session ended with an error: {e}"),
            None => "session still running".into(),
        }
    }

    pub fn outcome(&self) -> Option<Result<SessionMeta, String>> {
        self.shared.lock().ok()?.outcome.clone()
    }

    /// Waits for the engine thread to finish (after an abort).
    pub fn wait(&mut self) {
        // Closing the channel ends the thread once it has handled what was sent.
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The console's keys, as they arrive on the channel.
struct Keys<'a>(&'a Receiver<EngineAction>);

impl ActionSource for Keys<'_> {
    fn next_action(&mut self, _engine: &Engine) -> Option<EngineAction> {
        self.0.try_recv().ok()
    }

    fn right_before_tick(&self) -> bool {
        true
    }
}

/// The snapshot the console draws from.
struct Publish<'a>(&'a Mutex<Shared>);

impl Sink for Publish<'_> {
    fn ticked(&mut self, engine: &Engine) {
        if let Ok(mut s) = self.0.lock() {
            s.snapshot = Some(engine.snapshot());
        }
    }
}

fn run(engine: Engine, rx: Receiver<EngineAction>, shared: Arc<Mutex<Shared>>) {
    let clock = engine.clock().clone();
    let Driven { outcome, mut rig, dir: engine_dir, .. } = drive(engine, &mut Keys(&rx), &mut Publish(&shared));
    if let Ok(meta) = &outcome {
        // The full report (its t-SNE takes seconds) on a thread of its own: this one keeps
        // serving the emergency stop.
        let (dir, meta) = (engine_dir.clone(), meta.clone());
        let _ = std::thread::Builder::new().name("report".into()).spawn(move || {
            let opts =
                crate::report::ReportOptions { tsne_per_intent: crate::report::TSNE_PER_INTENT, seed: meta.start.seed };
            if let Err(e) = crate::report::write_final_report(&dir, &meta, &opts) {
                tracing::warn!("the session report could not be written: {e:#}");
            }
        });
    }
    if let Ok(mut s) = shared.lock() {
        s.outcome = Some(outcome);
    }
    // The finished screen keeps the emergency stop one key away: the devices stay up, held by
    // their watchdogs, until the console leaves the screen (and drops the channel).
    loop {
        match rx.recv_timeout(std::time::Duration::from_nanos(TICK * 5)) {
            Ok(EngineAction::EmergencyStop) => {
                let now = clock.now();
                let stopped = rig.orthosis.emergency_stop(now);
                if let Ok(mut s) = shared.lock()
                    && let Some(snap) = s.snapshot.as_mut()
                {
                    snap.emergency_stop = true;
                    snap.alarms.insert(
                        0,
                        match stopped {
                            Ok(()) => format!("EMERGENCY STOP at {}", crate::clock::hms(now)),
                            Err(e) => format!("the stop did not reach the orthosis ({e}): use its hardware stop"),
                        },
                    );
                }
            }
            Ok(EngineAction::ReleaseEmergencyStop) => {
                let now = clock.now();
                if rig.orthosis.release(now).unwrap_or(false)
                    && let Ok(mut s) = shared.lock()
                    && let Some(snap) = s.snapshot.as_mut()
                {
                    crate::engine::released_in(&mut snap.alarms, now);
                }
            }
            Ok(_) | Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                let (status, _) = rig.orthosis.tick(clock.now());
                if let (Some(status), Ok(mut s)) = (status, shared.lock())
                    && let Some(snap) = s.snapshot.as_mut()
                {
                    snap.orthosis = status;
                    snap.emergency_stop = rig.orthosis.emergency_stopped();
                    snap.orthosis_at_end = Some(rig.orthosis.end_state());
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    // The console is leaving: the link stays alive until the hand rests (the orthosis's own
    // watchdog would hold it half-way once the host falls silent).
    let at_end = crate::engine::drive::settle(&mut rig, clock.as_ref());
    tracing::info!(%at_end, "devices closed");
    let _ = rig.armband.stop();
}
