//! JSON lines: `{"session": <session.json>}` first, then one object per sample,
//! `{"recording": stem, "t": session seconds, "label": 0|1|2, "emg": [8 values]}`.

use super::{ExportedFile, OutDir, Source};
use anyhow::Result;
use serde_json::json;

pub(super) fn write(src: &Source, out: &OutDir) -> Result<Vec<ExportedFile>> {
    let name = format!("{}.jsonl", src.file_stem());
    let mut lines = 1;
    let path = out.write(&name, |w| {
        serde_json::to_writer(&mut *w, &json!({ "session": src.meta }))?;
        writeln!(w)?;
        for rec in &src.recordings {
            for (i, s) in rec.samples.iter().enumerate() {
                let line = json!({"recording": rec.stem, "t": rec.t_secs(i), "label": s.gt, "emg": s.emg});
                serde_json::to_writer(&mut *w, &line)?;
                writeln!(w)?;
                lines += 1;
            }
        }
        Ok(())
    })?;
    Ok(vec![ExportedFile {
        summary: format!(
            "{}: {} lines (session metadata, then {} samples of {} recordings)",
            path.display(),
            lines,
            lines - 1,
            src.recordings.len()
        ),
        path,
    }])
}
