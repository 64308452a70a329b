//! Real robot TANDEM trials, as the thesis's public code logs them: a folder per trial holding
//! `obs.npy` (T × 1 × 60 × 60 uint8 grids: 0 contact, 255 free, 127 unexplored, 63 the finger on
//! a contact pixel, 191 the finger on a free pixel), `actions.npy` and `stat.json` (`0_actions`,
//! `0_explored_pixels`, `0_success`, `0_gt`, `0_prediction`, as strings). [`import`] turns a
//! folder of them into a trials run whose episodes keep every step's grid, the finger and the
//! recorded outcome, so `trials table`, `trials judge` and the monitor's replay read real runs
//! as they read simulated ones.
//!
//! `actions.npy` is a pickled Python object array: it is not read (no reader of pickles is safe
//! against a hostile file), so the robot's own per-step probabilities are not imported;
//! `trials judge` recomputes a discriminator's on every stored grid instead.
//!
//! Ours, where the logs are silent: a grid's first index is x (our `i`, to the right), its second
//! y (our `j`, up), as `grid[x, y]` reads in numpy; the finger's cell is the centre of its marked
//! pixels; a trial that ended before the action limit ended sure (the robot stops then).

use super::world::{Cell, GRID, Grid, MAX_ACTIONS, Shape};
use crate::jobs::Progress;
use crate::tactile::discriminator::{Discriminator, Judgement};
use crate::tactile::runs::{self, DiscriminatorInfo, RunMeta, RunStatus, RunWriter};
use crate::tactile::trials::{DiscriminatorKind, EpisodeRecord, RecordedStep};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

const CONTACT: u8 = 0;
const FINGER_ON_CONTACT: u8 = 63;
const UNEXPLORED: u8 = 127;
const FINGER_ON_FREE: u8 = 191;
const FREE: u8 = 255;

/// Grids past this are refused: one before the first action, one after each, to the limit.
pub const MAX_STEPS: usize = MAX_ACTIONS + 1;
/// An `obs.npy` larger than its most steps and a generous header is refused before it is read.
const MAX_OBS_BYTES: u64 = (MAX_STEPS * GRID * GRID) as u64 + 64 * 1024;
/// `stat.json` is a handful of fields.
const MAX_STAT_BYTES: u64 = 64 * 1024;

/// What `stat.json` says of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stat {
    pub actions: usize,
    pub explored: usize,
    pub success: bool,
    pub truth: usize,
    pub prediction: usize,
}

/// One logged trial, read and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedTrial {
    /// The trial's folder name.
    pub name: String,
    /// Where it came from, as the stored episode keeps it: its run folder's name when the run
    /// holds it alone (the public code's layout), `run/trial` when it holds several, else the
    /// trial folder's name.
    pub source: String,
    pub steps: Vec<RecordedStep>,
    pub last: Grid,
    pub stat: Stat,
}

/// The grids of an `obs.npy` (its bytes; `origin` names it in errors), with the finger's cell.
pub fn parse_obs(bytes: &[u8], origin: &str) -> Result<Vec<(Grid, Option<[u16; 2]>)>> {
    // npyz's message quotes the header, which may be the file's 400 KB: cut to a line.
    let npy = npyz::NpyFile::new(bytes).map_err(|e| {
        anyhow::anyhow!("{origin}: not a NumPy .npy file ({})", crate::text::escape_control(&e.to_string()))
    })?;
    let shape = npy.shape().to_vec();
    let steps = match shape[..] {
        [t, 1, h, w] | [t, h, w] if h == GRID as u64 && w == GRID as u64 => t,
        _ => bail!(
            "{origin}: shape {}, not T × 1 × {GRID} × {GRID} (T × {GRID} × {GRID} also reads)",
            crate::text::escape_control(&format!("{shape:?}"))
        ),
    };
    if steps == 0 {
        bail!("{origin}: no grids");
    }
    if steps > MAX_STEPS as u64 {
        bail!("{origin}: {steps} grids, more than a trial's {MAX_STEPS} (the action limit and the first)");
    }
    if npy.order() != npyz::Order::C {
        bail!("{origin}: Fortran order; save it in numpy's default (C) order");
    }
    let dtype = npy.dtype();
    if dtype != npyz::DType::new_scalar("|u1".parse().expect("a type string")) {
        bail!("{origin}: elements of type {}, not uint8 (|u1)", dtype.descr());
    }
    let values: Vec<u8> = npy.into_vec().with_context(|| format!("{origin}: the data ends early"))?;
    let cells = GRID * GRID;
    let mut out = Vec::with_capacity(steps as usize);
    for (t, frame) in values.chunks_exact(cells).enumerate() {
        let mut grid = Grid::default();
        let (mut finger_sum, mut finger_cells) = ([0usize; 2], 0usize);
        for (k, &v) in frame.iter().enumerate() {
            // C order: the first index (x) is the slow one.
            let (i, j) = (k / GRID, k % GRID);
            let cell = match v {
                CONTACT | FINGER_ON_CONTACT => Cell::Contact,
                FREE | FINGER_ON_FREE => Cell::Free,
                UNEXPLORED => Cell::Unexplored,
                other => bail!(
                    "{origin}: grid {t}, pixel [{i}, {j}]: {other} is none of 0 (contact), 63, 127 (unexplored), 191, 255 (free)"
                ),
            };
            if matches!(v, FINGER_ON_CONTACT | FINGER_ON_FREE) {
                finger_sum = [finger_sum[0] + i, finger_sum[1] + j];
                finger_cells += 1;
            }
            grid.set(i, j, cell);
        }
        let finger = (finger_cells > 0).then(|| {
            let centre = |s: usize| ((s as f64 / finger_cells as f64).round() as usize).min(GRID - 1) as u16;
            [centre(finger_sum[0]), centre(finger_sum[1])]
        });
        out.push((grid, finger));
    }
    if out.len() as u64 != steps {
        bail!("{origin}: {} grids of {steps} declared", out.len());
    }
    Ok(out)
}

