//! Recovery of a session whose process died: every `.partial` keeps its rows up to the last
//! complete one (what the last fsync put on disk), is renamed to `.csv`, and the session is
//! marked interrupted.

use super::event::{EventLog, SessionEvent};
use super::fsutil::{rename_no_clobber, sync_dir, write_atomic};
use super::meta::{EntryOutcome, RecordingEntry, RecoveryInfo, SessionStatus};
use super::store::{SessionStore, rfc3339};
use super::writer::{CSV_COLUMNS, append_event};
use crate::protocol::{Condition, RecordingId};
use anyhow::{Context, Result, bail};
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct RecoveryReport {
    pub recordings: Vec<RecordingEntry>,
    pub samples_kept: u64,
    pub bytes_dropped: u64,
}

pub fn recover(dir: &Path) -> Result<RecoveryReport> {
    let info = recoverable(dir)?;
    let was_crashed = info.crashed;
    let mut meta = info.meta;
    let mut report = RecoveryReport { recordings: Vec::new(), samples_kept: 0, bytes_dropped: 0 };
    let recordings = super::SessionLayout::of(dir).recordings();
    let mut partials: Vec<_> = std::fs::read_dir(&recordings)
        .with_context(|| format!("reading {}", recordings.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().ends_with(".csv.partial"))
        .collect();
    partials.sort();
    // The log as it stood at the crash (a half-written last line is simply unreadable).
    let log = EventLog::read(dir)?;
    let mut found = Found { dir, log: &log, first_loop: first_loop_s(&log), report: &mut report, last_unix: None };
    for partial in partials {
        found.partial(&partial, &recordings)?;
    }
    // A crash between a recording's rename and the manifest update leaves a complete file that
    // session.json does not list: it is adopted too, never left unaccounted for.
    let listed: Vec<String> = meta
        .recordings
        .iter()
        .map(|r| r.file.clone())
        .chain(found.report.recordings.iter().map(|r| r.file.clone()))
        .collect();
    for (folder, outcome) in
        [(recordings.clone(), EntryOutcome::Recovered), (recordings.join("discarded"), EntryOutcome::Discarded)]
    {
        found.unlisted(&folder, outcome, &listed)?;
    }
    sync_dir(&recordings)?;
    found.trim_events()?;
    // Unix time of the last sample or event kept: when the session really ended.
    let last_unix = found.last_unix;
    let now = rfc3339(crate::clock::unix_now());
    meta.recordings.extend(report.recordings.iter().cloned());
    // A session whose log says it finished keeps that status: only its session.json was lost.
    let finished = log.events.iter().rev().find_map(|e| match e.event {
        SessionEvent::SessionFinished { aborted } => Some((aborted, e.unix_ns)),
        _ => None,
    });
    if was_crashed {
        meta.status = match finished {
            Some((false, _)) => SessionStatus::Completed,
            Some((true, _)) => SessionStatus::Aborted,
            None => SessionStatus::Interrupted,
        };
    }
    // The session ended with its last sample or event, not when someone recovered it.
    if meta.ended_at.is_none() {
        let end = finished.and_then(|(_, unix)| unix).map(i128::from).or(last_unix);
        meta.ended_at = Some(end.map(rfc3339).unwrap_or_else(|| now.clone()));
    }
    meta.recovery = Some(RecoveryInfo {
        recovered_at: now,
        recordings: report.recordings.iter().map(|r| r.file.clone()).collect(),
        samples_kept: report.samples_kept,
        bytes_dropped: report.bytes_dropped,
    });
    write_atomic(&super::SessionLayout::of(dir).meta(), &serde_json::to_vec_pretty(&meta)?)?;
    append_event(
        dir,
        SessionEvent::Recovered { samples_kept: report.samples_kept, bytes_dropped: report.bytes_dropped },
    )?;
    Ok(report)
}

/// The session, when it needs and allows recovery; a damaged session.json is kept beside.
fn recoverable(dir: &Path) -> Result<super::SessionInfo> {
    // The lock first: a live writer's session is never touched, whatever its session.json says
    // (a damaged one may still read as completed).
    if super::store::is_locked_by(dir, "session.lock") {
        bail!("{} is still being recorded by a live process (it holds session.lock): not recovered", dir.display());
    }
    let info = SessionStore::load(dir)?;
    if !info.crashed {
        match (info.meta.status, &info.damaged) {
            (SessionStatus::Running, _) => bail!("{} is still being recorded by a live process", dir.display()),
            (_, Some(_)) => {}
            (s, None) => bail!("{} needs no recovery: it is {}", dir.display(), s.name()),
        }
    }
    if info.damaged.is_some() {
        // The unreadable original is kept beside the rewritten one: nothing in it is lost.
        let layout = super::SessionLayout::of(dir);
        let (original, kept) = (layout.meta(), layout.damaged_meta());
        if !kept.exists() {
            std::fs::copy(&original, &kept).with_context(|| format!("keeping a copy as {}", kept.display()))?;
        }
    }
    Ok(info)
}

/// What recovery has found so far: the recordings it lists, and the last sample's time.
struct Found<'a> {
    dir: &'a Path,
    log: &'a EventLog,
    first_loop: Option<f64>,
    report: &'a mut RecoveryReport,
    last_unix: Option<i128>,
}

