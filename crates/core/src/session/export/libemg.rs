//! LibEMG's offline layout: one headerless CSV per contiguous cue segment,
//! `C_<class>_R_<rep>_emg.csv` (class = label: 0/1/2 relax/open/close, or a data set's own
//! classes; rep counts that class's segments across the session, from 0), and
//! `collection_details.json` describing classes (their names), reps and every file's source. It loads with `OfflineDataHandler.get_data` and the two `RegexFilter`s it lists.
//!
//! A one-sample segment is left out (and listed as skipped): numpy reads a one-row file as a
//! single column, which would hand LibEMG a recording of 8 samples × 1 channel.

use super::{ExportedFile, OutDir, Source};
use crate::vocab::CHANNELS;
use anyhow::Result;
use serde_json::json;

pub const DETAILS: &str = "collection_details.json";

pub(super) fn write(src: &Source, out: &OutDir) -> Result<Vec<ExportedFile>> {
    let mut files = Vec::new();
    let classes =
        src.recordings.iter().flat_map(|r| r.samples.iter().map(|s| s.gt as usize + 1)).max().unwrap_or(0).max(3);
    let mut reps = vec![0usize; classes];
    let class_name = |label: u8| crate::session::meta::class_name(&src.classes, label as usize);
    let mut listed = Vec::new();
    let mut skipped = Vec::new();
    for rec in &src.recordings {
        for (label, start, end) in rec.segments() {
            let class = label as usize;
            if end - start < 2 {
                skipped.push(json!({"recording": rec.entry.file, "class": class, "start_s": rec.t_secs(start),
                                    "samples": end - start, "why": "a single sample"}));
                continue;
            }
            let rep = reps[class];
            reps[class] += 1;
            let name = format!("C_{class}_R_{rep}_emg.csv");
            let path = out.write(&name, |w| {
                for s in &rec.samples[start..end] {
                    let row: Vec<String> = s.emg.iter().map(f32::to_string).collect();
                    writeln!(w, "{}", row.join(","))?;
                }
                Ok(())
            })?;
            listed.push(json!({
                "file": name, "class": class, "class_name": class_name(label), "rep": rep, "samples": end - start,
                "recording": rec.entry.file, "condition": rec.entry.condition, "k": rec.entry.k,
                "training": rec.entry.training, "start_s": rec.t_secs(start), "end_s": rec.t_secs(end - 1),
            }));
            files.push(ExportedFile {
                summary: format!(
                    "{}: {} samples of {} (rep {rep}) from {}",
                    path.display(),
                    end - start,
                    class_name(label),
                    rec.entry.file
                ),
                path,
            });
        }
    }
    let num_reps = reps.iter().copied().max().unwrap_or(0);
    let rep_values: Vec<String> = (0..num_reps).map(|r| r.to_string()).collect();
    let ids: Vec<usize> = (0..classes).collect();
    let names: Vec<String> = ids.iter().map(|k| class_name(*k as u8)).collect();
    let class_map: serde_json::Map<String, serde_json::Value> =
        ids.iter().map(|k| (k.to_string(), json!(names[*k]))).collect();
    let reps_per_class: serde_json::Map<String, serde_json::Value> =
        ids.iter().map(|k| (k.to_string(), json!(reps[*k]))).collect();
    let class_values: Vec<String> = ids.iter().map(|k| k.to_string()).collect();
    let mut details = json!({
        "exported_by": format!("{} {}", env!("CARGO_PKG_NAME"), env!("CARGO_PKG_VERSION")),
        "session": src.id,
        "subject": src.subject,
        "protocol": src.protocol_name,
        "num_motions": classes,
        "num_reps": num_reps,
        "classes": names,
        "class_ids": ids,
        "class_map": class_map,
        "reps_per_class": reps_per_class,
        "sampling_rate": src.rate_hz(),
        "num_channels": CHANNELS,
        "regex_filters": [
            {"left_bound": "C_", "right_bound": "_R", "values": class_values, "description": "classes"},
            {"left_bound": "R_", "right_bound": "_emg.csv", "values": rep_values, "description": "reps"},
        ],
        "files": listed,
        "skipped": skipped,
    });
    if let Some(t) = &src.started_at {
        details["time"] = json!(t);
    }
    let path = out.write(DETAILS, |w| {
        serde_json::to_writer_pretty(&mut *w, &details)?;
        writeln!(w)?;
        Ok(())
    })?;
    files.push(ExportedFile {
        summary: format!(
            "{}: {} files, reps per class {}, {} Hz",
            path.display(),
            files.len(),
            names.iter().zip(&reps).map(|(n, r)| format!("{n} {r}")).collect::<Vec<_>>().join(" / "),
            src.rate_hz()
        ),
        path,
    });
    Ok(files)
}
