//! LibEMG's offline layout: a folder of headerless CSVs, one per class and repetition, named
//! `R_<rep>_C_<class>_EMG.csv` (LibEMG's screen-guided training) or `C_<class>_R_<rep>_emg.csv`
//! (its later spelling, and orthotact's `libemg` export), each row one sample of every channel,
//! and an optional `collection_details.json` with the class names (`classes`, or `class_map`
//! `{"0": name}`) and the `sampling_rate`.
//!
//! Each repetition becomes one recording: its classes' segments in class order, labelled by
//! class, so a recording holds one of each (the layout a `self` or `recording=` split expects),
//! and exporting the session again as `libemg` gives back the same files. The files carry no
//! times: the rate comes from `--rate` or the details, and samples are evenly spaced.

use super::{ImportOptions, ImportReport, Source, condition_of, import_sources};
use crate::session::SessionStore;
use crate::session::recording::{EMG_LIMIT, MAX_CLASSES, ReadLimits, RecordedSample, Recording};
use crate::signal::SignalKind;
use crate::vocab::CHANNELS;
use anyhow::{Context, Result, bail};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const DETAILS: &str = "collection_details.json";

/// One class of one rep: the file, its rows, and its bytes (for the content hash).
type ClassFile = (PathBuf, Vec<[f32; CHANNELS]>, Vec<u8>);

/// `(class, rep)` of a LibEMG file name, either spelling, case-insensitive.
pub fn parse_name(name: &str) -> Option<(usize, usize)> {
    let lower = name.to_ascii_lowercase();
    let stem = lower.strip_suffix("_emg.csv")?;
    let parts: Vec<&str> = stem.split('_').collect();
    let [a, x, b, y] = parts[..] else { return None };
    let (x, y): (usize, usize) = (x.parse().ok()?, y.parse().ok()?);
    match (a, b) {
        ("c", "r") => Some((x, y)),
        ("r", "c") => Some((y, x)),
        _ => None,
    }
}

/// What `collection_details.json` says that the import uses.
#[derive(Debug, Default, PartialEq)]
pub struct Details {
    pub classes: Vec<String>,
    pub sampling_rate: Option<f64>,
}

pub fn read_details(path: &Path) -> Result<Details> {
    // A collection's details are a few kilobytes.
    let text = crate::files::read_regular_text(path, 1 << 20)?;
    parse_details(path, &text)
}

/// [`read_details`] of text read from `path` (named in errors).
pub fn parse_details(path: &Path, text: &str) -> Result<Details> {
    let v: serde_json::Value = serde_json::from_str(text).with_context(|| format!("{}: not JSON", path.display()))?;
    let mut d = Details::default();
    if let Some(list) = v.get("classes").and_then(|c| c.as_array()) {
        d.classes = list.iter().map(|c| c.as_str().map(str::to_owned).unwrap_or_else(|| c.to_string())).collect();
    } else if let Some(map) = v.get("class_map").and_then(|c| c.as_object()) {
        let mut named: Vec<(usize, String)> = Vec::new();
        for (k, name) in map {
            let k: usize =
                k.parse().with_context(|| format!("{}: class_map key {k:?} is not a class", path.display()))?;
            named.push((k, name.as_str().map(str::to_owned).unwrap_or_else(|| name.to_string())));
        }
        named.sort();
        for (k, name) in named {
            if k >= MAX_CLASSES {
                bail!("{}: class_map names class {k}; at most {MAX_CLASSES} classes", path.display());
            }
            d.classes.resize(d.classes.len().max(k + 1), String::new());
            d.classes[k] = name;
        }
    }
    if d.classes.len() > MAX_CLASSES {
        bail!("{}: {} classes; at most {MAX_CLASSES}", path.display(), d.classes.len());
    }
    // The `--classes` rules; a gap in a class_map stays unnamed.
    if let Some(bad) = d.classes.iter().find(|n| !n.is_empty() && !crate::vocab::is_valid_class_name(n)) {
        bail!(
            "{}: class name `{}` is not one a table can show (1 to 32 characters, no control characters)",
            path.display(),
            crate::text::escape_control(bad)
        );
    }
    if let Some(rate) = v.get("sampling_rate") {
        let rate = rate
            .as_f64()
            .filter(|r| r.is_finite() && (1.0..=10_000.0).contains(r))
            .with_context(|| format!("{}: sampling_rate {rate} is not a rate in Hz (1 to 10000)", path.display()))?;
        d.sampling_rate = Some(rate);
    }
    Ok(d)
}

