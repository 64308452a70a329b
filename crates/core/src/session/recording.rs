//! Reading recordings back: orthotact's own CSVs and the lab's older layouts (pandas files with
//! an unnamed index column, extra multimodal columns). Columns are found by name, so any file
//! with `gt`, `time_elapsed` and `emg0..emg7` reads. Bad rows are skipped and reported by line
//! number.
//!
//! Files are outside bytes: they are streamed (never read whole), capped in size and in line
//! length so `/dev/zero` or a file without newlines cannot exhaust memory, and every number is
//! checked: non-finite or out-of-range values, times that go backwards or jump, make a row bad.

use crate::vocab::{CHANNELS, Ipsilateral};
use anyhow::{Context, Result, bail};
use std::io::Read;
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct RecordedSample {
    /// Label: 0 relax, 1 open, 2 close, or a data set's further class (below [`MAX_CLASSES`]).
    pub gt: u8,
    /// Seconds since the recording started.
    pub t: f64,
    pub emg: [f32; CHANNELS],
    pub motor_position: Option<f32>,
    /// Present when the file has the ipsilateral sensor columns.
    pub ipsilateral: Option<Ipsilateral>,
    /// The row's `current_time` (the lab's `YYYYMMDDHHMMSSmmm`) as unix nanoseconds, read as UTC
    /// (orthotact writes UTC; an importer applies the lab's local offset).
    pub unix_ns: Option<i64>,
    /// The row's `emg_timer_stamp` as it is in the file (the Myo's Unix ns in the lab's newer
    /// files, the session clock in orthotact's).
    pub stamp_ns: Option<i64>,
}

#[derive(Debug, Clone)]
pub struct Recording {
    pub samples: Vec<RecordedSample>,
    /// Rows over duration: robust to the Myo's bursty arrival (a median interval is not).
    pub rate_hz: f64,
    /// Raw or envelope, from the values (negative ones are raw).
    pub signal: crate::signal::SignalKind,
    /// Columns the reader has no field for (a force sensor's `futek`), kept by name.
    pub extra_columns: Vec<String>,
    /// Their values, by column.
    pub extra: ExtraValues,
    /// Rows skipped as malformed, with their 1-based line numbers and why (the first
    /// [`BAD_ROWS_KEPT`] of them; `bad_row_count` counts all).
    pub bad_rows: Vec<(usize, String)>,
    pub bad_row_count: usize,
    /// `time_elapsed` of the first kept row (sample times start at 0).
    pub start_elapsed: f64,
}

/// How big a recording file may be, and how long one of its lines.
#[derive(Debug, Clone, Copy)]
pub struct ReadLimits {
    pub max_bytes: u64,
    pub max_line: usize,
}

impl Default for ReadLimits {
    /// 2 GiB (a 90-minute 200 Hz recording with every column is about 150 MB) and 16 KiB a line
    /// (a row of the widest layout is under 300 bytes).
    fn default() -> Self {
        ReadLimits { max_bytes: 2 << 30, max_line: 16 << 10 }
    }
}

/// Labels a recording may hold: the three intents and a data set's further classes.
pub const MAX_CLASSES: usize = 16;

/// Bad rows whose reason is kept; more are only counted.
pub const BAD_ROWS_KEPT: usize = 100;
/// No EMG of any armband mode reaches this (0–1000 envelopes, −128..127 raw).
pub const EMG_LIMIT: f64 = 1e5;
/// Longest step between two rows of one continuous recording, seconds.
pub const MAX_ROW_GAP_S: f64 = 10.0;
/// Longest recording, seconds.
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Largest value of an extra column (a force in N, a position in steps).
pub const EXTRA_LIMIT: f64 = 1e9;
/// Columns with a field of their own, or that orthotact writes itself (the pandas index column
/// has an empty name or `Unnamed: 0`); everything else is an extra column, kept.
const KNOWN_COLUMNS: [&str; 7] =
    ["gt", "time_elapsed", "current_time", "current_task", "motor_position", "seq", "emg_timer_stamp"];

/// An imported file's further columns, column by column: a column stores nothing while every
/// cell so far is empty (a file of thousands of empty columns costs nothing), then one `f64` a
/// row, NaN for an empty cell (a cell is never NaN: numbers are range-checked when read).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtraValues {
    columns: Vec<Vec<f64>>,
    rows: usize,
}

impl ExtraValues {
    pub fn new(columns: usize) -> ExtraValues {
        ExtraValues { columns: vec![Vec::new(); columns], rows: 0 }
    }

    /// Appends one row (a value or `None` per column).
    pub fn push_row(&mut self, row: &[Option<f64>]) {
        for (column, v) in self.columns.iter_mut().zip(row) {
            match v {
                Some(v) => {
                    column.resize(self.rows, f64::NAN);
                    column.push(*v);
                }
                None if !column.is_empty() => column.push(f64::NAN),
                None => {}
            }
        }
        self.rows += 1;
    }

    /// The value of `column` in `row`; `None` for an empty cell.
    pub fn get(&self, row: usize, column: usize) -> Option<f64> {
        self.columns.get(column)?.get(row).copied().filter(|v| !v.is_nan())
    }

    /// Row `row`'s values into `out` (cleared first).
    pub fn row_into(&self, row: usize, out: &mut Vec<Option<f64>>) {
        out.clear();
        out.extend((0..self.columns.len()).map(|c| self.get(row, c)));
    }
}

