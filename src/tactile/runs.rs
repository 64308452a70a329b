//! Trial runs on disk: `<data>/trials/<date>_<n>/` with `run.json` (what was run, with what) and
//! `episodes.jsonl` (one finished episode per line, flushed as it ends), all 0600. A run cut short
//! keeps every episode written so far and resumes from the ones missing.

use super::trials::{DiscriminatorKind, EpisodeRecord, Row};
use crate::session::fsutil::{append_private_file, create_private_dir_all, create_private_file, write_atomic};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const FORMAT: u32 = 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunStatus {
    Running,
    Completed,
    /// Stopped before its last episode (cancelled, or the process died): resumable.
    Stopped,
}

impl RunStatus {
    /// As run.json spells it, for listings.
    pub fn name(self) -> &'static str {
        match self {
            RunStatus::Running => "running",
            RunStatus::Completed => "completed",
            RunStatus::Stopped => "stopped",
        }
    }
}

/// The discriminator a run used, enough to find and trust it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiscriminatorInfo {
    pub kind: super::trials::DiscriminatorKind,
    /// The model file (CNN), as given.
    pub file: Option<String>,
    /// A one-line account of the model: configuration and training.
    pub description: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMeta {
    pub format: u32,
    /// `<date>_<n>`
    pub id: String,
    pub task: super::task::Task,
    pub method: String,
    pub explorer: String,
    /// The co-training checkpoint of a learnt explorer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<String>,
    pub discriminator: DiscriminatorInfo,
    /// `built-in` (the paper's ten) or the folder the OBJ files came from.
    pub objects: String,
    pub object_names: Vec<String>,
    pub noise: f64,
    pub episodes: usize,
    pub seed: u64,
    /// The TANDEM3D world's version a run's episodes were made in: its episodes follow from the
    /// seed only in that world (none for TANDEM's and for runs of the first 3D world).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<u32>,
    /// GEOTACT's bed (`tabletop`, `cpu`, `paper`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bed: Option<String>,
    /// Where an imported run's episodes came from (`real robot logs: <folder>`); none for a run
    /// of the simulator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    pub software: crate::session::Software,
    pub started_at: String,
    pub ended_at: Option<String>,
    pub status: RunStatus,
}

pub fn runs_dir(data_dir: &Path) -> PathBuf {
    data_dir.join("trials")
}

impl RunMeta {
    /// The noise as tables and listings write it: a real run's is the real sensor's.
    pub fn noise_label(&self) -> String {
        if self.source.is_some() { "real robot".into() } else { self.task.noise_text(self.noise) }
    }

    /// `icp`, `none`, or the CNN or PointNet++ model's file name (with its folder, for a checkpoint's).
    pub fn discriminator_label(&self) -> String {
        match (&self.discriminator.kind, &self.discriminator.file) {
            (DiscriminatorKind::Cnn | DiscriminatorKind::PointNet, Some(f)) => {
                let path = Path::new(f);
                let stem = path.file_stem().map_or(f.clone(), |s| s.to_string_lossy().into_owned());
                // A co-training checkpoint's `discriminator.json` is known by its folder.
                match path.parent().and_then(|p| p.file_name()) {
                    Some(dir) if stem == "discriminator" => format!("{}/{stem}", dir.to_string_lossy()),
                    _ => stem,
                }
            }
            (DiscriminatorKind::None, _) => "none".into(),
            (DiscriminatorKind::Recorded, _) => "recorded".into(),
            (DiscriminatorKind::Lift, _) => format!("bed {}", self.bed.as_deref().unwrap_or("?")),
            _ => "icp".into(),
        }
    }
}

