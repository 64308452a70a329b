//! Batches of identification trials: a method (an explorer with a discriminator) over seeded
//! episodes, run side by side so the discriminator judges many grids at once. Every episode is
//! fixed by the run's seed and its index alone (object, placement, noise, explorer draws), so a
//! method compared with another sees the same episodes, and a run cut short resumes exactly.

use super::discriminator::{Discriminator, Judgement};
use super::explorers::{self, Decision, Explorer};
use super::tandem2d::{Episode, Shape};
use super::task::Task;
use anyhow::{Result, bail};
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

pub const METHODS: [Method; 9] = [
    Method { name: "random-walk", explorer: "random-walk", discriminator: DiscriminatorKind::Cnn },
    Method { name: "not-go-back", explorer: "not-go-back", discriminator: DiscriminatorKind::Cnn },
    Method { name: "info-gain", explorer: "info-gain", discriminator: DiscriminatorKind::Cnn },
    Method { name: "edge-follower", explorer: "edge-follower", discriminator: DiscriminatorKind::Cnn },
    Method { name: "edge-follower-seek", explorer: "edge-follower-seek", discriminator: DiscriminatorKind::Cnn },
    Method { name: "edge-icp", explorer: "edge-follower", discriminator: DiscriminatorKind::Icp },
    // The co-trained pair: explorer and CNN from one co-training checkpoint.
    Method { name: "tandem", explorer: "ppo", discriminator: DiscriminatorKind::Cnn },
    // A PPO explorer rewarded by ICP's confidence, and the 14-action agent that also names the object.
    Method { name: "ppo-icp", explorer: "ppo", discriminator: DiscriminatorKind::Icp },
    Method { name: "all-in-one", explorer: "ppo", discriminator: DiscriminatorKind::None },
];

impl Method {
    /// What the method does, in a sentence, for the console's settings.
    pub fn about(&self) -> &'static str {
        match self.name {
            "random-walk" => "random-walk: uniformly random moves; a CNN judges the grid after each contact.",
            "not-go-back" => "not-go-back: random moves that avoid cells already visited; judged by a CNN.",
            "info-gain" => "info-gain: moves towards the cells whose contact would tell the CNN most.",
            "edge-follower" => {
                "edge-follower: the paper's contour follower (hugs the edge it touched); judged by a CNN \
                 trained on noise-free grids."
            }
            "edge-follower-seek" => {
                "edge-follower-seek: ours; the follower that seeks the edge again when noise loses it."
            }
            "edge-icp" => "edge-icp: the contour follower, with ICP matching the contact points to each object.",
            "tandem" => "tandem: the co-trained PPO explorer and CNN discriminator of one checkpoint.",
            "ppo-icp" => "ppo-icp: a PPO explorer rewarded by ICP's confidence; ICP judges.",
            "all-in-one" => "all-in-one: one PPO agent with 14 actions that also names the object itself.",
            _ => "",
        }
    }

    pub fn by_name(name: &str) -> Result<Method> {
        match METHODS.iter().find(|m| m.name == name) {
            Some(m) => Ok(*m),
            None => {
                let known: Vec<&str> = METHODS.iter().map(|m| m.name).collect();
                bail!("unknown method `{name}` (one of {})", known.join(", "))
            }
        }
    }
}

/// TANDEM3D's methods, as the thesis's table lists them (random-walk first, as in TANDEM's):
/// PointNet++ judges the heuristics' clouds and the co-trained explorer's; the edge-follower's
/// contacts go to ICP for edge-ICP; the PPO methods come from a `train-tandem --task tandem3d`
/// checkpoint.
pub const METHODS_3D: [Method; 8] = [
    Method { name: "random-walk", explorer: "random-walk", discriminator: DiscriminatorKind::PointNet },
    Method { name: "not-go-back", explorer: "not-go-back", discriminator: DiscriminatorKind::PointNet },
    Method { name: "info-gain", explorer: "info-gain", discriminator: DiscriminatorKind::PointNet },
    Method { name: "edge-follower", explorer: "edge-follower", discriminator: DiscriminatorKind::PointNet },
    Method { name: "edge-icp", explorer: "edge-follower", discriminator: DiscriminatorKind::Icp },
    Method { name: "ppo-icp", explorer: "ppo", discriminator: DiscriminatorKind::Icp },
    Method { name: "all-in-one", explorer: "ppo", discriminator: DiscriminatorKind::None },
    Method { name: "tandem", explorer: "ppo", discriminator: DiscriminatorKind::PointNet },
];

