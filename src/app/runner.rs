//! The engine on its own thread: actions in by channel, snapshots out, so drawing never waits
//! for a device or a disk.

use crate::engine::{Engine, EngineAction, EngineConfig, EngineSnapshot};
use crate::session::SessionMeta;
use anyhow::Result;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Control loop period on the wall clock.
const TICK: std::time::Duration = std::time::Duration::from_millis(10);

pub struct EngineThread {
    tx: Sender<EngineAction>,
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
                drive(engine, rx, s);
            }
            Err(e) => {
                let _ = ready_tx.send(Err(e));
            }
        })?;
        ready_rx.recv().map_err(|_| anyhow::anyhow!("the engine thread ended during start-up"))??;
        Ok(EngineThread { tx, shared, handle: Some(handle) })
    }

    pub fn send(&self, action: EngineAction) {
        let _ = self.tx.send(action);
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
                format!("session {} {} — {} recordings saved", meta.id, meta.status.name(), meta.recordings.len())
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
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn drive(mut engine: Engine, rx: Receiver<EngineAction>, shared: Arc<Mutex<Shared>>) {
    let publish = |engine: &Engine| {
        if let Ok(mut s) = shared.lock() {
            s.snapshot = Some(engine.snapshot());
        }
    };
    let result = (|| -> Result<()> {
        let mut next = engine.clock().now();
        while !engine.is_finished() {
            while let Ok(action) = rx.try_recv() {
                engine.handle(action)?;
            }
            engine.tick()?;
            publish(&engine);
            next += TICK.as_nanos() as u64;
            engine.clock().wait_until(next);
        }
        Ok(())
    })();
    publish(&engine);
    let outcome = match result {
        Ok(()) => engine.finish().map_err(|e| format!("{e:#}")),
        Err(e) => {
            tracing::error!("engine error: {e:#}");
            let msg = format!("{e:#}");
            engine.finish().map_err(|e2| format!("{msg}; then {e2:#}")).and(Err(msg))
        }
    };
    if let Ok(mut s) = shared.lock() {
        s.outcome = Some(outcome);
    }
}
