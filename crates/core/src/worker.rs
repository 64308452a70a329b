//! A stepped state on a thread of its own: actions in, its newest snapshot out. The trials
//! monitor runs so (its physics and inference never on the UI thread): the screen draws the
//! last snapshot published, a key becomes an action sent, and an action waiting cuts the
//! current tick short, so a stop is applied after the step under way, not after the tick's.
//! The state is built on the worker's thread and never leaves it (a libtorch model need not
//! be `Send`); what it leaves at the end ([`Stepped::end`]) comes back.
//! With no period the worker ticks only when asked, and [`Worker::settle`] waits for
//! everything sent: tests and the virtual clock drive it step by step, deterministically.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a worker steps.
pub trait Stepped: 'static {
    type Action: Send + 'static;
    type Snapshot: Send + Sync + 'static;
    /// What the state leaves when the worker stops.
    type Outcome: Send + 'static;
    fn apply(&mut self, action: Self::Action) -> anyhow::Result<()>;
    /// One tick's work. `waiting()` turns true once an action has been sent: a long tick
    /// returns at its next step boundary.
    fn tick(&mut self, waiting: &dyn Fn() -> bool) -> anyhow::Result<()>;
    fn snapshot(&self) -> Self::Snapshot;
    fn end(self) -> Self::Outcome;
}

enum Message<A> {
    Act(A),
    Tick,
    /// Answered once every earlier message is handled.
    Sync(u64),
    Stop,
}

struct Shared<T> {
    snapshot: Arc<T>,
    /// The last `Sync` answered.
    synced: u64,
    /// The first error: the worker stops ticking and applying after it.
    error: Option<String>,
}

type Published<T> = Arc<(Mutex<Shared<T>>, Condvar)>;

pub struct Worker<S: Stepped> {
    tx: Sender<Message<S::Action>>,
    waiting: Arc<AtomicUsize>,
    shared: Published<S::Snapshot>,
    next_sync: std::cell::Cell<u64>,
    handle: Option<JoinHandle<Option<S::Outcome>>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic on the worker is reported by `finish`; the snapshot it left is still readable.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl<S: Stepped> Worker<S> {
    /// Builds the state on a thread named `name` and steps it there, ticking every `period`
    /// (none: only on [`tick`](Self::tick)); returns once it is built, or with its error.
    pub fn spawn(
        name: &str,
        build: impl FnOnce() -> anyhow::Result<S> + Send + 'static,
        period: Option<Duration>,
    ) -> anyhow::Result<Worker<S>> {
        let (tx, rx) = channel();
        let (ready_tx, ready_rx) = channel();
        let waiting = Arc::new(AtomicUsize::new(0));
        let w = waiting.clone();
        let handle = std::thread::Builder::new().name(name.into()).spawn(move || {
            let state = match build() {
                Ok(state) => state,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return None;
                }
            };
            let shared: Published<S::Snapshot> = Arc::new((
                Mutex::new(Shared { snapshot: Arc::new(state.snapshot()), synced: 0, error: None }),
                Condvar::new(),
            ));
            if ready_tx.send(Ok(shared.clone())).is_err() {
                return None;
            }
            Some(serve(state, rx, period, &w, &shared).end())
        })?;
        let shared = match ready_rx.recv() {
            Ok(Ok(shared)) => shared,
            Ok(Err(e)) => {
                let _ = handle.join();
                return Err(e);
            }
            Err(_) => {
                let _ = handle.join();
                anyhow::bail!("the {name} thread ended while starting");
            }
        };
        Ok(Worker { tx, waiting, shared, next_sync: std::cell::Cell::new(0), handle: Some(handle) })
    }

    pub fn send(&self, action: S::Action) {
        self.waiting.fetch_add(1, Ordering::SeqCst);
        if self.tx.send(Message::Act(action)).is_err() {
            self.waiting.fetch_sub(1, Ordering::SeqCst);
        }
    }

    /// One tick now (a worker without a period ticks only so).
    pub fn tick(&self) {
        let _ = self.tx.send(Message::Tick);
    }

    /// The newest snapshot published.
    pub fn snapshot(&self) -> Arc<S::Snapshot> {
        lock(&self.shared.0).snapshot.clone()
    }

    /// The error the state stopped on, if it did.
    pub fn error(&self) -> Option<String> {
        lock(&self.shared.0).error.clone()
    }

    /// Waits until everything sent so far is handled; the snapshot after it.
    pub fn settle(&self) -> Arc<S::Snapshot> {
        let n = self.next_sync.get() + 1;
        self.next_sync.set(n);
        if self.tx.send(Message::Sync(n)).is_err() {
            return self.snapshot();
        }
        let (m, cv) = &*self.shared;
        let mut g = lock(m);
        while g.synced < n && !self.handle.as_ref().is_some_and(|h| h.is_finished()) {
            g = cv.wait_timeout(g, Duration::from_millis(100)).unwrap_or_else(PoisonError::into_inner).0;
        }
        g.snapshot.clone()
    }