/// Rows per (method, discriminator, noise), episodes of several runs pooled; an episode present
/// twice (the same seed and index) counts once. Also says which runs had unreadable lines.
pub fn table(dirs: &[PathBuf]) -> Result<(Vec<Row>, Vec<String>)> {
    type Key = (String, String, u64, super::task::Task, bool);
    let mut groups: Vec<(Key, Vec<EpisodeRecord>)> = Vec::new();
    let (mut seen, mut warnings) = (std::collections::HashSet::new(), Vec::new());
    for dir in dirs {
        let (meta, episodes, bad) = load(dir)?;
        if bad > 0 {
            warnings.push(format!("{}: {bad} unreadable line(s) skipped", dir.display()));
        }
        let key = (
            meta.method.clone(),
            meta.discriminator_label(),
            (meta.noise * 1e6).round() as u64,
            meta.task,
            meta.source.is_some(),
        );
        let pos = match groups.iter().position(|(k, _)| *k == key) {
            Some(p) => p,
            None => {
                groups.push((key, Vec::new()));
                groups.len() - 1
            }
        };
        for e in episodes {
            if seen.insert((groups[pos].0.clone(), e.seed, e.index)) {
                groups[pos].1.push(e);
            }
        }
    }
    let order = |m: &str| super::tandem::trials::PAPER.iter().position(|(p, _)| *p == m).unwrap_or(usize::MAX);
    // TANDEM's rows first, then TANDEM3D's, each in the paper's order.
    groups.sort_by(|a, b| {
        (a.0.3, a.0.4, order(&a.0.0), &a.0.0, a.0.2, &a.0.1).cmp(&(b.0.3, b.0.4, order(&b.0.0), &b.0.0, b.0.2, &b.0.1))
    });
    let rows = groups
        .iter()
        .map(|((m, d, n, t, real), eps)| match real {
            true => Row::real(*t, m, d, eps),
            false => Row::new(*t, m, d, *n as f64 / 1e6, eps),
        })
        .collect();
    Ok((rows, warnings))
}

fn now() -> String {
    let ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i128);
    crate::session::rfc3339(ns)
}

/// Appends episodes to a run; holds its lock so two processes never write one run.
pub struct RunWriter {
    pub dir: PathBuf,
    pub meta: RunMeta,
    episodes: File,
    _lock: File,
    unsynced: usize,
}

impl RunWriter {
    /// A new run folder `<data>/trials/<today>_<n>`; `meta.id`, times and status are filled in.
    pub fn create(data_dir: &Path, mut meta: RunMeta) -> Result<RunWriter> {
        let root = runs_dir(data_dir);
        create_private_dir_all(&root).with_context(|| format!("creating {}", root.display()))?;
        let ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i128);
        let date = crate::session::import::utc_date(ns);
        let (dir, name) = crate::session::create_numbered_dir(&root, &date)?;
        let lock = create_private_file(&dir.join("run.lock"))?;
        lock.try_lock().map_err(|e| anyhow::anyhow!("locking {}: {e:?}", dir.display()))?;
        meta.id = name;
        meta.format = FORMAT;
        meta.started_at = now();
        meta.ended_at = None;
        meta.status = RunStatus::Running;
        let episodes = append_private_file(&dir.join("episodes.jsonl"))?;
        let w = RunWriter { dir, meta, episodes, _lock: lock, unsynced: 0 };
        w.write_meta()?;
        Ok(w)
    }

    /// Reopens a stopped run; returns the episodes it already has.
    pub fn resume(dir: &Path) -> Result<(RunWriter, Vec<EpisodeRecord>)> {
        let (mut meta, done, _) = load(dir)?;
        if meta.status == RunStatus::Completed {
            bail!("{}: the run is complete ({} episodes)", dir.display(), done.len());
        }
        let lock = std::fs::OpenOptions::new()
            .write(true)
            .open(dir.join("run.lock"))
            .with_context(|| format!("opening {}", dir.join("run.lock").display()))?;
        if lock.try_lock().is_err() {
            bail!("{}: another process is running it", dir.display());
        }
        meta.status = RunStatus::Running;
        let path = dir.join("episodes.jsonl");
        let torn = std::fs::read(&path).is_ok_and(|b| b.last().is_some_and(|c| *c != b'\n'));
        let mut episodes = append_private_file(&path)?;
        if torn {
            // End the torn line so the next episode starts on its own.
            episodes.write_all(b"\n")?;
        }
        let w = RunWriter { dir: dir.to_path_buf(), meta, episodes, _lock: lock, unsynced: 0 };
        w.write_meta()?;
        Ok((w, done))
    }

    fn write_meta(&self) -> Result<()> {
        let path = self.dir.join("run.json");
        write_atomic(&path, &serde_json::to_vec_pretty(&self.meta)?)
            .with_context(|| format!("writing {}", path.display()))
    }

    /// One line, flushed to the kernel at once and to the disk every ten episodes.
    pub fn append(&mut self, record: &EpisodeRecord) -> Result<()> {
        let mut line = serde_json::to_vec(record)?;
        line.push(b'\n');
        self.episodes.write_all(&line).context("writing episodes.jsonl")?;
        self.unsynced += 1;
        if self.unsynced >= 10 {
            self.episodes.sync_data()?;
            self.unsynced = 0;
        }
        Ok(())
    }

    pub fn finish(mut self, status: RunStatus) -> Result<PathBuf> {
        self.episodes.sync_all()?;
        self.meta.status = status;
        self.meta.ended_at = Some(now());
        self.write_meta()?;
        Ok(self.dir)
    }
}

