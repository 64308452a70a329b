//! Recovery of a session whose process died: every `.partial` keeps its rows up to the last
//! complete one (what the last fsync put on disk), is renamed to `.csv`, and the session is
//! marked interrupted.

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
    let info = SessionStore::load(dir)?;
    if !info.crashed {
        match info.meta.status {
            SessionStatus::Running => bail!("{} is still being recorded by a live process", dir.display()),
            s => bail!("{} needs no recovery: it is {}", dir.display(), s.name()),
        }
    }
    let mut meta = info.meta;
    let mut report = RecoveryReport { recordings: Vec::new(), samples_kept: 0, bytes_dropped: 0 };
    let recordings = dir.join("recordings");
    let mut partials: Vec<_> = std::fs::read_dir(&recordings)
        .with_context(|| format!("reading {}", recordings.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().ends_with(".csv.partial"))
        .collect();
    partials.sort();
    for partial in partials {
        let bytes = std::fs::read(&partial)?;
        let (kept, per_label, last_t) = complete_rows(&bytes);
        let dropped = bytes.len() - kept;
        if dropped > 0 {
            let f = std::fs::OpenOptions::new().write(true).open(&partial)?;
            f.set_len(kept as u64)?;
            f.sync_all()?;
        }
        let name = partial.file_name().unwrap().to_string_lossy().trim_end_matches(".partial").to_owned();
        let target = rename_no_clobber(&partial, &recordings.join(&name))?;
        let stem = name.trim_end_matches(".csv");
        let (iteration, condition, k) = RecordingId::parse_stem(stem);
        let samples = per_label.iter().sum();
        let started = last_start(dir, stem);
        let started_s = started.as_ref().map(|s| s.t).unwrap_or(0.0);
        let entry = RecordingEntry {
            file: target.strip_prefix(dir).unwrap_or(&target).display().to_string(),
            condition: condition.unwrap_or(Condition::ArmOnTableMotorOff),
            k,
            iteration,
            synthetic: false,
            attempt: started.as_ref().map(|s| s.attempt).unwrap_or(0),
            training: started.as_ref().is_some_and(|s| s.training),
            outcome: EntryOutcome::Recovered,
            samples,
            samples_per_label: per_label,
            started_s,
            ended_s: started_s + last_t,
        };
        report.samples_kept += samples;
        report.bytes_dropped += dropped as u64;
        report.recordings.push(entry);
    }
    // A crash between a recording's rename and the manifest update leaves a complete file that
    // session.json does not list: it is adopted too, never left unaccounted for.
    let listed: Vec<String> = meta
        .recordings
        .iter()
        .map(|r| r.file.clone())
        .chain(report.recordings.iter().map(|r| r.file.clone()))
        .collect();
    for folder in [recordings.clone(), recordings.join("discarded")] {
        let Ok(entries) = std::fs::read_dir(&folder) else { continue };
        let mut files: Vec<_> =
            entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "csv")).collect();
        files.sort();
        for path in files {
            let rel = path.strip_prefix(dir).unwrap_or(&path).display().to_string();
            if listed.contains(&rel) {
                continue;
            }
            let (_, per_label, last_t) = complete_rows(&std::fs::read(&path)?);
            let name = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
            let stem = name.split("_attempt").next().unwrap_or(&name).to_owned();
            let (iteration, condition, k) = RecordingId::parse_stem(&stem);
            let samples: u64 = per_label.iter().sum();
            report.samples_kept += samples;
            report.recordings.push(RecordingEntry {
                file: rel,
                condition: condition.unwrap_or(Condition::ArmOnTableMotorOff),
                k,
                iteration,
                synthetic: stem.starts_with("synthetic_"),
                attempt: 0,
                training: false,
                outcome: EntryOutcome::Recovered,
                samples,
                samples_per_label: per_label,
                started_s: 0.0,
                ended_s: last_t,
            });
        }
    }
    sync_dir(&recordings)?;
    // A half-written last event line is dropped the same way.
    let events = dir.join("events.jsonl");
    if let Ok(bytes) = std::fs::read(&events) {
        let keep = bytes.iter().rposition(|b| *b == b'\n').map(|i| i + 1).unwrap_or(0);
        if keep < bytes.len() {
            std::fs::OpenOptions::new().write(true).open(&events)?.set_len(keep as u64)?;
            report.bytes_dropped += (bytes.len() - keep) as u64;
        }
    }
    let now = rfc3339(crate::clock::unix_now());
    meta.recordings.extend(report.recordings.iter().cloned());
    meta.status = SessionStatus::Interrupted;
    meta.ended_at.get_or_insert_with(|| now.clone());
    meta.recovery = Some(RecoveryInfo {
        recovered_at: now,
        recordings: report.recordings.iter().map(|r| r.file.clone()).collect(),
        samples_kept: report.samples_kept,
        bytes_dropped: report.bytes_dropped,
    });
    write_atomic(&dir.join("session.json"), &serde_json::to_vec_pretty(&meta)?)?;
    append_event(
        dir,
        "recovered",
        serde_json::json!({"samples_kept": report.samples_kept, "bytes_dropped": report.bytes_dropped}),
    )?;
    Ok(report)
}

/// What the `recording-started` event of the last attempt of `stem` said.
#[derive(serde::Deserialize)]
struct Started {
    t: f64,
    attempt: u32,
    training: bool,
}

fn last_start(dir: &Path, stem: &str) -> Option<Started> {
    let text = std::fs::read_to_string(dir.join("events.jsonl")).ok()?;
    text.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["event"] == "recording-started" && v["recording"] == stem)
        .last()
        .and_then(|v| serde_json::from_value(v).ok())
}

/// Length of the prefix made of the header and complete, well-formed rows; samples per label;
/// and the `time_elapsed` of the last kept row.
fn complete_rows(bytes: &[u8]) -> (usize, [u64; 3], f64) {
    let mut kept = 0;
    let mut per_label = [0u64; 3];
    let mut last_t = 0.0;
    let mut first = true;
    let mut columns = CSV_COLUMNS;
    for line in bytes.split_inclusive(|b| *b == b'\n') {
        if !line.ends_with(b"\n") {
            break; // half a row: the crash happened while it was being written
        }
        let text = String::from_utf8_lossy(line);
        let fields: Vec<&str> = text.trim_end().split(',').collect();
        if first {
            // The header says how many columns a row has (sensor columns are optional).
            first = false;
            columns = fields.len().max(CSV_COLUMNS);
            kept += line.len();
            continue;
        }
        if fields.len() != columns {
            break;
        }
        let Ok(label) = fields[0].parse::<usize>() else {
            break;
        };
        if let Some(n) = per_label.get_mut(label) {
            *n += 1;
        }
        last_t = fields[1].parse().unwrap_or(last_t);
        kept += line.len();
    }
    (kept, per_label, last_t)
}
