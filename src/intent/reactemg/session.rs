//! [`ReactEmg`] in a session: behind the intent-model interface for the train stage and the
//! live pipeline, its forwards on a worker thread of their own under the wall clock.

use super::{Adapt, ReactConfig, ReactEmg, Series, TrainConfig};
use crate::intent::model::CLASSES;
use crate::vocab::CHANNELS;
use anyhow::{Context, Result};
use std::path::Path;
use tch::{Device, nn};

/// Between two of the live model's forwards, steps: the probabilities are held in between. Live
/// decisions come at 5 Hz (every 20 steps at 100 Hz), so the newest is at most 30 ms old.
pub const LIVE_EVERY: usize = 3;

/// The rate the session's envelope arrives at (the sim and the Myo's scaled mode).
const SESSION_RATE_HZ: f64 = 100.0;

/// [`ReactEmg`] behind the intent-model interface, for a session's train stage and the live
/// pipeline: it reads single time steps ([`crate::model_spec::InputSpec::Emg`], the envelope
/// scaled as every model reads it), keeps the last window of them, and gives the newest step's
/// probabilities (no look-ahead).
pub struct ReactModel {
    net: Option<ReactEmg>,
    epochs: usize,
    seed: u64,
    adapt: Adapt,
    /// The pretrained model [`fit`](crate::intent::model::IntentModel::fit) adapts, and what
    /// it was pretrained on; without one, fitting trains from scratch.
    pretrained: Option<ReactEmg>,
    /// How the weights came to be, for the training review (`pretrained on …, adapted …`).
    origin: String,
    recent: std::collections::VecDeque<[f32; CHANNELS]>,
    last: Vec<f64>,
    since: usize,
    samples: usize,
    worker: Option<Worker>,
}

impl ReactModel {
    pub fn new(epochs: usize, seed: u64, adapt: Adapt) -> ReactModel {
        ReactModel {
            net: None,
            epochs,
            seed,
            adapt,
            pretrained: None,
            origin: String::new(),
            recent: Default::default(),
            last: Vec::new(),
            since: 0,
            samples: 0,
            worker: None,
        }
    }

    /// A saved model: its configuration and rate from `state`, its weights from `weights`.
    pub fn from_weights(
        epochs: usize,
        seed: u64,
        adapt: Adapt,
        state: &serde_json::Value,
        weights: &Path,
    ) -> Result<ReactModel> {
        let config: ReactConfig = serde_json::from_value(state.get("config").cloned().unwrap_or_default())
            .context("field `state.config` is not a ReactEMG configuration")?;
        let rate =
            state.get("rate_hz").and_then(serde_json::Value::as_f64).context("field `state.rate_hz` is missing")?;
        let mut net = ReactEmg::new(config, rate, seed as i64, Device::Cpu)?;
        crate::intent::store::load_weights(&mut net.vs, weights)?;
        let samples = state.get("samples").and_then(serde_json::Value::as_u64).unwrap_or(0) as usize;
        let origin = state.get("origin").and_then(serde_json::Value::as_str).unwrap_or_default().to_owned();
        Ok(ReactModel { net: Some(net), samples, origin, ..ReactModel::new(epochs, seed, adapt) })
    }

    /// The next [`fit`](crate::intent::model::IntentModel::fit) adapts `net` (pretrained on
    /// other people's recordings, as `about` says) as the configuration's `adapt` says.
    pub fn adapting(mut self, net: ReactEmg, about: impl Into<String>) -> ReactModel {
        self.pretrained = Some(net);
        self.origin = about.into();
        self
    }

    /// The trained model, without its window or worker.
    fn copy(&self) -> ReactModel {
        let net = self.net.as_ref().map(|n| {
            let mut copy = ReactEmg::new(n.config, n.rate_hz, self.seed as i64, n.vs.device()).expect("the same shape");
            copy.vs.copy(&n.vs).expect("copying a variable store of the same shape");
            copy
        });
        ReactModel {
            net,
            samples: self.samples,
            origin: self.origin.clone(),
            ..ReactModel::new(self.epochs, self.seed, self.adapt)
        }
    }

    fn row(x: &[f64]) -> [f32; CHANNELS] {
        std::array::from_fn(|c| x.get(c).copied().unwrap_or(-1.0) as f32)
    }