/// A reader that refuses more than `limits` allows, so memory stays bounded whatever the input.
struct Capped<R> {
    inner: R,
    limits: ReadLimits,
    total: u64,
    line: usize,
    lines: usize,
}

impl<R: Read> Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.total += n as u64;
        if self.total > self.limits.max_bytes {
            return Err(std::io::Error::other(format!(
                "the file is larger than {} MiB: not a recording",
                self.limits.max_bytes >> 20
            )));
        }
        for b in &buf[..n] {
            if *b == b'\n' {
                self.line = 0;
                self.lines += 1;
            } else {
                self.line += 1;
                if self.line > self.limits.max_line {
                    return Err(std::io::Error::other(format!(
                        "line {} is longer than {} KiB: not a recording",
                        self.lines + 1,
                        self.limits.max_line >> 10
                    )));
                }
            }
        }
        Ok(n)
    }
}

impl Recording {
    /// Reads a recording file, streaming it; refuses what is not a regular file.
    pub fn read(path: &Path) -> Result<Recording> {
        Recording::read_with(path, ReadLimits::default())
    }

    pub fn read_with(path: &Path, limits: ReadLimits) -> Result<Recording> {
        let file = open_regular(path, limits)?;
        Recording::from_reader(std::io::BufReader::with_capacity(256 << 10, file), limits)
            .with_context(|| path.display().to_string())
    }

