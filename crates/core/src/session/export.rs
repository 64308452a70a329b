//! Exports of a session for other tools: the lab's MyHand CSVs, LibEMG's offline folder layout,
//! XDF (LSL's file format) and JSON lines.
//!
//! Only the completed recordings listed in `session.json` are exported, in session order. Every
//! format reads the same [`Source`]: the recordings as samples on the session clock, the events,
//! and the metadata, anonymized once here so no writer can leak what it was not given.

mod jsonl;
mod libemg;
mod myhand;
mod xdf;

use super::event::{EventLog, LoggedEvent, SessionEvent};
use super::fsutil::{create_private_dir_all, create_private_file};
use super::meta::RecordingEntry;
use super::recording::{RecordedSample, Recording};
use super::store::{SessionInfo, SessionStore};
use crate::clock::NANOS_PER_SEC;
use anyhow::{Context, Result, bail};
use serde_json::Value;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// The lab's CSV layout (its 2022 multimodal files), one file per recording
    Myhand,
    /// LibEMG's offline layout: `C_<class>_R_<rep>_emg.csv` per cue segment + collection_details.json
    Libemg,
    /// XDF 1.0 with an EMG and a Markers stream
    Xdf,
    /// One JSON object per sample, the session metadata first
    Jsonl,
}

impl ExportFormat {
    /// The name the command line takes, and the export folder's suffix.
    pub fn name(self) -> &'static str {
        match self {
            ExportFormat::Myhand => "myhand",
            ExportFormat::Libemg => "libemg",
            ExportFormat::Xdf => "xdf",
            ExportFormat::Jsonl => "jsonl",
        }
    }
}

#[derive(Debug, Clone)]
pub struct ExportOptions {
    pub format: ExportFormat,
    pub out: PathBuf,
    /// Pseudonymize the subject; drop the operator, wall-clock times and notes.
    pub anonymize: bool,
    /// Write into a folder that already holds files.
    pub force: bool,
}

/// One file written, with a one-line description for the operator.
#[derive(Debug, Clone)]
pub struct ExportedFile {
    pub path: PathBuf,
    pub summary: String,
}

/// What an export wrote, and files that were in the folder before (with `--force`).
#[derive(Debug, Clone)]
pub struct ExportReport {
    pub files: Vec<ExportedFile>,
    pub foreign: Vec<PathBuf>,
    /// Recordings left out, each with why (an empty one that a crash left).
    pub skipped: Vec<String>,
}

pub fn export_session(session_dir: &Path, opts: &ExportOptions) -> Result<ExportReport> {
    export_session_watched(session_dir, opts, &crate::jobs::Progress::unwatched())
}

/// [`export_session`] reporting its progress: the recordings read, then the files written. A
/// cancel before the writing leaves no export folder behind.
pub fn export_session_watched(
    session_dir: &Path,
    opts: &ExportOptions,
    progress: &crate::jobs::Progress,
) -> Result<ExportReport> {
    let info = SessionStore::load(session_dir)?;
    if info.crashed {
        bail!(
            "{} was interrupted and not recovered: run `orthotact sessions recover {}` first",
            session_dir.display(),
            session_dir.display()
        );
    }
    refuse_inside_store(&opts.out, &store_root(session_dir)?)?;
    let info_skipped: Vec<String> = info.meta.recordings.iter().filter_map(|r| r.left_out()).collect();
    let key = if opts.anonymize { Some(PseudonymKey::for_store(&store_root(session_dir)?)?) } else { None };
    // Reading dominates: every sample is parsed, and written once.
    let src = Source::load(info, key.as_ref(), &progress.part(0.0, 0.6))?;
    if src.recordings.is_empty() {
        bail!("{} has no completed recordings to export", session_dir.display());
    }
    if progress.cancelled() {
        bail!("export cancelled: nothing was written");
    }
    progress.report(0.6, format!("writing {} files", opts.format.name()));
    let out = OutDir::prepare(&opts.out, opts.force, progress.part(0.6, 0.4))?;
    let written = match opts.format {
        ExportFormat::Myhand => myhand::write(&src, &out),
        ExportFormat::Libemg => libemg::write(&src, &out),
        ExportFormat::Xdf => xdf::write(&src, &out),
        ExportFormat::Jsonl => jsonl::write(&src, &out),
    };
    // A cancelled or failed export leaves no folder that looks like a finished one.
    let files = match written {
        // A stop during the last file is heard here: it is not reported as an export.
        Ok(_) if progress.cancelled() => {
            out.discard();
            bail!("export cancelled: the files written are removed");
        }
        Ok(files) => files,
        Err(e) => {
            out.discard();
            return Err(e);
        }
    };
    let written: Vec<&Path> = files.iter().map(|f| f.path.as_path()).collect();
    let foreign = out.before.into_iter().filter(|p| !written.contains(&p.as_path())).collect();
    let skipped = info_skipped;
    Ok(ExportReport { files, foreign, skipped })
}