    /// Stops the thread after what was sent; what the state left.
    pub fn finish(mut self) -> anyhow::Result<S::Outcome> {
        let _ = self.tx.send(Message::Stop);
        let handle = self.handle.take().expect("a worker is finished once");
        match handle.join() {
            Ok(Some(outcome)) => Ok(outcome),
            Ok(None) => anyhow::bail!("the worker had stopped before it was built"),
            Err(_) => anyhow::bail!("the worker's thread panicked"),
        }
    }
}

impl<S: Stepped> Drop for Worker<S> {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            let _ = self.tx.send(Message::Stop);
            let _ = h.join();
        }
    }
}

fn serve<S: Stepped>(
    mut state: S,
    rx: Receiver<Message<S::Action>>,
    period: Option<Duration>,
    waiting: &AtomicUsize,
    shared: &Published<S::Snapshot>,
) -> S {
    let mut next_tick = period.map(|p| Instant::now() + p);
    let mut failed = false;
    loop {
        let message = match next_tick {
            Some(at) => match rx.recv_timeout(at.saturating_duration_since(Instant::now())) {
                Ok(m) => m,
                Err(RecvTimeoutError::Timeout) => {
                    // Late ticks are not made up: a slow step slows the run, it does not race.
                    next_tick = period.map(|p| at.max(Instant::now()) + p);
                    Message::Tick
                }
                Err(RecvTimeoutError::Disconnected) => break,
            },
            None => match rx.recv() {
                Ok(m) => m,
                Err(_) => break,
            },
        };
        let result = match message {
            Message::Act(a) => {
                waiting.fetch_sub(1, Ordering::SeqCst);
                if failed { Ok(()) } else { state.apply(a) }
            }
            Message::Tick if failed => Ok(()),
            Message::Tick => state.tick(&|| waiting.load(Ordering::SeqCst) > 0),
            Message::Sync(n) => {
                let (m, cv) = &**shared;
                lock(m).synced = n;
                cv.notify_all();
                continue;
            }
            Message::Stop => break,
        };
        let snapshot = Arc::new(state.snapshot());
        let mut g = lock(&shared.0);
        g.snapshot = snapshot;
        if let Err(e) = result {
            failed = true;
            g.error.get_or_insert_with(|| format!("{e:#}"));
        }
    }
    state
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts steps; a tick is `per_tick` steps, cut short when an action waits.
    struct Counter {
        steps: usize,
        per_tick: usize,
        stopped: bool,
    }

    impl Stepped for Counter {
        type Action = &'static str;
        type Snapshot = (usize, bool);
        type Outcome = usize;
        fn apply(&mut self, action: &'static str) -> anyhow::Result<()> {
            match action {
                "stop" => self.stopped = true,
                "fail" => anyhow::bail!("step {} failed", self.steps),
                _ => {}
            }
            Ok(())
        }
        fn tick(&mut self, waiting: &dyn Fn() -> bool) -> anyhow::Result<()> {
            for _ in 0..self.per_tick {
                if self.stopped || waiting() {
                    break;
                }
                self.steps += 1;
            }
            Ok(())
        }
        fn snapshot(&self) -> (usize, bool) {
            (self.steps, self.stopped)
        }
        fn end(self) -> usize {
            self.steps
        }
    }

    fn counter() -> Worker<Counter> {
        Worker::spawn("counter", || Ok(Counter { steps: 0, per_tick: 3, stopped: false }), None).unwrap()
    }

    #[test]
    fn without_a_period_it_ticks_only_when_asked_and_settles_on_what_was_sent() {
        let w = counter();
        assert_eq!(*w.settle(), (0, false));
        w.tick();
        w.tick();
        assert_eq!(*w.settle(), (6, false));
        w.send("stop");
        w.tick();
        assert_eq!(*w.settle(), (6, true), "nothing moves after the stop");
        assert_eq!(w.finish().unwrap(), 6);
    }

    #[test]
    fn a_state_that_fails_to_build_says_why_and_no_thread_is_left() {
        let e = Worker::<Counter>::spawn("counter", || anyhow::bail!("no discriminator"), None).err().unwrap();
        assert_eq!(format!("{e:#}"), "no discriminator");
    }

    #[test]
    fn an_error_is_kept_and_stops_the_state() {
        let w = counter();
        w.tick();
        // Settled first: an action sent at once would cut that tick short.
        w.settle();
        w.send("fail");
        w.tick();
        assert_eq!(*w.settle(), (3, false));
        assert_eq!(w.error().as_deref(), Some("step 3 failed"));
        assert_eq!(w.finish().unwrap(), 3, "no tick after the error");
    }

    #[test]
    fn an_action_sent_during_a_long_tick_is_applied_at_its_next_step() {
        // A tick of 2^40 steps would run for hours: the stop sent while it runs ends it.
        let w = Worker::spawn("counter", || Ok(Counter { steps: 0, per_tick: 1 << 40, stopped: false }), None).unwrap();
        w.tick();
        w.send("stop");
        let (steps, stopped) = *w.settle();
        assert!(stopped && steps < 1 << 40, "{steps}");
    }
}