    /// As [`read`](Self::read), with the SHA-256 of the file's bytes (computed in the same pass).
    pub fn read_hashed(path: &Path) -> Result<(Recording, [u8; 32])> {
        use sha2::Digest;
        struct Hashing<R> {
            inner: R,
            hash: sha2::Sha256,
        }
        impl<R: Read> Read for Hashing<R> {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                let n = self.inner.read(buf)?;
                self.hash.update(&buf[..n]);
                Ok(n)
            }
        }
        let limits = ReadLimits::default();
        let file = open_regular(path, limits)?;
        let mut reader =
            Hashing { inner: std::io::BufReader::with_capacity(256 << 10, file), hash: sha2::Sha256::new() };
        let rec = Recording::from_reader(&mut reader, limits).with_context(|| path.display().to_string())?;
        // Whatever the CSV reader left unread (nothing, for a well-formed file) is hashed too.
        std::io::copy(&mut reader, &mut std::io::sink()).with_context(|| format!("reading {}", path.display()))?;
        Ok((rec, reader.hash.finalize().into()))
    }

    pub fn parse(text: &str) -> Result<Recording> {
        Recording::from_reader(text.as_bytes(), ReadLimits::default())
    }

    /// Reads rows from `input` (the csv crate, columns by name; a UTF-8 BOM is skipped).
    pub fn from_reader(input: impl Read, limits: ReadLimits) -> Result<Recording> {
        let capped = Capped { inner: input, limits, total: 0, line: 0, lines: 0 };
        let mut reader = csv_reader(capped);
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| anyhow::anyhow!("line 1: {}", csv_error(&e)))?
            .iter()
            .map(|h| h.trim_start_matches('\u{feff}').to_owned())
            .collect();
        if header.iter().all(String::is_empty) {
            bail!("empty file");
        }
        // A name twice (`gt,gt,…`) would leave which column is meant to chance: refused.
        if let Some((i, dup)) = header.iter().enumerate().find(|(i, h)| !h.is_empty() && header[..*i].contains(h)) {
            bail!(
                "line 1: column `{}` appears twice (columns {} and {})",
                crate::text::escape_control(dup),
                header.iter().position(|h| h == dup).unwrap_or(0) + 1,
                i + 1
            );
        }
        let col = |name: &str| header.iter().position(|h| h == name);
        let gt = col("gt").context("line 1: no `gt` column")?;
        let t = col("time_elapsed").context("line 1: no `time_elapsed` column")?;
        let emg: Vec<usize> = (0..CHANNELS)
            .map(|i| col(&format!("emg{i}")).with_context(|| format!("line 1: no `emg{i}` column")))
            .collect::<Result<_>>()?;
        let sensors: Option<Vec<usize>> = Ipsilateral::COLUMNS.iter().map(|c| col(c)).collect();
        let extra_at: Vec<usize> = (0..header.len())
            .filter(|&i| {
                let h = header[i].as_str();
                !(h.is_empty()
                    || h.starts_with("Unnamed:")
                    || KNOWN_COLUMNS.contains(&h)
                    || emg.contains(&i)
                    || (sensors.is_some() && Ipsilateral::COLUMNS.contains(&h)))
            })
            .collect();
        let extra_columns: Vec<String> = extra_at.iter().map(|&i| header[i].clone()).collect();
        let columns = Columns {
            gt,
            t,
            emg: std::array::from_fn(|i| emg[i]),
            motor: col("motor_position"),
            sensors,
            current_time: col("current_time"),
            stamp: col("emg_timer_stamp"),
            extra: extra_at.iter().copied().zip(extra_columns.iter().cloned()).collect(),
        };
        let mut extra = ExtraValues::new(extra_columns.len());
        // Each kept row's line: the rate counts the rows between first and last, bad ones too.
        let mut lines: Vec<u64> = Vec::new();
        let mut samples: Vec<RecordedSample> = Vec::new();
        let mut bad_rows = Vec::new();
        let mut bad_row_count = 0;
        let mut bytes = csv::ByteRecord::new();
        loop {
            let more = reader.read_byte_record(&mut bytes).map_err(|e| anyhow::anyhow!("{}", csv_error(&e)))?;
            if !more {
                break;
            }
            let lineno = bytes.position().map_or(0, |p| p.line() as usize);
            // One stray byte (a flipped bit on the SD card) costs its row, not the recording.
            let record = match csv::StringRecord::from_byte_record(std::mem::take(&mut bytes)) {
                Ok(r) => r,
                Err(_) => {
                    bad_row_count += 1;
                    if bad_rows.len() < BAD_ROWS_KEPT {
                        bad_rows.push((lineno, "not UTF-8 text".to_owned()));
                    }
                    continue;
                }
            };
            if record.iter().all(str::is_empty) {
                continue;
            }
            let previous = samples.last().map(|s| s.t);
            match columns.row(&record, previous, &mut extra) {
                Ok(r) => {
                    // Out of memory is an error naming the file (by the caller), not an abort.
                    if samples.try_reserve(1).and_then(|()| lines.try_reserve(1)).is_err() {
                        bail!("line {lineno}: out of memory after {} rows", samples.len());
                    }
                    samples.push(r);
                    lines.push(lineno as u64);
                }
                Err(why) => {
                    bad_row_count += 1;
                    if bad_rows.len() < BAD_ROWS_KEPT {
                        bad_rows.push((lineno, why));
                    }
                }
            }
        }
        if samples.is_empty() {
            bail!("no valid rows{}", bad_rows.first().map(|(l, w)| format!(" (line {l}: {w})")).unwrap_or_default());
        }
        let start = samples[0].t;
        let duration = samples[samples.len() - 1].t - start;
        if duration > MAX_DURATION_S {
            bail!("the rows span {:.1} h: a recording is at most {} h", duration / 3600.0, MAX_DURATION_S / 3600.0);
        }
        for s in &mut samples {
            s.t -= start;
        }
        // The lab writes an unused sensor suite as zeros in every row (so does the myhand
        // export): that is no suite, not a suite that read zero for a whole recording.
        if samples.iter().all(|s| s.ipsilateral.is_some_and(|i| i.values() == [0.0; 4])) {
            for s in &mut samples {
                s.ipsilateral = None;
            }
        }
        let rate_hz = estimate_rate(&samples, &lines);
        let min = samples.iter().flat_map(|s| s.emg).fold(f32::INFINITY, f32::min);
        let signal = crate::signal::SignalKind::detect(min);
        Ok(Recording { samples, rate_hz, signal, extra_columns, extra, bad_rows, bad_row_count, start_elapsed: start })
    }

    /// The same recording holding `samples` only (a part of it, or a transform of its rows);
    /// extra columns and bad-row notes are not carried over.
    pub fn with_samples(&self, samples: Vec<RecordedSample>) -> Recording {
        Recording {
            samples,
            rate_hz: self.rate_hz,
            signal: self.signal,
            extra_columns: Vec::new(),
            extra: ExtraValues::default(),
            bad_rows: Vec::new(),
            bad_row_count: 0,
            start_elapsed: self.start_elapsed,
        }
    }

    /// A raw recording as the Myo driver's `scaled-100hz` mode would have streamed it: each pair
    /// of samples one envelope sample ([`crate::signal::envelope_pair`]), labelled and timed by the
    /// second, at half the rate. An envelope recording is returned as it is.
    pub fn envelope(&self) -> Recording {
        if self.signal == crate::signal::SignalKind::Envelope {
            return self.clone();
        }
        let samples = self
            .samples
            .chunks_exact(2)
            .map(|p| RecordedSample { emg: crate::signal::envelope_pair(&p[0].emg, &p[1].emg), ..p[1].clone() })
            .collect();
        Recording {
            rate_hz: self.rate_hz / 2.0,
            signal: crate::signal::SignalKind::Envelope,
            ..self.with_samples(samples)
        }
    }

    /// A raw recording's samples themselves, rectified onto the envelope's 0–1000 scale at
    /// their own rate (no pairing, unlike [`envelope`](Self::envelope)); an envelope as it is.
    pub fn rectified(&self) -> Recording {
        if self.signal == crate::signal::SignalKind::Envelope {
            return self.clone();
        }
        let samples = self
            .samples
            .iter()
            .map(|s| RecordedSample { emg: crate::signal::envelope_pair(&s.emg, &s.emg), ..s.clone() })
            .collect();
        Recording { signal: crate::signal::SignalKind::Envelope, ..self.with_samples(samples) }
    }

    /// One line for the operator about the skipped rows: how many, and the first few.
    pub fn bad_rows_summary(&self) -> Option<String> {
        summarize_bad_rows(self.bad_row_count, &self.bad_rows)
    }
}

/// The reader of a recording's text. Rows end at `\n` only, as the line numbers the errors
/// name count them: a stray `\r` must not end a row mid-line (a CRLF file's `\r` is trimmed with
/// the last field).
fn csv_reader<R: Read>(input: R) -> csv::Reader<R> {
    csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_reader(input)
}

/// The header of the smallest recording [`Recording::read`] takes: the label, the time and the
/// eight channels (generated data, test fixtures; the session writer's is `writer::CSV_HEADER`).
pub const MINIMAL_HEADER: &str = "gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7";

