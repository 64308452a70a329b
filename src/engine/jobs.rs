//! The engine's background work: training, evaluation and synthetic data run as jobs on threads
//! of their own, each writing its own files, so the engine thread only starts them and collects
//! their results; it keeps serving the emergency stop meanwhile.

use super::Engine;
use super::iteration::{self, Trained};
use crate::clock::{Nanos, hms};
use crate::jobs::Job;
use crate::protocol::Event;
use crate::report::records::IterationMetrics;
use crate::session::SessionEvent;
use anyhow::Result;
use std::path::PathBuf;

/// The job the runner waits for. Each writes its own files (models, reports, synthetic
/// recordings): nothing slow runs on the engine thread, which carries the emergency stop.
pub(super) enum RunningJob {
    /// The trained classifier and its model file.
    Train(Job<(Trained, String)>),
    /// The metrics, and why the report could not be written if it could not.
    Evaluate(Job<(IterationMetrics, Option<String>)>),
    Generate(Job<Vec<crate::session::RecordingEntry>>),
}

impl Engine {
    /// Starts background work on a thread of its own.
    pub(super) fn spawn<T: Send + 'static>(
        &self,
        name: &str,
        work: impl FnOnce(&crate::jobs::Progress) -> Result<T> + Send + 'static,
    ) -> Job<T> {
        #[cfg(test)]
        let work = {
            let gate = self.job_gate.clone();
            move |p: &crate::jobs::Progress| {
                if let Some(g) = gate {
                    g.pass();
                }
                work(p)
            }
        };
        Job::start(name, work)
    }

    /// True while the runner waits for a background job.
    pub fn job_pending(&self) -> bool {
        self.job.is_some()
    }

    /// Blocks until the running job (if any) has ended; the next [`tick`](Self::tick) hands its
    /// result to the runner. A driver on the virtual clock calls this before moving time on, so
    /// a job takes no session time and a run is the same every time.
    pub fn wait_for_job(&mut self) {
        match &mut self.job {
            None => {}
            Some(RunningJob::Train(j)) => j.wait(),
            Some(RunningJob::Evaluate(j)) => j.wait(),
            Some(RunningJob::Generate(j)) => j.wait(),
        }
    }

    /// Collects a finished job and tells the runner.
    pub(super) fn poll_job(&mut self, now: Nanos) -> Result<()> {
        let ok = match &mut self.job {
            None => return Ok(()),
            Some(RunningJob::Train(job)) => match job.poll() {
                None => return Ok(()),
                Some(result) => {
                    self.job = None;
                    self.trained(result, now)?
                }
            },
            Some(RunningJob::Evaluate(job)) => match job.poll() {
                None => return Ok(()),
                Some(result) => {
                    self.job = None;
                    self.evaluated(result, now)?
                }
            },
            Some(RunningJob::Generate(job)) => match job.poll() {
                None => return Ok(()),
                Some(result) => {
                    self.job = None;
                    self.generated(result, now)?
                }
            },
        };
        let cmds = self.runner.step(Event::JobDone { ok }, now);
        self.apply(cmds, now)
    }

    pub(super) fn trained(&mut self, result: Result<(Trained, String)>, t: Nanos) -> Result<bool> {
        let (trained, file) = match result {
            Ok(done) => done,
            Err(e) => {
                let why = format!("{e:#}");
                self.alarm(t, format!("{} training failed: {why}", hms(t)));
                self.review_error = Some(why.clone());
                self.log(t, SessionEvent::TrainingFailed { error: why })?;
                return Ok(false);
            }
        };
        let iteration = trained.review.iteration;
        self.log(
            t,
            SessionEvent::ModelTrained {
                iteration,
                file,
                model: trained.review.model.clone(),
                train_accuracy: trained.review.train_accuracy,
                test_accuracy: trained.review.test_accuracy,
            },
        )?;
        // A retraining says so, with its time: the review's figures may well not change.
        let again = self.trained_iterations.contains(&iteration);
        self.trained_iterations.push(iteration);
        self.message = Some(format!(
            "classifier {} at {}: {}",
            if again { "retrained" } else { "trained" },
            hms(t),
            trained.review.model
        ));
        self.model = Some(trained.model);
        self.review = Some(trained.review);
        Ok(true)
    }

    pub(super) fn generated(&mut self, result: Result<Vec<crate::session::RecordingEntry>>, t: Nanos) -> Result<bool> {
        match result {
            Ok(entries) => {
                let files: Vec<String> = entries.iter().map(|e| e.file.clone()).collect();
                let samples: u64 = entries.iter().map(|e| e.samples).sum();
                for e in entries {
                    self.writer().add_entry(e)?;
                }
                self.message = Some(format!("synthetic data: {samples} samples in {} files", files.len()));
                self.log(t, SessionEvent::SyntheticGenerated { files, samples })?;
                Ok(true)
            }
            Err(e) => {
                // Onboarding goes on with the real recordings only.
                let why = format!("{e:#}");
                self.alarm(t, format!("{} no synthetic data: {why}", hms(t)));
                self.log(t, SessionEvent::GenerationFailed { error: why })?;
                Ok(false)
            }
        }
    }

    pub(super) fn evaluated(&mut self, result: Result<(IterationMetrics, Option<String>)>, t: Nanos) -> Result<bool> {
        let (metrics, report_error) = match result {
            Ok(done) => done,
            Err(e) => {
                let why = format!("{e:#}");
                self.alarm(t, format!("{} evaluation failed: {why}", hms(t)));
                self.log(t, SessionEvent::EvaluationFailed { error: why })?;
                return Ok(false);
            }
        };
        self.accuracies.retain(|(i, _)| *i != metrics.iteration);
        self.accuracies.push((metrics.iteration, metrics.metrics.accuracy));
        self.log(
            t,
            SessionEvent::Evaluated {
                iteration: metrics.iteration,
                accuracy: metrics.metrics.accuracy,
                motor_command_accuracy: metrics.metrics.motor_command_accuracy,
                open_weight_variance: metrics.separability.open_weight_variance,
            },
        )?;
        // The evaluation passes in a moment: the next stage's screen says it ran, and what it found.
        let stage = self.runner.view(t).stage_index + 1;
        self.message = Some(format!(
            "{} stage {stage} evaluated iteration {}: motor-command {:.0} %, per-timestep {:.0} % on the held-out recordings",
            hms(t),
            metrics.iteration,
            metrics.metrics.motor_command_accuracy * 100.0,
            metrics.metrics.accuracy * 100.0
        ));
        if let Some(e) = report_error {
            self.alarm(t, format!("{} the report could not be written: {e}", hms(t)));
        }
        Ok(true)
    }
}