    fn window(&self) -> Vec<[f32; CHANNELS]> {
        self.recent.iter().copied().collect()
    }

    fn decide(&self) -> Vec<f64> {
        match self.net.as_ref().map(|n| n.decide(&self.window())) {
            Some(Ok(p)) => p.to_vec(),
            _ => uniform(),
        }
    }

    /// Off the thread as [`off_thread`](crate::intent::model::IntentModel::off_thread), each
    /// forward waiting for a message on the returned sender.
    #[cfg(test)]
    fn off_thread_gated(&mut self) -> std::sync::mpsc::Sender<()> {
        let (tx, rx) = std::sync::mpsc::channel();
        self.worker = Some(Worker::start(self.net.as_ref().expect("trained"), self.seed as i64, Some(rx)).unwrap());
        tx
    }

    /// Blocks until the worker's forward in flight (if any) has come back; for tests, which
    /// must not depend on how fast a thread runs.
    #[cfg(test)]
    fn wait_for_forward(&mut self) {
        if let Some(w) = self.worker.as_mut()
            && let Some(p) = w.wait()
        {
            self.last = p.to_vec();
        }
    }
}

fn uniform() -> Vec<f64> {
    vec![1.0 / CLASSES as f64; CLASSES]
}

/// The live model's forwards on a thread of their own: a window goes out, its probabilities
/// come back when they are ready, and the newest that came back is what the pipeline reads.
/// The thread that feeds samples (the engine's, which carries the emergency stop) never waits
/// for a forward.
struct Worker {
    windows: std::sync::mpsc::Sender<Vec<[f32; CHANNELS]>>,
    results: std::sync::mpsc::Receiver<(Result<[f64; CLASSES], String>, f64)>,
    in_flight: bool,
    /// Each forward's own time, µs (the decision latency the pipeline measures no longer
    /// includes it).
    forward_us: Vec<f64>,
}

impl Worker {
    /// `gate`: a test's hand on the worker, which waits for a message before each forward.
    fn start(net: &ReactEmg, seed: i64, gate: Option<std::sync::mpsc::Receiver<()>>) -> Result<Worker> {
        let mut copy = ReactEmg::new(net.config, net.rate_hz, seed, net.vs.device())?;
        copy.vs.copy(&net.vs)?;
        let (windows, inbox) = std::sync::mpsc::channel::<Vec<[f32; CHANNELS]>>();
        let (outbox, results) = std::sync::mpsc::channel();
        std::thread::Builder::new().name("reactemg".into()).spawn(move || {
            // Ends when the model (and its sender) is dropped.
            while let Ok(window) = inbox.recv() {
                if gate.as_ref().is_some_and(|g| g.recv().is_err()) {
                    break;
                }
                let started = std::time::Instant::now();
                let p = copy.decide(&window).map_err(|e| format!("{e:#}"));
                if outbox.send((p, started.elapsed().as_secs_f64() * 1e6)).is_err() {
                    break;
                }
            }
        })?;
        Ok(Worker { windows, results, in_flight: false, forward_us: Vec::new() })
    }

    fn take(&mut self, got: (Result<[f64; CLASSES], String>, f64)) -> Option<[f64; CLASSES]> {
        self.in_flight = false;
        if self.forward_us.len() == 2000 {
            self.forward_us.remove(0);
        }
        self.forward_us.push(got.1);
        got.0.inspect_err(|e| tracing::warn!(error = %e, "a reactemg forward failed")).ok()
    }

    /// The newest probabilities that came back, without waiting.
    fn poll(&mut self) -> Option<[f64; CLASSES]> {
        let mut newest = None;
        while let Ok(got) = self.results.try_recv() {
            newest = self.take(got).or(newest);
        }
        newest
    }

    #[cfg(test)]
    fn wait(&mut self) -> Option<[f64; CLASSES]> {
        if !self.in_flight {
            return None;
        }
        let got = self.results.recv().ok()?;
        self.take(got)
    }

    /// Sends the window unless a forward is still running (then this one is skipped: the
    /// next goes out with newer samples).
    fn send(&mut self, window: Vec<[f32; CHANNELS]>) -> bool {
        if self.in_flight {
            return false;
        }
        self.in_flight = self.windows.send(window).is_ok();
        self.in_flight
    }
}