impl Found<'_> {
    /// A recording cut by the crash: its complete rows kept, the half-written one dropped.
    fn partial(&mut self, partial: &Path, recordings: &Path) -> Result<()> {
        let (dir, log, first_loop) = (self.dir, self.log, self.first_loop);
        let bytes = std::fs::read(partial).with_context(|| format!("reading {}", partial.display()))?;
        let Rows { kept, per_label, last_t, last_unix: unix } = complete_rows(&bytes);
        self.last_unix = self.last_unix.max(unix);
        let dropped = bytes.len() - kept;
        if dropped > 0 {
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(partial)
                .with_context(|| format!("opening {}", partial.display()))?;
            f.set_len(kept as u64).with_context(|| format!("truncating {}", partial.display()))?;
            f.sync_all()?;
        }
        let name = partial.file_name().unwrap_or_default().to_string_lossy().trim_end_matches(".partial").to_owned();
        let target = rename_no_clobber(partial, &recordings.join(&name))
            .with_context(|| format!("renaming {}", partial.display()))?;
        let stem = name.trim_end_matches(".csv");
        let (iteration, condition, k) = RecordingId::parse_stem(stem);
        let samples: u64 = per_label.iter().sum();
        let started = last_start(log, stem);
        let started_s = started.as_ref().map(|s| s.t).unwrap_or(0.0);
        let entry = RecordingEntry {
            file: target.strip_prefix(dir).unwrap_or(&target).display().to_string(),
            condition: condition.unwrap_or(Condition::ARM_ON_TABLE_MOTOR_OFF),
            k,
            iteration,
            synthetic: false,
            looped: first_loop.is_some_and(|t| t < started_s + last_t),
            attempt: started.as_ref().map(|s| s.attempt).unwrap_or(0),
            training: started.as_ref().is_some_and(|s| s.training),
            // A recording killed before its first flush holds a header only: listed, never data.
            outcome: if samples == 0 { EntryOutcome::Empty } else { EntryOutcome::Recovered },
            samples,
            samples_per_label: per_label,
            started_s,
            ended_s: started_s + last_t,
            info: Default::default(),
            replaced_by: None,
        };
        self.report.samples_kept += samples;
        self.report.bytes_dropped += dropped as u64;
        self.report.recordings.push(entry);
        Ok(())
    }

    /// Complete files of `folder` that session.json does not list.
    fn unlisted(&mut self, folder: &Path, outcome: EntryOutcome, listed: &[String]) -> Result<()> {
        let (dir, log, first_loop) = (self.dir, self.log, self.first_loop);
        let Ok(entries) = std::fs::read_dir(folder) else { return Ok(()) };
        let mut files: Vec<_> =
            entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "csv")).collect();
        files.sort();
        for path in files {
            let rel = path.strip_prefix(dir).unwrap_or(&path).display().to_string();
            if listed.contains(&rel) {
                continue;
            }
            let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            let Rows { per_label, last_t, last_unix: unix, .. } = complete_rows(&bytes);
            self.last_unix = self.last_unix.max(unix);
            let name = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
            let stem = name.split("_attempt").next().unwrap_or(&name).to_owned();
            let (iteration, condition, k) = RecordingId::parse_stem(&stem);
            let samples: u64 = per_label.iter().sum();
            // The log says how the recording began and ended (a session.json lost or cut after
            // the session finished, or a recovery that renamed the file and then failed).
            let ended = ended_event(log, &rel);
            let started = match &ended {
                Some(e) => start_of_attempt(log, &stem, e.attempt).or_else(|| last_start(log, &stem)),
                None => last_start(log, &stem),
            };
            let started_s = started.as_ref().map(|s| s.t).unwrap_or(0.0);
            let outcome = match &ended {
                Some(e) => e.outcome,
                None if samples == 0 => EntryOutcome::Empty,
                None => outcome,
            };
            self.report.samples_kept += samples;
            self.report.recordings.push(RecordingEntry {
                file: rel,
                condition: condition.unwrap_or(Condition::ARM_ON_TABLE_MOTOR_OFF),
                k,
                iteration,
                synthetic: stem.starts_with("synthetic_"),
                // With no start in the log its times are unknown: any loop makes it suspect.
                looped: match &started {
                    Some(s) => first_loop.is_some_and(|t| t < s.t + last_t),
                    None => first_loop.is_some(),
                },
                attempt: started.as_ref().map(|s| s.attempt).or(ended.as_ref().map(|e| e.attempt)).unwrap_or(0),
                training: started.as_ref().is_some_and(|s| s.training),
                outcome,
                samples,
                samples_per_label: per_label,
                started_s,
                ended_s: ended.as_ref().and_then(|e| e.t).unwrap_or(started_s + last_t),
                info: Default::default(),
                replaced_by: replaced_in(log, &path, dir),
            });
        }
        Ok(())
    }

    /// A half-written last event line is dropped the same way.
    fn trim_events(&mut self) -> Result<()> {
        let events = super::SessionLayout::of(self.dir).events();
        if let Ok(bytes) = std::fs::read(&events) {
            let keep = bytes.iter().rposition(|b| *b == b'\n').map(|i| i + 1).unwrap_or(0);
            if keep < bytes.len() {
                std::fs::OpenOptions::new()
                    .write(true)
                    .open(&events)
                    .and_then(|f| f.set_len(keep as u64))
                    .with_context(|| format!("truncating {}", events.display()))?;
                self.report.bytes_dropped += (bytes.len() - keep) as u64;
            }
            self.last_unix = self.last_unix.max(self.log.events.iter().rev().find_map(|e| e.unix_ns).map(i128::from));
        }
        Ok(())
    }
}

