//! Batches of identification trials: a method (an explorer with a discriminator) over seeded
//! episodes, run side by side so the discriminator judges many grids at once. Every episode is
//! fixed by the run's seed and its index alone (object, placement, noise, explorer draws), so a
//! method compared with another sees the same episodes, and a run cut short resumes exactly.

use super::discriminator::Judgement;
use super::task::Task;
use anyhow::Result;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Which discriminator a method uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DiscriminatorKind {
    Cnn,
    /// TANDEM3D's PointNet++ on the contact cloud.
    #[serde(rename = "pointnet")]
    PointNet,
    Icp,
    /// The explorer names the object itself (all-in-one).
    None,
    /// An imported real run: the robot's own, known only by the outcomes its logs recorded.
    Recorded,
    /// GEOTACT: nothing judges; an episode succeeds when the grasp lifts the object.
    Lift,
}

/// A method of the TANDEM table that runs from heuristics: its explorer and discriminator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Method {
    pub name: &'static str,
    pub explorer: &'static str,
    pub discriminator: DiscriminatorKind,
}

/// Episode `index` of a run: its seed, then its object from a stream of its own.
pub fn episode_seed(run_seed: u64, index: usize) -> u64 {
    run_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(index as u64)
}

pub fn episode_object(seed: u64, objects: usize) -> usize {
    ChaCha8Rng::seed_from_u64(seed ^ 0x6f62_6a65_6374_0000).random_range(0..objects)
}

/// What an explorer does next: move, or (the all-in-one agent) name the object and end.
/// TANDEM3D's explorers decide among its actions (`Decision<Action3>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision<A = super::tandem::world::Action> {
    Move(A),
    Declare(usize),
}

/// How a declaration is written among an episode's moves.
pub const DECLARED: char = '!';

/// One finished episode, as stored (one JSON line each).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EpisodeRecord {
    pub index: usize,
    pub seed: u64,
    pub object: usize,
    pub prediction: usize,
    /// The discriminator was sure (≥ 0.98) before the action limit.
    pub confident: bool,
    pub correct: bool,
    pub actions: usize,
    pub explored: usize,
    pub contacts: usize,
    pub probabilities: Vec<f32>,
    /// `U`/`R`/`D`/`L` per action: with the seed, enough to replay the episode.
    pub moves: String,
    /// The final grid (`?`, `.`, `#` per cell, row-major from the bottom row).
    pub grid: String,
    /// The trial a recorded episode came from (its log folder's name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Every step's grid of a recorded episode: a real run has no seed to replay it from.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub steps: Vec<RecordedStep>,
}

impl EpisodeRecord {
    /// The record of episode `index` (seed `seed`, object `object`) as `judgement` left it: its
    /// answer and whether it was right; no judgement yet is no answer. The caller adds what the
    /// finger did.
    pub fn judged(index: usize, seed: u64, object: usize, judgement: Option<&Judgement>) -> EpisodeRecord {
        let (probabilities, best, confident) = match judgement {
            Some(j) => (j.probabilities.clone(), j.best, j.confident),
            None => (Vec::new(), super::discriminator::NO_ANSWER, false),
        };
        EpisodeRecord {
            index,
            seed,
            object,
            prediction: best,
            confident,
            correct: best == object,
            probabilities,
            ..Default::default()
        }
    }
}

/// One step of a recorded episode: the grid as [`EpisodeRecord::grid`] spells it, and the
/// finger's cell when the log marks it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedStep {
    pub grid: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger: Option<[u16; 2]>,
}

/// A task's episodes as the batch runner runs them side by side: TANDEM's grids judged by a
/// [`Discriminator`], TANDEM3D's clouds by PointNet++ (`tandem3d::trials`).
pub trait Batched {
    type Trial;
    /// What judges the trials (and what an explorer may ask, as info-gain asks the CNN).
    type Judge: ?Sized;
    /// Episodes run side by side.
    fn parallel(&self) -> usize;
    fn begin(&self, index: usize) -> Result<Self::Trial>;
    /// Judges, in one batch, every trial whose evidence changed.
    fn judge(&self, trials: &mut [Self::Trial], judge: &mut Self::Judge) -> Result<()>;
    fn done(trial: &Self::Trial) -> bool;
    fn record(trial: &Self::Trial) -> EpisodeRecord;
    /// One action of the trial's explorer.
    fn advance(trial: &mut Self::Trial, judge: &mut Self::Judge) -> Result<()>;

    /// One action of every trial's explorer; learnt explorers' policies run in one forward.
    fn advance_all(&self, trials: &mut [Self::Trial], judge: &mut Self::Judge) -> Result<()> {
        trials.iter_mut().try_for_each(|t| Self::advance(t, judge))
    }
}