impl Engine {
    pub(super) fn start_training(
        &mut self,
        iteration: u32,
        model: crate::model_spec::ModelConfig,
        data: crate::protocol::TrainData,
        t: Nanos,
    ) -> Result<()> {
        self.review = None;
        self.review_error = None;
        let request = iteration::TrainRequest {
            dir: self.session_dir.clone(),
            entries: self.writer().meta().recordings.clone(),
            config: model,
            data,
            iteration,
            seed: self.seed,
            store: self.data_dir.clone(),
            subject: self.subject.clone(),
        };
        self.log(t, SessionEvent::TrainingStarted { iteration })?;
        let dir = self.session_dir.clone();
        self.job = Some(RunningJob::Train(self.spawn("training", move |p| {
            let trained = iteration::train(request, p)?;
            p.report(1.0, "saving the model");
            let file = iteration::save_trained(&dir, &trained)?;
            Ok((trained, file))
        })));
        Ok(())
    }

    /// Starts the evaluation of the classifier in use; false when there is none to evaluate.
    pub(super) fn start_evaluation(&mut self, iteration: u32, t: Nanos) -> bool {
        let Some(model) = self.model.as_ref().map(|m| m.boxed_clone()) else {
            self.alarm(t, format!("{} nothing to evaluate: no classifier is trained", hms(t)));
            return false;
        };
        let dir = self.session_dir.clone();
        let entries = self.writer().meta().recordings.clone();
        let seed = self.seed;
        self.job = Some(RunningJob::Evaluate(self.spawn("evaluation", move |p| {
            let metrics = iteration::evaluate(&dir, &entries, model.as_ref(), iteration, p)?;
            p.report(0.95, "writing the report");
            let report_error = iteration::save_evaluation(&dir, &metrics, seed)?;
            Ok((metrics, report_error))
        })));
        true
    }

    pub(super) fn start_generation(
        &mut self,
        iteration: u32,
        models: String,
        per_intent: u32,
        prompt: u32,
        t: Nanos,
    ) -> Result<()> {
        let models = if std::path::Path::new(&models).is_absolute() {
            PathBuf::from(&models)
        } else {
            self.data_dir.join("models").join(&models)
        };
        self.log(t, SessionEvent::GenerationStarted { iteration, per_intent })?;
        let request = iteration::GenerateRequest {
            dir: self.session_dir.clone(),
            entries: self.writer().meta().recordings.clone(),
            iteration,
            models,
            per_intent,
            prompt,
            seed: self.seed,
        };
        self.job = Some(RunningJob::Generate(self.spawn("synthetic data", move |p| iteration::generate(request, p))));
        Ok(())
    }
}