/// What the `recording-started` event of the last attempt of a recording said.
struct Started {
    t: f64,
    attempt: u32,
    training: bool,
}

/// Session time of the first `replay-looped` event: recordings that end after it may hold
/// repeated data, so recovery marks them looped as the engine would have.
fn first_loop_s(log: &EventLog) -> Option<f64> {
    log.events.iter().find(|e| matches!(e.event, SessionEvent::ReplayLooped { .. })).and_then(|e| e.t)
}

/// What the `recording-ended` event of a file said.
struct Ended {
    t: Option<f64>,
    attempt: u32,
    outcome: EntryOutcome,
}

fn ended_event(log: &EventLog, file: &str) -> Option<Ended> {
    log.events.iter().rev().find_map(|e| match &e.event {
        SessionEvent::RecordingEnded { file: f, attempt, outcome, .. } if f == file => {
            Some(Ended { t: e.t, attempt: *attempt, outcome: (*outcome).into() })
        }
        _ => None,
    })
}

/// The take that replaced `path` at a training review, as the log says (`recording-replaced`):
/// a session.json rebuilt from the log keeps the old take out of training, as it was.
fn replaced_in(log: &EventLog, path: &Path, dir: &Path) -> Option<String> {
    let rel = path.strip_prefix(dir).unwrap_or(path).display().to_string();
    log.events.iter().rev().find_map(|e| match &e.event {
        SessionEvent::RecordingReplaced { replaced, by, .. } if replaced.contains(&rel) => Some(by.clone()),
        _ => None,
    })
}

fn start_of_attempt(log: &EventLog, stem: &str, attempt: u32) -> Option<Started> {
    log.events.iter().rev().find_map(|e| match &e.event {
        SessionEvent::RecordingStarted { recording, attempt: a, training, .. }
            if recording == stem && *a == attempt =>
        {
            Some(Started { t: e.t?, attempt: *a, training: *training })
        }
        _ => None,
    })
}