/// Rows of (label, seconds, channels) as a minimal recording's text ([`MINIMAL_HEADER`]); the
/// one writer of this layout, so what it writes is what the reader reads.
pub fn minimal_csv<E: std::fmt::Display>(rows: impl IntoIterator<Item = (u8, f64, [E; CHANNELS])>) -> String {
    use std::fmt::Write as _;
    let mut csv = format!("{MINIMAL_HEADER}\n");
    for (label, t, emg) in rows {
        let _ = write!(csv, "{label},{t}");
        for v in &emg {
            let _ = write!(csv, ",{v}");
        }
        csv.push('\n');
    }
    csv
}

/// Samples per second: a least-squares fit of the device stamps against the row's line when
/// every row has a stamp, otherwise rows over the `time_elapsed` span. `lines` are the rows' line
/// numbers, so skipped bad rows still count as samples. The Myo delivers its samples in packets
/// (gaps alternate between well under 1 ms and ~10 ms), so any per-interval estimate such as a
/// median is wrong by an order of magnitude; both of these average over the whole file.
pub fn estimate_rate(samples: &[RecordedSample], lines: &[u64]) -> f64 {
    const FALLBACK: f64 = 100.0;
    let n = samples.len();
    if n < 2 || lines.len() != n {
        return FALLBACK;
    }
    if let Some(stamps) = samples.iter().map(|s| s.stamp_ns).collect::<Option<Vec<i64>>>() {
        let x = |i: usize| (lines[i] - lines[0]) as f64;
        let y = |i: usize| stamps[i].wrapping_sub(stamps[0]) as f64;
        let (mean_x, mean_y) = ((0..n).map(x).sum::<f64>() / n as f64, (0..n).map(y).sum::<f64>() / n as f64);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for i in 0..n {
            sxy += (x(i) - mean_x) * (y(i) - mean_y);
            sxx += (x(i) - mean_x).powi(2);
        }
        let ns_per_sample = sxy / sxx;
        // Stamps that do not advance (a constant column) say nothing: fall back on the times.
        if ns_per_sample.is_finite() && ns_per_sample > 1e3 {
            return 1e9 / ns_per_sample;
        }
    }
    let span = samples[n - 1].t - samples[0].t;
    let rows = (lines[n - 1] - lines[0]) as f64;
    if span > 0.0 { rows / span } else { FALLBACK }
}

/// "`count` bad row(s) skipped (line 4: why; line 7: why; …)": one line, however many there are.
pub fn summarize_bad_rows(count: usize, first: &[(usize, String)]) -> Option<String> {
    if count == 0 {
        return None;
    }
    let shown: Vec<String> = first.iter().take(3).map(|(l, w)| format!("line {l}: {w}")).collect();
    Some(format!("{count} bad row(s) skipped ({}{})", shown.join("; "), if count > shown.len() { "; …" } else { "" }))
}

/// Opens a file that may be read as a recording: a regular file within the size cap.
fn open_regular(path: &Path, limits: ReadLimits) -> Result<std::fs::File> {
    let file = crate::files::open_regular(path)?;
    let meta = file.metadata().with_context(|| format!("reading {}", path.display()))?;
    if meta.len() > limits.max_bytes {
        let (size, cap) = (meta.len() >> 20, limits.max_bytes >> 20);
        bail!("{}: {size} MiB is larger than {cap} MiB: not a recording", path.display());
    }
    Ok(file)
}

/// The position of a CSV error, in the words of a line number.
fn csv_error(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::Io(io) => io.to_string(),
        csv::ErrorKind::Utf8 { pos, .. } => {
            format!("line {}: not UTF-8 text", pos.as_ref().map_or(0, |p| p.line()))
        }
        _ => e.to_string(),
    }
}

/// Where the columns of one file are.
struct Columns {
    gt: usize,
    t: usize,
    emg: [usize; CHANNELS],
    motor: Option<usize>,
    sensors: Option<Vec<usize>>,
    current_time: Option<usize>,
    stamp: Option<usize>,
    /// Extra columns: position and name.
    extra: Vec<(usize, String)>,
}