/// One headerless file: rows of [`CHANNELS`] finite numbers. An error names the file, line and
/// column.
pub fn read_rows(path: &Path, limits: ReadLimits) -> Result<(Vec<[f32; CHANNELS]>, Vec<u8>)> {
    let bytes = crate::files::read_regular(path, limits.max_bytes)?;
    let rows = parse_rows(path, &bytes, limits)?;
    Ok((rows, bytes))
}

fn memchr_nul(bytes: &[u8]) -> Option<usize> {
    bytes.iter().position(|b| *b == 0)
}

/// [`read_rows`] of bytes read from `path` (named in errors).
pub fn parse_rows(path: &Path, bytes: &[u8], limits: ReadLimits) -> Result<Vec<[f32; CHANNELS]>> {
    // Before the csv reader sees it: a sparse or binary file (zeros, no newline for gigabytes)
    // would otherwise grow one record to the size of the file.
    if let Some(at) = memchr_nul(bytes) {
        bail!("{}: byte {at} is NUL: not a text file", path.display());
    }
    if let Some((line, len)) = bytes
        .split(|b| *b == b'\n')
        .enumerate()
        .find(|(_, l)| l.trim_ascii().len() > limits.max_line)
        .map(|(i, l)| (i + 1, l.trim_ascii().len()))
    {
        bail!("{}:{line}: a line of {len} bytes", path.display());
    }
    std::str::from_utf8(bytes).with_context(|| format!("{}: not text", path.display()))?;
    let mut reader =
        csv::ReaderBuilder::new().has_headers(false).flexible(true).trim(csv::Trim::All).from_reader(bytes);
    let mut rows = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        let start = reader.position().byte() as usize;
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => bail!("{}:{}: {e}", path.display(), reader.position().line()),
        }
        let line = record.position().map_or(reader.position().line(), csv::Position::line);
        let at = || format!("{}:{line}", path.display());
        let read = &bytes[start..reader.position().byte() as usize];
        let len = read.trim_ascii().len();
        if len > limits.max_line {
            bail!("{}: a line of {len} bytes", at());
        }
        // A blank line reads as one empty field.
        if record.len() == 1 && record[0].is_empty() {
            continue;
        }
        if record.len() != CHANNELS {
            bail!("{}: {} columns; orthotact reads {CHANNELS}-channel (Myo) data", at(), record.len());
        }
        let mut row = [0f32; CHANNELS];
        for (c, cell) in record.iter().enumerate() {
            let v: f64 =
                cell.parse().map_err(|_| anyhow::anyhow!("{}: column {}: {cell:?} is not a number", at(), c + 1))?;
            if !v.is_finite() || v.abs() > EMG_LIMIT {
                bail!("{}: column {}: {v} is not a finite EMG value within ±{EMG_LIMIT}", at(), c + 1);
            }
            row[c] = v as f32;
        }
        rows.push(row);
    }
    Ok(rows)
}

/// A details file and what it says.
type DetailsFile = (PathBuf, Details);

/// The LibEMG files named (a folder stands for its files) and the details file beside them.
fn gather(paths: &[PathBuf]) -> Result<(Vec<PathBuf>, Option<DetailsFile>)> {
    let mut files: Vec<PathBuf> = Vec::new();
    let mut details: Option<(PathBuf, Details)> = None;
    for p in paths {
        if p.is_dir() {
            let mut inside: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("reading {}", p.display()))?
                .flatten()
                .map(|e| e.path())
                .filter(|f| f.file_name().and_then(|n| n.to_str()).and_then(parse_name).is_some())
                .collect();
            inside.sort();
            if inside.is_empty() {
                bail!("{}: no LibEMG files (R_<rep>_C_<class>_EMG.csv or C_<class>_R_<rep>_emg.csv)", p.display());
            }
            files.extend(inside);
            let d = p.join(DETAILS);
            if d.exists() && details.is_none() {
                details = Some((d.clone(), read_details(&d)?));
            }
        } else if p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n == DETAILS) {
            details = Some((p.clone(), read_details(p)?));
        } else {
            files.push(p.clone());
        }
    }
    Ok((files, details))
}

