//! Import of the lab's MyHand CSVs (the 2022–2024 100 Hz envelopes on a 0–1000 scale, the newer
//! 200 Hz raw int8 ones) into a session of the store, written by the one [`SessionWriter`] so the
//! files are orthotact's own CSVs and `session.json` lists them like recorded ones.
//!
//! Files are read with [`Recording::read`] (streamed and capped; columns by name, in any order;
//! bad rows skipped and summarised). Nothing is lost: columns orthotact has no field for (`futek`)
//! are kept by name, the device's `emg_timer_stamp` is kept as it was, and each recording's entry
//! says its source file, measured rate and signal kind. A file whose content the store already
//! holds is refused. All files are read before anything is written: a file that cannot be
//! imported creates no half session.
//!
//! Conditions come from the file names through a [`ConditionMap`] (`--condition` sets one for
//! all). The lab's numeric code in an older file name (`p7_131.csv` → `131`) is kept as `code`.
//!
//! Time: the lab writes `current_time` in local wall time; it is converted to UTC with the offset
//! the operator gives (or the machine's), and the offset is kept with the recording. Files are
//! placed at their real start times when those are known and do not overlap; otherwise each
//! starts [`GAP_SECONDS`] after the previous one ends.

use super::conditions::ConditionMap;
use super::event::{EventLog, SessionEvent};
use super::meta::{NewSession, RecordingEntry, RecordingInfo, SessionClock, SessionMeta, SessionStatus, SourceFile};
use super::recording::Recording;
use super::store::{SessionStore, rfc3339};
use super::writer::{SampleRow, SyncPolicy};
use crate::clock::{Nanos, secs};
use crate::config::profile::{DeviceProfile, EmgMode};
use crate::protocol::{Condition, Protocol, RecordingId, RecordingOutcome};
use crate::vocab::Intent;
use anyhow::{Context, Result, bail};
use serde_json::json;
use std::path::{Path, PathBuf};

mod libemg;
pub use libemg::{
    Details as LibemgDetails, import_libemg, parse_details as parse_libemg_details, parse_name as libemg_name,
    parse_rows as parse_libemg_rows,
};

/// The protocol name of an imported session.
const IMPORT_PROTOCOL: &str = "myhand-import";

/// Rest placed between two files whose real times are unknown or overlap.
pub const GAP_SECONDS: f64 = 5.0;

/// The measured rates a file may have without `--rate`.
pub const MIN_RATE_HZ: f64 = 1.0;
pub const MAX_RATE_HZ: f64 = 10_000.0;

/// A measured rate further than this from the declared one is reported.
pub const RATE_TOLERANCE: f64 = 0.05;

pub struct ImportOptions {
    /// The subject's pseudonym (the lab's files carry initials, which are not used).
    pub subject: String,
    /// One condition for every file; `None`: each file's from its name through `conditions`.
    pub condition: Option<Condition>,
    pub conditions: ConditionMap,
    /// The offset from UTC of the lab's local `current_time`.
    pub utc_offset: time::UtcOffset,
    /// `--tz local`: each file's offset is this machine's zone at the file's own date (a summer
    /// file read in winter is not an hour off); `utc_offset` is then today's, for files without
    /// times.
    pub local_zone: bool,
    /// The rate the files were recorded at; `None`: their signal kind's (200 Hz raw, 100 Hz
    /// envelope).
    pub declared_rate_hz: Option<f64>,
    /// Import files the store already holds (same content) again.
    pub allow_duplicate: bool,
    /// The names of labels 0, 1, 2, …; empty: relax, open, close (or a LibEMG collection's own).
    pub classes: Vec<String>,
    /// A stopping signal (Ctrl-C, SIGTERM) ends the import with nothing imported.
    pub interrupt: Option<crate::signals::Interrupt>,
}

