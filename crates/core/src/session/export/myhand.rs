//! The lab's CSV layout, as its 2022 multimodal files have it (`2022_09_19/dm_12.csv`): a pandas
//! index column, then `gt,time_elapsed,current_time,current_task`, the ipsilateral suite,
//! `motor_position`, `emg0..emg7` and the pressure columns. The lab's loaders read it with
//! `pd.read_csv(path, index_col=0)` and keep every column whose name contains `emg`, so no other
//! column may contain `emg` (orthotact's `emg_timer_stamp` stays out).
//!
//! Sensor columns hold 0 when no sensors were recorded, as the lab's files do for an unused suite.
//! The lab's derived columns (`*_derivative`, `filtered_pressure*`) are not computed by orthotact:
//! with sensors they are left empty (NaN to pandas) rather than invented. An imported file's
//! further columns follow, by name, except one whose name contains `emg` (the lab's loaders would
//! take it for a channel): the file's summary names it.

use super::{ExportedFile, OutDir, Source, SourceRecording};
use crate::session::lab_timestamp;
use crate::vocab::Intent;
use anyhow::Result;
use std::io::Write;

pub const HEADER: &str = ",gt,time_elapsed,current_time,current_task,pressure_derivative,imu_roll,imu_roll_derivative,shoulder_tension,motor_position,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,pressure0,pressure1,filtered_pressure0,filtered_pressure1";

pub(super) fn write(src: &Source, out: &OutDir) -> Result<Vec<ExportedFile>> {
    let mut files = Vec::new();
    let mut taken: Vec<String> = Vec::new();
    for rec in &src.recordings {
        let name = file_name(src, rec, &taken);
        taken.push(name.clone());
        let path = out.write(&name, |w| write_recording(src, rec, w))?;
        let left_out: Vec<String> = rec
            .extra_columns
            .iter()
            .filter(|c| c.contains("emg"))
            .map(|c| format!("`{}`", crate::text::escape_control(c)))
            .collect();
        let left_out = if left_out.is_empty() {
            String::new()
        } else {
            format!("; left out (`emg` in the name): {}", left_out.join(", "))
        };
        files.push(ExportedFile {
            summary: format!(
                "{}: {} rows from {} ({}){left_out}",
                path.display(),
                rec.samples.len(),
                rec.entry.file,
                rec.entry.condition
            ),
            path,
        });
    }
    Ok(files)
}

/// `<subject>_<code>.csv` for recordings that came with a lab code (the lab's convention), else
/// `<condition>_<k>.csv`.
fn file_name(src: &Source, rec: &SourceRecording, taken: &[String]) -> String {
    if let Some(code) = &rec.code {
        let name = format!("{}_{code}.csv", src.subject);
        if !taken.contains(&name) {
            return name;
        }
    }
    format!("{}.csv", rec.stem)
}

/// Whether an extra column goes into the file after the lab's: not one of the lab's own (an
/// imported lab file's derived columns fill those), and not one the lab's loaders would take
/// for a channel.
fn kept(name: &str) -> bool {
    !name.contains("emg") && !HEADER.split(',').any(|h| h == name)
}

/// The header line: the lab's columns, then the kept extra ones, quoted where a name needs it.
fn header(extra: &[String]) -> Result<String> {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    let names: Vec<&str> = HEADER.split(',').chain(extra.iter().map(String::as_str).filter(|c| kept(c))).collect();
    w.write_record(&names)?;
    Ok(String::from_utf8(w.into_inner()?)?)
}

fn write_recording(src: &Source, rec: &SourceRecording, w: &mut dyn Write) -> Result<()> {
    write!(w, "{}", header(&rec.extra_columns)?)?;
    let width = rec.extra_columns.len();
    let extra_at = |name: &str| rec.extra_columns.iter().position(|c| c == name);
    let kept_at: Vec<usize> = (0..width).filter(|&j| kept(&rec.extra_columns[j])).collect();
    // The lab's derived columns, when the recording was imported with them.
    let derived: Vec<Option<usize>> =
        ["pressure_derivative", "imu_roll_derivative", "filtered_pressure0", "filtered_pressure1"]
            .iter()
            .map(|n| extra_at(n))
            .collect();
    for (i, s) in rec.samples.iter().enumerate() {
        let value = |j: usize| rec.extra.get(i, j);
        // A derived value as imported; else empty beside real sensors, 0 without (the lab's way).
        let derived = |k: usize, zero: &'static str| -> String {
            match derived[k].map(value) {
                Some(Some(v)) => v.to_string(),
                Some(None) => String::new(),
                None if s.ipsilateral.is_some() || rec.has_sensors => String::new(),
                None => zero.to_owned(),
            }
        };
        // Anonymized, the clock starts at the epoch: the column keeps its format, not the date.
        let unix_ns = src.unix_ns(rec, i);
        let task = Intent::from_label(s.gt).map(Intent::name).unwrap_or("None");
        write!(w, "{i},{},{:.9},{},{task},", s.gt, rec.elapsed_secs(i), lab_timestamp(unix_ns))?;
        match &s.ipsilateral {
            Some(ips) => write!(w, "{},{},{},{},", derived(0, ""), ips.imu_roll, derived(1, ""), ips.shoulder_tension)?,
            None if rec.has_sensors => write!(w, "{},,{},,", derived(0, ""), derived(1, ""))?,
            None => write!(w, "{},0.0,{},0.0,", derived(0, "0.0"), derived(1, "0.0"))?,
        }
        write!(w, "{}", s.motor_position.unwrap_or(0.0))?;
        for v in s.emg {
            write!(w, ",{v}")?;
        }
        match &s.ipsilateral {
            Some(ips) => write!(w, ",{},{},{},{}", ips.pressure[0], ips.pressure[1], derived(2, ""), derived(3, ""))?,
            None if rec.has_sensors => write!(w, ",,,{},{}", derived(2, ""), derived(3, ""))?,
            None => write!(w, ",0,0,{},{}", derived(2, "0.0"), derived(3, "0.0"))?,
        }
        for &j in &kept_at {
            match value(j) {
                Some(v) => write!(w, ",{v}")?,
                None => write!(w, ",")?,
            }
        }
        writeln!(w)?;
    }
    Ok(())
}