/// Imports LibEMG folders (or files) as one session of `opts.subject`.
pub fn import_libemg(store: &SessionStore, paths: &[PathBuf], opts: &ImportOptions) -> Result<ImportReport> {
    if !crate::vocab::is_valid_pseudonym(&opts.subject) {
        bail!(
            "subject `{}` is not a pseudonym (letters, digits, - or _, at most 32 characters; not a folder name \
             the store keeps: {})",
            crate::text::escape_control(&opts.subject),
            crate::vocab::RESERVED_NAMES.join(", ")
        );
    }
    let (files, details) = gather(paths)?;
    let details_of = details.as_ref().map(|(_, d)| d);
    let rate = match (opts.declared_rate_hz, details_of.and_then(|d| d.sampling_rate)) {
        (Some(r), _) | (None, Some(r)) => r,
        (None, None) => {
            bail!("LibEMG's files hold no times: give --rate HZ (or a {DETAILS} with sampling_rate beside them)")
        }
    };
    // rep → class → its file
    let mut reps: BTreeMap<usize, BTreeMap<usize, ClassFile>> = BTreeMap::new();
    for f in &files {
        let name = f.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let Some((class, rep)) = parse_name(name) else {
            bail!("{}: not a LibEMG file name (R_<rep>_C_<class>_EMG.csv or C_<class>_R_<rep>_emg.csv)", f.display());
        };
        if class >= MAX_CLASSES {
            bail!("{}: class {class}; at most {MAX_CLASSES} classes (0 to {})", f.display(), MAX_CLASSES - 1);
        }
        let (rows, bytes) = read_rows(f, ReadLimits::default())?;
        if rows.len() < 2 {
            bail!("{}: {} sample(s); a class segment needs at least 2", f.display(), rows.len());
        }
        if let Some((earlier, _, _)) = reps.entry(rep).or_default().insert(class, (f.clone(), rows, bytes)) {
            bail!("{} and {}: class {class} of rep {rep} twice", earlier.display(), f.display());
        }
    }
    let classes_seen = reps.values().flat_map(|r| r.keys().copied()).max().map_or(0, |m| m + 1);
    let mut names = if opts.classes.is_empty() {
        details_of.map(|d| d.classes.clone()).unwrap_or_default()
    } else {
        opts.classes.clone()
    };
    if !names.is_empty() && names.len() < classes_seen {
        bail!(
            "{}: names {} classes, the files hold {classes_seen}",
            details.as_ref().map(|(p, _)| p.display().to_string()).unwrap_or_default(),
            names.len()
        );
    }
    let intents: Vec<String> = crate::vocab::Intent::ALL.iter().map(|i| i.name().to_owned()).collect();
    if names == intents {
        names.clear(); // the default: relax, open, close
    } else if names.is_empty() && classes_seen > 3 {
        names = (0..classes_seen).map(|k| format!("class {k}")).collect();
    }
    let period = 1.0 / rate;
    let mut sources = Vec::new();
    for (rep, by_class) in reps {
        let mut samples = Vec::new();
        let mut hash = Sha256::new();
        let mut first_name = String::new();
        for (class, (path, rows, bytes)) in by_class {
            hash.update(&bytes);
            if first_name.is_empty() {
                first_name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_owned();
            }
            for emg in rows {
                samples.push(RecordedSample {
                    gt: class as u8,
                    t: samples.len() as f64 * period,
                    emg,
                    motor_position: None,
                    ipsilateral: None,
                    unix_ns: None,
                    stamp_ns: None,
                });
            }
        }
        let min = samples.iter().flat_map(|s| s.emg).fold(f32::INFINITY, f32::min);
        let recording = Recording {
            samples,
            rate_hz: rate,
            signal: SignalKind::detect(min),
            extra_columns: Vec::new(),
            extra: Default::default(),
            bad_rows: Vec::new(),
            bad_row_count: 0,
            start_elapsed: 0.0,
        };
        // The recording is named for its rep: the class part of the first file's name as `*`.
        let name = rep_name(&first_name, rep);
        let path = PathBuf::from(&name);
        let sha256 = hash.finalize().iter().map(|b| format!("{b:02x}")).collect();
        let condition = condition_of(&path, opts);
        sources.push(Source { path, recording, start_unix: None, sha256, condition, offset: time::UtcOffset::UTC });
    }
    if sources.is_empty() {
        bail!("no files to import");
    }
    import_sources(store, sources, opts, names, "libemg-import")
}