fn last_start(log: &EventLog, stem: &str) -> Option<Started> {
    log.events.iter().rev().find_map(|e| match &e.event {
        SessionEvent::RecordingStarted { recording, attempt, training, .. } if recording == stem => {
            Some(Started { t: e.t?, attempt: *attempt, training: *training })
        }
        _ => None,
    })
}

/// What the well-formed prefix of a recording holds.
struct Rows {
    /// Bytes of the header and the complete, well-formed rows.
    kept: usize,
    per_label: Vec<u64>,
    /// `time_elapsed` of the last kept row.
    last_t: f64,
    /// `current_time` of the last kept row, as unix ns.
    last_unix: Option<i128>,
}

fn complete_rows(bytes: &[u8]) -> Rows {
    let mut per_label = vec![0u64; 3];
    let mut last_t = 0.0;
    let mut last_unix = None;
    // The header through the csv crate: an imported column's name may be quoted and hold
    // commas or newlines. It says how many columns a row has (sensor columns are optional).
    let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(bytes);
    let mut header = csv::ByteRecord::new();
    let header_end = match reader.read_byte_record(&mut header) {
        Ok(true) => reader.position().byte() as usize,
        _ => 0,
    };
    if header_end == 0 || header_end > bytes.len() || bytes[header_end - 1] != b'\n' {
        return Rows { kept: 0, per_label, last_t, last_unix };
    }
    let columns = header.len().max(CSV_COLUMNS);
    let mut kept = header_end;
    // Rows through the same reader: a row counts once its line is whole (the crash may have
    // cut the last one anywhere) and it has every column.
    let mut row = csv::ByteRecord::new();
    while let Ok(true) = reader.read_byte_record(&mut row) {
        let end = reader.position().byte() as usize;
        if end > bytes.len() || bytes[end - 1] != b'\n' || row.len() != columns {
            break;
        }
        let field = |k: usize| std::str::from_utf8(&row[k]).unwrap_or("");
        let Ok(label) = field(0).parse::<usize>() else {
            break;
        };
        if label >= crate::session::recording::MAX_CLASSES {
            break;
        }
        if label >= per_label.len() {
            per_label.resize(label + 1, 0);
        }
        per_label[label] += 1;
        last_t = field(1).parse::<f64>().ok().filter(|t| t.is_finite()).unwrap_or(last_t);
        last_unix = super::writer::parse_lab_timestamp(field(2)).or(last_unix);
        kept = end;
    }
    Rows { kept, per_label, last_t, last_unix }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Rows as the session writer writes them (`CSV_HEADER`'s 15 columns).
    fn file(rows: usize) -> String {
        let mut text = format!("{}\n", super::super::writer::CSV_HEADER);
        for i in 0..rows {
            let gt = [0, 1, 0, 2][i % 4];
            text += &format!(
                "{gt},{:.2},20261224103105{:03},relax,0.0,1,2,3,4,5,6,7,8,{i},{}\n",
                i as f64 * 0.01,
                i,
                i * 10
            );
        }
        text
    }

    proptest! {
        /// A crash cuts the file at any byte: exactly the rows whose line is whole are kept, and
        /// the kept bytes end at a row's end.
        #[test]
        fn a_file_cut_anywhere_keeps_exactly_its_whole_rows(rows in 1usize..40, cut in 0usize..2000) {
            let text = file(rows);
            let cut = cut.min(text.len());
            let bytes = &text.as_bytes()[..cut];
            let got = complete_rows(bytes);
            let header_end = text.find('\n').unwrap() + 1;
            let whole = if cut < header_end { 0 } else { bytes[header_end..].iter().filter(|b| **b == b'\n').count() };
            prop_assert_eq!(got.per_label.iter().sum::<u64>(), whole as u64);
            let want_kept = if cut < header_end { 0 } else { bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1) };
            prop_assert_eq!(got.kept, want_kept);
            if whole > 0 {
                prop_assert!((got.last_t - (whole - 1) as f64 * 0.01).abs() < 1e-9);
            }
        }

        /// Any bytes at all: no panic, and what is kept never runs past the bytes.
        #[test]
        fn any_bytes_recover_without_panicking(bytes in proptest::collection::vec(any::<u8>(), 0..600), rows in 0usize..5) {
            let mut b = file(rows).into_bytes();
            b.extend(bytes);
            let got = complete_rows(&b);
            prop_assert!(got.kept <= b.len());
            prop_assert!(got.last_t.is_finite());
        }
    }
}