impl ImportOptions {
    /// The offset of a file whose first `current_time`, read as UTC, is `local_ns`.
    fn offset_for(&self, local_ns: Option<i128>) -> Result<time::UtcOffset> {
        match local_ns {
            Some(local) if self.local_zone => local_offset_at(local),
            _ => Ok(self.utc_offset),
        }
    }

    /// The lab's defaults: conditions from the file names, `current_time` in UTC.
    pub fn new(subject: &str) -> ImportOptions {
        ImportOptions {
            subject: subject.to_owned(),
            condition: None,
            conditions: ConditionMap::builtin(),
            utc_offset: time::UtcOffset::UTC,
            local_zone: false,
            declared_rate_hz: None,
            allow_duplicate: false,
            classes: Vec::new(),
            interrupt: None,
        }
    }
}

#[derive(Debug, Clone)]
pub struct ImportedRecording {
    pub source: PathBuf,
    /// Its condition, code, measured rate and signal kind are in `entry` (`entry.info`).
    pub entry: RecordingEntry,
    /// Where the condition came from: `file name`, `--condition` or `default`.
    pub condition_from: &'static str,
    /// Set when the measured rate is not the declared one.
    pub rate_warning: Option<String>,
    /// Skipped rows: 1-based line number in the source file, and why (the first ones).
    pub bad_rows: Vec<(usize, String)>,
    pub bad_row_count: usize,
}

#[derive(Debug, Clone)]
pub struct ImportReport {
    pub session_dir: PathBuf,
    pub session_id: String,
    pub recordings: Vec<ImportedRecording>,
}

/// The lab's condition code of a file name: the first part after the subject's initials that
/// is 2 or 3 digits (`p7_131.csv` → `131`; the 2022 files use 2: `jx_02_short.csv` → `02`).
pub fn lab_code(file_name: &str) -> Option<String> {
    let stem = file_name.rsplit('/').next()?.trim_end_matches(".csv");
    stem.split('_')
        .skip(1)
        .find(|p| (2..=3).contains(&p.len()) && p.bytes().all(|b| b.is_ascii_digit()))
        .map(str::to_owned)
}

