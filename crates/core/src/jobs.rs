//! Background jobs (training, evaluation, generation, reports): a closure on a thread of its own
//! that reports progress by message and can be cancelled. A job never runs on the thread that
//! started it, so the engine thread keeps serving the emergency stop while one runs; a driver on
//! the virtual clock [`wait`](Job::wait)s for the job before moving time on, which keeps a
//! headless session deterministic.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::time::{Duration, Instant};

enum Message<T> {
    Progress {
        fraction: f64,
        what: String,
    },
    /// A line worth keeping (a result, a warning), unlike progress, which the next replaces.
    Note(String),
    /// The share of the whole that was done before this job began (a resumed run's, `true`), or
    /// where a phase of another pace begins (`false`).
    Resumed(f64, bool),
    Done(anyhow::Result<T>),
}

type Sink<A> = Arc<dyn Fn(A) + Send + Sync>;

/// What a job reports on its way (whatever it returns at the end): handed to the job's closure.
pub struct Progress {
    report: Arc<dyn Fn(f64, String) + Send + Sync>,
    notes: Option<Sink<String>>,
    /// Where a job hears of the work done before it began (`true`), or of a new phase (`false`).
    resumed: Option<Sink<(f64, bool)>>,
    cancel: Arc<AtomicBool>,
}

impl Progress {
    /// Progress nobody watches (a function called outside a job).
    pub fn unwatched() -> Progress {
        Progress { report: Arc::new(|_, _| {}), notes: None, resumed: None, cancel: Arc::new(AtomicBool::new(false)) }
    }

    /// Progress told to `report(fraction, what)` (a command line's progress line).
    pub fn to(report: impl Fn(f64, String) + Send + Sync + 'static) -> Progress {
        Progress { report: Arc::new(report), notes: None, resumed: None, cancel: Arc::new(AtomicBool::new(false)) }
    }

    /// Progress told to `report`, which returns false to cancel the work (a test stopping a
    /// long run at a given point).
    pub fn until(report: impl Fn(f64, String) -> bool + Send + Sync + 'static) -> Progress {
        let cancel = Arc::new(AtomicBool::new(false));
        let flag = cancel.clone();
        let report = move |fraction, what| {
            if !report(fraction, what) {
                flag.store(true, Ordering::Relaxed);
            }
        };
        Progress { report: Arc::new(report), notes: None, resumed: None, cancel }
    }

    /// The same progress, whose [`note`](Self::note)s go to `notes`.
    pub fn with_notes(self, notes: impl Fn(String) + Send + Sync + 'static) -> Progress {
        Progress { notes: Some(Arc::new(notes)), ..self }
    }

    /// The progress of one part of the work, which spans `share` of the whole from `done` on:
    /// the part reports its own 0..=1 and is cancelled with the whole.
    pub fn part(&self, done: f64, share: f64) -> Progress {
        let (parent, resumed) = (self.report.clone(), self.resumed.clone());
        Progress {
            report: Arc::new(move |f: f64, what| parent(done + share * f.clamp(0.0, 1.0), what)),
            notes: self.notes.clone(),
            resumed: resumed.map(|r| {
                Arc::new(move |(f, before): (f64, bool)| r((done + share * f.clamp(0.0, 1.0), before))) as Sink<_>
            }),
            cancel: self.cancel.clone(),
        }
    }

    /// An error once the work was cancelled, for long loops to return with `?` between steps
    /// (what they stored before stays stored).
    pub fn stop_if_cancelled(&self) -> anyhow::Result<()> {
        if self.cancelled() {
            anyhow::bail!("cancelled; what was finished before is kept");
        }
        Ok(())
    }

    /// `fraction` in 0..=1 of the whole job.
    pub fn report(&self, fraction: f64, what: impl Into<String>) {
        (self.report)(fraction.clamp(0.0, 1.0), what.into());
    }