/// The secret that makes a store's export pseudonyms: 32 random bytes in `<store>/.pseudonym-key`
/// (0600), created by the first anonymized export. The same subject gets the same pseudonym in
/// every export of one store; without the key nobody can tell which subject (or session) a
/// pseudonym stands for, however short the list of candidates.
pub struct PseudonymKey([u8; 32]);

impl PseudonymKey {
    pub const FILE: &'static str = ".pseudonym-key";

    /// The store's key, created if it has none yet.
    pub fn for_store(root: &Path) -> Result<PseudonymKey> {
        let path = root.join(Self::FILE);
        if let Some(key) = Self::read(&path)? {
            return Ok(key);
        }
        let mut bytes = [0u8; 32];
        std::io::Read::read_exact(&mut std::fs::File::open("/dev/urandom")?, &mut bytes)
            .context("reading /dev/urandom for the pseudonym key")?;
        // Written aside and linked into place: two exports at once agree on one key.
        let tmp = root.join(format!(".pseudonym-key.{}.tmp", std::process::id()));
        let _ = std::fs::remove_file(&tmp);
        let mut f = create_private_file(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(&bytes)?;
        f.sync_all()?;
        let linked = std::fs::hard_link(&tmp, &path);
        let _ = std::fs::remove_file(&tmp);
        match linked {
            Ok(()) => Ok(PseudonymKey(bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                Self::read(&path)?.with_context(|| format!("{} vanished", path.display()))
            }
            Err(e) => Err(e).with_context(|| format!("creating {}", path.display())),
        }
    }

    fn read(path: &Path) -> Result<Option<PseudonymKey>> {
        match std::fs::read(path) {
            Ok(bytes) => {
                let key: [u8; 32] = bytes
                    .try_into()
                    .map_err(|_| anyhow::anyhow!("{} is not a pseudonym key (32 bytes)", path.display()))?;
                Ok(Some(PseudonymKey(key)))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
        }
    }

    /// 8 hex digits of HMAC-SHA-256(key, `what`:`text`).
    fn tag(&self, what: &str, text: &str) -> String {
        use hmac::Mac;
        let mut mac = <hmac::Hmac<sha2::Sha256> as Mac>::new_from_slice(&self.0).expect("any key length");
        mac.update(what.as_bytes());
        mac.update(b":");
        mac.update(text.as_bytes());
        mac.finalize().into_bytes()[..4].iter().map(|b| format!("{b:02x}")).collect()
    }

    /// A subject's pseudonym in exports: `anon-` and 8 hex digits.
    pub fn subject(&self, subject: &str) -> String {
        format!("anon-{}", self.tag("subject", subject))
    }

    /// A session's pseudonym: `s-` and 8 hex digits.
    pub fn session(&self, id: &str) -> String {
        format!("s-{}", self.tag("session", id))
    }
}

/// The store a session folder belongs to: `<root>/<subject>/<date>_<n>`.
fn store_root(session_dir: &Path) -> Result<PathBuf> {
    let dir = session_dir.canonicalize().with_context(|| format!("resolving {}", session_dir.display()))?;
    dir.parent().and_then(Path::parent).map(Path::to_path_buf).context("a session folder sits in a store")
}

/// A completed recording, its samples on the session clock.
pub struct SourceRecording {
    pub entry: RecordingEntry,
    /// `recordings/<stem>.csv` without folder and extension.
    pub stem: String,
    pub samples: Vec<RecordedSample>,
    /// Session time of the first sample, in microseconds.
    pub first_us: i64,
    pub rate_hz: f64,
    pub has_sensors: bool,
    /// Each sample's `current_time` as unix nanoseconds (empty when anonymized).
    pub unix_ns: Vec<Option<i128>>,
    /// The lab's condition code, for recordings imported from its files.
    pub code: Option<String>,
    /// An imported file's further columns and their values, row-major.
    pub extra_columns: Vec<String>,
    pub extra: crate::session::ExtraValues,
}

impl SourceRecording {
    /// Session time of sample `i` in microseconds (whole microseconds, so sums of decimal
    /// seconds do not turn 0.01 into 0.009999).
    pub fn t_us(&self, i: usize) -> i64 {
        self.first_us + (self.samples[i].t * 1e6).round() as i64
    }

    pub fn t_secs(&self, i: usize) -> f64 {
        self.t_us(i) as f64 / 1e6
    }

    /// Seconds since the recording started (the lab's `time_elapsed`).
    pub fn elapsed_secs(&self, i: usize) -> f64 {
        (self.t_us(i) - (self.entry.started_s * 1e6).round() as i64) as f64 / 1e6
    }

    /// Contiguous runs of one label: `(label, first index, end index)`.
    pub fn segments(&self) -> Vec<(u8, usize, usize)> {
        super::recording::label_runs(self.samples.iter().map(|s| s.gt))
    }
}

/// Everything a format writer may use. With `anonymize`, identifying fields are already gone.
pub struct Source {
    /// `<subject>/<date>_<n>`, or `anon-…/s-…` when anonymized.
    pub id: String,
    pub subject: String,
    /// Unix time of session time 0 (absent when anonymized or unknown).
    pub unix_start_ns: Option<i128>,
    /// RFC 3339 start (absent when anonymized).
    pub started_at: Option<String>,
    pub protocol_name: String,
    pub recordings: Vec<SourceRecording>,
    /// Events of the session; anonymized, only the protocol's own, without unix stamps.
    pub events: Vec<LoggedEvent>,
    /// `session.json` as JSON, anonymized when asked.
    pub meta: Value,
    /// The session's declared class names ([`super::SessionMeta::classes`]; empty: the intents).
    pub classes: Vec<String>,
}

impl Source {
    fn load(info: SessionInfo, anonymize: Option<&PseudonymKey>, progress: &crate::jobs::Progress) -> Result<Source> {
        let dir = &info.dir;
        let events = EventLog::read(dir)?.strict(dir)?;
        let codes: Vec<(&str, &str)> = events
            .iter()
            .filter_map(|e| match &e.event {
                SessionEvent::RecordingImported { recording, code: Some(code), .. } => {
                    Some((recording.as_str(), code.as_str()))
                }
                _ => None,
            })
            .collect();
        let mut recordings = Vec::new();
        let kept: Vec<_> = info.meta.recordings.iter().filter(|r| r.holds_data() && !r.synthetic).collect();
        for (k, entry) in kept.iter().copied().enumerate() {
            progress.stop_if_cancelled()?;
            progress
                .report(k as f64 / kept.len() as f64, format!("reading {} ({} of {})", entry.file, k + 1, kept.len()));
            let rec = Recording::read(&dir.join(&entry.file))?;
            let stem = Path::new(&entry.file).file_stem().unwrap_or_default().to_string_lossy().into_owned();
            let first_elapsed = rec.start_elapsed;
            let unix_ns = if anonymize.is_some() {
                Vec::new()
            } else {
                rec.samples.iter().map(|s| s.unix_ns.map(i128::from)).collect()
            };
            recordings.push(SourceRecording {
                // Listed in the entry; in the events only, for sessions imported before that.
                code: entry
                    .info
                    .source
                    .as_ref()
                    .and_then(|s| s.code.clone())
                    .or_else(|| codes.iter().find(|(s, _)| *s == stem).map(|(_, c)| c.to_string())),
                stem,
                first_us: ((entry.started_s + first_elapsed) * 1e6).round() as i64,
                rate_hz: rec.rate_hz,
                has_sensors: rec.samples.first().is_some_and(|s| s.ipsilateral.is_some()),
                unix_ns,
                samples: rec.samples,
                extra_columns: rec.extra_columns,
                extra: rec.extra,
                entry: entry.clone(),
            });
        }
        let unix_start_ns = events.iter().find_map(|e| {
            let (unix, t) = (e.unix_ns? as i128, e.t?);
            Some(unix - (t * NANOS_PER_SEC as f64).round() as i128)
        });
        let mut meta = serde_json::to_value(&info.meta)?;
        let m = &info.meta;
        let Some(key) = anonymize else {
            return Ok(Source {
                id: m.id.clone(),
                subject: m.start.subject.clone(),
                unix_start_ns,
                started_at: Some(m.start.started_at.clone()),
                protocol_name: m.start.protocol_name.clone(),
                recordings,
                events,
                meta,
                classes: m.classes.clone(),
            });
        };
        let subject = key.subject(&m.start.subject);
        let id = format!("{subject}/{}", key.session(&m.id));
        let duration_s = events.iter().filter_map(|e| e.t).fold(0.0, f64::max);
        let obj = meta.as_object_mut().context("session.json is not an object")?;
        obj.insert("id".into(), id.clone().into());
        obj.insert("subject".into(), subject.clone().into());
        for key in ["operator", "started_at", "ended_at"] {
            obj.remove(key);
        }
        obj.insert("duration_s".into(), duration_s.into());
        if let Some(rec) = obj.get_mut("recovery").and_then(Value::as_object_mut) {
            rec.remove("recovered_at");
        }
        // A replay profile's path may name a person's home folder; an armband's address ties the
        // export to one lab's device.
        if let Some(a) = obj.get_mut("devices").and_then(|d| d.get_mut("armband")).and_then(Value::as_object_mut) {
            a.insert("file".into(), Value::Null);
            a.insert("address".into(), Value::Null);
        }
        // An imported recording's file name carries the lab's initials, its hash and time zone
        // tie it to the original file and place: only the lab's condition code stays.
        for r in obj.get_mut("recordings").and_then(Value::as_array_mut).into_iter().flatten() {
            if let Some(src) = r.get_mut("source").and_then(Value::as_object_mut) {
                src.retain(|k, _| k == "code");
            }
        }
        obj.insert("anonymized".into(), true.into());
        // Only the protocol's own events: notes, and operator actions that may carry one, go.
        let events = events
            .into_iter()
            .filter(|e| e.event.is_protocol())
            .map(|e| LoggedEvent { t: e.t, unix_ns: None, event: e.event.anonymized() })
            .collect();
        Ok(Source {
            id,
            subject,
            unix_start_ns: None,
            started_at: None,
            protocol_name: m.start.protocol_name.clone(),
            recordings,
            events,
            meta,
            classes: m.classes.clone(),
        })
    }

    /// The session's id as a file-name stem: `S1_2026-12-13_1`.
    pub fn file_stem(&self) -> String {
        self.id.replace('/', "_")
    }

    /// The median sampling rate of the recordings, rounded to 0.1 Hz.
    pub fn rate_hz(&self) -> f64 {
        let mut rates: Vec<f64> = self.recordings.iter().map(|r| r.rate_hz).collect();
        rates.sort_by(f64::total_cmp);
        rates.get(rates.len().saturating_sub(1) / 2).map(|r| (r * 10.0).round() / 10.0).unwrap_or(100.0)
    }

    /// Events logged while an exported recording's attempt was open (between its
    /// `recording-started` and `recording-ended`), in log order. A redo ends one attempt and
    /// starts the next at the same instant, so times alone cannot tell them apart.
    pub fn events_in_recordings(&self) -> Vec<&LoggedEvent> {
        let mut out = Vec::new();
        let mut open = false;
        for e in &self.events {
            match &e.event {
                SessionEvent::RecordingStarted { recording, attempt, .. } => {
                    open = self.recordings.iter().any(|r| *recording == r.stem && *attempt == r.entry.attempt);
                }
                SessionEvent::RecordingEnded { .. } => open = false,
                _ if open => out.push(e),
                _ => {}
            }
        }
        out
    }

    /// Unix time of sample `i` of `rec`: the file's own `current_time` where it has one, else
    /// the session clock's; anonymized, an offset from the epoch standing for the session start.
    pub fn unix_ns(&self, rec: &SourceRecording, i: usize) -> i128 {
        rec.unix_ns.get(i).copied().flatten().unwrap_or(self.unix_start_ns.unwrap_or(0) + rec.t_us(i) as i128 * 1000)
    }
}

/// The output folder: created 0700, refused when it holds files unless forced.
pub struct OutDir {
    dir: PathBuf,
    /// Files there before this export.
    before: Vec<PathBuf>,
    /// This export made the folder (so a failed export may remove it).
    created: bool,
    /// Files written so far, for a failed export to remove.
    written: std::cell::RefCell<Vec<PathBuf>>,
    progress: crate::jobs::Progress,
}

impl OutDir {
    fn prepare(dir: &Path, force: bool, progress: crate::jobs::Progress) -> Result<OutDir> {
        refuse_session_folders(dir)?;
        let mut before = Vec::new();
        let created = !dir.exists();
        if !created {
            if !dir.is_dir() {
                bail!("{} exists and is not a folder", dir.display());
            }
            walk_files(dir, &mut before)?;
            let any = std::fs::read_dir(dir)?.next().is_some();
            if any && !force {
                bail!("{} is not empty: choose an empty folder or pass --force", dir.display());
            }
        } else {
            create_private_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        Ok(OutDir { dir: dir.to_path_buf(), before, created, written: Default::default(), progress })
    }

    /// Removes what this export wrote: the folder when it made it, else its own files.
    fn discard(self) {
        if self.created {
            let _ = std::fs::remove_dir_all(&self.dir);
        } else {
            // A forced export's file that replaced an older one stays: the older is gone anyway.
            for f in self.written.borrow().iter().filter(|f| !self.before.contains(f)) {
                let _ = std::fs::remove_file(f);
            }
        }
    }

    /// Writes `name` (0600) through a temporary file renamed into place when `fill` succeeds.
    pub fn write(&self, name: &str, fill: impl FnOnce(&mut dyn Write) -> Result<()>) -> Result<PathBuf> {
        if self.progress.cancelled() {
            bail!("export cancelled: the files written so far are removed");
        }
        // The count of files is the writer's to know: progress names the file, the share halves.
        let n = self.written.borrow().len() as i32;
        self.progress.report(1.0 - 0.5f64.powi(n + 1), format!("writing {name}"));
        let path = self.dir.join(name);
        let tmp = self.dir.join(format!(".{name}.partial"));
        let _ = std::fs::remove_file(&tmp);
        let file = create_private_file(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut w = BufWriter::with_capacity(256 * 1024, file);
        let filled = fill(&mut w).and_then(|()| {
            w.flush()?;
            w.get_ref().sync_all()?;
            Ok(())
        });
        if let Err(e) = filled {
            let _ = std::fs::remove_file(&tmp);
            return Err(e.context(format!("writing {}", path.display())));
        }
        std::fs::rename(&tmp, &path).with_context(|| format!("renaming to {}", path.display()))?;
        self.written.borrow_mut().push(path.clone());
        Ok(path)
    }
}

/// An export never writes into a session of any store, `--force` or not: its recordings are the
/// originals, and a same-named export file would replace one. Nor into a folder that holds
/// sessions (a store's root or a subject's folder).
/// Exports go outside the store, or into its own `exports/` folder: anywhere else in it a new
/// folder would pass for a subject or a session. `out` need not exist yet: the nearest folder
/// that does is resolved (links, `..`) and the rest is followed by name.
fn refuse_inside_store(out: &Path, root: &Path) -> Result<()> {
    use std::path::Component;
    // Component by component: what exists is resolved as the file system sees it, the rest
    // (not made yet) by name.
    let start = if out.is_absolute() { PathBuf::from("/") } else { PathBuf::from(".") };
    let mut resolved = start.canonicalize().with_context(|| format!("resolving {}", out.display()))?;
    let mut exists = true;
    for part in out.components() {
        match part {
            Component::RootDir | Component::Prefix(_) | Component::CurDir => {}
            Component::ParentDir => {
                resolved.pop();
            }
            Component::Normal(name) => {
                let next = resolved.join(name);
                exists = exists && next.exists();
                resolved = if exists { next.canonicalize().unwrap_or(next) } else { next };
            }
        }
    }
    if resolved.starts_with(root) && !resolved.starts_with(root.join("exports")) {
        bail!(
            "{} is inside the session store {}: exports go outside it or into its exports/ folder (choose another --out)",
            out.display(),
            root.display()
        );
    }
    Ok(())
}

fn refuse_session_folders(dir: &Path) -> Result<()> {
    let is_session = |p: &Path| p.join("session.json").exists() || p.join("session.lock").exists();
    // The nearest folder that exists, resolved (symbolic links and `..` included).
    let mut existing = dir.to_path_buf();
    while !existing.exists() {
        if !existing.pop() {
            existing = PathBuf::from(".");
            break;
        }
    }
    let resolved = existing.canonicalize().with_context(|| format!("resolving {}", existing.display()))?;
    if let Some(session) = resolved.ancestors().find(|p| is_session(p)) {
        bail!(
            "{} is inside the session folder {}: exports go outside every session (choose another --out)",
            dir.display(),
            session.display()
        );
    }
    if resolved == dir.canonicalize().unwrap_or_default() {
        let holds_sessions = std::fs::read_dir(&resolved).into_iter().flatten().flatten().any(|child| {
            let p = child.path();
            p.is_dir()
                && (is_session(&p)
                    || std::fs::read_dir(&p).into_iter().flatten().flatten().any(|g| is_session(&g.path())))
        });
        if holds_sessions {
            bail!("{} holds sessions: exports go outside the session store (choose another --out)", dir.display());
        }
    }
    Ok(())
}

fn walk_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let p = e?.path();
        if p.is_dir() { walk_files(&p, out)? } else { out.push(p) }
    }
    Ok(())
}

pub use crate::text::xml_escape;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudonyms_are_keyed_stable_per_store_and_differ_between_subjects() {
        let store = tempfile::tempdir().unwrap();
        let key = PseudonymKey::for_store(store.path()).unwrap();
        assert_eq!(key.subject("S1"), key.subject("S1"));
        assert_ne!(key.subject("S1"), key.subject("S2"));
        let p = key.subject("S1");
        assert!(p.starts_with("anon-") && p.len() == 13, "{p}");
        assert!(p[5..].bytes().all(|b| b.is_ascii_hexdigit()), "{p}");
        assert_ne!(key.session("S1").trim_start_matches("s-"), p.trim_start_matches("anon-"), "domains differ");
        // The key is kept 0600 and read back: the next export agrees.
        let file = store.path().join(PseudonymKey::FILE);
        assert_eq!(crate::session::fsutil::mode(&file).unwrap(), 0o600);
        assert_eq!(PseudonymKey::for_store(store.path()).unwrap().subject("S1"), p);
        // Another store has another key: nothing links its exports to these.
        let other = tempfile::tempdir().unwrap();
        assert_ne!(PseudonymKey::for_store(other.path()).unwrap().subject("S1"), p);
        // The old unkeyed pseudonym (FNV-1a of the id), which brute force reversed, is not it.
        let fnv = |text: &str| {
            let mut h: u64 = 0xcbf2_9ce4_8422_2325;
            for b in text.bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
            format!("anon-{:08x}", (h ^ (h >> 32)) as u32)
        };
        assert_ne!(fnv("S1"), p);
        std::fs::write(&file, b"short").unwrap();
        assert!(PseudonymKey::for_store(store.path()).is_err(), "a damaged key is an error, never replaced");
    }

    #[test]
    fn segments_are_runs_of_one_label() {
        let s = |gt| RecordedSample {
            gt,
            t: 0.0,
            emg: [0.0; 8],
            motor_position: None,
            ipsilateral: None,
            unix_ns: None,
            stamp_ns: None,
        };
        let rec = SourceRecording {
            entry: RecordingEntry {
                file: "recordings/x_1.csv".into(),
                condition: crate::protocol::Condition::ARM_ON_TABLE_MOTOR_OFF,
                k: 1,
                iteration: 0,
                synthetic: false,
                looped: false,
                attempt: 1,
                training: true,
                outcome: crate::session::EntryOutcome::Completed,
                samples: 6,
                samples_per_label: vec![3, 2, 1],
                started_s: 0.0,
                ended_s: 1.0,
                info: Default::default(),
                replaced_by: None,
            },
            stem: "x_1".into(),
            samples: [0, 0, 1, 1, 0, 2].into_iter().map(s).collect(),
            first_us: 0,
            rate_hz: 100.0,
            has_sensors: false,
            unix_ns: Vec::new(),
            code: None,
            extra_columns: Vec::new(),
            extra: Default::default(),
        };
        assert_eq!(rec.segments(), vec![(0, 0, 2), (1, 2, 4), (0, 4, 5), (2, 5, 6)]);
    }

    #[test]
    fn xml_text_is_escaped() {
        assert_eq!(xml_escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