/// A `stat.json`'s fields, range-checked against `objects` objects.
pub fn parse_stat(text: &str, origin: &str, objects: usize) -> Result<Stat> {
    let value: serde_json::Value = serde_json::from_str(text).with_context(|| format!("{origin}: not JSON"))?;
    let Some(map) = value.as_object() else { bail!("{origin}: not a JSON object") };
    // The logger writes strings; a number or a boolean reads too.
    let field = |key: &str| -> Result<String> {
        match map.get(key) {
            Some(serde_json::Value::String(s)) => Ok(s.trim().to_owned()),
            Some(v @ (serde_json::Value::Number(_) | serde_json::Value::Bool(_))) => Ok(v.to_string()),
            Some(other) => bail!("{origin}: {key}: {other} is not a string"),
            None => bail!("{origin}: no {key}"),
        }
    };
    let count = |key: &str, most: usize| -> Result<usize> {
        let text = field(key)?;
        let n: usize = text.parse().with_context(|| format!("{origin}: {key}: `{text}` is not a whole number"))?;
        if n > most {
            bail!("{origin}: {key}: {n} is more than {most}");
        }
        Ok(n)
    };
    let success = match field("0_success")?.to_ascii_lowercase().as_str() {
        "true" | "1" => true,
        "false" | "0" => false,
        other => bail!("{origin}: 0_success: `{other}` is not True or False"),
    };
    let last = objects.saturating_sub(1);
    Ok(Stat {
        actions: count("0_actions", MAX_ACTIONS)?,
        explored: count("0_explored_pixels", GRID * GRID)?,
        success,
        truth: count("0_gt", last).with_context(|| format!("{objects} objects"))?,
        prediction: count("0_prediction", last).with_context(|| format!("{objects} objects"))?,
    })
}

/// Reads one trial's folder.
pub fn read_trial(dir: &Path, objects: usize) -> Result<LoggedTrial> {
    let read = |name: &str, most: u64| -> Result<Vec<u8>> {
        crate::files::read_regular(&dir.join(name), most).context("more than a trial's log holds")
    };
    let stat_path = dir.join("stat.json");
    let stat_bytes = read("stat.json", MAX_STAT_BYTES)?;
    let stat_text = std::str::from_utf8(&stat_bytes).with_context(|| format!("{}: not UTF-8", stat_path.display()))?;
    let stat = parse_stat(stat_text, &stat_path.display().to_string(), objects)?;
    let obs_path = dir.join("obs.npy");
    let grids = parse_obs(&read("obs.npy", MAX_OBS_BYTES)?, &obs_path.display().to_string())?;
    let last = grids.last().expect("parse_obs refuses an empty log").0.clone();
    let steps = grids.into_iter().map(|(g, finger)| RecordedStep { grid: g.to_text(), finger }).collect();
    let name = dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
    Ok(LoggedTrial { source: name.clone(), name, steps, last, stat })
}

/// How deep below the import's folder trial folders are looked for.
const MAX_DEPTH: usize = 8;
/// Folders visited at most while looking (a folder of a whole experiment holds hundreds).
const MAX_FOLDERS: usize = 100_000;
/// `results.json` is a handful of fields.
const MAX_RESULTS_BYTES: u64 = 64 * 1024;