    /// Says that `fraction` of the whole was done before this work began (a resumed run's
    /// episodes): the fraction reported goes on from there, and the time left is judged from
    /// the pace of what this job does itself.
    pub fn resumed_at(&self, fraction: f64) {
        if let Some(resumed) = &self.resumed {
            resumed((fraction.clamp(0.0, 1.0), true));
        }
        (self.report)(fraction.clamp(0.0, 1.0), "resuming".into());
    }

    /// Says that a phase of the work that goes at another pace begins at `fraction` of the whole
    /// (a CNN's training after its grids): the time left is judged from this phase's pace on.
    pub fn phase_at(&self, fraction: f64) {
        if let Some(resumed) = &self.resumed {
            resumed((fraction.clamp(0.0, 1.0), false));
        }
    }

    /// A line to keep (a per-recording result, a skipped file), where progress lines are
    /// replaced by the next; unwatched, it goes to the log.
    pub fn note(&self, line: impl Into<String>) {
        let line = line.into();
        match &self.notes {
            Some(notes) => notes(line),
            None => tracing::info!("{line}"),
        }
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
    /// The fraction done before the job began ([`Progress::resumed_at`]).
    base: f64,
    /// Where the pace the time left is judged from began: the start, a resume or a phase
    /// ([`Progress::phase_at`]).
    pace_base: f64,
    what: String,
    finished: bool,
    started: Instant,
    notes: Vec<String>,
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
        let (reporter, noter, resumer) = (tx.clone(), tx.clone(), tx.clone());
        let progress = Progress {
            report: Arc::new(move |fraction, what| {
                let _ = reporter.send(Message::Progress { fraction, what });
            }),
            notes: Some(Arc::new(move |line| {
                let _ = noter.send(Message::Note(line));
            })),
            resumed: Some(Arc::new(move |(fraction, before)| {
                let _ = resumer.send(Message::Resumed(fraction, before));
            })),
            cancel: cancel.clone(),
        };
        let name = name.into();
        let job = |rx, what: &str| Job {
            name: name.clone(),
            rx,
            cancel: cancel.clone(),
            fraction: 0.0,
            base: 0.0,
            pace_base: 0.0,
            what: what.into(),
            finished: false,
            started: Instant::now(),
            notes: Vec::new(),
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
                Ok(Message::Note(line)) => self.notes.push(line),
                Ok(Message::Resumed(fraction, before)) => self.resumed(fraction, before),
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
                Ok(Message::Note(line)) => self.notes.push(line),
                Ok(Message::Resumed(fraction, before)) => self.resumed(fraction, before),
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

    /// The notes that arrived since the last call, oldest first.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// The time the job still needs, judged from its own pace so far (not counting what was
    /// done before it resumed).
    pub fn left(&self) -> Option<Duration> {
        estimate_left(self.started.elapsed(), own_share(self.fraction, self.pace_base))
    }

    /// The fraction done before the job began; 0 unless it resumed work.
    pub fn resumed_from(&self) -> f64 {
        self.base
    }

    fn resumed(&mut self, fraction: f64, before: bool) {
        if before {
            self.base = fraction;
        }
        (self.pace_base, self.fraction) = (fraction, fraction);
        // Its pace counts from here.
        self.started = Instant::now();
    }
}

/// How much of its own work a job has done at `fraction` of the whole when `base` was done
/// before it began.
fn own_share(fraction: f64, base: f64) -> f64 {
    if base >= 1.0 { 1.0 } else { ((fraction - base) / (1.0 - base)).clamp(0.0, 1.0) }
}

/// The time left when `fraction` of the work took `elapsed`, at the same pace; none until the
/// pace means something (5 s and 1 % in).
pub fn estimate_left(elapsed: Duration, fraction: f64) -> Option<Duration> {
    if !(0.01..1.0).contains(&fraction) || elapsed < Duration::from_secs(5) {
        return None;
    }
    Some(elapsed.mul_f64((1.0 - fraction) / fraction))
}

/// A duration as an operator reads it: `40 s`, `12 min`, `2 h 05 min`.
pub fn human(d: Duration) -> String {
    let s = d.as_secs();
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min", (s + 30) / 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_runs_on_its_own_thread_and_reports_progress_then_its_result() {
        let started_on = std::thread::current().id();
        let mut job = Job::start("sum", move |p: &Progress| {
            p.note("first");
            p.part(0.5, 0.5).note("second");
            p.report(0.5, "half way");
            assert_ne!(std::thread::current().id(), started_on, "never on the caller's thread");
            Ok(42)
        });
        job.wait();
        assert_eq!(job.progress(), (0.5, "half way"), "progress arrives before the result");
        assert_eq!(job.take_notes(), ["first", "second"], "every note is kept, parts' too");
        assert!(job.take_notes().is_empty());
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
    fn a_part_reports_its_share_of_the_whole_and_is_cancelled_with_it() {
        let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let log = seen.clone();
        let whole = Progress::until(move |f, what: String| {
            log.lock().unwrap().push((f, what.clone()));
            what != "stop"
        });
        let second = whole.part(0.5, 0.25);
        second.report(0.0, "a");
        second.report(1.0, "b");
        second.report(2.0, "c");
        assert_eq!(*seen.lock().unwrap(), [(0.5, "a".into()), (0.75, "b".into()), (0.75, "c".into())]);
        assert!(second.stop_if_cancelled().is_ok());
        whole.part(0.0, 0.5).report(0.3, "stop");
        assert!(second.cancelled(), "a part shares the whole's cancellation");
        assert!(second.stop_if_cancelled().unwrap_err().to_string().contains("kept"));
    }

    #[test]
    fn a_new_phase_judges_the_time_left_from_its_own_pace_and_is_not_a_resume() {
        let mut job = Job::start("two paces", |p| {
            p.report(0.3, "grids collected");
            p.part(0.0, 1.0).phase_at(0.3);
            p.report(0.44, "epoch 1/5");
            Ok(())
        });
        job.wait();
        assert_eq!((job.progress().0, job.resumed_from()), (0.44, 0.0), "the whole shown; nothing done before");
        // A fifth of the training (0.14 of its 0.7) done: judged from the training's own pace.
        assert!((own_share(job.fraction, job.pace_base) - 0.2).abs() < 1e-9, "{}", job.pace_base);
    }

    #[test]
    fn a_resumed_job_shows_the_whole_and_judges_the_time_left_from_its_own_work() {
        let mut job = Job::start("resumed", |p| {
            p.resumed_at(0.6);
            p.report(0.7, "7/10");
            Ok(())
        });
        job.wait();
        assert_eq!((job.progress().0, job.resumed_from()), (0.7, 0.6), "7 of 10 shows 70 %");
        // A quarter of its own four episodes in a minute: three minutes left, not 26 s.
        assert!((own_share(0.7, 0.6) - 0.25).abs() < 1e-12);
        assert_eq!(estimate_left(Duration::from_secs(60), own_share(0.7, 0.6)), Some(Duration::from_secs(180)));
        assert_eq!((own_share(0.3, 0.0), own_share(1.0, 1.0)), (0.3, 1.0));
        // A part resumes within its share of the whole.
        let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let log = seen.clone();
        Progress::to(move |f, _| log.lock().unwrap().push(f)).part(0.5, 0.5).resumed_at(0.5);
        assert_eq!(*seen.lock().unwrap(), [0.75]);
    }

    #[test]
    fn the_time_left_follows_the_pace_and_waits_until_it_means_something() {
        let s = Duration::from_secs;
        assert_eq!(estimate_left(s(60), 0.25), Some(s(180)));
        assert_eq!(estimate_left(s(2), 0.5), None, "too early to judge");
        assert_eq!(estimate_left(s(60), 0.0), None);
        assert_eq!(estimate_left(s(60), 1.0), None, "done");
        assert_eq!(human(s(40)), "40 s");
        assert_eq!(human(s(719)), "12 min");
        assert_eq!(human(s(7500)), "2 h 05 min");
    }

    #[test]
    fn a_failing_job_hands_back_its_error() {
        let mut job: Job<()> = Job::start("fail", |_: &Progress| anyhow::bail!("no samples of close"));
        job.wait();
        assert!(job.poll().unwrap().unwrap_err().to_string().contains("close"));
    }
}