struct Source {
    path: PathBuf,
    recording: Recording,
    /// Unix time of the first kept row.
    start_unix: Option<i128>,
    /// SHA-256 of the file's bytes, hex: the same file imported twice is the same recording.
    sha256: String,
    /// Its condition, and where that came from (set once the options are applied).
    condition: (Condition, &'static str),
    /// The offset from UTC of its `current_time` (set once the options are applied).
    offset: time::UtcOffset,
}

/// What to subtract from a local time read as UTC to get UTC.
fn offset_ns(o: time::UtcOffset) -> i128 {
    o.whole_seconds() as i128 * 1_000_000_000
}

/// This machine's offset from UTC at the local wall time `local_ns` (read as UTC): the zone's
/// rule at that date, daylight saving included. At a clock change's repeated hour the first
/// reading is taken.
pub fn local_offset_at(local_ns: i128) -> Result<time::UtcOffset> {
    let at = |utc_ns: i128| -> Result<time::UtcOffset> {
        let when = time::OffsetDateTime::from_unix_timestamp_nanos(utc_ns).context("a time outside the calendar")?;
        time::UtcOffset::local_offset_at(when)
            .context("the machine's time zone cannot be read here: give --tz as an offset such as +02:00")
    };
    let mut offset = at(local_ns)?;
    for _ in 0..3 {
        let next = at(local_ns - offset_ns(offset))?;
        if next == offset {
            break;
        }
        offset = next;
    }
    Ok(offset)
}

pub fn import_myhand(store: &SessionStore, files: &[PathBuf], opts: &ImportOptions) -> Result<ImportReport> {
    if !crate::vocab::is_valid_pseudonym(&opts.subject) {
        bail!(
            "subject `{}` is not a pseudonym (letters, digits, - or _, at most 32 characters; not a folder name \
             the store keeps: {})",
            crate::text::escape_control(&opts.subject),
            crate::vocab::RESERVED_NAMES.join(", ")
        );
    }
    if files.is_empty() {
        bail!("no files to import");
    }
    // Every file is read and checked before anything is written: a file that cannot be
    // imported creates no half session.
    let sources = files.iter().map(|p| read_source(p)).collect::<Result<Vec<_>>>()?;
    import_sources(store, sources, opts, opts.classes.clone(), "myhand-import")
}

/// Writes read and checked sources as one session: duplicates refused, files in time order,
/// nothing left behind when a write fails. `classes` names the labels when the data set declares
/// its own.
fn import_sources(
    store: &SessionStore,
    mut sources: Vec<Source>,
    opts: &ImportOptions,
    classes: Vec<String>,
    devices_name: &str,
) -> Result<ImportReport> {
    if !classes.is_empty() {
        let labels = sources.iter().flat_map(|s| s.recording.samples.iter().map(|x| x.gt as usize + 1)).max();
        if let Some(n) = labels.filter(|n| *n > classes.len()) {
            bail!(
                "{} class name(s) given ({}), but the files hold labels up to {}",
                classes.len(),
                classes.join(", "),
                n - 1
            );
        }
    }
    for (i, s) in sources.iter().enumerate() {
        if let Some(earlier) = sources[..i].iter().find(|e| e.sha256 == s.sha256) {
            bail!(
                "{} and {} are the same file (same content): import it once",
                earlier.path.display(),
                s.path.display()
            );
        }
    }
    // A rate read off odd stamps (constant, CR-only lines, a slow clock) would time every
    // sample wrongly: refused unless the operator says the rate.
    for s in &mut sources {
        let measured = s.recording.rate_hz;
        if !(measured.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&measured)) {
            match opts.declared_rate_hz {
                Some(declared) => s.recording.rate_hz = declared,
                None => bail!(
                    "{}: the measured rate, {measured:.1} Hz, is outside {MIN_RATE_HZ}–{MAX_RATE_HZ} Hz (its \
                     emg_timer_stamp or time_elapsed column does not advance as samples do); give --rate HZ \
                     to import it at the rate it was recorded at",
                    s.path.display()
                ),
            }
        }
    }
    let hashes: Vec<(PathBuf, String)> = sources.iter().map(|s| (s.path.clone(), s.sha256.clone())).collect();
    // Checked now to fail early, and again under the store's lock as the session moves in.
    if !opts.allow_duplicate {
        refuse_duplicates(store.root(), &hashes)?;
    }
    for s in &mut sources {
        s.offset = opts.offset_for(s.start_unix).with_context(|| s.path.display().to_string())?;
        s.start_unix = s.start_unix.map(|u| u - offset_ns(s.offset));
        s.condition = condition_of(&s.path, opts);
    }
    // Ordered by true time: a file of the summer and one of the winter may swap once offset.
    if sources.iter().all(|s| s.start_unix.is_some()) {
        sources.sort_by_key(|s| s.start_unix);
    }
    let unix0 = sources[0].start_unix.unwrap_or_else(crate::clock::unix_now);
    let rate = median(sources.iter().map(|s| s.recording.rate_hz).collect());
    let conditions: Vec<Condition> = sources.iter().map(|s| s.condition.0).collect();
    let mut meta = SessionMeta::new(NewSession {
        subject: opts.subject.clone(),
        operator: "import".into(),
        protocol_name: IMPORT_PROTOCOL.into(),
        protocol: protocol(&conditions)?,
        devices_name: devices_name.into(),
        devices: devices(rate)?,
        seed: 0,
        day: 1,
        clock: SessionClock::Wall,
        started_at: rfc3339(unix0),
    });
    meta.classes = classes;
    // Written under the store's `.staging/` and moved in whole: an error, a signal or a kill
    // part-way leaves no half session (the folder holds copies of files still where they were).
    let date = utc_date(unix0);
    let (staged, w) = store.create_staged(meta, &date, SyncPolicy::default())?;
    let staged_dir = staged.dir().to_path_buf();
    let recordings = write_session(w, sources, unix0, opts)
        .with_context(|| format!("importing into {} (removed again: nothing was imported)", staged_dir.display()))?;
    stop_if_signalled(opts).context("nothing was imported")?;
    let allow_duplicate = opts.allow_duplicate;
    let (session_dir, session_id) = store
        .publish(staged, &date, || if allow_duplicate { Ok(()) } else { refuse_duplicates(store.root(), &hashes) })
        .context("nothing was imported")?;
    Ok(ImportReport { session_dir, session_id, recordings })
}

