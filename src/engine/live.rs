//! Live control: the classifier takes the orthosis (practice, the functional task, a
//! classifier-controlled recording). It decides at 5 Hz through the live pipeline, the safety
//! guard judges every command, and a pause or the end of the stage gives the motor back, held.

use super::Engine;
use crate::clock::{Nanos, hms};
use crate::device::armband::EmgSample;
use crate::intent::live::{LatencySummary, LivePipeline};
use crate::protocol::Bars;
use crate::protocol::StageKind;
use crate::session::{DecisionMotor, SessionEvent};
use crate::vocab::{Intent, Verdict};
use anyhow::Result;
use std::collections::VecDeque;

/// The classifier's live output, for the practice screen.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveView {
    pub kind: StageKind,
    /// Filtered probabilities of relax, open, close.
    pub probs: [f64; 3],
    /// Recent decisions, oldest first.
    pub history: Vec<Intent>,
    pub latency: LatencySummary,
    pub decisions: u64,
    pub feedback: bool,
    pub motor: bool,
    /// The cue the OT is giving (practice), if any.
    pub cue: Option<Intent>,
}

/// The live classifier while it runs.
pub(super) struct Live {
    pub(super) kind: StageKind,
    pub(super) pipeline: LivePipeline,
    pub(super) feedback: bool,
    pub(super) motor: bool,
    pub(super) cue: Option<Intent>,
    pub(super) shown: ShownBars,
}

/// What the subject's bars show of the classifier's (open, close) probabilities under the
/// protocol's [`Bars`].
pub(super) struct ShownBars {
    bars: Bars,
    first: Option<(f32, f32)>,
    recent: VecDeque<(f32, f32)>,
    rng: rand_chacha::ChaCha8Rng,
}

impl ShownBars {
    /// A shuffled run shows a sample from between 1000 and 4000 samples back (10–40 s at 100 Hz):
    /// older than a cue or two, so the bars move as usual but not with what the subject does now.
    const RECENT: usize = 4000;
    const LAG: usize = 1000;

    pub(super) fn new(bars: Bars, seed: u64) -> ShownBars {
        use rand::SeedableRng;
        ShownBars { bars, first: None, recent: VecDeque::new(), rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed) }
    }

    pub(super) fn show(&mut self, open: f32, close: f32) -> (f32, f32) {
        use rand::RngExt;
        let first = *self.first.get_or_insert((open, close));
        match self.bars {
            Bars::Classifier => (open, close),
            Bars::Frozen => first,
            Bars::Shuffled => {
                if self.recent.len() == Self::RECENT {
                    self.recent.pop_front();
                }
                self.recent.push_back((open, close));
                match self.recent.len().checked_sub(Self::LAG) {
                    Some(older) if older > 0 => self.recent[self.rng.random_range(0..older)],
                    _ => first,
                }
            }
        }
    }
}

impl Engine {
    /// Hands the classifier to the live pipeline (it comes back in [`stop_live`](Self::stop_live)).
    pub(super) fn start_live(&mut self, kind: StageKind, feedback: bool, motor: bool, t: Nanos) -> Result<()> {
        self.stop_live(t)?;
        let Some(model) = self.model.take() else {
            self.alarm(t, format!("{} no classifier is trained: the orthosis stays still", hms(t)));
            return self.log(t, SessionEvent::LiveRefused { reason: "no classifier".into() });
        };
        if motor {
            self.rig.orthosis.set_closed_loop(true, t);
        }
        let mut model = model;
        // Under the wall clock a slow forward must not hold the engine thread, which carries the
        // emergency stop; the virtual clock waits for each one, so a run is the same every time.
        if !self.clock.is_virtual() && model.off_thread() {
            tracing::debug!("the classifier's forwards run on a worker thread");
        }
        let pipeline = LivePipeline::new(model, crate::device::DECISION_RATE_HZ);
        let shown = ShownBars::new(self.bars, self.seed ^ t);
        self.live = Some(Live { kind, pipeline, feedback, motor, cue: None, shown });
        Ok(())
    }

    pub(super) fn stop_live(&mut self, t: Nanos) -> Result<()> {
        let Some(live) = self.live.take() else { return Ok(()) };
        if live.motor {
            self.rig.orthosis.set_closed_loop(false, t);
            // The classifier's last command went out after the status was read: the guard
            // holds after any motion, whatever that status says.
            self.hold_tendon(t);
        }
        if live.feedback {
            let _ = self.rig.orthosis.set_feedback(0.0, 0.0, t);
            self.rig.subject(|s| s.on_feedback(0.0, 0.0, t));
        }
        let latency = live.pipeline.latency();
        let forward = live.pipeline.model().forward_latency().filter(|f| f.count > 0);
        self.log(
            t,
            SessionEvent::LiveSummary {
                decisions: live.pipeline.decisions(),
                latency_p50_us: latency.p50_us,
                latency_p99_us: latency.p99_us,
                latency_max_us: latency.max_us,
                forward_p99_us: forward.map(|f| f.p99_us),
                forward_max_us: forward.map(|f| f.max_us),
            },
        )?;
        // An adapting model (SemiEMG) keeps what it learned live.
        self.model = Some(live.pipeline.into_model());
        Ok(())
    }

