//! A stored session opened from the home screen: read once, browsed by recording, and acted on
//! (export in a chosen format, the report written again as a background job, recovery of an
//! interrupted one, the report folder's path for a file manager). Nothing here changes a
//! recording.

use super::Action;
use crate::jobs::Job;
use crate::report::overview::Overview;
use crate::session::EntryOutcome;
use crate::session::export::ExportFormat;
use orthotact_screens::{RecordingRow, SessionDetailView};
use std::path::{Path, PathBuf};

/// Points per channel of the selected recording's traces.
const TRACE_POINTS: usize = 160;

const FORMATS: [(ExportFormat, &str); 4] = [
    (ExportFormat::Myhand, "myhand: the lab's CSV layout"),
    (ExportFormat::Libemg, "libemg: LibEMG's offline layout"),
    (ExportFormat::Xdf, "xdf: XDF 1.0, EMG and markers"),
    (ExportFormat::Jsonl, "jsonl: one JSON object per sample"),
];

pub struct Browse {
    dir: PathBuf,
    overview: Overview,
    selected: usize,
    chooser: Option<usize>,
    message: Option<String>,
    report: Option<Job<Vec<PathBuf>>>,
    /// The selected recording's traces, and which recording they are of.
    traces: (usize, Vec<Vec<u64>>),
    /// t-SNE samples per intent of a report written again (the slow part of a report).
    pub tsne_per_intent: usize,
}

impl Browse {
    pub fn open(dir: &Path) -> anyhow::Result<Browse> {
        let mut b = Browse {
            dir: dir.to_path_buf(),
            overview: Overview::read(dir)?,
            selected: 0,
            chooser: None,
            message: None,
            report: None,
            traces: (usize::MAX, Vec::new()),
            tsne_per_intent: crate::report::summary::ReportOptions::default().tsne_per_intent,
        };
        b.load_traces();
        Ok(b)
    }

    /// Handles an action; true when the operator leaves the screen.
    pub fn update(&mut self, action: Action, data_dir: &Path) -> bool {
        let n = self.overview.info.meta.recordings.len();
        if let Some(at) = &mut self.chooser {
            match action {
                Action::Up => *at = at.saturating_sub(1),
                Action::Down => *at = (*at + 1).min(FORMATS.len() - 1),
                Action::Confirm => {
                    let format = FORMATS[*at].0;
                    self.chooser = None;
                    self.export(format, data_dir);
                }
                Action::Back | Action::Dismiss => self.chooser = None,
                _ => {}
            }
            return false;
        }
        match action {
            Action::Up => self.selected = self.selected.saturating_sub(1),
            Action::Down => self.selected = (self.selected + 1).min(n.saturating_sub(1)),
            Action::Export => self.chooser = Some(0),
            Action::Report if self.report.is_none() => {
                let dir = self.dir.clone();
                let opts = crate::report::summary::ReportOptions {
                    seed: self.overview.info.meta.seed,
                    tsne_per_intent: self.tsne_per_intent,
                };
                self.report = Some(Job::start("report", move |p| {
                    crate::report::summary::write_session_report_watched(&dir, &opts, p)
                }));
                self.message = Some("writing the report…".into());
            }
            Action::Recover if self.recoverable() => {
                self.message = Some(match crate::session::recover(&self.dir) {
                    Ok(r) => format!(
                        "recovered: {} samples kept, {} bytes of half-written rows dropped",
                        r.samples_kept, r.bytes_dropped
                    ),
                    Err(e) => format!("recovery failed: {e:#}"),
                });
                self.reload();
            }
            Action::Recover => {
                self.message = Some("this session was neither interrupted nor damaged: nothing to recover".into())
            }
            Action::ShowPath => {
                let reports = crate::session::SessionLayout::of(&self.dir).reports();
                self.message = Some(format!("reports: {}", reports.display()));
            }
            // The report's writer is not left running unseen (a second one would race it).
            Action::Back if self.report.is_some() => {
                self.message = Some("the report is still being written: wait for it, then go back".into())
            }
            Action::Back => return true,
            _ => {}
        }
        self.load_traces();
        false
    }

    /// Background work between frames: the report job's progress.
    pub fn tick(&mut self) {
        let Some(job) = &mut self.report else { return };
        match job.poll() {
            None => {
                let (f, what) = job.progress();
                let left = job.left().map(|d| format!(", about {} left", crate::jobs::human(d))).unwrap_or_default();
                self.message = Some(format!("writing the report: {:.0} % {what}{left}", f * 100.0));
            }
            Some(result) => {
                self.message = Some(match result {
                    Ok(files) => format!(
                        "report written: {} files in {}",
                        files.len(),
                        crate::session::SessionLayout::of(&self.dir).reports().display()
                    ),
                    Err(e) => format!("the report failed: {e:#}"),
                });
                self.report = None;
                self.reload();
            }
        }
    }

    /// Blocks until the report job has ended, then takes its result (tests drive time so).
    #[cfg(test)]
    pub fn wait_report(&mut self) {
        if let Some(job) = &mut self.report {
            job.wait();
        }
        self.tick();
    }