/// Refuses files whose content the store already holds.
fn refuse_duplicates(root: &Path, hashes: &[(PathBuf, String)]) -> Result<()> {
    let known = imported_files(root);
    for (path, hash) in hashes {
        if let Some((session, source)) = known.iter().find(|(_, _, h)| h == hash).map(|(a, b, _)| (a, b)) {
            bail!(
                "{} was imported before, as {source} in {session}: importing it again would count its samples \
                 twice (--allow-duplicate to import it anyway)",
                path.display()
            );
        }
    }
    Ok(())
}

fn write_session(
    mut w: super::SessionWriter,
    sources: Vec<Source>,
    unix0: i128,
    opts: &ImportOptions,
) -> Result<Vec<ImportedRecording>> {
    let unix = |t: Nanos| unix0 + t as i128;
    let mut per_condition: std::collections::BTreeMap<Condition, u32> = Default::default();
    w.log(
        0,
        unix(0),
        SessionEvent::SessionStarted { protocol: IMPORT_PROTOCOL.into(), seed: None, files: Some(sources.len()) },
    )?;
    let mut cursor: Nanos = 0;
    let mut report = Vec::new();
    for (n, src) in sources.into_iter().enumerate() {
        let rec = &src.recording;
        let period = secs(1.0 / rec.rate_hz.max(1.0));
        let known = src.start_unix.map(|u| u - unix0).filter(|d| *d >= cursor as i128).map(|d| d as Nanos);
        let start = known.unwrap_or(if n == 0 { 0 } else { cursor + secs(GAP_SECONDS) });
        let (condition, condition_from) = src.condition;
        let k = per_condition.entry(condition).or_default();
        *k += 1;
        let id = RecordingId { stage: 0, condition, k: *k, iteration: 0 };
        let stem = id.file_stem();
        let name = src.path.file_name().unwrap_or_default().to_string_lossy().into_owned();
        let code = lab_code(&name);
        let sensors = rec.samples[0].ipsilateral.is_some();
        let declared = opts.declared_rate_hz.unwrap_or(rec.signal.nominal_rate_hz());
        let rate_warning = ((rec.rate_hz / declared - 1.0).abs() > RATE_TOLERANCE)
            .then(|| format!("measured {:.1} Hz, declared {declared} Hz: the measured rate is used", rec.rate_hz));
        let info = RecordingInfo {
            source: Some(SourceFile {
                name: name.clone(),
                code: code.clone(),
                sha256: src.sha256.clone(),
                utc_offset: offset_name(src.offset),
                bad_rows: rec.bad_row_count,
            }),
            rate_hz: Some((rec.rate_hz * 1000.0).round() / 1000.0),
            signal: Some(rec.signal),
            extra_columns: rec.extra_columns.clone(),
        };
        w.begin_recording_with(id, 1, true, start, sensors, info)?;
        w.log(
            start,
            unix(start),
            SessionEvent::RecordingStarted {
                recording: stem.clone(),
                condition,
                k: id.k,
                attempt: 1,
                training: true,
                motor_commanded: false,
                iteration: None,
                control: None,
                feedback: None,
            },
        )?;
        w.log(
            start,
            unix(start),
            SessionEvent::RecordingImported {
                recording: stem.clone(),
                source: Some(name),
                code,
                rows: rec.samples.len(),
                bad_rows: rec.bad_row_count,
                rate_hz: rec.rate_hz,
                signal: rec.signal,
                utc_offset: Some(offset_name(src.offset)),
                extra_columns: rec.extra_columns.clone(),
                sha256: Some(src.sha256.clone()),
            },
        )?;
        write_samples(&mut w, &src, &stem, start, unix0, opts)?;
        let end = start + secs(rec.samples.last().map(|s| s.t).unwrap_or(0.0)) + period;
        let entry = w.end_recording(RecordingOutcome::Completed, end)?.context("the recording was not open")?;
        w.log(
            end,
            unix(end),
            SessionEvent::RecordingEnded {
                recording: stem,
                attempt: 1,
                outcome: RecordingOutcome::Completed,
                file: entry.file.clone(),
                samples: entry.samples,
            },
        )?;
        cursor = end;
        report.push(ImportedRecording {
            source: src.path.clone(),
            entry,
            condition_from,
            rate_warning,
            bad_rows: src.recording.bad_rows.clone(),
            bad_row_count: src.recording.bad_row_count,
        });
    }
    w.log(cursor, unix(cursor), SessionEvent::SessionFinished { aborted: false })?;
    w.close(SessionStatus::Completed, cursor, rfc3339(unix(cursor)))?;
    Ok(report)
}