/// A run's description, its episodes, and how many lines could not be read (a torn last line
/// after a crash). A run marked running whose lock nobody holds is reported as stopped.
pub fn load(dir: &Path) -> Result<(RunMeta, Vec<EpisodeRecord>, usize)> {
    let meta = load_meta(dir)?;
    let text = episodes_text(dir)?;
    let (mut episodes, mut bad) = (Vec::new(), 0);
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        match serde_json::from_str::<EpisodeRecord>(line) {
            Ok(r) => episodes.push(r),
            Err(_) => bad += 1,
        }
    }
    // A resumed run never repeats an index, but keep the first should a file be edited by hand.
    let mut seen = std::collections::HashSet::new();
    episodes.retain(|r| seen.insert(r.index));
    Ok((meta, episodes, bad))
}

/// A run's description alone.
fn load_meta(dir: &Path) -> Result<RunMeta> {
    let path = dir.join("run.json");
    let text = crate::files::read_regular_text(&path, MAX_RUN_JSON)?;
    let mut meta: RunMeta =
        serde_json::from_str(&text).with_context(|| format!("{} is not a trial run", path.display()))?;
    if meta.status == RunStatus::Running && !crate::session::is_locked_by(dir, "run.lock") {
        meta.status = RunStatus::Stopped;
    }
    Ok(meta)
}

fn episodes_text(dir: &Path) -> Result<String> {
    let jsonl = dir.join("episodes.jsonl");
    match std::fs::symlink_metadata(&jsonl) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(String::new()),
        _ => crate::files::read_regular_text(&jsonl, MAX_EPISODES_JSONL),
    }
}

/// A run's description is a few kilobytes; its episodes a few kilobytes each (the grids), so a
/// million-episode run stays well under this.
const MAX_RUN_JSON: u64 = 16 << 20;
const MAX_EPISODES_JSONL: u64 = 4 << 30;

/// The runs under `<data>/trials`.
pub struct Listing {
    /// Folder, description and episode count, oldest first.
    pub runs: Vec<(PathBuf, RunMeta, usize)>,
    /// Folders with a `run.json` that cannot be read, and why.
    pub unreadable: Vec<(PathBuf, String)>,
}