impl crate::intent::model::IntentModel for ReactModel {
    fn kind(&self) -> &'static str {
        "reactemg"
    }

    fn input(&self) -> crate::model_spec::InputSpec {
        crate::model_spec::InputSpec::Emg
    }

    /// The rows are a session's time steps in order (recordings one after another): one
    /// series. A pretrained model given by [`ReactModel::adapting`] is adapted on them;
    /// otherwise a new one is trained from scratch.
    fn fit(&mut self, rows: &crate::intent::input::Rows) -> Result<()> {
        rows.check(self.input())?;
        let series = Series {
            emg: rows.x.iter().map(|x| ReactModel::row(x)).collect(),
            labels: rows.y.iter().map(|y| *y as u8).collect(),
            rate_hz: SESSION_RATE_HZ,
        };
        let (mut net, mode) = match self.pretrained.take() {
            Some(net) if self.adapt.pretrains() => (net, self.adapt),
            _ => {
                self.origin = "trained from scratch on the session".into();
                (ReactEmg::new(ReactConfig::default(), SESSION_RATE_HZ, self.seed as i64, Device::Cpu)?, Adapt::Scratch)
            }
        };
        if mode != Adapt::None {
            let cfg = TrainConfig { epochs: self.epochs, lr: 1e-3, batch: 32, stride_s: 0.1, seed: self.seed as i64 };
            net.train(std::slice::from_ref(&series), mode, &cfg, &mut |_| true)?;
        }
        if mode.pretrains() {
            self.origin = format!("{}, adapted ({}) on the session", self.origin, mode.name());
        }
        self.net = Some(net);
        self.samples = rows.len();
        self.worker = None;
        Ok(())
    }

    /// One step alone (its window is that step repeated); live use goes through `observe`.
    fn predict_proba(&self, x: &[f64]) -> Vec<f64> {
        match self.net.as_ref().map(|n| n.decide(&[ReactModel::row(x)])) {
            Some(Ok(p)) => p.to_vec(),
            _ => uniform(),
        }
    }

    /// The newest step joins the window; every [`LIVE_EVERY`] steps the model runs again (on
    /// the worker, once [`off_thread`](crate::intent::model::IntentModel::off_thread), where
    /// a window is sent only when the previous forward has come back).
    fn observe(&mut self, x: &[f64]) -> Vec<f64> {
        let window = self.net.as_ref().map_or(1, |n| n.window() as usize);
        if self.recent.len() == window {
            self.recent.pop_front();
        }
        self.recent.push_back(ReactModel::row(x));
        self.since += 1;
        let due = self.last.is_empty() || self.since >= LIVE_EVERY;
        let recent = (due && self.worker.is_some()).then(|| self.window());
        if let Some(w) = self.worker.as_mut() {
            if let Some(p) = w.poll() {
                self.last = p.to_vec();
            }
            if let Some(recent) = recent
                && w.send(recent)
            {
                self.since = 0;
            }
            if self.last.is_empty() {
                return uniform();
            }
        } else if due {
            self.since = 0;
            self.last = self.decide();
        }
        self.last.clone()
    }

    /// From now on, forwards run on a worker thread (the live pipeline under the wall clock).
    fn off_thread(&mut self) -> bool {
        if self.worker.is_none()
            && let Some(net) = self.net.as_ref()
        {
            match Worker::start(net, self.seed as i64, None) {
                Ok(w) => self.worker = Some(w),
                Err(e) => tracing::warn!(error = %format!("{e:#}"), "reactemg: no worker thread, forwards run inline"),
            }
        }
        self.worker.is_some()
    }

    fn forward_latency(&self) -> Option<crate::intent::live::LatencySummary> {
        self.worker.as_ref().map(|w| crate::intent::live::LatencySummary::of(w.forward_us.clone()))
    }

    fn describe(&self) -> String {
        let c = self.net.as_ref().map_or(ReactConfig::default(), |n| n.config);
        let origin = if self.origin.is_empty() { String::new() } else { format!("; {}", self.origin) };
        format!(
            "ReactEMG (causal transformer, {} × {}, {:.0} s window), {} samples{origin}",
            c.layers,
            c.width,
            c.window_s,
            crate::intent::model::group(self.samples as u64)
        )
    }

    fn config(&self) -> crate::model_spec::ModelConfig {
        crate::model_spec::ModelConfig::Reactemg { epochs: self.epochs, seed: self.seed, adapt: self.adapt }
    }

    fn state(&self) -> serde_json::Value {
        let net = self.net.as_ref();
        serde_json::json!({
            "config": net.map(|n| n.config),
            "rate_hz": net.map(|n| n.rate_hz),
            "samples": self.samples,
            "origin": self.origin,
        })
    }

    fn var_store(&self) -> Option<&nn::VarStore> {
        self.net.as_ref().map(|n| &n.vs)
    }

    fn boxed_clone(&self) -> Box<dyn crate::intent::model::IntentModel> {
        Box::new(self.copy())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intent::reactemg::tests::series;

    /// Behind the intent-model interface: trained on a session's rows, the live window gives
    /// the same probabilities from a copy and from the saved file.
    #[test]
    fn the_intent_model_trains_on_rows_and_its_copy_and_file_decide_alike() {
        use crate::intent::model::IntentModel;
        let s = series(1200);
        let rows = crate::intent::input::Rows {
            x: s.emg.iter().map(|e| e.iter().map(|v| f64::from(*v)).collect()).collect(),
            y: s.labels.iter().map(|l| *l as usize).collect(),
        };
        let mut m = ReactModel::new(1, 3, Adapt::Scratch);
        m.fit(&rows).unwrap();
        assert!(m.describe().starts_with("ReactEMG") && m.describe().contains("1,200 samples"), "{}", m.describe());
        let mut copy = m.boxed_clone();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.json");
        crate::intent::model::save(&m, Default::default(), &path).unwrap();
        let (mut back, _) = crate::intent::model::load(&path).unwrap();
        for x in rows.x.iter().take(40) {
            let p = m.observe(x);
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-6 && p.iter().all(|v| v.is_finite()), "{p:?}");
            assert_eq!(copy.observe(x), p);
            let q = back.observe(x);
            assert!(q.iter().zip(&p).all(|(a, b)| (a - b).abs() < 1e-6), "{q:?} vs {p:?}");
        }
        // A file of another shape is refused, naming it.
        let mut state = m.state();
        state["config"]["width"] = serde_json::json!(64);
        let weights = crate::intent::store::weights_path(&path, "m.safetensors");
        let err = ReactModel::from_weights(1, 3, Adapt::Scratch, &state, &weights).err().unwrap();
        assert!(format!("{err:#}").contains("m.safetensors"), "{err:#}");
    }

    /// Under the wall clock the forwards run on the worker: the thread feeding samples gets the
    /// newest probabilities that came back and never waits; a window is skipped while a forward
    /// runs; once back, the probabilities are those the inline model gives for the same window.
    #[test]
    fn off_thread_forwards_never_hold_the_feeding_thread_and_match_the_inline_ones() {
        use crate::intent::model::IntentModel;
        let s = series(600);
        let rows: Vec<Vec<f64>> = s.emg.iter().map(|e| e.iter().map(|v| f64::from(*v)).collect()).collect();
        let mut m = ReactModel::new(1, 3, Adapt::Scratch);
        m.fit(&crate::intent::input::Rows { x: rows.clone(), y: s.labels.iter().map(|l| *l as usize).collect() })
            .unwrap();
        let mut inline = m.boxed_clone();
        let gate = m.off_thread_gated();
        // The first forward is held: ten samples go through, each at once, all uniform.
        for x in &rows[..10] {
            assert_eq!(m.observe(x), uniform());
        }
        let first = inline.observe(&rows[0]);
        gate.send(()).unwrap();
        m.wait_for_forward();
        assert!(m.last.iter().zip(&first).all(|(a, b)| (a - b).abs() < 1e-6), "{:?} vs {first:?}", m.last);
        assert_eq!(m.forward_latency().unwrap().count, 1, "the nine windows after the first were skipped");
        // Released forward by forward, each step's probabilities come back as the inline model's.
        let mut m = m.copy();
        let mut inline = m.copy();
        let gate = m.off_thread_gated();
        for x in &rows[..40] {
            let want = inline.observe(x);
            let _ = gate.send(());
            m.observe(x);
            m.wait_for_forward();
            assert!(m.last.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-6), "{:?} vs {want:?}", m.last);
        }
    }
}