impl Columns {
    /// One row, checked; `previous` is the time of the last kept row.
    /// A good row's extra values are appended to `extra`.
    fn row(
        &self,
        f: &csv::StringRecord,
        previous: Option<f64>,
        extra: &mut ExtraValues,
    ) -> std::result::Result<RecordedSample, String> {
        let field = |c: usize, name: &str| -> std::result::Result<f64, String> {
            let v = f.get(c).ok_or_else(|| format!("missing `{name}`"))?;
            let x = v.parse::<f64>().map_err(|_| format!("`{name}` is not a number: {v:?}"))?;
            if x.is_finite() { Ok(x) } else { Err(format!("`{name}` is {v}: not a finite number")) }
        };
        let label = field(self.gt, "gt")?;
        if !(label.fract() == 0.0 && (0.0..MAX_CLASSES as f64).contains(&label)) {
            return Err(format!(
                "`gt` must be a class 0 to {} (0 relax, 1 open, 2 close), not {label}",
                MAX_CLASSES - 1
            ));
        }
        let mut values = [0f32; CHANNELS];
        for (ch, c) in self.emg.iter().enumerate() {
            let v = field(*c, &format!("emg{ch}"))?;
            if v.abs() > EMG_LIMIT {
                return Err(format!("`emg{ch}` is {v}: outside ±{EMG_LIMIT}"));
            }
            values[ch] = v as f32;
        }
        let t = field(self.t, "time_elapsed")?;
        if !(0.0..=MAX_DURATION_S * 10.0).contains(&t.abs()) {
            return Err(format!("`time_elapsed` is {t}: outside ±{} s", MAX_DURATION_S * 10.0));
        }
        if let Some(p) = previous {
            if t < p {
                return Err(format!("`time_elapsed` goes back from {p} to {t}"));
            }
            if t - p > MAX_ROW_GAP_S {
                return Err(format!("`time_elapsed` jumps by {} s (at most {MAX_ROW_GAP_S} s between rows)", t - p));
            }
        }
        // An empty or unreadable motor position is no reading; a sensor row is all or nothing.
        let motor_position = self.motor.and_then(|c| field(c, "motor_position").ok()).filter(|v| v.abs() <= 1e6);
        let ipsilateral = match &self.sensors {
            Some(cols) => {
                let v: Vec<f32> = cols
                    .iter()
                    .zip(Ipsilateral::COLUMNS)
                    .map(|(i, n)| {
                        let v = field(*i, n)?;
                        if v.abs() > 1e6 { Err(format!("`{n}` is {v}: outside ±1e6")) } else { Ok(v as f32) }
                    })
                    .collect::<Result<_, _>>()?;
                Some(Ipsilateral { pressure: [v[0], v[1]], imu_roll: v[2], shoulder_tension: v[3] })
            }
            None => None,
        };
        let unix_ns = self
            .current_time
            .and_then(|c| f.get(c))
            .and_then(super::writer::parse_lab_timestamp)
            .and_then(|ns| i64::try_from(ns).ok());
        // An empty stamp is no stamp; a stamp that is there must be an integer.
        let stamp_ns = match self.stamp.and_then(|c| f.get(c)).filter(|v| !v.is_empty()) {
            None => None,
            Some(v) => Some(v.parse::<i64>().map_err(|_| format!("`emg_timer_stamp` is not an integer: {v:?}"))?),
        };
        // Checked in full before any is kept, so a bad row leaves no values behind.
        let mut values_extra = Vec::with_capacity(self.extra.len());
        for (c, name) in &self.extra {
            values_extra.push(match f.get(*c).filter(|v| !v.is_empty()) {
                None => None,
                Some(_) => {
                    let v = field(*c, name)?;
                    if v.abs() > EXTRA_LIMIT {
                        return Err(format!("`{name}` is {v}: outside ±{EXTRA_LIMIT}"));
                    }
                    Some(v)
                }
            });
        }
        extra.push_row(&values_extra);
        Ok(RecordedSample {
            gt: label as u8,
            t,
            emg: values,
            motor_position: motor_position.map(|v| v as f32),
            ipsilateral,
            unix_ns,
            stamp_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_with_a_byte_that_is_not_utf8_is_skipped_not_the_recording() {
        let mut bytes = HEADER.as_bytes().to_vec();
        for i in 0..10 {
            bytes.extend_from_slice(format!("0,{},1,2,3,4,5,6,7,8\n", i as f64 / 100.0).as_bytes());
            if i == 4 {
                bytes.extend_from_slice(b"0,0.045,1,2,\xff3,4,5,6,7,8\n");
            }
        }
        let r = Recording::from_reader(&bytes[..], ReadLimits::default()).unwrap();
        assert_eq!((r.samples.len(), r.bad_row_count), (10, 1));
        assert_eq!(r.bad_rows, vec![(7, "not UTF-8 text".to_owned())]);
    }

    #[test]
    fn raw_recordings_are_rectified_before_their_statistics() {
        // Signed samples on channel 0 swing ±100 in open, ±5 at rest: their plain mean is 0.
        let mut text = String::from(HEADER);
        for i in 0..400 {
            let gt = [0, 1, 0, 2][i * 4 / 400];
            let sign = if i % 2 == 0 { 1 } else { -1 };
            let (a, b) = match gt {
                1 => (100, 5),
                2 => (5, 100),
                _ => (5, 5),
            };
            text += &format!("{gt},{},{},{},5,5,5,5,5,5\n", i as f64 / 200.0, sign * a, sign * b);
        }
        let r = Recording::parse(&text).unwrap();
        assert_eq!(r.signal, crate::signal::SignalKind::Raw);
        let env = r.envelope();
        assert_eq!((env.samples.len(), env.rate_hz.round()), (200, 100.0));
        assert_eq!(env.samples[50].emg[0], 781.0, "open: |100| on the 0–1000 scale");
        let s = r.stats();
        assert_eq!((s.rows, s.rate_hz.round()), (400, 200.0), "the file's own rows and rate");
        assert!(s.open_contrast > 10.0 && s.close_contrast > 10.0, "{s:?}");
    }

    #[test]
    fn reads_the_lab_layout_with_an_index_column_and_reports_bad_rows() {
        let text = ",gt,time_elapsed,current_time,current_task,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n\
                    0,0,2.00,20221214195620219,None,21,27,25,51,39,24,23,26\n\
                    1,1,2.01,20221214195620229,None,22,27,25,51,39,24,23,26\n\
                    2,x,2.02,20221214195620239,None,22,27,25,51,39,24,23,26\n\
                    3,2,2.03,20221214195620249,None,22,27,25,51,39,24,23\n\
                    4,2,2.04,20221214195620259,None,23,27,25,51,39,24,23,99\n";
        let r = Recording::parse(text).unwrap();
        assert_eq!(r.samples.len(), 3);
        assert_eq!(r.samples[2].emg[7], 99.0);
        assert!((r.samples[2].t - 0.04).abs() < 1e-9, "times start at 0");
        assert!((r.rate_hz - 100.0).abs() < 1e-6);
        assert_eq!(r.bad_rows.iter().map(|(l, _)| *l).collect::<Vec<_>>(), vec![4, 5]);
        assert!(r.bad_rows[0].1.contains("`gt` is not a number"), "{:?}", r.bad_rows);
        assert!(r.bad_rows[1].1.contains("missing `emg7`"), "{:?}", r.bad_rows);
    }

    const HEADER: &str = "gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n";

    #[test]
    fn crlf_rows_read_as_lf_rows_and_a_stray_cr_ends_no_row() {
        let lf = format!("{HEADER}0,0.00,1,2,3,4,5,6,7,8\n1,0.01,1,2,3,4,5,6,7,9\n");
        let a = Recording::parse(&lf).unwrap();
        let b = Recording::parse(&lf.replace('\n', "\r\n")).unwrap();
        assert_eq!(a.samples, b.samples);
        // A `\r` inside a line is part of its field, not the start of a row on the same line.
        let err = Recording::parse("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6\remg7\n0,0,1,1,1,1,1,1,1,1\n");
        assert!(err.unwrap_err().to_string().starts_with("line 1: no `emg6` column"));
    }

    fn rows(times: &[&str], emg: &str) -> String {
        let mut text = String::from(HEADER);
        for t in times {
            text += &format!("0,{t},{emg}\n");
        }
        text
    }

    #[test]
    fn non_finite_out_of_range_and_unordered_values_make_bad_rows() {
        let good = "1,2,3,4,5,6,7,8";
        let r =
            Recording::parse(&rows(&["0.00", "0.01", "NaN", "0.02", "0.015", "1e13", "inf", "0.03"], good)).unwrap();
        assert_eq!(r.samples.len(), 4, "{:?}", r.bad_rows);
        let why: Vec<(usize, &str)> = r.bad_rows.iter().map(|(l, w)| (*l, w.as_str())).collect();
        assert_eq!(why.iter().map(|w| w.0).collect::<Vec<_>>(), [4, 6, 7, 8]);
        assert!(why[0].1.contains("not a finite number"), "{why:?}");
        assert!(why[1].1.contains("goes back"), "{why:?}");
        assert!(why[2].1.contains("outside"), "{why:?}");
        assert!(why[3].1.contains("not a finite number"), "{why:?}");
        for bad in ["nan,2,3,4,5,6,7,8", "1,2,3,inf,5,6,7,8", "1,2,3,4,5,6,7,1e9"] {
            let r = Recording::parse(&rows(&["0.0", "0.01"], bad)).unwrap_err();
            assert!(r.to_string().contains("line 2"), "{bad}: {r}");
        }
        let jump = Recording::parse(&rows(&["0.0", "0.01", "30.0"], good)).unwrap();
        assert_eq!(jump.bad_row_count, 1);
        assert!(jump.bad_rows[0].1.contains("jumps by"), "{:?}", jump.bad_rows);
    }

    #[test]
    fn a_byte_order_mark_before_the_header_is_skipped() {
        let text = format!("\u{feff}{}", rows(&["0.0", "0.01"], "1,2,3,4,5,6,7,8"));
        assert_eq!(Recording::parse(&text).unwrap().samples.len(), 2);
    }

    #[test]
    fn bad_rows_are_counted_all_and_kept_in_part() {
        let mut text = rows(&["0.0"], "1,2,3,4,5,6,7,8");
        for _ in 0..1000 {
            text += "x,y\n";
        }
        let r = Recording::parse(&text).unwrap();
        assert_eq!((r.bad_row_count, r.bad_rows.len()), (1000, BAD_ROWS_KEPT));
        let summary = r.bad_rows_summary().unwrap();
        assert!(summary.starts_with("1000 bad row(s) skipped (line 3: "), "{summary}");
    }

    #[test]
    fn what_is_not_a_recording_is_refused_in_bounded_memory() {
        // /dev/zero: not a regular file.
        let err = Recording::read(Path::new("/dev/zero")).unwrap_err();
        assert!(err.to_string().contains("not a regular file"), "{err}");
        // Endless bytes without a newline stop at the line cap, naming the line.
        let endless = std::io::repeat(b'7').take(1 << 30);
        let err = Recording::from_reader(endless, ReadLimits::default()).unwrap_err();
        assert!(format!("{err:#}").contains("line 1 is longer than 16 KiB"), "{err:#}");
        let long_row = format!("{}0,0.0,{}\n", HEADER, "1,".repeat(20_000));
        let err = Recording::parse(&long_row).unwrap_err();
        assert!(format!("{err:#}").contains("line 2 is longer than"), "{err:#}");
        // The size cap.
        let limits = ReadLimits { max_bytes: 100, max_line: 1 << 10 };
        let err = Recording::from_reader(rows(["0.0"; 20].as_slice(), "1,2,3,4,5,6,7,8").as_bytes(), limits);
        assert!(format!("{:#}", err.unwrap_err()).contains("larger than"));
    }

    #[test]
    fn a_file_without_emg_columns_is_refused_clearly() {
        let err = Recording::parse("gt,time_elapsed\n0,0\n").unwrap_err();
        assert_eq!(err.to_string(), "line 1: no `emg0` column");
    }
}

/// Summary statistics of a recording, for comparing simulated and real data and for checking a
/// recording by eye (`orthotact recordings stats`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RecordingStats {
    pub rows: usize,
    pub rate_hz: f64,
    /// Mean over channels of the mean level at rest.
    pub rest_level: f64,
    /// Mean over channels of the standard deviation at rest.
    pub rest_sd: f64,
    /// Largest per-channel ratio of the open (close) mean to the rest mean.
    pub open_contrast: f64,
    pub close_contrast: f64,
    /// Correlation across channels of the open and close activity above rest (1 = the same
    /// pattern, as with strong coactivation).
    pub open_close_similarity: f64,
    /// Mean over channels of the lag-1 autocorrelation.
    pub lag1_autocorrelation: f64,
    /// How the open and close patterns change within the recording: between the first and the
    /// second half of an intent's cues (`halves`, slow drift and cue-to-cue spread) and between
    /// its odd and even cues (`alternate`, cue-to-cue spread only). Each is the spread across
    /// channels of the log ratio of the activity above rest, averaged over the intents with at
    /// least two cues and three active channels (`None` when neither has).
    pub pattern_change: Option<PatternChange>,
}

/// Contiguous runs of one label: `(label, first index, end index)`.
pub fn label_runs(labels: impl IntoIterator<Item = u8>) -> Vec<(u8, usize, usize)> {
    let mut out: Vec<(u8, usize, usize)> = Vec::new();
    for (i, label) in labels.into_iter().enumerate() {
        match out.last_mut() {
            Some((last, _, end)) if *last == label => *end = i + 1,
            _ => out.push((label, i, i + 1)),
        }
    }
    out
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PatternChange {
    pub halves: f64,
    pub alternate: f64,
}

/// Cues shorter than this are label flickers, not cues.
const MIN_CUE_S: f64 = 0.5;
/// A channel counts as active for an intent when its mean is this far above rest (0–1000 scale).
const ACTIVE_ABOVE_REST: f64 = 30.0;

impl Recording {
    /// Statistics on the envelope: a raw recording is rectified into the driver's envelope
    /// first (its signed samples average to about zero in every intent). `rows` and `rate_hz`
    /// stay the file's own.
    pub fn stats(&self) -> RecordingStats {
        if self.signal == crate::signal::SignalKind::Raw {
            return RecordingStats { rows: self.samples.len(), rate_hz: self.rate_hz, ..self.envelope().stats() };
        }
        let per_label = |label: u8| -> Vec<&RecordedSample> { self.samples.iter().filter(|s| s.gt == label).collect() };
        let mean = |rows: &[&RecordedSample], ch: usize| {
            if rows.is_empty() { 0.0 } else { rows.iter().map(|s| s.emg[ch] as f64).sum::<f64>() / rows.len() as f64 }
        };
        let (rest, open, close) = (per_label(0), per_label(1), per_label(2));
        let m = |rows: &[&RecordedSample]| -> [f64; CHANNELS] { std::array::from_fn(|ch| mean(rows, ch)) };
        let (mr, mo, mc) = (m(&rest), m(&open), m(&close));
        let sd: f64 = (0..CHANNELS)
            .map(|ch| {
                let v: f64 =
                    rest.iter().map(|s| (s.emg[ch] as f64 - mr[ch]).powi(2)).sum::<f64>() / rest.len().max(1) as f64;
                v.sqrt()
            })
            .sum::<f64>()
            / CHANNELS as f64;
        let contrast = |a: &[f64; CHANNELS]| (0..CHANNELS).map(|ch| a[ch] / mr[ch].max(1.0)).fold(0.0, f64::max);
        let above = |a: &[f64; CHANNELS]| -> [f64; CHANNELS] { std::array::from_fn(|ch| a[ch] - mr[ch]) };
        let ac1: f64 = (0..CHANNELS)
            .map(|ch| {
                let v: Vec<f64> = self.samples.iter().map(|s| s.emg[ch] as f64).collect();
                let mu = v.iter().sum::<f64>() / v.len() as f64;
                let num: f64 = v.windows(2).map(|w| (w[0] - mu) * (w[1] - mu)).sum();
                let den: f64 = v.iter().map(|x| (x - mu).powi(2)).sum();
                if den > 0.0 { num / den } else { 0.0 }
            })
            .sum::<f64>()
            / CHANNELS as f64;
        RecordingStats {
            rows: self.samples.len(),
            rate_hz: self.rate_hz,
            rest_level: mr.iter().sum::<f64>() / CHANNELS as f64,
            rest_sd: sd,
            open_contrast: contrast(&mo),
            close_contrast: contrast(&mc),
            open_close_similarity: correlation(&above(&mo), &above(&mc)),
            lag1_autocorrelation: ac1,
            pattern_change: self.pattern_change(&mr),
        }
    }

    /// The cues: runs of one label at least `MIN_CUE_S` long, as sample index ranges. A shorter
    /// run is a label flicker; dropping it lets the runs on either side join up again.
    fn cues(&self) -> Vec<(u8, std::ops::Range<usize>)> {
        let min = (MIN_CUE_S * self.rate_hz).round() as usize;
        let mut out: Vec<(u8, std::ops::Range<usize>)> = Vec::new();
        for (label, start, end) in label_runs(self.samples.iter().map(|s| s.gt)) {
            match out.last_mut() {
                Some((last, range)) if *last == label => range.end = end,
                _ if end - start >= min => out.push((label, start..end)),
                _ => {}
            }
        }
        out
    }

    fn pattern_change(&self, rest: &[f64; CHANNELS]) -> Option<PatternChange> {
        let cues = self.cues();
        let level = |group: &[&std::ops::Range<usize>]| -> [f64; CHANNELS] {
            let n: usize = group.iter().map(|r| r.len()).sum();
            std::array::from_fn(|ch| {
                group.iter().flat_map(|r| &self.samples[(*r).clone()]).map(|s| s.emg[ch] as f64).sum::<f64>() / n as f64
                    - rest[ch]
            })
        };
        // Spread across the active channels of log(b / a).
        let change = |a: [f64; CHANNELS], b: [f64; CHANNELS]| -> Option<f64> {
            let r: Vec<f64> = (0..CHANNELS)
                .filter(|ch| a[*ch] > ACTIVE_ABOVE_REST && b[*ch] > ACTIVE_ABOVE_REST)
                .map(|ch| (b[ch] / a[ch]).ln())
                .collect();
            (r.len() >= 3).then(|| {
                let m = r.iter().sum::<f64>() / r.len() as f64;
                (r.iter().map(|v| (v - m).powi(2)).sum::<f64>() / r.len() as f64).sqrt()
            })
        };
        let per_intent: Vec<(f64, f64)> = [1u8, 2]
            .into_iter()
            .filter_map(|intent| {
                let own: Vec<_> = cues.iter().filter(|(g, _)| *g == intent).map(|(_, r)| r).collect();
                if own.len() < 2 {
                    return None;
                }
                let (first, second) = own.split_at(own.len() / 2);
                let odd: Vec<_> = own.iter().step_by(2).copied().collect();
                let even: Vec<_> = own.iter().skip(1).step_by(2).copied().collect();
                Some((change(level(first), level(second))?, change(level(&odd), level(&even))?))
            })
            .collect();
        let n = per_intent.len() as f64;
        (n > 0.0).then(|| PatternChange {
            halves: per_intent.iter().map(|p| p.0).sum::<f64>() / n,
            alternate: per_intent.iter().map(|p| p.1).sum::<f64>() / n,
        })
    }
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    if va > 0.0 && vb > 0.0 { cov / (va * vb).sqrt() } else { 0.0 }
}

#[cfg(test)]
mod stats_tests {
    use super::*;

    #[test]
    fn statistics_of_a_small_known_recording() {
        let mut text = String::from("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
        for i in 0..30 {
            let (gt, row) = match i / 10 {
                0 => (0, "10,10,10,10,10,10,10,10"),
                1 => (1, "40,10,10,10,10,10,10,10"),
                _ => (2, "10,10,10,10,50,10,10,10"),
            };
            text += &format!("{gt},{},{row}\n", i as f64 * 0.01);
        }
        let s = Recording::parse(&text).unwrap().stats();
        assert_eq!((s.rows, s.rest_level, s.rest_sd), (30, 10.0, 0.0));
        assert_eq!((s.open_contrast, s.close_contrast), (4.0, 5.0));
        assert!(s.open_close_similarity < 0.0, "different channels: {}", s.open_close_similarity);
        assert_eq!(s.pattern_change, None, "its 0.1 s cues are flickers, not cues");
    }

    /// Four cues per intent over the first `active` channels; `late` scales channels 0 and 1
    /// from the third cue of each intent on; with `flicker`, 0.1 s of relax interrupts every open
    /// cue, whose two parts are then 0.6 s and 0.5 s long.
    fn four_cues(late: f64, active: usize, flicker: bool) -> Recording {
        let mut text = String::from("gt,time_elapsed,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n");
        let mut t = 0.0;
        for cue in 0..4 {
            let gain = if cue >= 2 { late } else { 1.0 };
            for (gt, base) in [(0u8, 0.0), (1, 100.0), (0, 0.0), (2, 200.0)] {
                for i in 0..120 {
                    let gt = if flicker && gt == 1 && (60..70).contains(&i) { 0 } else { gt };
                    let ch = |c: usize| {
                        if c >= active {
                            return 10.0;
                        }
                        10.0 + base * if c < 2 { gain } else { 1.0 } * (1.0 + c as f64 / 10.0)
                    };
                    let row: Vec<String> = (0..CHANNELS).map(|c| ch(c).to_string()).collect();
                    text += &format!("{gt},{t:.2},{}\n", row.join(","));
                    t += 0.01;
                }
            }
        }
        Recording::parse(&text).unwrap()
    }

    #[test]
    fn a_pattern_that_drifts_changes_between_halves_more_than_between_alternate_cues() {
        let steady = four_cues(1.0, 4, false).stats().pattern_change.unwrap();
        assert!(steady.halves < 1e-9 && steady.alternate < 1e-9, "{steady:?}");
        let drifting = four_cues(1.5, 4, false).stats().pattern_change.unwrap();
        // Half the active channels up by log 1.5 between the halves: spread ln(1.5) / 2.
        assert!((drifting.halves - 1.5f64.ln() / 2.0).abs() < 0.01, "{drifting:?}");
        // Odd and even cues each hold one early and one late cue: they do not differ.
        assert!(drifting.alternate < 1e-9, "{drifting:?}");
        // A label flicker inside a cue neither splits it nor adds a cue.
        let flickered = four_cues(1.5, 4, true);
        assert_eq!(flickered.cues().len(), 16, "4 × relax, open, relax, close");
        let flickering = flickered.stats().pattern_change.unwrap();
        assert!((flickering.halves - drifting.halves).abs() < 0.02, "{flickering:?} against {drifting:?}");
        assert!(flickering.alternate < 0.02, "{flickering:?}");
        // With two active channels there is no spread to speak of.
        assert_eq!(four_cues(1.5, 2, false).stats().pattern_change, None);
    }
}