/// The paper's results (1000 trials): actions and success at 0.1 % and 0.5 % noise.
pub const PAPER: [(&str, [(f64, f64); 2]); 8] = [
    ("random-walk", [(1427.0, 0.31), (1350.0, 0.27)]),
    ("not-go-back", [(684.0, 0.49), (621.0, 0.43)]),
    ("info-gain", [(435.0, 0.45), (365.0, 0.42)]),
    ("edge-follower", [(60.0, 0.91), (95.0, 0.75)]),
    ("edge-icp", [(136.0, 0.94), (401.0, 0.81)]),
    ("ppo-icp", [(921.0, 0.35), (860.0, 0.31)]),
    ("all-in-one", [(29.0, 0.23), (66.0, 0.22)]),
    ("tandem", [(55.0, 0.96), (65.0, 0.95)]),
];

/// The paper's real-robot TANDEM trials: 67 actions on average, 27 of 30 right.
pub const PAPER_REAL: [(&str, (f64, f64)); 1] = [("tandem", (67.0, 0.9))];

/// TANDEM3D's paper results: success at 0.025 % / 0.5 mm and at 0.1 % / 2 mm noise (the thesis
/// gives actions only for TANDEM3D, about 45).
pub const PAPER_3D: [(&str, [f64; 2]); 7] = [
    ("not-go-back", [0.68, 0.52]),
    ("info-gain", [0.29, 0.23]),
    ("edge-follower", [0.89, 0.83]),
    ("edge-icp", [0.26, 0.26]),
    ("ppo-icp", [0.13, 0.14]),
    ("all-in-one", [0.13, 0.12]),
    ("tandem", [0.98, 0.93]),
];

/// The paper's (actions, success) for a method of `task` at a noise level it reported (GEOTACT's
/// in the bed its rows are labelled with); actions the paper does not give are NaN.
pub fn paper_of(task: Task, method: &str, label: &str, noise: f64) -> Option<(f64, f64)> {
    if task == Task::Geotact {
        let bed = label.strip_prefix("bed ").unwrap_or(label);
        return super::geotact::trials::paper(method, bed).map(|s| (f64::NAN, s));
    }
    if task != Task::Tandem3d {
        return paper(method, noise);
    }
    let col = if (noise - 0.00025).abs() < 1e-9 {
        0
    } else if (noise - 0.001).abs() < 1e-9 {
        1
    } else {
        return None;
    };
    let success = PAPER_3D.iter().find(|(m, _)| *m == method)?.1[col];
    Some((if method == "tandem" { 45.0 } else { f64::NAN }, success))
}

/// The paper's (actions, success) for a TANDEM method at a noise level it reported.
pub fn paper(method: &str, noise: f64) -> Option<(f64, f64)> {
    let col = if (noise - 0.001).abs() < 1e-9 {
        0
    } else if (noise - 0.005).abs() < 1e-9 {
        1
    } else {
        return None;
    };
    PAPER.iter().find(|(m, _)| *m == method).map(|(_, r)| r[col])
}

/// Episode `index` of a run: its seed, then its object from a stream of its own.
pub fn episode_seed(run_seed: u64, index: usize) -> u64 {
    run_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(index as u64)
}