    /// One sample through the live classifier: bars, LED feedback, and a decision at 5 Hz.
    pub(super) fn live_sample(&mut self, s: &EmgSample) -> Result<()> {
        let Some(live) = self.live.as_mut() else { return Ok(()) };
        let step = match live.pipeline.push(s.t, &s.emg, s.ipsilateral.as_ref()) {
            Ok(step) => step,
            Err(e) => {
                let what = format!("classifier: {e}");
                self.stop_live(s.t)?;
                return self.fault(s.t, what);
            }
        };
        let (feedback, motor) = (live.feedback, live.motor);
        let (open, close) = live.shown.show(step.probs[1] as f32, step.probs[2] as f32);
        if feedback {
            self.rig.subject(|subject| subject.on_feedback(open, close, s.t));
        }
        let Some(decision) = step.decision else { return Ok(()) };
        if feedback && let Err(e) = self.rig.orthosis.set_feedback(open, close, s.t) {
            tracing::debug!("LED bars: {e}");
        }
        let outcome = if motor {
            match self.rig.orthosis.decide(decision.intent, s.t) {
                Ok(Verdict::Sent { command }) => {
                    self.last_motor = Some((command, s.t));
                    self.motor_commands += 1;
                    DecisionMotor::Sent
                }
                Ok(v) => DecisionMotor::from(&v),
                Err(e) => {
                    self.fault(s.t, format!("orthosis: {e}"))?;
                    DecisionMotor::Failed
                }
            }
        } else {
            DecisionMotor::Display
        };
        let p = decision.probs;
        self.log(
            s.t,
            SessionEvent::Decision {
                intent: decision.intent,
                p: [round3(p[0]), round3(p[1]), round3(p[2])],
                motor: outcome,
                latency_us: (decision.latency_us * 10.0).round() / 10.0,
            },
        )
    }
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

#[cfg(test)]
mod tests {
    use super::super::tests::{TICK, engine};
    use super::{Bars, ShownBars};

    #[test]
    fn sham_bars_show_the_first_or_an_older_moment_never_the_present() {
        let probs = |i: usize| ((i % 97) as f32 / 100.0, (i % 89) as f32 / 100.0);
        let mut real = ShownBars::new(Bars::Classifier, 1);
        assert!((0..50).all(|i| real.show(probs(i).0, probs(i).1) == probs(i)));
        let mut frozen = ShownBars::new(Bars::Frozen, 1);
        assert!((0..5000).all(|i| frozen.show(probs(i).0, probs(i).1) == probs(0)));
        let mut shuffled = ShownBars::new(Bars::Shuffled, 1);
        let mut distinct = std::collections::BTreeSet::new();
        for i in 0..6000 {
            let shown = shuffled.show(probs(i).0, probs(i).1);
            if i <= ShownBars::LAG {
                assert_eq!(shown, probs(0), "too young to shuffle: the first is held");
            } else {
                // The shown moment is one of the samples 1000–4000 back.
                let back = (ShownBars::LAG..=ShownBars::RECENT.min(i)).any(|k| probs(i - k) == shown);
                assert!(back, "sample {i}: {shown:?} is not an older moment");
                distinct.insert((shown.0.to_bits(), shown.1.to_bits()));
            }
        }
        assert!(distinct.len() > 100, "the shuffled bars move: {}", distinct.len());
    }
    use crate::clock::{Clock, NANOS_PER_SEC};
    use crate::engine::EngineAction;
    use crate::protocol::{OperatorAction, Phase};

    #[test]
    fn a_pause_takes_the_orthosis_from_the_classifier_and_a_resume_gives_it_back() {
        let data = tempfile::tempdir().unwrap();
        let (mut e, clock, gate) = engine(data.path());
        gate.allow(10);
        while !matches!(e.phase(), Phase::Live { .. }) {
            assert!(clock.now() < 120 * NANOS_PER_SEC, "practice never started: {:?}", e.phase());
            e.wait_for_job();
            clock.advance(TICK);
            e.tick().unwrap();
        }
        for _ in 0..200 {
            clock.advance(TICK);
            e.tick().unwrap();
        }
        let live = e.snapshot().live.expect("the classifier runs the practice");
        assert!((9..=11).contains(&live.decisions), "5 Hz over 2 s: {} decisions", live.decisions);
        assert!(e.model.is_none(), "the live pipeline holds the classifier");

        e.handle(EngineAction::Protocol(OperatorAction::Pause)).unwrap();
        assert!(e.snapshot().live.is_none(), "paused: no classifier drives anything");
        assert!(!e.tendon().is_moving(), "the tendon is left held: {:?}", e.tendon());
        assert!(e.model.is_some(), "the classifier came back from the pipeline");
        let decided = live.decisions;
        for _ in 0..100 {
            clock.advance(TICK);
            e.tick().unwrap();
        }
        assert!(e.snapshot().live.is_none(), "nothing decides while paused");

        e.handle(EngineAction::Protocol(OperatorAction::Resume)).unwrap();
        for _ in 0..100 {
            clock.advance(TICK);
            e.tick().unwrap();
        }
        let again = e.snapshot().live.expect("the practice goes on after the resume");
        assert!(again.decisions >= 4, "a new pipeline decides again: {} (had {decided})", again.decisions);
        e.finish().unwrap();
    }
}