/// Trial folders (those holding `stat.json`) at any depth below `src`, symbolic links not
/// followed, in the order they were recorded: by their run folder's date and time (the public
/// code's `<object>_<method>_<YYYY-MM-DD>_<HH-MM-SS>/`; undated folders first, by path), then by
/// the number ending the trial's name, then by name.
pub fn trial_dirs(src: &Path) -> Result<Vec<PathBuf>> {
    fn collect(dir: &Path, depth: usize, visited: &mut usize, out: &mut Vec<PathBuf>) -> Result<()> {
        *visited += 1;
        if *visited > MAX_FOLDERS {
            bail!("more than {MAX_FOLDERS} folders below the import's folder: name a smaller one");
        }
        if dir.join("stat.json").is_file() {
            out.push(dir.to_path_buf()); // a trial folder holds no further trials
            return Ok(());
        }
        if depth == MAX_DEPTH {
            return Ok(());
        }
        for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
            let entry = entry.with_context(|| format!("reading {}", dir.display()))?;
            // The entry's own type: a link to a folder is not followed.
            if entry.file_type().is_ok_and(|t| t.is_dir()) {
                collect(&entry.path(), depth + 1, visited, out)?;
            }
        }
        Ok(())
    }
    let mut dirs = Vec::new();
    collect(src, 0, &mut 0, &mut dirs)?;
    let number = |p: &Path| -> Option<u64> {
        let name = p.file_name()?.to_string_lossy().into_owned();
        let name = name.trim_end_matches("_True").trim_end_matches("_False");
        let digits: String = name.chars().rev().take_while(|c| c.is_ascii_digit()).collect();
        digits.chars().rev().collect::<String>().parse().ok()
    };
    let run = |p: &Path| p.parent().map(|r| (run_stamp(r), r.to_path_buf()));
    dirs.sort_by(|a, b| (run(a), number(a), a).cmp(&(run(b), number(b), b)));
    Ok(dirs)
}

/// The date and time ending a run folder's name (`…_2022-02-22_17-15-14` →
/// `2022-02-22_17-15-14`), which sorts as time does.
pub fn run_stamp(run: &Path) -> Option<String> {
    let name = run.file_name()?.to_string_lossy().into_owned();
    let mut parts = name.rsplitn(3, '_');
    let (time, date) = (parts.next()?, parts.next()?);
    let shaped = |s: &str, lens: [usize; 3]| {
        let f: Vec<&str> = s.split('-').collect();
        f.len() == 3 && f.iter().zip(lens).all(|(x, n)| x.len() == n && x.bytes().all(|b| b.is_ascii_digit()))
    };
    (shaped(date, [4, 2, 2]) && shaped(time, [2, 2, 2])).then(|| format!("{date}_{time}"))
}

/// What a run folder's `results.json` says of its trials (means over them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunResults {
    pub actions: f64,
    pub explored: f64,
    pub success_rate: f64,
}

/// A `results.json`'s fields, range-checked (`origin` names it in errors).
pub fn parse_results(text: &str, origin: &str) -> Result<RunResults> {
    let value: serde_json::Value = serde_json::from_str(text).with_context(|| format!("{origin}: not JSON"))?;
    let Some(map) = value.as_object() else { bail!("{origin}: not a JSON object") };
    let number = |key: &str, most: f64| -> Result<f64> {
        let v = match map.get(key) {
            Some(serde_json::Value::Number(n)) => n.as_f64().unwrap_or(f64::NAN),
            Some(serde_json::Value::String(s)) => {
                s.trim().parse().with_context(|| format!("{origin}: {key}: `{s}` is not a number"))?
            }
            Some(other) => bail!("{origin}: {key}: {other} is not a number"),
            None => bail!("{origin}: no {key}"),
        };
        if !(v.is_finite() && (0.0..=most).contains(&v)) {
            bail!("{origin}: {key}: {v} is outside 0–{most}");
        }
        Ok(v)
    };
    Ok(RunResults {
        actions: number("actions", MAX_ACTIONS as f64)?,
        explored: number("explored_pixels", (GRID * GRID) as f64)?,
        success_rate: number("success_rate", 1.0)?,
    })
}

/// Where a trial's records disagree with each other: its folder's `_True`/`_False` against
/// `0_success`, and the public code's `polygon_<k>_…` run folder against `0_gt`.
fn name_disagreements(dir: &Path, t: &LoggedTrial) -> Vec<String> {
    let mut out = Vec::new();
    let said = if t.name.ends_with("_True") {
        Some(true)
    } else if t.name.ends_with("_False") {
        Some(false)
    } else {
        None
    };
    if let Some(said) = said
        && said != t.stat.success
    {
        out.push(format!(
            "{}: the folder's name says success {said}, stat.json's 0_success {}",
            t.name, t.stat.success
        ));
    }
    let run = dir.parent().and_then(|r| r.file_name()).map(|n| n.to_string_lossy().into_owned());
    if let Some(k) = run.as_deref().and_then(|r| r.strip_prefix("polygon_")).and_then(|r| r.split('_').next())
        && let Ok(k) = k.parse::<usize>()
        && k != t.stat.truth
    {
        out.push(format!("{}: the run folder names polygon {k}, stat.json's 0_gt {}", t.name, t.stat.truth));
    }
    out
}