pub fn list(data_dir: &Path) -> Result<Listing> {
    let mut listing = Listing { runs: Vec::new(), unreadable: Vec::new() };
    let Ok(rd) = std::fs::read_dir(runs_dir(data_dir)) else { return Ok(listing) };
    for e in rd.flatten() {
        if e.path().join("run.json").exists() {
            // Counted as `table` reads them (readable, each index once), so the two agree.
            let counted = load(&e.path()).map(|(meta, episodes, _)| (meta, episodes.len()));
            match counted {
                Ok((meta, n)) => listing.runs.push((e.path(), meta, n)),
                Err(err) => listing.unreadable.push((e.path(), format!("{err:#}"))),
            }
        }
    }
    listing.runs.sort_by(|a, b| a.1.started_at.cmp(&b.1.started_at).then(a.1.id.cmp(&b.1.id)));
    listing.unreadable.sort();
    Ok(listing)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> RunMeta {
        RunMeta {
            format: FORMAT,
            id: String::new(),
            task: crate::tactile::task::Task::Tandem,
            method: "edge-icp".into(),
            explorer: "edge-follower".into(),
            policy: None,
            discriminator: DiscriminatorInfo { kind: DiscriminatorKind::Icp, file: None, description: "icp".into() },
            objects: "built-in".into(),
            object_names: vec!["0".into()],
            noise: 0.005,
            episodes: 3,
            seed: 10,
            world: None,
            bed: None,
            source: None,
            software: crate::session::Software::current(),
            started_at: String::new(),
            ended_at: None,
            status: RunStatus::Running,
        }
    }

    fn record(index: usize) -> EpisodeRecord {
        EpisodeRecord {
            index,
            seed: index as u64,
            object: 0,
            prediction: 0,
            confident: true,
            correct: true,
            actions: 10,
            explored: 9,
            contacts: 3,
            probabilities: vec![1.0],
            moves: "UUUUURRRRR".into(),
            grid: "?".repeat(3600),
            ..Default::default()
        }
    }

    /// `trials list` and `trials table` count one set of episodes: a line that ends in `}` but
    /// is no episode, and an index written twice, are in neither.
    #[test]
    fn the_listing_counts_the_episodes_the_table_reads() {
        let data = tempfile::tempdir().unwrap();
        let mut w = RunWriter::create(data.path(), meta()).unwrap();
        for i in 0..3 {
            w.append(&record(i)).unwrap();
        }
        w.append(&record(1)).unwrap();
        let dir = w.dir.clone();
        w.finish(RunStatus::Completed).unwrap();
        let mut f = std::fs::OpenOptions::new().append(true).open(dir.join("episodes.jsonl")).unwrap();
        f.write_all(b"{\"index\": \"not an episode\"}\n").unwrap();
        let (_, episodes, bad) = load(&dir).unwrap();
        assert_eq!((episodes.len(), bad), (3, 1));
        assert_eq!(list(data.path()).unwrap().runs[0].2, 3, "as the table reads them");
        let (rows, _) = table(std::slice::from_ref(&dir)).unwrap();
        assert_eq!(rows[0].episodes, 3);
    }

    #[test]
    fn a_run_cut_short_keeps_its_episodes_and_resumes_from_the_missing_ones() {
        let data = tempfile::tempdir().unwrap();
        let mut w = RunWriter::create(data.path(), meta()).unwrap();
        w.append(&record(0)).unwrap();
        w.append(&record(1)).unwrap();
        let dir = w.dir.clone();
        assert_eq!(crate::session::fsutil::mode(&dir.join("episodes.jsonl")).unwrap(), 0o600);
        assert_eq!(crate::session::fsutil::mode(&dir.join("run.json")).unwrap(), 0o600);
        assert!(RunWriter::resume(&dir).is_err(), "the live writer holds the lock");
        // The process dies mid-line: the torn line is counted, the two whole ones kept.
        drop(w);
        let mut f = std::fs::OpenOptions::new().append(true).open(dir.join("episodes.jsonl")).unwrap();
        f.write_all(b"{\"index\": 2, \"se").unwrap();
        let (m, eps, bad) = load(&dir).unwrap();
        assert_eq!((m.status, eps.len(), bad), (RunStatus::Stopped, 2, 1));
        let (mut w, done) = RunWriter::resume(&dir).unwrap();
        assert_eq!(done.iter().map(|r| r.index).collect::<Vec<_>>(), [0, 1]);
        w.append(&record(2)).unwrap();
        w.finish(RunStatus::Completed).unwrap();
        let (m, eps, _) = load(&dir).unwrap();
        assert_eq!(m.status, RunStatus::Completed);
        assert_eq!(
            eps.iter().map(|r| r.index).collect::<Vec<_>>(),
            [0, 1, 2],
            "the torn line does not swallow the next"
        );
        assert!(RunWriter::resume(&dir).err().unwrap().to_string().contains("complete"));
        let listing = list(data.path()).unwrap();
        assert_eq!(listing.runs.len(), 1);
        assert_eq!(listing.runs[0].2, 3);
        // A run whose description is damaged is named, not skipped in silence.
        let broken = runs_dir(data.path()).join("2026-01-01_1");
        std::fs::create_dir_all(&broken).unwrap();
        std::fs::write(broken.join("run.json"), "{").unwrap();
        let listing = list(data.path()).unwrap();
        assert_eq!(listing.runs.len(), 1);
        assert_eq!(listing.unreadable.len(), 1);
        assert!(listing.unreadable[0].1.contains("not a trial run"), "{:?}", listing.unreadable);
    }
}
