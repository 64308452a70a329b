//! `evaluate --model metaemg`: MetaEMG in the evaluation's folds. The fold's training parts are
//! its meta-training tasks (each split at its own first relax–open–relax–close round: support
//! before, query after; a part holding one round only is split in halves); on each test part
//! the meta-trained network adapts, as it learned to, on the part's first round and is scored
//! on the rest. So its scored rows are fewer than the other models' (each test part's first
//! round is its adaptation data, never scored), and a row is a window (2 s by default, labelled
//! by its last sample) every `stride` samples.
//!
//! Live scoring runs the window predictions through the live pipeline's median filter (its
//! 0.2 s, in windows) and takes a decision at 5 Hz, as for the other models.

use super::{Cache, Fold, FoldScores, TestPart, missing_classes, part_name};
use crate::experiment::metaemg::Options;
use crate::intent::live::MEDIAN_WINDOW;
use crate::intent::model::{CLASSES, argmax};
use crate::learn::corpus::{RecordingRef, Task, WindowSet, first_round_end, window_split};
use crate::learn::maml::{FunctionalMlp, adapt, forward, meta_train};
use crate::session::catalogue::Stored;
use crate::signal::clip_scale;
use crate::signal::filter::MedianFilter;
use crate::vocab::CHANNELS;
use anyhow::{Result, bail};

/// A part's windows, scaled as the networks read them, split at `split` samples.
fn windows(
    cache: &mut Cache,
    cat: &[Stored],
    i: usize,
    part: super::Part,
    opts: &Options,
    halves: bool,
) -> Result<(WindowSet, WindowSet, f64)> {
    let rec = cache.part(i, part)?;
    let scaled: Vec<[f32; CHANNELS]> = rec.samples.iter().map(|s| s.emg.map(clip_scale)).collect();
    let labels: Vec<u8> = rec.samples.iter().map(|s| s.gt).collect();
    if let Some(k) = labels.iter().find(|l| **l as usize >= CLASSES) {
        bail!("{}: label {k} is past relax/open/close; MetaEMG classifies those three", cat[i].name());
    }
    let mut split = first_round_end(&labels);
    if split >= labels.len() && halves {
        split = labels.len() / 2;
    }
    let (support, query) = window_split(&scaled, &labels, opts.spec, split);
    Ok((support, query, rec.rate_hz))
}

pub(crate) fn score_fold(
    cache: &mut Cache,
    cat: &[Stored],
    fold: &Fold,
    opts: &Options,
    seed: i64,
) -> Result<FoldScores> {
    let mut labels = Vec::new();
    for &(i, part) in &fold.train {
        if let Some(why) = cache.lacks_rows(i, part)? {
            return Ok(FoldScores::unscored(format!("{}: {why}", fold.name)));
        }
        labels.extend(cache.part(i, part)?.samples.iter().map(|s| s.gt as usize));
    }
    if let Some(why) = missing_classes(cat, fold, &labels) {
        return Ok(FoldScores::unscored(why));
    }
    let mut tasks = Vec::new();
    let mut train_rows = 0;
    for &(i, part) in &fold.train {
        let (support, query, _) = windows(cache, cat, i, part, opts, true)?;
        if support.is_empty() || query.is_empty() {
            bail!(
                "{}: too short for a support and a query set of {}-sample windows (MetaEMG's tasks)",
                cat[i].name(),
                opts.spec.window
            );
        }
        train_rows += (support.len() + query.len()) as usize;
        let recording = RecordingRef {
            subject: cat[i].subject.clone(),
            day: cat[i].day,
            condition: cat[i].condition,
            path: cat[i].path.clone(),
        };
        tasks.push(Task { recording, support: support.to(opts.device), query: query.to(opts.device) });
    }
    let mut meta = FunctionalMlp::new(opts.model, seed, opts.device);
    meta_train(
        &mut meta,
        &tasks,
        &crate::learn::maml::MamlConfig { seed, ..opts.maml.clone() },
        &crate::jobs::Progress::unwatched(),
    )?;
    let mut out = FoldScores { train_rows, ..Default::default() };
    for &(i, part) in &fold.test {
        if let Some(why) = cache.lacks_rows(i, part)? {
            out.skipped.push(why);
            continue;
        }
        let (support, query, rate) = windows(cache, cat, i, part, opts, false)?;
        if support.is_empty() || query.is_empty() {
            out.skipped.push(format!(
                "{}: holds no more than one round of {}-sample windows (MetaEMG adapts on a test part's first \
                 round and scores the rest)",
                cat[i].name(),
                opts.spec.window
            ));
            continue;
        }
        let fast = adapt(&meta.params, &support.to(opts.device), opts.maml.finetune_epochs, opts.maml.inner_lr, false);
        let probs: Vec<Vec<f64>> = tch::no_grad(|| -> Result<Vec<Vec<f64>>> {
            let p = forward(&fast, &query.x.to(opts.device)).softmax(-1, tch::Kind::Double).to(tch::Device::Cpu);
            let classes = p.size()[1] as usize;
            let flat = Vec::<f64>::try_from(p.flatten(0, -1))?;
            Ok(flat.chunks(classes.max(1)).map(<[f64]>::to_vec).collect())
        })?;
        let truth: Vec<u8> = Vec::<i64>::try_from(&query.y)?.iter().map(|y| *y as u8).collect();
        out.window.0.extend(probs.iter().map(|p| argmax(p) as u8));
        out.window.1.extend(&truth);
        // The live pipeline's median filter, at the windows' rate; its 5 Hz decisions follow.
        let window_rate = rate / opts.spec.stride as f64;
        let width = (MEDIAN_WINDOW / opts.spec.stride).max(1);
        let mut median: Vec<MedianFilter> = (0..CLASSES).map(|_| MedianFilter::new(width)).collect();
        let filtered: Vec<Vec<f64>> =
            probs.iter().map(|p| p.iter().zip(median.iter_mut()).map(|(v, m)| m.push(*v)).collect()).collect();
        out.parts.push(TestPart { name: part_name(cat, i, part), rate_hz: window_rate, truth, probs: filtered });
    }
    Ok(out)
}