/// Each run folder's `results.json` against the means of its trials' `stat.json`.
fn results_disagreements(runs: &[(PathBuf, RunResults, Vec<Stat>)]) -> Vec<String> {
    let mut out = Vec::new();
    for (run, said, stats) in runs {
        let n = stats.len().max(1) as f64;
        let mean = |f: &dyn Fn(&Stat) -> f64| stats.iter().map(f).sum::<f64>() / n;
        let name = run.file_name().map_or_else(|| run.display().to_string(), |n| n.to_string_lossy().into());
        for (field, recorded, from_trials) in [
            ("success_rate", said.success_rate, mean(&|s| f64::from(u8::from(s.success)))),
            ("actions", said.actions, mean(&|s| s.actions as f64)),
            ("explored_pixels", said.explored, mean(&|s| s.explored as f64)),
        ] {
            if (recorded - from_trials).abs() > 1e-6 {
                out.push(format!(
                    "{name}/results.json: {field} {recorded} but its {} trial(s) say {from_trials}",
                    stats.len()
                ));
            }
        }
    }
    out
}

/// A trial's `source` (see [`LoggedTrial::source`]) among the import's trial folders `all`.
fn source_of(dir: &Path, all: &[PathBuf]) -> String {
    let name = |p: &Path| p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned());
    let Some(run) = dir.parent().filter(|r| run_stamp(r).is_some() || r.join("results.json").is_file()) else {
        return name(dir);
    };
    match all.iter().filter(|d| d.parent() == Some(run)).count() {
        1 => name(run),
        _ => format!("{}/{}", name(run), name(dir)),
    }
}

/// What an import is asked to do.
#[derive(Debug, Clone)]
pub struct ImportRequest {
    /// The folder of trial folders.
    pub source: PathBuf,
    /// The method the robot ran (a TANDEM method's name).
    pub method: String,
    /// The object set the trials' `0_gt` indexes [default: the built-in ten].
    pub objects: Option<PathBuf>,
    /// Import the readable trials and name the rest, instead of refusing them all.
    pub skip_bad: bool,
}

#[derive(Debug)]
pub struct Imported {
    pub dir: PathBuf,
    pub episodes: usize,
    /// Trials left out, each with why.
    pub skipped: Vec<String>,
    /// Trials whose records disagree with themselves, with how: `0_success` against `0_gt` =
    /// `0_prediction` (the recorded success is kept), or a grid count other than the actions
    /// (and one before them).
    pub inconsistent: Vec<String>,
}

/// Imports the trials of `req.source` as a completed run of `data_dir`, with progress over them.
/// A bad trial refuses the whole import (nothing is written) unless `skip_bad`.
pub fn import(req: &ImportRequest, data_dir: &Path, progress: &Progress) -> Result<Imported> {
    let method = super::trials::method(&req.method)?;
    let shapes = Shape::load_set(req.objects.as_deref())?;
    let dirs = trial_dirs(&req.source)?;
    if dirs.is_empty() {
        bail!("{}: no trial folders (each holds obs.npy and stat.json)", req.source.display());
    }
    let (mut trials, mut skipped) = (Vec::new(), Vec::new());
    let mut runs: Vec<(PathBuf, RunResults, Vec<Stat>)> = Vec::new();
    let mut inconsistent = Vec::new();
    for (k, dir) in dirs.iter().enumerate() {
        if progress.cancelled() {
            bail!("import cancelled: nothing written");
        }
        progress.report(k as f64 / dirs.len() as f64, format!("reading {}", dir.display()));
        let run = dir.parent().filter(|r| r.join("results.json").is_file());
        let results = match run {
            Some(r) if !runs.iter().any(|(d, ..)| d == r) => {
                let path = r.join("results.json");
                let read = crate::files::read_regular(&path, MAX_RESULTS_BYTES)
                    .context("more than a run's results hold")
                    .and_then(|b| String::from_utf8(b).with_context(|| format!("{}: not UTF-8", path.display())))
                    .and_then(|t| parse_results(&t, &path.display().to_string()));
                match read {
                    Ok(said) => {
                        runs.push((r.to_path_buf(), said, Vec::new()));
                        Ok(())
                    }
                    Err(e) => Err(e),
                }
            }
            _ => Ok(()),
        };
        match results.and_then(|()| read_trial(dir, shapes.len())) {
            Ok(mut t) => {
                inconsistent.extend(name_disagreements(dir, &t));
                if let Some(entry) = runs.iter_mut().find(|(d, ..)| Some(d.as_path()) == dir.parent()) {
                    entry.2.push(t.stat);
                }
                t.source = source_of(dir, &dirs);
                trials.push(t);
            }
            Err(e) => skipped.push(format!("{e:#}")),
        }
    }
    inconsistent.extend(results_disagreements(&runs));
    if !skipped.is_empty() && !req.skip_bad {
        bail!(
            "{} of {} trials cannot be read (nothing written; --skip-bad imports the rest):\n  {}",
            skipped.len(),
            dirs.len(),
            skipped.join("\n  ")
        );
    }
    if trials.is_empty() {
        bail!("{}: no readable trial", req.source.display());
    }
    let source =
        req.source.file_name().map_or_else(|| req.source.display().to_string(), |n| n.to_string_lossy().into());
    let meta = RunMeta {
        format: runs::FORMAT,
        id: String::new(),
        task: crate::tactile::task::Task::Tandem,
        method: method.name.into(),
        explorer: "robot".into(),
        policy: None,
        discriminator: DiscriminatorInfo {
            kind: DiscriminatorKind::Recorded,
            file: None,
            description: "the robot's own, as its logs recorded the outcome".into(),
        },
        objects: req.objects.as_ref().map_or("built-in".into(), |p| p.display().to_string()),
        object_names: shapes.iter().map(|s| s.name.clone()).collect(),
        noise: 0.0,
        episodes: trials.len(),
        seed: 0,
        world: None,
        bed: None,
        source: Some(format!("real robot logs: {source}")),
        software: crate::session::Software::current(),
        started_at: String::new(),
        ended_at: None,
        status: RunStatus::Running,
    };
    let mut writer = RunWriter::create(data_dir, meta)?;
    for (index, t) in trials.iter().enumerate() {
        if t.stat.success != (t.stat.truth == t.stat.prediction) {
            inconsistent.push(format!(
                "{}: 0_success {} but 0_gt {} and 0_prediction {}",
                t.name, t.stat.success, t.stat.truth, t.stat.prediction
            ));
        }
        if ![t.stat.actions, t.stat.actions + 1].contains(&t.steps.len()) {
            inconsistent.push(format!("{}: {} grids for {} actions", t.name, t.steps.len(), t.stat.actions));
        }
        writer.append(&record(index, t))?;
    }
    let episodes = trials.len();
    let dir = writer.finish(RunStatus::Completed)?;
    Ok(Imported { dir, episodes, skipped, inconsistent })
}

