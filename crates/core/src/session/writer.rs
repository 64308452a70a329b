//! The one session writer: `events.jsonl`, recording CSVs and `session.json`, crash-safe.
//!
//! Rows are appended to `recordings/<stem>.csv.partial` through a buffer that is flushed and
//! fsynced at least once per `SyncPolicy::interval` of wall time; on completion the file is
//! renamed to `<stem>.csv`. A crash loses at most the rows written since the last sync.

use super::event::{LoggedEvent, SessionEvent};
use super::fsutil::{
    append_private_file, create_private_dir, create_private_file, rename_no_clobber, sync_dir, write_atomic,
};
use super::layout::SessionLayout;
use super::meta::{EntryOutcome, RecordingEntry, RecordingInfo, SessionMeta, SessionStatus};
use crate::clock::{Nanos, as_secs};
use crate::protocol::{RecordingId, RecordingOutcome};
use crate::vocab::{CHANNELS, Ipsilateral};
use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The lab's column layout, plus `seq` and `emg_timer_stamp`.
pub const CSV_HEADER: &str = "gt,time_elapsed,current_time,current_task,motor_position,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,seq,emg_timer_stamp";
pub const CSV_COLUMNS: usize = 15;

#[derive(Debug, Clone, Copy)]
pub struct SyncPolicy {
    /// Longest wall time between two fsyncs.
    pub interval: Duration,
}

impl Default for SyncPolicy {
    fn default() -> Self {
        SyncPolicy { interval: Duration::from_secs(1) }
    }
}

/// A recording's header line: the lab's columns, the sensor suite's when it is worn, then an
/// imported file's extra columns, quoted by the csv crate where a name needs it (a comma, a
/// quote, a newline), so any name reads back as itself.
pub fn csv_header(ipsilateral: bool, extra_columns: &[String]) -> Vec<u8> {
    let mut names: Vec<&str> = CSV_HEADER.split(',').collect();
    if ipsilateral {
        names.extend(Ipsilateral::COLUMNS);
    }
    names.extend(extra_columns.iter().map(String::as_str));
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(&names);
    w.into_inner().unwrap_or_default()
}

/// One row of a recording.
#[derive(Debug, Clone, Copy)]
pub struct SampleRow {
    pub label: u8,
    pub task: &'static str,
    /// Arrival time of the sample, session clock.
    pub t: Nanos,
    pub unix_nanos: i128,
    pub motor_position: f32,
    pub emg: [f32; CHANNELS],
    /// Written as extra columns when the recording was opened with sensors.
    pub ipsilateral: Option<Ipsilateral>,
    /// The device's own stamp, kept as `emg_timer_stamp` (an imported file's); the session
    /// clock's `t` otherwise.
    pub stamp_ns: Option<i64>,
}

struct RecordingWriter {
    id: RecordingId,
    attempt: u32,
    training: bool,
    partial: PathBuf,
    out: BufWriter<File>,
    started: Nanos,
    last_t: Nanos,
    seq: u64,
    per_label: Vec<u64>,
    ipsilateral: bool,
    info: RecordingInfo,
    /// See [`RecordingEntry::looped`].
    looped: bool,
}

impl RecordingWriter {
    fn write_row(&mut self, row: &SampleRow, extra: &[Option<f64>]) -> std::io::Result<()> {
        let elapsed = as_secs(row.t.saturating_sub(self.started));
        let w = &mut self.out;
        write!(
            w,
            "{},{:.9},{},{},{:.4}",
            row.label,
            elapsed,
            lab_timestamp(row.unix_nanos),
            row.task,
            row.motor_position
        )?;
        for v in row.emg {
            write!(w, ",{v}")?;
        }
        write!(w, ",{},{}", self.seq, row.stamp_ns.map_or(row.t as i64, |s| s))?;
        if self.ipsilateral {
            // A sample without a reading keeps the row's shape: empty cells, not missing ones.
            match row.ipsilateral {
                Some(s) => s.values().iter().try_for_each(|v| write!(w, ",{v:.2}"))?,
                None => write!(w, ",,,,")?,
            }
        }
        for v in extra {
            match v {
                Some(v) => write!(w, ",{v}")?,
                None => write!(w, ",")?,
            }
        }
        writeln!(w)?;
        self.seq += 1;
        self.last_t = row.t;
        let label = row.label as usize;
        if label >= self.per_label.len() {
            self.per_label.resize(label + 1, 0);
        }
        self.per_label[label] += 1;
        Ok(())
    }
}

