//! Background jobs (training, evaluation, generation, reports): a closure on a thread of its own
//! that reports progress by message and can be cancelled. A job never runs on the thread that
//! started it, so the engine thread keeps serving the emergency stop while one runs; a driver on
//! the virtual clock [`wait`](Job::wait)s for the job before moving time on, which keeps a
//! headless session deterministic.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, channel};

enum Message<T> {
    Progress { fraction: f64, what: String },
    Done(anyhow::Result<T>),
}

/// What a job reports on its way (whatever it returns at the end): handed to the job's closure.
pub struct Progress {
    report: Box<dyn Fn(f64, String) + Send>,
    cancel: Arc<AtomicBool>,
}

impl Progress {
    /// Progress nobody watches (a function called outside a job).
    pub fn unwatched() -> Progress {
        Progress { report: Box::new(|_, _| {}), cancel: Arc::new(AtomicBool::new(false)) }
    }

    /// Progress told to `report(fraction, what)` (a command line's progress line).
    pub fn to(report: impl Fn(f64, String) + Send + 'static) -> Progress {
        Progress { report: Box::new(report), cancel: Arc::new(AtomicBool::new(false)) }
    }

    /// Progress told to `report`, which returns false to cancel the work (a test stopping a
    /// long run at a given point).
    pub fn until(report: impl Fn(f64, String) -> bool + Send + 'static) -> Progress {
        let cancel = Arc::new(AtomicBool::new(false));
        let flag = cancel.clone();
        let report = move |fraction, what| {
            if !report(fraction, what) {
                flag.store(true, Ordering::Relaxed);
            }
        };
        Progress { report: Box::new(report), cancel }
    }

    /// `fraction` in 0..=1 of the whole job.
    pub fn report(&self, fraction: f64, what: impl Into<String>) {
        (self.report)(fraction.clamp(0.0, 1.0), what.into());
    }

    /// Long jobs check this between steps and return early.
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

pub struct Job<T> {
    pub name: String,
    rx: Receiver<Message<T>>,
    cancel: Arc<AtomicBool>,
    fraction: f64,
    what: String,
    finished: bool,
    /// A result [`wait`](Self::wait) received, handed out by the next [`poll`](Self::poll).
    ready: Option<anyhow::Result<T>>,
}

impl<T: Send + 'static> Job<T> {
    /// Starts `work` on a thread of its own.
    pub fn start<F>(name: impl Into<String>, work: F) -> Job<T>
    where
        F: FnOnce(&Progress) -> anyhow::Result<T> + Send + 'static,
    {
        let (tx, rx) = channel::<Message<T>>();
        let cancel = Arc::new(AtomicBool::new(false));
        let reporter = tx.clone();
        let progress = Progress {
            report: Box::new(move |fraction, what| {
                let _ = reporter.send(Message::Progress { fraction, what });
            }),
            cancel: cancel.clone(),
        };
        let name = name.into();
        let job = |rx, what: &str| Job {
            name: name.clone(),
            rx,
            cancel: cancel.clone(),
            fraction: 0.0,
            what: what.into(),
            finished: false,
            ready: None,
        };
        let spawned = std::thread::Builder::new().name(format!("job-{name}")).spawn(move || {
            let result = work(&progress);
            let _ = tx.send(Message::Done(result));
        });
        if let Err(e) = spawned {
            let (tx, rx2) = channel();
            let _ = tx.send(Message::Done(Err(anyhow::anyhow!("cannot start the job's thread: {e}"))));
            return job(rx2, "");
        }
        job(rx, "starting")
    }

    /// Blocks until the job has ended (its result comes with the next [`poll`](Self::poll)).
    pub fn wait(&mut self) {
        if self.finished || self.ready.is_some() {
            return;
        }
        loop {
            match self.rx.recv() {
                Ok(Message::Progress { fraction, what }) => {
                    self.fraction = fraction;
                    self.what = what;
                }
                Ok(Message::Done(result)) => {
                    self.ready = Some(result);
                    return;
                }
                Err(_) => {
                    self.ready = Some(Err(anyhow::anyhow!("the {} job stopped without a result", self.name)));
                    return;
                }
            }
        }
    }

    /// Takes the messages that arrived; `Some` once the job has ended.
    pub fn poll(&mut self) -> Option<anyhow::Result<T>> {
        if self.finished {
            return None;
        }
        if let Some(result) = self.ready.take() {
            self.finished = true;
            self.fraction = 1.0;
            return Some(result);
        }
        loop {
            match self.rx.try_recv() {
                Ok(Message::Progress { fraction, what }) => {
                    self.fraction = fraction;
                    self.what = what;
                }
                Ok(Message::Done(result)) => {
                    self.finished = true;
                    self.fraction = 1.0;
                    return Some(result);
                }
                Err(TryRecvError::Empty) => return None,
                Err(TryRecvError::Disconnected) => {
                    self.finished = true;
                    return Some(Err(anyhow::anyhow!("the {} job stopped without a result", self.name)));
                }
            }
        }
    }

    pub fn progress(&self) -> (f64, &str) {
        (self.fraction, &self.what)
    }

    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_runs_on_its_own_thread_and_reports_progress_then_its_result() {
        let started_on = std::thread::current().id();
        let mut job = Job::start("sum", move |p: &Progress| {
            p.report(0.5, "half way");
            assert_ne!(std::thread::current().id(), started_on, "never on the caller's thread");
            Ok(42)
        });
        job.wait();
        assert_eq!(job.progress(), (0.5, "half way"), "progress arrives before the result");
        assert_eq!(job.poll().unwrap().unwrap(), 42);
        assert_eq!(job.progress().0, 1.0);
        assert!(job.poll().is_none(), "a result comes once");
    }

    #[test]
    fn a_threaded_job_can_be_cancelled() {
        let (go_tx, go_rx) = channel::<()>();
        let mut job = Job::start("wait", move |p: &Progress| {
            go_rx.recv().ok();
            Ok(if p.cancelled() { "cancelled" } else { "ran" })
        });
        job.cancel();
        go_tx.send(()).unwrap();
        let result = loop {
            if let Some(r) = job.poll() {
                break r;
            }
            std::thread::yield_now();
        };
        assert_eq!(result.unwrap(), "cancelled");
    }

    #[test]
    fn a_failing_job_hands_back_its_error() {
        let mut job: Job<()> = Job::start("fail", |_: &Progress| anyhow::bail!("no samples of close"));
        job.wait();
        assert!(job.poll().unwrap().unwrap_err().to_string().contains("close"));
    }
}
