//! The lab's CSV layout, as its 2022 multimodal files have it (`2022_09_19/dm_12.csv`): a pandas
//! index column, then `gt,time_elapsed,current_time,current_task`, the ipsilateral suite,
//! `motor_position`, `emg0..emg7` and the pressure columns. The lab's loaders read it with
//! `pd.read_csv(path, index_col=0)` and keep every column whose name contains `emg`, so no other
//! column may contain `emg` (orthotact's `emg_timer_stamp` stays out).
//!
//! Sensor columns hold 0 when no sensors were recorded, as the lab's files do for an unused suite.
//! The lab's derived columns (`*_derivative`, `filtered_pressure*`) are not computed by orthotact:
//! with sensors they are left empty (NaN to pandas) rather than invented.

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
        files.push(ExportedFile {
            summary: format!(
                "{}: {} rows from {} ({})",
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

fn write_recording(src: &Source, rec: &SourceRecording, w: &mut dyn Write) -> Result<()> {
    writeln!(w, "{HEADER}")?;
    for (i, s) in rec.samples.iter().enumerate() {
        // Anonymized, the clock starts at the epoch: the column keeps its format, not the date.
        let unix_ns = src.unix_ns(rec, i);
        let task = Intent::from_label(s.gt).map(Intent::name).unwrap_or("None");
        write!(w, "{i},{},{:.9},{},{task},", s.gt, rec.elapsed_secs(i), lab_timestamp(unix_ns))?;
        match &s.ipsilateral {
            Some(ips) => write!(w, ",{},,{},", ips.imu_roll, ips.shoulder_tension)?,
            None if rec.has_sensors => write!(w, ",,,,")?,
            None => write!(w, "0.0,0.0,0.0,0.0,")?,
        }
        write!(w, "{}", s.motor_position.unwrap_or(0.0))?;
        for v in s.emg {
            write!(w, ",{v}")?;
        }
        match &s.ipsilateral {
            Some(ips) => writeln!(w, ",{},{},,", ips.pressure[0], ips.pressure[1])?,
            None if rec.has_sensors => writeln!(w, ",,,,")?,
            None => writeln!(w, ",0,0,0.0,0.0")?,
        }
    }
    Ok(())
}
