//! `evaluate --augment chatemg`: ChatEMG's augmentation in the folds. Three generators (one per
//! intent, ChatEMG's small configuration, [`crate::experiment::chatemg`]) are trained on every
//! recording of the store that is not a test subject's, kept under
//! `<store>/.models/chatemg-evaluate/<corpus>/`, and continue random stretches of the fold's
//! training part; the synthetic windows join the training rows.
//!
//! Each synthetic window weighs as many rows as one of the experiment's support windows stands
//! for (`spec.stride`, 16 time steps): a window model gets the window that many times, a
//! single-step model that many of its generated frames, evenly spaced after the prompt. The
//! synthetic share of the training set is then the experiment's, whatever the input.

use super::{Cache, Fold};
use crate::experiment::chatemg::{self, Options};
use crate::intent::input::Rows;
use crate::learn::chatemg::ChatEmg;
use crate::learn::corpus::RecordingRef;
use crate::model_spec::InputSpec;
use crate::session::catalogue::Stored;
use anyhow::{Result, bail};
use std::collections::BTreeSet;
use std::path::PathBuf;

/// What `--augment chatemg` runs with.
#[derive(Debug, Clone)]
pub struct Augmentation {
    pub chatemg: Options,
    /// `<store>/.models/chatemg-evaluate`.
    pub models: PathBuf,
}

impl Augmentation {
    pub fn new(models: PathBuf) -> Augmentation {
        Augmentation { chatemg: Options::small(chatemg::Scenario::Subject), models }
    }

    /// Whether `input` can take synthetic windows, and why not.
    pub fn check(&self, input: InputSpec) -> Result<()> {
        let window = crate::learn::onboard::sequence_len(&self.chatemg.generator);
        match input {
            InputSpec::Emg => Ok(()),
            InputSpec::Window { samples, .. } if samples as usize == window => Ok(()),
            InputSpec::Window { samples, .. } => {
                bail!("--augment chatemg: ChatEMG generates {window}-sample windows, the model reads {samples}")
            }
            InputSpec::Features { .. } | InputSpec::Multimodal => bail!(
                "--augment chatemg: for models on single time steps or 256-sample windows (lda, forest, transformer)"
            ),
        }
    }

    pub fn describe(&self) -> serde_json::Value {
        let o = &self.chatemg;
        serde_json::json!({
            "kind": "chatemg", "generator": o.generator, "iterations": o.training.iterations,
            "synthetic_per_intent": o.synthetic, "prompt": o.prompt, "weight": o.spec.stride,
        })
    }

    /// The generators for the fold's corpus (every recording of another subject than its test
    /// parts'), trained once; `None` and why when there is no such recording.
    pub(super) fn generators(
        &self,
        cat: &[Stored],
        fold: &Fold,
        notes: &mut Vec<String>,
    ) -> Result<Result<Vec<ChatEmg>, String>> {
        use sha2::Digest;
        let test: BTreeSet<&str> = fold.test.iter().map(|&(i, _)| cat[i].subject.as_str()).collect();
        let corpus: Vec<RecordingRef> = cat
            .iter()
            .filter(|r| !test.contains(r.subject.as_str()))
            .map(|r| RecordingRef {
                subject: r.subject.clone(),
                day: r.day,
                condition: r.condition,
                path: r.path.clone(),
            })
            .collect();
        if corpus.is_empty() {
            let subjects: Vec<&str> = test.into_iter().collect();
            return Ok(Err(format!(
                "{}: no recording of another subject than {} to train ChatEMG on",
                fold.name,
                subjects.join(", ")
            )));
        }
        let mut names: Vec<String> = corpus.iter().map(|r| r.path.display().to_string()).collect();
        names.sort();
        let key: String =
            sha2::Sha256::digest(names.join("\n").as_bytes()).iter().take(8).map(|b| format!("{b:02x}")).collect();
        let started = std::time::Instant::now();
        let progress = crate::jobs::Progress::unwatched();
        let generators = chatemg::generators(&corpus, &self.chatemg, &self.models.join(key), &progress)?;
        notes.push(format!(
            "{}: ChatEMG's generators on {} recording(s) of other subjects ready in {:.0} s",
            fold.name,
            corpus.len(),
            started.elapsed().as_secs_f64()
        ));
        Ok(Ok(generators))
    }

    /// Synthetic training rows for `input`, continuing stretches of the fold's training part.
    pub(super) fn rows(
        &self,
        generators: &[ChatEmg],
        cache: &mut Cache,
        fold: &Fold,
        input: InputSpec,
        seed: i64,
    ) -> Result<Rows> {
        let (mut emg, mut labels) = (Vec::new(), Vec::new());
        for &(i, part) in &fold.train {
            let rec = cache.part(i, part)?;
            emg.extend(rec.samples.iter().map(|s| s.emg));
            labels.extend(rec.samples.iter().map(|s| s.gt));
        }
        let o = &self.chatemg;
        let windows = chatemg::synthetic_from(generators, &emg, &labels, o, seed)
            .map_err(|e| anyhow::anyhow!("{}: {e:#} in its training part", fold.name))?;
        let weight = o.spec.stride.max(1);
        let mut out = Rows::default();
        match input {
            InputSpec::Window { pool, .. } => {
                let rows = windows.pooled(i64::from(pool)).rows()?;
                for (x, y) in rows.x.iter().zip(&rows.y) {
                    for _ in 0..weight {
                        out.x.push(x.clone());
                        out.y.push(*y);
                    }
                }
            }
            _ => {
                let frames = windows.rows()?;
                let window = crate::learn::onboard::sequence_len(&o.generator);
                let generated = window.saturating_sub(o.prompt).max(1);
                for (x, y) in frames.x.iter().zip(&frames.y) {
                    for k in 0..weight {
                        let t = o.prompt.min(window - 1) + k * generated / weight;
                        let at = t.min(window - 1) * crate::vocab::CHANNELS;
                        out.x.push(x[at..at + crate::vocab::CHANNELS].to_vec());
                        out.y.push(*y);
                    }
                }
            }
        }
        Ok(out)
    }
}