/// A logged trial as a stored episode.
fn record(index: usize, t: &LoggedTrial) -> EpisodeRecord {
    EpisodeRecord {
        index,
        seed: 0,
        object: t.stat.truth,
        prediction: t.stat.prediction,
        confident: t.stat.actions < MAX_ACTIONS,
        correct: t.stat.success,
        actions: t.stat.actions,
        explored: t.stat.explored,
        contacts: t.last.contacts().len(),
        grid: t.last.to_text(),
        source: Some(t.source.clone()),
        steps: t.steps.clone(),
        ..Default::default()
    }
}

/// A discriminator's verdicts on a stored run's grids, beside what the run recorded.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Rejudged {
    pub episodes: usize,
    /// Grids judged (every stored step; an episode without steps gives its last grid).
    pub grids: usize,
    pub recorded_success: f64,
    /// Right on each episode's last grid.
    pub last_grid_success: f64,
    /// Right where it would have stopped: its first sure grid, or the last.
    pub stopping_success: f64,
    /// Episodes it was sure on before the last grid.
    pub sure: usize,
    /// The step it was first sure at, over those episodes (mean, sd).
    pub sure_at: (f64, f64),
}

/// Runs `discriminator` over every stored grid of `episodes` (the run in `dir`, named in
/// errors), with progress over the episodes.
pub fn rejudge(
    dir: &Path,
    episodes: &[EpisodeRecord],
    discriminator: &mut dyn Discriminator,
    progress: &Progress,
) -> Result<Rejudged> {
    if episodes.is_empty() {
        bail!("{}: no stored episodes", dir.display());
    }
    let (mut grids, mut last_right, mut stop_right, mut sure_at) = (0, 0, 0, Vec::new());
    for (k, e) in episodes.iter().enumerate() {
        if progress.cancelled() {
            bail!("judging cancelled");
        }
        progress.report(k as f64 / episodes.len() as f64, format!("episode {}", e.index));
        let texts: Vec<&str> =
            if e.steps.is_empty() { vec![e.grid.as_str()] } else { e.steps.iter().map(|s| s.grid.as_str()).collect() };
        let parsed: Vec<Grid> = texts
            .iter()
            .enumerate()
            .map(|(t, g)| {
                Grid::from_text(g).with_context(|| format!("{}: episode {}, grid {t}", dir.display(), e.index))
            })
            .collect::<Result<_>>()?;
        grids += parsed.len();
        let mut judgements: Vec<Judgement> = Vec::with_capacity(parsed.len());
        for chunk in parsed.chunks(256) {
            judgements.extend(discriminator.judge(&chunk.iter().collect::<Vec<_>>())?);
        }
        let last = judgements.last().expect("one grid at least");
        last_right += usize::from(last.best == e.object);
        match judgements.iter().position(|j| j.confident) {
            Some(t) if t + 1 < judgements.len() => {
                sure_at.push(t as f64);
                stop_right += usize::from(judgements[t].best == e.object);
            }
            _ => stop_right += usize::from(last.best == e.object),
        }
    }
    let n = episodes.len() as f64;
    Ok(Rejudged {
        episodes: episodes.len(),
        grids,
        recorded_success: episodes.iter().filter(|e| e.correct).count() as f64 / n,
        last_grid_success: last_right as f64 / n,
        stopping_success: stop_right as f64 / n,
        sure: sure_at.len(),
        sure_at: crate::stats::mean_sd(sure_at.iter().copied()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixtures() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/real-trials")
    }

    #[test]
    fn the_fixture_trials_read_in_the_loggers_order_with_their_grids_and_outcome() {
        let dirs = trial_dirs(&fixtures()).unwrap();
        let names: Vec<String> = dirs.iter().map(|d| d.file_name().unwrap().to_string_lossy().into()).collect();
        assert_eq!(names, ["trial_0", "trial_2", "trial_10"]);
        let t = read_trial(&dirs[1], 10).unwrap();
        assert_eq!(t.stat, Stat { actions: 14, explored: t.stat.explored, success: false, truth: 7, prediction: 1 });
        assert_eq!(t.steps.len(), 14);
        // The script's finger walks +x along one row from the left edge to the block at x = 8.
        let first = t.steps[0].finger.unwrap();
        assert_eq!(first[0], 1);
        assert!(t.last.contacts().iter().all(|&(i, _)| i == 8), "{:?}", t.last.contacts());
        assert!(!t.last.contacts().is_empty());
        // The script counts the pixels it marked; the last grid also shows the finger's new cell.
        assert_eq!(t.stat.explored + 1, t.last.explored());
    }

    fn npy(shape: &str, descr: &str, data: &[u8]) -> Vec<u8> {
        let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend((header.len() as u16).to_le_bytes());
        out.extend(header.as_bytes());
        out.extend(data);
        out
    }

    #[test]
    fn bad_logs_are_refused_with_the_place() {
        let frame = vec![UNEXPLORED; GRID * GRID];
        assert_eq!(parse_obs(&npy("(1, 1, 60, 60)", "|u1", &frame), "o").unwrap().len(), 1);
        let mut bad = frame.clone();
        bad[GRID + 2] = 5;
        let e = parse_obs(&npy("(1, 60, 60)", "|u1", &bad), "o.npy").unwrap_err().to_string();
        assert!(e.contains("o.npy: grid 0, pixel [1, 2]: 5"), "{e}");
        let e = parse_obs(&npy("(1, 60, 61)", "|u1", &frame), "o.npy").unwrap_err().to_string();
        assert!(e.contains("shape"), "{e}");
        let e = parse_obs(&npy("(1, 60, 60)", "<f4", &frame), "o.npy").unwrap_err().to_string();
        assert!(e.contains("not uint8"), "{e}");
        let e = parse_obs(&npy("(2, 60, 60)", "|u1", &frame), "o.npy").unwrap_err();
        assert!(format!("{e:#}").contains("ends early"), "{e:#}");
        let e = parse_obs(&npy("(9999999, 60, 60)", "|u1", &frame), "o.npy").unwrap_err().to_string();
        assert!(e.contains("more than a trial's"), "{e}");
        // A header of 60,000 characters that npyz cannot read is not echoed whole.
        let e = parse_obs(&npy(&"x".repeat(60_000), "|u1", &frame), "o.npy").unwrap_err();
        let e = format!("{e:#}");
        assert!(e.starts_with("o.npy: not a NumPy .npy file") && e.len() < 400, "{} bytes: {}", e.len(), &e[..200]);
        let stat =
            r#"{"0_actions": "12", "0_explored_pixels": "40", "0_success": "True", "0_gt": "3", "0_prediction": "3"}"#;
        assert_eq!(parse_stat(stat, "s", 10).unwrap().truth, 3);
        for (bad, says) in [
            (stat.replace("\"3\", \"0_pred", "\"10\", \"0_pred"), "0_gt: 10 is more than 9"),
            (stat.replace("\"12\"", "\"NaN\""), "0_actions: `NaN` is not a whole number"),
            (stat.replace("\"True\"", "\"maybe\""), "0_success"),
            (stat.replace("\"0_explored_pixels\": \"40\",", ""), "no 0_explored_pixels"),
            ("[1]".into(), "not a JSON object"),
        ] {
            let e = format!("{:#}", parse_stat(&bad, "s.json", 10).unwrap_err());
            assert!(e.contains("s.json") && e.contains(says), "{e} lacks {says}");
        }
    }

    #[test]
    fn fuzz_arbitrary_bytes_never_panic_and_errors_name_the_file() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let good = npy("(2, 1, 60, 60)", "|u1", &vec![FREE; 2 * GRID * GRID]);
        for _ in 0..400 {
            let mut bytes = good.clone();
            match rng.random_range(0..3) {
                0 => bytes.truncate(rng.random_range(0..bytes.len())),
                1 => {
                    for _ in 0..rng.random_range(1..8) {
                        let k = rng.random_range(0..bytes.len());
                        bytes[k] = rng.random();
                    }
                }
                _ => bytes = (0..rng.random_range(0..300)).map(|_| rng.random()).collect(),
            }
            if let Err(e) = parse_obs(&bytes, "fuzz.npy") {
                assert!(format!("{e:#}").contains("fuzz.npy"), "{e:#}");
            }
            let text = String::from_utf8_lossy(&bytes);
            if let Err(e) = parse_stat(&text, "fuzz.json", 10) {
                assert!(format!("{e:#}").contains("fuzz.json"), "{e:#}");
            }
        }
        // results.json: a good one mutated byte by byte, or garbage; what parses is in range.
        let good = br#"{"actions": 87.0, "explored_pixels": 74.0, "success_rate": 1.0}"#.to_vec();
        for _ in 0..400 {
            let mut bytes = good.clone();
            for _ in 0..rng.random_range(1..6) {
                let k = rng.random_range(0..bytes.len());
                bytes[k] = rng.random_range(b' '..=b'~');
            }
            match parse_results(&String::from_utf8_lossy(&bytes), "fuzz-results.json") {
                Ok(r) => assert!(
                    [r.actions, r.explored, r.success_rate].iter().all(|v| v.is_finite() && *v >= 0.0)
                        && r.success_rate <= 1.0,
                    "{r:?}"
                ),
                Err(e) => assert!(format!("{e:#}").contains("fuzz-results.json"), "{e:#}"),
            }
        }
    }

    /// Sure of object 3 from the grid holding `sure_from` contacts on; before, unsure of object 0.
    struct Counting {
        sure_from: usize,
    }

    impl Discriminator for Counting {
        fn name(&self) -> String {
            "counting".into()
        }

        fn judge(&mut self, grids: &[&Grid]) -> Result<Vec<Judgement>> {
            Ok(grids
                .iter()
                .map(|g| {
                    let mut p = vec![0.01; 10];
                    if g.contacts().len() >= self.sure_from {
                        p[3] = 0.991;
                    } else {
                        p[0] = 0.5;
                    }
                    Judgement::from_probabilities(p)
                })
                .collect())
        }
    }

    #[test]
    fn rejudging_reads_every_stored_grid_and_stops_where_the_discriminator_is_first_sure() {
        let data = tempfile::tempdir().unwrap();
        let req = ImportRequest { source: fixtures(), method: "tandem".into(), objects: None, skip_bad: false };
        let imported = import(&req, data.path(), &Progress::unwatched()).unwrap();
        assert_eq!((imported.episodes, imported.skipped.len()), (3, 0));
        // trial_0 (object 3) touches its block at grid 7; trial_2 (object 7) and trial_10 (object 0) too.
        let (_, episodes, _) = runs::load(&imported.dir).unwrap();
        let judged = rejudge(&imported.dir, &episodes, &mut Counting { sure_from: 1 }, &Progress::unwatched()).unwrap();
        assert_eq!((judged.episodes, judged.grids), (3, 12 + 14 + 13));
        assert!((judged.recorded_success - 2.0 / 3.0).abs() < 1e-9);
        assert_eq!(judged.sure, 3, "sure at the first contact, before each last grid");
        assert!((judged.stopping_success - 1.0 / 3.0).abs() < 1e-9, "only trial_0's object is 3");
        assert!((judged.last_grid_success - 1.0 / 3.0).abs() < 1e-9);
        // Never sure: each episode's last grid decides (object 0 every time: trial_10 is right).
        let unsure =
            rejudge(&imported.dir, &episodes, &mut Counting { sure_from: 999 }, &Progress::unwatched()).unwrap();
        assert_eq!(unsure.sure, 0);
        assert!((unsure.stopping_success - 1.0 / 3.0).abs() < 1e-9);
        let meta = runs::load(&imported.dir).unwrap().0;
        assert_eq!((meta.status, meta.discriminator_label().as_str()), (RunStatus::Completed, "recorded"));
        assert_eq!(episodes[2].source.as_deref(), Some("trial_10"));
        assert!(episodes.iter().all(|e| e.confident && e.steps.len() == e.actions));
    }

    /// A copy of the shared real-robot logs (three run folders of the public code's layout) in
    /// `into`, under a day folder so that they sit two levels down.
    fn copy_real_logs(into: &Path) -> Option<PathBuf> {
        let src = crate::files::shared_data("tandem-real-logs")?;
        let root = into.join("logs");
        for run in std::fs::read_dir(&src).unwrap() {
            let run = run.unwrap().path();
            let to = root.join("day-1").join(run.file_name().unwrap());
            for entry in walk(&run) {
                let rel = entry.strip_prefix(&run).unwrap();
                std::fs::create_dir_all(to.join(rel).parent().unwrap()).unwrap();
                std::fs::copy(&entry, to.join(rel)).unwrap();
            }
        }
        Some(root)
    }

    fn walk(dir: &Path) -> Vec<PathBuf> {
        let mut out = Vec::new();
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() { out.extend(walk(&p)) } else { out.push(p) }
        }
        out
    }

    /// Issue 36 item 12: the public code's real experiment, a folder of run folders
    /// `<object>_<method>_<date>_<time>/` each holding `results.json` and one `exp_<nnn>_<ok>/`.
    #[test]
    fn the_public_codes_run_folders_import_in_time_order_and_every_disagreement_is_named() {
        let tmp = tempfile::tempdir().unwrap();
        let Some(logs) = copy_real_logs(tmp.path()) else { return };
        let dirs = trial_dirs(&logs).unwrap();
        let runs: Vec<String> =
            dirs.iter().map(|d| d.parent().unwrap().file_name().unwrap().to_string_lossy().into()).collect();
        assert_eq!(
            runs,
            [
                "polygon_5_ppo_learned_2022-02-22_16-03-28",
                "polygon_8_ppo_learned_2022-02-22_17-15-14",
                "polygon_0_ppo_learned_2022-02-22_19-25-18"
            ],
            "ordered by the run's date and time"
        );
        let import_into = |data: &Path| {
            let req = ImportRequest { source: logs.clone(), method: "tandem".into(), objects: None, skip_bad: false };
            import(&req, data, &Progress::unwatched())
        };
        let data = tempfile::tempdir().unwrap();
        let imported = import_into(data.path()).unwrap();
        assert_eq!((imported.episodes, imported.skipped.len()), (3, 0));
        assert!(imported.inconsistent.is_empty(), "the real logs agree with themselves: {:?}", imported.inconsistent);
        let (_, episodes, _) = runs::load(&imported.dir).unwrap();
        let sources: Vec<&str> = episodes.iter().map(|e| e.source.as_deref().unwrap()).collect();
        assert_eq!(sources, runs.iter().map(String::as_str).collect::<Vec<_>>(), "the run folder's name as source");
        let outcome: Vec<(bool, usize)> = episodes.iter().map(|e| (e.correct, e.object)).collect();
        assert_eq!(outcome, [(false, 5), (true, 8), (false, 0)]);

        // Hostile copies: each disagreement is named, the recorded success kept.
        let run8 = logs.join("day-1/polygon_8_ppo_learned_2022-02-22_17-15-14");
        std::fs::rename(run8.join("exp_000_True"), run8.join("exp_000_False")).unwrap();
        let results = std::fs::read_to_string(run8.join("results.json")).unwrap();
        std::fs::write(run8.join("results.json"), results.replace("\"actions\": 87.0", "\"actions\": 88.0")).unwrap();
        let run0 = logs.join("day-1/polygon_0_ppo_learned_2022-02-22_19-25-18");
        std::fs::rename(&run0, logs.join("day-1/polygon_3_ppo_learned_2022-02-22_19-25-18")).unwrap();
        let data = tempfile::tempdir().unwrap();
        let said = import_into(data.path()).unwrap().inconsistent;
        let has = |what: &str| said.iter().any(|s| s.contains(what));
        assert!(has("exp_000_False: the folder's name says success false, stat.json's 0_success true"), "{said:?}");
        assert!(has("17-15-14/results.json: actions 88 but its 1 trial(s) say 87"), "{said:?}");
        assert!(has("the run folder names polygon 3, stat.json's 0_gt 0"), "{said:?}");
        assert_eq!(said.len(), 3, "{said:?}");

        // A results.json with a number out of range refuses the import, naming file and field.
        std::fs::write(run8.join("results.json"), r#"{"actions": "NaN", "explored_pixels": 74, "success_rate": 1}"#)
            .unwrap();
        let data = tempfile::tempdir().unwrap();
        let err = format!("{:#}", import_into(data.path()).unwrap_err());
        assert!(err.contains("results.json: actions: NaN is outside") && err.contains("nothing written"), "{err}");
        assert_eq!(std::fs::read_dir(data.path()).map(|d| d.count()).unwrap_or(0), 0, "nothing written");
        for (bad, says) in [
            ("[]", "not a JSON object"),
            (r#"{"actions": 1, "explored_pixels": 2}"#, "no success_rate"),
            (r#"{"actions": 1, "explored_pixels": 2, "success_rate": 1.5}"#, "success_rate: 1.5 is outside 0–1"),
            (r#"{"actions": true, "explored_pixels": 2, "success_rate": 1}"#, "actions: true is not a number"),
        ] {
            let e = format!("{:#}", parse_results(bad, "r.json").unwrap_err());
            assert!(e.contains("r.json") && e.contains(says), "{e} lacks {says}");
        }
        assert_eq!(run_stamp(Path::new("a_b_2022-02-22_17-15-14")).as_deref(), Some("2022-02-22_17-15-14"));
        assert_eq!(run_stamp(Path::new("trial_10")), None);
        assert_eq!(run_stamp(Path::new("x_2022-2-22_17-15-14")), None);
    }
}