/// `R_3_C_*_EMG.csv` for rep 3, in the spelling of the files.
fn rep_name(first: &str, rep: usize) -> String {
    let lower = first.to_ascii_lowercase();
    if lower.starts_with("r_") {
        format!("R_{rep}_C_*_{}", &first[first.len() - "EMG.csv".len()..])
    } else {
        format!("C_*_R_{rep}_{}", &first[first.len() - "emg.csv".len()..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_spellings_of_a_libemg_name_are_read() {
        assert_eq!(parse_name("R_2_C_4_EMG.csv"), Some((4, 2)));
        assert_eq!(parse_name("C_4_R_2_emg.csv"), Some((4, 2)));
        assert_eq!(parse_name("c_0_r_10_EMG.CSV"), Some((0, 10)));
        assert_eq!(parse_name("C_x_R_2_emg.csv"), None);
        assert_eq!(parse_name("C_1_R_2.csv"), None);
        assert_eq!(parse_name("collection_details.json"), None);
        assert_eq!(rep_name("R_0_C_1_EMG.csv", 3), "R_3_C_*_EMG.csv");
        assert_eq!(rep_name("C_1_R_0_emg.csv", 3), "C_*_R_3_emg.csv");
    }

    #[test]
    fn details_give_names_and_a_checked_rate() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(DETAILS);
        std::fs::write(&p, r#"{"class_map": {"1": "open", "0": "rest", "3": "pinch"}, "sampling_rate": 200}"#).unwrap();
        let d = read_details(&p).unwrap();
        assert_eq!(d.classes, ["rest", "open", "", "pinch"]);
        assert_eq!(d.sampling_rate, Some(200.0));
        std::fs::write(&p, r#"{"classes": ["a", "b"], "sampling_rate": -4}"#).unwrap();
        let err = read_details(&p).unwrap_err().to_string();
        assert!(err.contains("sampling_rate -4 is not a rate"), "{err}");
        // Names reach tables and terminals: escapes, newlines and essays are refused, shown escaped.
        let long = format!("\"{}\"", "x".repeat(5000));
        for bad in [r#""\u001b[2Jopen""#, r#""a\nb""#, long.as_str()] {
            std::fs::write(&p, format!(r#"{{"classes": ["rest", {bad}]}}"#)).unwrap();
            let err = read_details(&p).unwrap_err().to_string();
            assert!(
                err.contains("is not one a table can show") && !err.contains('\u{1b}') && !err.contains('\n'),
                "{err}"
            );
            assert!(err.len() < 400, "the name is cut: {} bytes", err.len());
        }
    }

    #[test]
    fn a_sparse_or_newline_free_file_is_refused_before_it_is_parsed() {
        let limits = ReadLimits::default();
        let zeros = vec![0u8; 1 << 20];
        let e = parse_rows(Path::new("C_0_R_0_emg.csv"), &zeros, limits).unwrap_err().to_string();
        assert!(e.contains("byte 0 is NUL"), "{e}");
        let long = format!("1,2,3,4,5,6,7,8\n{}\n", "1".repeat(limits.max_line + 1));
        let e = parse_rows(Path::new("C_0_R_0_emg.csv"), long.as_bytes(), limits).unwrap_err().to_string();
        assert!(e.contains("C_0_R_0_emg.csv:2: a line of"), "{e}");
    }

    #[test]
    fn a_malformed_row_names_its_file_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("C_0_R_0_emg.csv");
        std::fs::write(&p, "1,2,3,4,5,6,7,8\n1,2,3,x,5,6,7,8\n").unwrap();
        let err = read_rows(&p, ReadLimits::default()).unwrap_err().to_string();
        assert!(err.ends_with("C_0_R_0_emg.csv:2: column 4: \"x\" is not a number"), "{err}");
        std::fs::write(&p, "1,2,3\n").unwrap();
        assert!(read_rows(&p, ReadLimits::default()).unwrap_err().to_string().contains("3 columns"));
        std::fs::write(&p, "1,2,3,4,5,6,7,NaN\n").unwrap();
        assert!(read_rows(&p, ReadLimits::default()).unwrap_err().to_string().contains("column 8: NaN"));
    }
}
