//! Background jobs (training, evaluation, generation): a closure on a thread that reports
//! progress by message and can be cancelled. Under the virtual clock a job runs inline instead,
//! so a headless session stays deterministic; the messages are the same either way.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};

enum Message<T> {
    Progress { fraction: f64, what: String },
    Done(anyhow::Result<T>),
}

/// Handed to the job's closure.
pub struct Progress<T> {
    tx: Sender<Message<T>>,
    cancel: Arc<AtomicBool>,
}

impl<T> Progress<T> {
    /// `fraction` in 0..=1 of the whole job.
    pub fn report(&self, fraction: f64, what: impl Into<String>) {
        let _ = self.tx.send(Message::Progress { fraction: fraction.clamp(0.0, 1.0), what: what.into() });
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
}

impl<T: Send + 'static> Job<T> {
    /// Starts `work`; on a thread unless `inline`.
    pub fn start<F>(name: impl Into<String>, inline: bool, work: F) -> Job<T>
    where
        F: FnOnce(&Progress<T>) -> anyhow::Result<T> + Send + 'static,
    {
        let (tx, rx) = channel();
        let cancel = Arc::new(AtomicBool::new(false));
        let progress = Progress { tx, cancel: cancel.clone() };
        let name = name.into();
        if inline {
            let result = work(&progress);
            let _ = progress.tx.send(Message::Done(result));
        } else {
            let thread_name = format!("job-{name}");
            let spawned = std::thread::Builder::new().name(thread_name).spawn(move || {
                let result = work(&progress);
                let _ = progress.tx.send(Message::Done(result));
            });
            if let Err(e) = spawned {
                let (tx, rx2) = channel();
                let _ = tx.send(Message::Done(Err(anyhow::anyhow!("cannot start the job's thread: {e}"))));
                return Job { name, rx: rx2, cancel, fraction: 0.0, what: String::new(), finished: false };
            }
        }
        Job { name, rx, cancel, fraction: 0.0, what: "starting".into(), finished: false }
    }

    /// Takes the messages that arrived; `Some` once the job has ended.
    pub fn poll(&mut self) -> Option<anyhow::Result<T>> {
        if self.finished {
            return None;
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
    fn an_inline_job_reports_progress_then_its_result() {
        let mut job = Job::start("sum", true, |p: &Progress<u32>| {
            p.report(0.5, "half way");
            Ok(42)
        });
        assert_eq!(job.poll().unwrap().unwrap(), 42);
        assert_eq!(job.progress().0, 1.0);
        assert!(job.poll().is_none(), "a result comes once");
    }

    #[test]
    fn a_threaded_job_can_be_cancelled() {
        let (go_tx, go_rx) = channel::<()>();
        let mut job = Job::start("wait", false, move |p: &Progress<&'static str>| {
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
        let mut job = Job::start("fail", true, |_: &Progress<()>| anyhow::bail!("no samples of close"));
        assert!(job.poll().unwrap().unwrap_err().to_string().contains("close"));
    }
}