pub fn episode_object(seed: u64, objects: usize) -> usize {
    ChaCha8Rng::seed_from_u64(seed ^ 0x6f62_6a65_6374_0000).random_range(0..objects)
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

/// An episode in progress with its explorer.
pub struct Trial {
    pub index: usize,
    pub seed: u64,
    pub episode: Episode,
    explorer: Box<dyn Explorer>,
    pub judgement: Option<Judgement>,
    pub moves: String,
    pending: bool,
}

/// Makes an episode's explorer from its seed.
pub type ExplorerFactory = Box<dyn Fn(u64) -> Result<Box<dyn Explorer>>>;

/// The heuristic explorers' factory.
pub fn heuristic_factory(name: &'static str) -> ExplorerFactory {
    Box::new(move |seed| explorers::heuristic(name, seed))
}

/// What every episode of a batch shares. It owns its objects and explorer factory, so a
/// monitor or a job can keep it as long as the run goes on.
pub struct Batch {
    pub shapes: Vec<Shape>,
    pub explorer: ExplorerFactory,
    pub noise: f64,
    /// The run's seed: episode `i` is fixed by it and `i`.
    pub seed: u64,
    /// Episodes run side by side.
    pub parallel: usize,
}

impl Trial {
    pub fn new(batch: &Batch, index: usize) -> Result<Trial> {
        let seed = episode_seed(batch.seed, index);
        let episode = Episode::new(&batch.shapes, episode_object(seed, batch.shapes.len()), seed, batch.noise)?;
        let explorer = (batch.explorer)(seed ^ 0x6578_706c_6f72_6572)?;
        Ok(Trial { index, seed, episode, explorer, judgement: None, moves: String::new(), pending: true })
    }

    pub fn done(&self) -> bool {
        self.judgement.as_ref().is_some_and(|j| j.confident) || self.episode.finished()
    }

    /// Whether the grid changed since the last judgement.
    pub fn pending(&self) -> bool {
        self.pending
    }

    /// One explorer action. A declaration (all-in-one) counts as an action and ends the episode
    /// with that answer; it is stored as `!` after the moves.
    pub fn advance(&mut self, discriminator: &mut dyn Discriminator) -> Result<()> {
        self.advance_given(discriminator, None)
    }

    /// [`Trial::advance`] with the policy's distribution when a batch computed it.
    fn advance_given(&mut self, discriminator: &mut dyn Discriminator, given: Option<Vec<f32>>) -> Result<()> {
        let decision = match given {
            Some(p) => self.explorer.decide_given(&self.episode, p)?,
            None => self.explorer.decide(&self.episode, discriminator)?,
        };
        match decision {
            Decision::Move(a) => {
                self.moves.push(a.symbol());
                if self.episode.step(a)?.revealed {
                    self.pending = true;
                }
            }
            Decision::Declare(k) => {
                self.episode.actions += 1;
                self.moves.push(DECLARED);
                self.judgement = Some(Judgement::declared(k, self.episode.objects()));
                self.pending = false;
            }
        }
        Ok(())
    }

    pub fn record(&self) -> EpisodeRecord {
        EpisodeRecord {
            actions: self.episode.actions,
            explored: self.episode.explored(),
            contacts: self.episode.grid().contacts().len(),
            moves: self.moves.clone(),
            grid: self.episode.grid().to_text(),
            ..EpisodeRecord::judged(self.index, self.seed, self.episode.object, self.judgement.as_ref())
        }
    }
}

/// Judges, in one batch, every trial whose grid changed.
pub fn judge_pending(trials: &mut [Trial], discriminator: &mut dyn Discriminator) -> Result<()> {
    let idx: Vec<usize> = (0..trials.len()).filter(|k| trials[*k].pending).collect();
    if idx.is_empty() {
        return Ok(());
    }
    let grids: Vec<&super::tandem2d::Grid> = idx.iter().map(|k| trials[*k].episode.grid()).collect();
    let judged = discriminator.judge(&grids)?;
    for (k, j) in idx.into_iter().zip(judged) {
        trials[k].judgement = Some(j);
        trials[k].pending = false;
    }
    Ok(())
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

impl Batched for Batch {
    type Trial = Trial;
    type Judge = dyn Discriminator;

    fn parallel(&self) -> usize {
        self.parallel
    }

    fn begin(&self, index: usize) -> Result<Trial> {
        Trial::new(self, index)
    }

    fn judge(&self, trials: &mut [Trial], judge: &mut (dyn Discriminator + 'static)) -> Result<()> {
        judge_pending(trials, judge)
    }

    fn done(trial: &Trial) -> bool {
        trial.done()
    }

    fn record(trial: &Trial) -> EpisodeRecord {
        trial.record()
    }

    fn advance(trial: &mut Trial, judge: &mut (dyn Discriminator + 'static)) -> Result<()> {
        trial.advance(judge)
    }

    fn advance_all(&self, trials: &mut [Trial], judge: &mut (dyn Discriminator + 'static)) -> Result<()> {
        let given = batched_policies(trials, |t| t.explorer.policy_input(&t.episode))?;
        for (t, g) in trials.iter_mut().zip(given) {
            t.advance_given(judge, g)?;
        }
        Ok(())
    }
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
            paper: paper_of(task, method, discriminator, noise),
        }
    }

    /// The noise as the table writes it: a real run's is the real sensor's.
    pub fn noise_label(&self) -> String {
        if self.real { "real robot".into() } else { noise_text(self.noise) }
    }

    /// The row of a real robot's episodes, beside the paper's real-robot result.
    pub fn real(task: Task, method: &str, discriminator: &str, episodes: &[EpisodeRecord]) -> Row {
        let paper =
            (task == Task::Tandem).then(|| PAPER_REAL.iter().find(|(m, _)| *m == method).map(|(_, r)| *r)).flatten();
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

/// GEOTACT's rows: steps per episode, the step of the first pushing contact, the lift rate.
fn retrieval_table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| method | bed | episodes | steps | first pushing contact at step | success (lifted) | paper success |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let paper = r.paper.map_or("—".into(), |(_, s)| format!("{s:.2}"));
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {paper} |\n",
            r.method,
            r.discriminator.strip_prefix("bed ").unwrap_or(&r.discriminator),
            r.episodes,
            pm(r.actions, r.episodes),
            pm(r.explored, r.episodes),
            rate(r.success, r.episodes)
        ));
    }
    out
}

fn identification_table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| method | discriminator | noise | episodes | actions | explored pixels | success | sure before the limit | paper actions | paper success |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let (pa, ps) = match r.paper {
            Some((a, s)) if a.is_nan() => ("—".into(), format!("{s:.2}")),
            Some((a, s)) => (format!("{a:.0}"), format!("{s:.2}")),
            None => ("—".into(), "—".into()),
        };
        let method = if r.task == Task::Tandem { r.method.clone() } else { format!("{} ({})", r.method, r.task) };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {pa} | {ps} |\n",
            method,
            r.discriminator,
            r.noise_label(),
            r.episodes,
            pm(r.actions, r.episodes),
            pm(r.explored, r.episodes),
            rate(r.success, r.episodes),
            rate(r.confident, r.episodes)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::icp::{Icp, IcpConfig};
    use super::*;

    fn shapes() -> Vec<Shape> {
        vec![
            Shape::rectangle("bar", 0.14, 0.03),
            Shape::rectangle("square", 0.06, 0.06),
            Shape::rectangle("slab", 0.10, 0.06),
        ]
    }

    #[test]
    fn edge_icp_identifies_rectangles_and_results_do_not_depend_on_batching() {
        let shapes = shapes();
        let method = Method::by_name("edge-icp").unwrap();
        let indices: Vec<usize> = (0..12).collect();
        let collect = |parallel: usize| {
            let mut icp = Icp::new(&shapes, IcpConfig::default());
            let mut out = Vec::new();
            let batch = Batch {
                shapes: shapes.clone(),
                explorer: heuristic_factory(method.explorer),
                noise: 0.0,
                seed: 10,
                parallel,
            };
            run(&batch, &mut icp, &indices, |r| {
                out.push(r);
                Ok(true)
            })
            .unwrap();
            out.sort_by_key(|r| r.index);
            out
        };
        let one = collect(1);
        assert_eq!(one, collect(5), "batching changes nothing");
        assert_eq!(one.len(), 12);
        let row = Row::new(Task::Tandem, "edge-icp", "icp", 0.0, &one);
        assert!(row.success >= 0.9, "{row:?}");
        assert!(row.actions.0 < 400.0, "{row:?}");
        for r in &one {
            // Every action is stored; the approach is neither (the episode makes it).
            assert_eq!(r.moves.len(), r.actions);
            assert_eq!(r.grid.len(), 3600);
            assert!(r.confident || r.actions == super::super::tandem2d::MAX_ACTIONS);
        }
        // Episodes are fixed by (seed, index): another run seed gives other episodes.
        let objects: Vec<usize> = (0..12).map(|i| episode_object(episode_seed(10, i), 3)).collect();
        assert_eq!(objects, one.iter().map(|r| r.object).collect::<Vec<_>>());
        let other: Vec<usize> = (0..12).map(|i| episode_object(episode_seed(11, i), 3)).collect();
        assert_ne!(objects, other);
    }

    #[test]
    fn a_stored_episode_replays_to_the_same_grid() {
        let shapes = shapes();
        let mut icp = Icp::new(&shapes, IcpConfig::default());
        let mut records = Vec::new();
        let batch = Batch {
            shapes: shapes.clone(),
            explorer: heuristic_factory("not-go-back"),
            noise: 0.005,
            seed: 3,
            parallel: 1,
        };
        run(&batch, &mut icp, &[4], |r| {
            records.push(r);
            Ok(true)
        })
        .unwrap();
        let r = &records[0];
        let mut e = Episode::new(&shapes, r.object, r.seed, 0.005).unwrap();
        for ch in r.moves.chars() {
            e.step(super::super::tandem2d::Action::from_symbol(ch).unwrap()).unwrap();
        }
        assert_eq!(e.grid().to_text(), r.grid);
    }

    #[test]
    fn the_table_puts_the_papers_numbers_beside_ours() {
        assert_eq!(paper("edge-follower", 0.005), Some((95.0, 0.75)));
        assert_eq!(paper("edge-follower", 0.02), None);
        assert!(Method::by_name("teleport").unwrap_err().to_string().contains("edge-icp"));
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
            md.contains("| edge-follower | cnn-small | 0.1 % | 2 | 60 ± 14 | 60 ± 14 | 0.50 | 1.00 | 60 | 0.91 |"),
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