/// The distributions a batch's learnt explorers need, computed together: `None` for the trials
/// whose explorer has no policy.
pub fn batched_policies<T>(
    trials: &[T],
    input: impl Fn(&T) -> Option<super::cotrain::PolicyInput>,
) -> Result<Vec<Option<Vec<f32>>>> {
    let inputs: Vec<(usize, super::cotrain::PolicyInput)> =
        trials.iter().enumerate().filter_map(|(k, t)| input(t).map(|i| (k, i))).collect();
    let mut given = vec![None; trials.len()];
    if inputs.is_empty() {
        return Ok(given);
    }
    let (at, inputs): (Vec<usize>, Vec<_>) = inputs.into_iter().unzip();
    for (k, d) in at.into_iter().zip(super::cotrain::distributions(&inputs)?) {
        given[k] = Some(d);
    }
    Ok(given)
}

/// One step of a monitor's single live trial, as the batch runner steps each of its trials:
/// judged if its evidence changed, ended (its record returned, `live` emptied) when done,
/// advanced otherwise.
pub fn step_live<C: Batched>(
    course: &C,
    live: &mut Option<C::Trial>,
    judge: &mut C::Judge,
) -> Result<Option<EpisodeRecord>> {
    let Some(trial) = live.as_mut() else { return Ok(None) };
    course.judge(std::slice::from_mut(trial), judge)?;
    if C::done(trial) {
        return Ok(live.take().map(|t| C::record(&t)));
    }
    C::advance(trial, judge)?;
    Ok(None)
}

/// Runs episodes `indices` of `course`, `course.parallel()` at a time, handing each finished
/// episode to `finished` (in the order they end). `finished` returning false stops the run early.
pub fn run<C: Batched>(
    course: &C,
    judge: &mut C::Judge,
    indices: &[usize],
    mut finished: impl FnMut(EpisodeRecord) -> Result<bool>,
) -> Result<()> {
    let mut queue = indices.iter().copied();
    let mut active: Vec<C::Trial> = Vec::new();
    loop {
        while active.len() < course.parallel().max(1) {
            let Some(i) = queue.next() else { break };
            active.push(course.begin(i)?);
        }
        if active.is_empty() {
            return Ok(());
        }
        course.judge(&mut active, judge)?;
        let mut k = 0;
        while k < active.len() {
            if C::done(&active[k]) {
                let t = active.swap_remove(k);
                if !finished(C::record(&t))? {
                    return Ok(());
                }
            } else {
                k += 1;
            }
        }
        course.advance_all(&mut active, judge)?;
    }
}

/// One row of the table: a method at a noise level, over its episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub task: Task,
    pub method: String,
    /// `icp`, or the CNN's model file name.
    pub discriminator: String,
    pub noise: f64,
    pub episodes: usize,
    pub actions: (f64, f64),
    pub explored: (f64, f64),
    pub success: f64,
    /// Share of episodes the discriminator ended sure (≥ 0.98) before the action limit.
    pub confident: f64,
    pub paper: Option<(f64, f64)>,
    /// Episodes of a real robot, imported from its logs (the noise is the real sensor's).
    pub real: bool,
}

impl Row {
    pub fn new(task: Task, method: &str, discriminator: &str, noise: f64, episodes: &[EpisodeRecord]) -> Row {
        Row {
            real: false,
            task,
            method: method.to_string(),
            discriminator: discriminator.to_string(),
            noise,
            episodes: episodes.len(),
            actions: crate::stats::mean_sd(episodes.iter().map(|e| e.actions as f64)),
            explored: crate::stats::mean_sd(episodes.iter().map(|e| e.explored as f64)),
            success: episodes.iter().filter(|e| e.correct).count() as f64 / episodes.len().max(1) as f64,
            confident: episodes.iter().filter(|e| e.confident).count() as f64 / episodes.len().max(1) as f64,
            paper: task.trial().paper(method, discriminator, noise),
        }
    }

    /// The noise as the table writes it: a real run's is the real sensor's.
    pub fn noise_label(&self) -> String {
        if self.real { "real robot".into() } else { self.task.noise_text(self.noise) }
    }

    /// The row of a real robot's episodes, beside the paper's real-robot result.
    pub fn real(task: Task, method: &str, discriminator: &str, episodes: &[EpisodeRecord]) -> Row {
        let paper = (task == Task::Tandem)
            .then(|| super::tandem::trials::PAPER_REAL.iter().find(|(m, _)| *m == method).map(|(_, r)| *r))
            .flatten();
        Row { real: true, paper, ..Row::new(task, method, discriminator, 0.0, episodes) }
    }
}

/// A flip probability as the tables write it: `0.1 %`, `0.025 %` (TANDEM3D's low setting), `none`.
pub fn noise_text(p: f64) -> String {
    match p {
        0.0 => "none".to_owned(),
        p if p < 0.001 => format!("{:.3} %", p * 100.0),
        p => format!("{:.1} %", p * 100.0),
    }
}