    fn export(&mut self, format: ExportFormat, data_dir: &Path) {
        let name = self.overview.info.meta.id.replace('/', "_");
        // The format's name, as the chooser lists it before its colon.
        let tag = FORMATS.iter().find(|(f, _)| *f == format).and_then(|(_, d)| d.split(':').next()).unwrap_or("export");
        let mut out = data_dir.join("exports").join(format!("{name}-{tag}"));
        let mut n = 2;
        while out.exists() {
            out = data_dir.join("exports").join(format!("{name}-{tag}-{n}"));
            n += 1;
        }
        let opts = crate::session::export::ExportOptions { format, out: out.clone(), anonymize: false, force: false };
        self.message = Some(match crate::session::export::export_session(&self.dir, &opts) {
            Ok(r) => format!("exported {} files to {}", r.files.len(), out.display()),
            Err(e) => format!("export failed: {e:#}"),
        });
    }

    fn reload(&mut self) {
        match Overview::read(&self.dir) {
            Ok(o) => self.overview = o,
            Err(e) => self.message = Some(format!("cannot read the session again: {e:#}")),
        }
        self.traces.0 = usize::MAX;
        self.load_traces();
    }

    /// Reads the selected recording's channels, once per selection.
    fn load_traces(&mut self) {
        if self.traces.0 == self.selected {
            return;
        }
        let entry = self.overview.info.meta.recordings.get(self.selected);
        let traces = entry
            .and_then(|e| crate::session::Recording::read(&self.dir.join(&e.file)).ok())
            .map(|rec| {
                (0..crate::vocab::CHANNELS)
                    .map(|ch| {
                        let values: Vec<f32> = rec.samples.iter().map(|s| s.emg[ch]).collect();
                        let step = values.len().div_ceil(TRACE_POINTS).max(1);
                        values
                            .chunks(step)
                            .map(|c| {
                                (c.iter().map(|v| v.abs()).sum::<f32>() / c.len() as f32).clamp(0.0, 1000.0) as u64
                            })
                            .collect()
                    })
                    .collect()
            })
            .unwrap_or_default();
        self.traces = (self.selected, traces);
    }

    pub fn view(&self, help: Vec<orthotact_screens::KeyHint>) -> SessionDetailView {
        let o = &self.overview;
        let m = &o.info.meta;
        let at = |t: &Option<f64>| t.map(|t| crate::clock::hms(crate::clock::secs(t))).unwrap_or_else(|| "—".into());
        let mut facts = vec![
            format!("subject {} · operator {} · visit {}", m.subject, m.operator, m.day),
            format!("protocol {} · devices {}", m.protocol_name, m.devices_name),
            format!("started {} · ended {}", m.started_at, m.ended_at.as_deref().unwrap_or("—")),
            m.saved_summary(),
        ];
        if o.unreadable_events > 0 {
            facts.push(format!("{} unreadable line(s) in events.jsonl", o.unreadable_events));
        }
        SessionDetailView {
            title: format!("{} · {}", m.id, o.info.status_name()),
            facts,
            recordings: m
                .recordings
                .iter()
                .map(|r| RecordingRow {
                    file: r.file.trim_start_matches("recordings/").to_owned(),
                    condition: r.condition.name().to_owned(),
                    outcome: match r.outcome {
                        EntryOutcome::Completed => "completed".into(),
                        EntryOutcome::Recovered => "recovered".into(),
                        EntryOutcome::Skipped => "skipped".into(),
                        EntryOutcome::Discarded | EntryOutcome::Aborted => {
                            o.set_aside.get(&r.file).cloned().unwrap_or_else(|| "set aside".into())
                        }
                    },
                    seconds: format!("{:.0}", (r.ended_s - r.started_s).max(0.0)),
                    samples: (0..3).map(|k| r.samples_of(k).to_string()).collect::<Vec<_>>().join(" / "),
                })
                .collect(),
            selected: self.selected,
            metrics: o
                .iterations
                .iter()
                .map(|(n, e)| {
                    format!(
                        "iteration {n}: per-timestep {:.1} %, motor-command {:.1} % ({})",
                        e.metrics.accuracy * 100.0,
                        e.metrics.motor_command_accuracy * 100.0,
                        e.model
                    )
                })
                .collect(),
            notes: o.notes.iter().map(|(t, text)| format!("{} {text}", at(t))).collect(),
            faults: o.faults.iter().map(|(t, text)| format!("{} {text}", at(t))).collect(),
            traces: self.traces.1.clone(),
            chooser: self.chooser.map(|at| (FORMATS.iter().map(|(_, d)| (*d).to_owned()).collect(), at)),
            message: self.message.clone(),
            help,
        }
    }

    pub fn choosing(&self) -> bool {
        self.chooser.is_some()
    }

    /// Interrupted, or with a session.json that recovery rewrites.
    pub fn recoverable(&self) -> bool {
        self.overview.info.crashed || self.overview.info.damaged.is_some()
    }
}