/// A source's samples into the open recording, from `start`, with a cue event where the label
/// changes.
fn write_samples(
    w: &mut super::SessionWriter,
    src: &Source,
    stem: &str,
    start: Nanos,
    unix0: i128,
    opts: &ImportOptions,
) -> Result<()> {
    let unix = |t: Nanos| unix0 + t as i128;
    let rec = &src.recording;
    let mut extra_row = Vec::with_capacity(rec.extra_columns.len());
    let mut cues = 0;
    for (i, s) in rec.samples.iter().enumerate() {
        if i % 4096 == 0 {
            stop_if_signalled(opts)?;
        }
        let t = start + secs(s.t);
        // A data set's further class has no intent: its task is the lab's "None".
        let intent = Intent::from_label(s.gt);
        if i == 0 || rec.samples[i - 1].gt != s.gt {
            cues += 1;
            let until =
                rec.samples[i..].iter().find(|x| x.gt != s.gt).map(|x| x.t).unwrap_or(rec.samples.last().unwrap().t);
            w.log(
                t,
                unix(t),
                SessionEvent::Cue {
                    recording: stem.to_owned(),
                    index: cues,
                    intent,
                    label: s.gt,
                    round: None,
                    seconds: ((until - s.t) * 1000.0).round() / 1000.0,
                },
            )?;
        }
        w.write_sample_with(
            &SampleRow {
                label: s.gt,
                task: intent.map_or("None", Intent::name),
                t,
                unix_nanos: s.unix_ns.map(|u| i128::from(u) - offset_ns(src.offset)).unwrap_or(unix(t)),
                motor_position: s.motor_position.unwrap_or(0.0),
                emg: s.emg,
                ipsilateral: s.ipsilateral,
                stamp_ns: s.stamp_ns,
            },
            {
                rec.extra.row_into(i, &mut extra_row);
                &extra_row
            },
        )?;
    }
    Ok(())
}

fn stop_if_signalled(opts: &ImportOptions) -> Result<()> {
    match opts.interrupt.as_ref().and_then(crate::signals::Interrupt::received) {
        Some(sig) => bail!("stopped by {}", crate::signals::name(sig)),
        None => Ok(()),
    }
}

/// A file's condition, and where it came from.
fn condition_of(path: &Path, opts: &ImportOptions) -> (Condition, &'static str) {
    if let Some(c) = opts.condition {
        return (c, "--condition");
    }
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    match opts.conditions.condition_of(&name) {
        Some(c) => (c, "file name"),
        None => (Condition::default(), "default"),
    }
}