/// The paper-style tables, as Markdown: identification's (TANDEM, TANDEM3D), then retrieval's
/// (GEOTACT) with its own columns.
pub fn table(rows: &[Row]) -> String {
    let (retrieval, identification): (Vec<Row>, Vec<Row>) = rows.iter().cloned().partition(|r| r.task == Task::Geotact);
    match (identification.is_empty(), retrieval.is_empty()) {
        (false, true) => identification_table(&identification),
        (true, false) => retrieval_table(&retrieval),
        _ => format!("{}\n{}", identification_table(&identification), retrieval_table(&retrieval)),
    }
}

/// `mean ± sd` as the tables write it; `—` for a run without episodes (never `-0 ± -0`).
fn pm((mean, sd): (f64, f64), episodes: usize) -> String {
    if episodes == 0 || !mean.is_finite() {
        return "—".into();
    }
    // `+ 0.0` turns a negative zero into zero.
    format!("{:.0} ± {:.0}", mean + 0.0, if sd.is_finite() { sd + 0.0 } else { 0.0 })
}

/// A rate as the tables write it; `—` without episodes.
fn rate(v: f64, episodes: usize) -> String {
    if episodes == 0 || !v.is_finite() { "—".into() } else { format!("{:.2}", v + 0.0) }
}

/// A success rate's 95 % Wilson interval (`0.09–0.91`): how far a run of few episodes is from
/// the paper's figure beside it; `—` without episodes.
pub fn interval(success: f64, episodes: usize) -> String {
    if episodes == 0 || !success.is_finite() {
        return "—".into();
    }
    let (lo, hi) = crate::stats::wilson95((success * episodes as f64).round() as usize, episodes);
    format!("{lo:.2}–{hi:.2}")
}

/// GEOTACT's rows: steps per episode, the step of the first pushing contact, the lift rate.
fn retrieval_table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| method | bed | episodes | steps | first pushing contact at step | success (lifted) | 95 % CI | paper success |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let paper = r.paper.map_or("—".into(), |(_, s)| format!("{s:.2}"));
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {paper} |\n",
            r.method,
            r.discriminator.strip_prefix("bed ").unwrap_or(&r.discriminator),
            r.episodes,
            pm(r.actions, r.episodes),
            pm(r.explored, r.episodes),
            rate(r.success, r.episodes),
            interval(r.success, r.episodes)
        ));
    }
    out
}

fn identification_table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| method | discriminator | noise | episodes | actions | explored pixels | success | 95 % CI | sure before the limit | paper actions | paper success |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let (pa, ps) = match r.paper {
            Some((a, s)) if a.is_nan() => ("—".into(), format!("{s:.2}")),
            Some((a, s)) => (format!("{a:.0}"), format!("{s:.2}")),
            None => ("—".into(), "—".into()),
        };
        let method = if r.task == Task::Tandem { r.method.clone() } else { format!("{} ({})", r.method, r.task) };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {pa} | {ps} |\n",
            method,
            r.discriminator,
            r.noise_label(),
            r.episodes,
            pm(r.actions, r.episodes),
            pm(r.explored, r.episodes),
            rate(r.success, r.episodes),
            interval(r.success, r.episodes),
            rate(r.confident, r.episodes)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem::trials::{method, paper};

    #[test]
    fn the_table_puts_the_papers_numbers_beside_ours() {
        assert_eq!(paper("edge-follower", 0.005), Some((95.0, 0.75)));
        assert_eq!(paper("edge-follower", 0.02), None);
        assert!(method("teleport").unwrap_err().to_string().contains("edge-icp"));
        let rec = |actions, correct| EpisodeRecord {
            index: 0,
            seed: 0,
            object: 0,
            prediction: if correct { 0 } else { 1 },
            confident: true,
            correct,
            actions,
            explored: actions,
            contacts: 1,
            probabilities: vec![],
            moves: String::new(),
            grid: String::new(),
            ..Default::default()
        };
        let row = Row::new(Task::Tandem, "edge-follower", "cnn-small", 0.001, &[rec(50, true), rec(70, false)]);
        assert_eq!(row.success, 0.5);
        assert_eq!(row.actions.0, 60.0);
        assert!((row.actions.1 - 200f64.sqrt()).abs() < 1e-9, "sample sd");
        let md = table(&[row]);
        assert!(
            // Two episodes: the interval says how little 0.50 tells beside the paper's 0.91.
            md.contains(
                "| edge-follower | cnn-small | 0.1 % | 2 | 60 ± 14 | 60 ± 14 | 0.50 | 0.09–0.91 | 1.00 | 60 | 0.91 |"
            ),
            "{md}"
        );
        // A run stopped before its first episode: dashes, not `-0 ± -0` or NaN.
        for task in [Task::Tandem, Task::Geotact] {
            let md = table(&[Row::new(task, "edge-follower", "cnn-small", 0.001, &[])]);
            assert!(!md.contains("-0") && !md.contains("NaN"), "{md}");
            assert!(md.contains("| 0 | — | — | — |"), "{md}");
        }
    }
}