pub struct SessionWriter {
    dir: PathBuf,
    meta: SessionMeta,
    events: BufWriter<File>,
    recording: Option<RecordingWriter>,
    policy: SyncPolicy,
    last_sync: Instant,
    /// Rows of the current recording known to be on disk.
    synced_rows: u64,
    _lock: File,
}

impl SessionWriter {
    /// Creates the session's files in `dir` (which the store has just created, empty).
    pub(super) fn create(dir: PathBuf, meta: SessionMeta, lock: File, policy: SyncPolicy) -> Result<Self> {
        for sub in SessionLayout::FOLDERS {
            let path = dir.join(sub);
            create_private_dir(&path).with_context(|| format!("creating {}", path.display()))?;
        }
        let events_path = SessionLayout::of(&dir).events();
        let events = BufWriter::new(
            create_private_file(&events_path).with_context(|| format!("creating {}", events_path.display()))?,
        );
        let writer = SessionWriter {
            dir,
            meta,
            events,
            recording: None,
            policy,
            last_sync: Instant::now(),
            synced_rows: 0,
            _lock: lock,
        };
        writer.save_meta()?;
        sync_dir(&writer.dir).with_context(|| format!("syncing {}", writer.dir.display()))?;
        Ok(writer)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn meta(&self) -> &SessionMeta {
        &self.meta
    }

    fn save_meta(&self) -> Result<()> {
        let json = serde_json::to_vec_pretty(&self.meta)?;
        let path = SessionLayout::of(&self.dir).meta();
        write_atomic(&path, &json).with_context(|| format!("writing {}", path.display()))
    }

    /// Appends one event: `{"t": seconds, "unix_ns": …, "event": kind, …fields}`.
    pub fn log(&mut self, t: Nanos, unix_nanos: i128, event: SessionEvent) -> Result<()> {
        let line = LoggedEvent { t: Some(as_secs(t)), unix_ns: Some(unix_nanos as i64), event };
        serde_json::to_writer(&mut self.events, &line)
            .map_err(std::io::Error::from)
            .and_then(|()| self.events.write_all(b"\n"))
            .with_context(|| format!("writing {}", SessionLayout::of(&self.dir).events().display()))
    }

    /// Opens a recording; with `ipsilateral` its rows also carry the sensor columns.
    pub fn begin_recording(
        &mut self,
        id: RecordingId,
        attempt: u32,
        training: bool,
        t: Nanos,
        ipsilateral: bool,
    ) -> Result<()> {
        self.begin_recording_with(id, attempt, training, t, ipsilateral, RecordingInfo::default())
    }

    /// As [`begin_recording`](Self::begin_recording), for a recording with facts of its own
    /// (an imported file): `info.extra_columns` are written after the others.
    pub fn begin_recording_with(
        &mut self,
        id: RecordingId,
        attempt: u32,
        training: bool,
        t: Nanos,
        ipsilateral: bool,
        info: RecordingInfo,
    ) -> Result<()> {
        if self.recording.is_some() {
            anyhow::bail!("a recording is already open");
        }
        let partial = SessionLayout::of(&self.dir).partial(&id.file_stem());
        let mut out = BufWriter::with_capacity(
            64 * 1024,
            create_private_file(&partial).with_context(|| format!("creating {}", partial.display()))?,
        );
        let header = csv_header(ipsilateral, &info.extra_columns);
        out.write_all(&header).with_context(|| format!("writing {}", partial.display()))?;
        self.recording = Some(RecordingWriter {
            ipsilateral,
            id,
            attempt,
            training,
            partial,
            out,
            started: t,
            last_t: t,
            seq: 0,
            per_label: vec![0; 3],
            looped: false,
            info,
        });
        self.synced_rows = 0;
        self.sync()?; // the header and the new file's directory entry are durable from the start
        Ok(())
    }

    pub fn is_recording(&self) -> bool {
        self.recording.is_some()
    }

    /// Rows written to the open recording so far.
    pub fn open_rows(&self) -> Option<u64> {
        self.recording.as_ref().map(|r| r.seq)
    }

    /// Marks the open recording as holding a looped replay's repeated data (never scored).
    pub fn mark_looped(&mut self) {
        if let Some(rec) = self.recording.as_mut() {
            rec.looped = true;
        }
    }

    pub fn write_sample(&mut self, row: &SampleRow) -> Result<()> {
        let Some(rec) = self.recording.as_mut() else { anyhow::bail!("no recording is open") };
        // A full disk or a file-size limit names the file (the error comes at a buffer flush).
        rec.write_row(row, &[]).with_context(|| format!("writing {}", rec.partial.display()))
    }

    /// Writes a row with the values of the recording's extra columns (`None`: an empty cell).
    pub fn write_sample_with(&mut self, row: &SampleRow, extra: &[Option<f64>]) -> Result<()> {
        let Some(rec) = self.recording.as_mut() else { anyhow::bail!("no recording is open") };
        anyhow::ensure!(
            extra.len() == rec.info.extra_columns.len(),
            "{} extra values for {} extra columns",
            extra.len(),
            rec.info.extra_columns.len()
        );
        rec.write_row(row, extra).with_context(|| format!("writing {}", rec.partial.display()))
    }

    /// Marks every earlier recording of `id` that holds data as replaced by `by` (a file of
    /// this session) and saves `session.json` at once; the files stay where they are. Returns
    /// the files replaced.
    pub fn mark_replaced(&mut self, id: RecordingId, by: &str) -> Result<Vec<String>> {
        let mut replaced = Vec::new();
        for e in &mut self.meta.recordings {
            let same = (e.condition, e.k, e.iteration) == (id.condition, id.k, id.iteration);
            if same && e.file != by && e.holds_data() && !e.synthetic {
                e.replaced_by = Some(by.to_owned());
                replaced.push(e.file.clone());
            }
        }
        if !replaced.is_empty() {
            self.save_meta()?;
        }
        Ok(replaced)
    }

    /// Closes the open recording: completed ones become `<stem>.csv`, other attempts are kept
    /// under `recordings/discarded/`.
    pub fn end_recording(&mut self, outcome: RecordingOutcome, t: Nanos) -> Result<Option<RecordingEntry>> {
        let Some(mut rec) = self.recording.take() else {
            return Ok(None);
        };
        rec.out
            .flush()
            .and_then(|()| rec.out.get_ref().sync_all())
            .with_context(|| format!("writing {}", rec.partial.display()))?;
        let recordings = SessionLayout::of(&self.dir).recordings();
        let target = match outcome {
            RecordingOutcome::Completed => recordings.join(format!("{}.csv", rec.id.file_stem())),
            _ => {
                let discarded = recordings.join("discarded");
                if !discarded.exists() {
                    create_private_dir(&discarded).with_context(|| format!("creating {}", discarded.display()))?;
                }
                discarded.join(format!("{}_attempt{}.csv", rec.id.file_stem(), rec.attempt))
            }
        };
        let target =
            rename_no_clobber(&rec.partial, &target).with_context(|| format!("renaming {}", rec.partial.display()))?;
        sync_dir(target.parent().unwrap_or(&recordings))
            .with_context(|| format!("syncing {}", recordings.display()))?;
        let entry = RecordingEntry {
            file: target.strip_prefix(&self.dir).unwrap_or(&target).display().to_string(),
            condition: rec.id.condition,
            k: rec.id.k,
            iteration: rec.id.iteration,
            synthetic: false,
            looped: rec.looped,
            attempt: rec.attempt,
            training: rec.training,
            outcome: EntryOutcome::from(outcome),
            samples: rec.seq,
            samples_per_label: rec.per_label,
            started_s: as_secs(rec.started),
            ended_s: as_secs(t.max(rec.last_t)),
            info: rec.info,
            replaced_by: None,
        };
        self.meta.recordings.push(entry.clone());
        self.save_meta()?;
        self.synced_rows = 0;
        Ok(Some(entry))
    }

    /// Lists a file written into `recordings/` by something else than a recording (synthetic
    /// data); `session.json` is saved at once.
    pub fn add_entry(&mut self, entry: RecordingEntry) -> Result<()> {
        self.meta.recordings.push(entry);
        self.save_meta()
    }

    /// Flushes and fsyncs when the policy's interval has passed. Returns the rows of the open
    /// recording now on disk when it synced.
    pub fn sync_if_due(&mut self) -> Result<Option<u64>> {
        if self.last_sync.elapsed() < self.policy.interval {
            return Ok(None);
        }
        self.sync()?;
        Ok(Some(self.synced_rows))
    }

    pub fn sync(&mut self) -> Result<()> {
        self.events
            .flush()
            .and_then(|()| self.events.get_ref().sync_data())
            .with_context(|| format!("writing {}", SessionLayout::of(&self.dir).events().display()))?;
        if let Some(rec) = self.recording.as_mut() {
            rec.out
                .flush()
                .and_then(|()| rec.out.get_ref().sync_data())
                .with_context(|| format!("writing {}", rec.partial.display()))?;
            self.synced_rows = rec.seq;
        }
        self.last_sync = Instant::now();
        Ok(())
    }

    /// Ends the session: closes an open recording as aborted and writes the final status.
    pub fn close(mut self, status: SessionStatus, t: Nanos, ended_at: String) -> Result<SessionMeta> {
        if self.recording.is_some() {
            self.end_recording(RecordingOutcome::Aborted, t)?;
        }
        self.meta.status = status;
        self.meta.ended_at = Some(ended_at);
        self.events
            .flush()
            .and_then(|()| self.events.get_ref().sync_all())
            .with_context(|| format!("writing {}", SessionLayout::of(&self.dir).events().display()))?;
        self.save_meta()?;
        Ok(self.meta.clone())
    }
}

/// `YYYYMMDDHHMMSSmmm` in UTC, the lab's `current_time` format.
pub fn lab_timestamp(unix_nanos: i128) -> String {
    let Ok(t) = time::OffsetDateTime::from_unix_timestamp_nanos(unix_nanos) else {
        return "0".into();
    };
    format!(
        "{:04}{:02}{:02}{:02}{:02}{:02}{:03}",
        t.year(),
        t.month() as u8,
        t.day(),
        t.hour(),
        t.minute(),
        t.second(),
        t.millisecond()
    )
}

/// `YYYYMMDDHHMMSSmmm` (the lab's `current_time`) as unix nanoseconds, read as UTC: an importer
/// subtracts the lab's offset.
pub fn parse_lab_timestamp(s: &str) -> Option<i128> {
    let s = s.trim();
    if s.len() != 17 || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let n = |a: usize, b: usize| s[a..b].parse::<u32>().ok();
    let month = time::Month::try_from(n(4, 6)? as u8).ok()?;
    let date = time::Date::from_calendar_date(n(0, 4)? as i32, month, n(6, 8)? as u8).ok()?;
    let t = date.with_hms_milli(n(8, 10)? as u8, n(10, 12)? as u8, n(12, 14)? as u8, n(14, 17)? as u16).ok()?;
    Some(t.assume_utc().unix_timestamp_nanos())
}

/// Appends to `events.jsonl` of an existing session (recovery notes, which have no session time).
pub(super) fn append_event(dir: &Path, event: SessionEvent) -> Result<()> {
    let mut f = append_private_file(&SessionLayout::of(dir).events())?;
    serde_json::to_writer(&mut f, &LoggedEvent { t: None, unix_ns: None, event })?;
    f.write_all(b"\n")?;
    f.sync_all()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lab_timestamp_matches_the_lab_format() {
        // 2022-12-14 19:56:20.219 UTC
        let ns = 1_671_047_780_219_000_000i128;
        assert_eq!(lab_timestamp(ns), "20221214195620219");
    }

    #[test]
    fn lab_timestamps_read_back_what_the_writer_wrote() {
        let ns = 1_671_047_780_219_000_000i128;
        assert_eq!(parse_lab_timestamp(&lab_timestamp(ns)), Some(ns));
        assert_eq!(parse_lab_timestamp("20221314195620219"), None, "month 13");
        assert_eq!(parse_lab_timestamp("2022121419562021"), None, "16 digits");
    }
}