/// `+02:00`, `-04:00`, `+00:00`.
pub fn offset_name(o: time::UtcOffset) -> String {
    let (h, m, _) = o.as_hms();
    format!("{}{:02}:{:02}", if o.is_negative() { '-' } else { '+' }, h.unsigned_abs(), m.unsigned_abs())
}

/// The `--tz` of `import`: `UTC`, `local` (the machine's zone now) or an offset such as `+02:00`,
/// `-0400`, `+5`.
pub fn parse_utc_offset(s: &str) -> Result<time::UtcOffset> {
    let s = s.trim();
    match s.to_ascii_lowercase().as_str() {
        "utc" | "z" | "gmt" => return Ok(time::UtcOffset::UTC),
        "local" => {
            return time::UtcOffset::current_local_offset()
                .context("the machine's time zone cannot be read here: give --tz as an offset such as +02:00");
        }
        _ => {}
    }
    let bad = || anyhow::anyhow!("--tz `{s}`: write UTC, local or an offset such as +02:00 or -0400");
    let (sign, rest) = match s.as_bytes().first() {
        Some(b'+') => (1i32, &s[1..]),
        Some(b'-') => (-1, &s[1..]),
        _ => return Err(bad()),
    };
    // `+H`, `+HH`, `+HHMM`, `+H:MM` or `+HH:MM`: anything else (`+1:2:3`, `+530`) is ambiguous.
    let number = |d: &str, lengths: &[usize]| -> Result<i32> {
        if !lengths.contains(&d.len()) || !d.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        d.parse().map_err(|_| bad())
    };
    let (h, m) = match rest.split_once(':') {
        Some((h, m)) => (number(h, &[1, 2])?, number(m, &[2])?),
        None if rest.len() == 4 => (number(&rest[..2], &[2])?, number(&rest[2..], &[2])?),
        None => (number(rest, &[1, 2])?, 0),
    };
    if h > 14 || m >= 60 {
        return Err(bad());
    }
    time::UtcOffset::from_whole_seconds(sign * (h * 3600 + m * 60)).map_err(|_| bad())
}

fn read_source(path: &Path) -> Result<Source> {
    let (recording, digest) = Recording::read_hashed(path)?;
    let sha256 = digest.iter().map(|b| format!("{b:02x}")).collect();
    let start_unix = recording.samples.first().and_then(|s| s.unix_ns).map(i128::from);
    let condition = (Condition::default(), "default");
    Ok(Source { path: path.to_path_buf(), start_unix, recording, sha256, condition, offset: time::UtcOffset::UTC })
}

/// `(session id, source file name, sha256)` of every file imported into the store so far.
fn imported_files(root: &Path) -> Vec<(String, String, String)> {
    let mut out = Vec::new();
    let Ok(store) = SessionStore::open(root) else { return out };
    for info in store.list().unwrap_or_default().into_iter().filter(|i| i.meta.start.protocol_name == IMPORT_PROTOCOL) {
        // `session.json` lists each imported file's hash; sessions imported before it did have
        // it only in their `recording-imported` events (live sessions, whose logs hold every
        // decision, are never read).
        let listed: Vec<_> = info.meta.recordings.iter().filter_map(|r| r.info.source.as_ref()).collect();
        if !listed.is_empty() {
            out.extend(listed.into_iter().map(|s| (info.meta.id.clone(), s.name.clone(), s.sha256.clone())));
            continue;
        }
        let Ok(log) = EventLog::read(&info.dir) else { continue };
        for e in log.events {
            if let SessionEvent::RecordingImported { source, sha256: Some(hash), .. } = e.event {
                out.push((info.meta.id.clone(), source.unwrap_or_else(|| "?".into()), hash));
            }
        }
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len().saturating_sub(1) / 2).copied().unwrap_or(100.0)
}

pub fn utc_date(unix_ns: i128) -> String {
    let t = time::OffsetDateTime::from_unix_timestamp_nanos(unix_ns).unwrap_or(time::OffsetDateTime::UNIX_EPOCH);
    format!("{:04}-{:02}-{:02}", t.year(), t.month() as u8, t.day())
}

/// A one-stage protocol that says what the session was: recordings brought in (the conditions
/// in order of first appearance, as many per condition as the most frequent one has), cue timing
/// the lab operator's.
fn protocol(conditions: &[Condition]) -> Result<Protocol> {
    let mut distinct: Vec<Condition> = Vec::new();
    for c in conditions {
        if !distinct.contains(c) {
            distinct.push(*c);
        }
    }
    let most = distinct.iter().map(|d| conditions.iter().filter(|c| *c == d).count()).max().unwrap_or(1);
    Ok(serde_json::from_value(json!({
        "description": "imported from the lab's MyHand CSVs (cues were timed by the lab's operator)",
        "version": 1,
        "conditions": distinct,
        "stages": [{"type": "collect", "name": "imported recordings", "conditions": distinct,
                    "recordings_per_condition": most, "prompt": "never"}],
    }))?)
}

/// A replay armband in the mode the files' rate says (50, 100 or 200 Hz).
fn devices(rate_hz: f64) -> Result<DeviceProfile> {
    let mode = [EmgMode::Rectified50hz, EmgMode::Scaled100hz, EmgMode::Raw200hz]
        .into_iter()
        .min_by(|a, b| {
            let d = |m: &EmgMode| (rate_hz / m.rate_hz() as f64).ln().abs();
            d(a).total_cmp(&d(b))
        })
        .unwrap_or_default();
    Ok(serde_json::from_value(json!({
        "description": "the lab's MyHand recordings (imported)",
        "armband": {"kind": "replay", "mode": mode},
        "orthosis": {"kind": "sim"},
    }))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lab_codes_come_from_the_file_name() {
        assert_eq!(lab_code("p7_131.csv").as_deref(), Some("131"));
        assert_eq!(lab_code("data/2022_12_14/jx_02_short.csv").as_deref(), Some("02"));
        assert_eq!(lab_code("dm_12.csv").as_deref(), Some("12"));
        assert_eq!(lab_code("recording.csv"), None);
        assert_eq!(lab_code("p7_1311.csv"), None);
    }

    #[test]
    fn time_zone_offsets_read_the_ways_people_write_them() {
        let secs = |s: &str| parse_utc_offset(s).map(|o| o.whole_seconds()).ok();
        assert_eq!(secs("UTC"), Some(0));
        assert_eq!(secs("+02:00"), Some(7200));
        assert_eq!(secs("-0400"), Some(-14400));
        assert_eq!(secs("+5"), Some(18000));
        assert_eq!(secs("+05:30"), Some(19800));
        assert_eq!(secs("+15:00"), None, "no zone is 15 h from UTC");
        assert_eq!(secs("02:00"), None, "the sign says which way");
        assert_eq!(secs("+2:75"), None);
        assert_eq!(secs("+2:30"), Some(9000));
        for ambiguous in ["+1:2:3", "+530", "+1:2", "+12345", "+:30", "+1:"] {
            assert_eq!(secs(ambiguous), None, "{ambiguous}");
        }
        assert_eq!(offset_name(parse_utc_offset("-04:00").unwrap()), "-04:00");
        assert_eq!(offset_name(parse_utc_offset("+05:30").unwrap()), "+05:30");
    }

    #[test]
    fn the_armband_mode_follows_the_rate() {
        assert_eq!(devices(99.7).unwrap().armband.mode, EmgMode::Scaled100hz);
        assert_eq!(devices(201.0).unwrap().armband.mode, EmgMode::Raw200hz);
        assert_eq!(devices(50.0).unwrap().armband.mode, EmgMode::Rectified50hz);
    }
}
