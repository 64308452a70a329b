//! A stored session opened from the home screen: read once, browsed by recording, and acted on
//! (export in a chosen format, anonymized or not, and the report written again, each as a
//! background job with progress; recovery of an interrupted one; the report folder's path for a
//! file manager). Nothing here changes a recording.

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

/// The chooser's row after the formats: whether the export is anonymized.
const ANONYMIZE_ROW: usize = FORMATS.len();

/// The work in the background; one at a time (a second report would race the first).
enum Work {
    Report(Job<Vec<PathBuf>>),
    Export(Job<crate::session::export::ExportReport>, PathBuf),
}

impl Work {
    fn cancel(&self) {
        match self {
            Work::Report(job) => job.cancel(),
            Work::Export(job, _) => job.cancel(),
        }
    }

    fn wait(&mut self) {
        match self {
            Work::Report(job) => job.wait(),
            Work::Export(job, _) => job.wait(),
        }
    }
}

pub struct Browse {
    dir: PathBuf,
    overview: Overview,
    selected: usize,
    chooser: Option<usize>,
    /// The chooser's anonymize toggle: a pseudonym for the subject; no operator, times or notes.
    anonymize: bool,
    /// The events shown in place of the recordings, from this line on.
    events: Option<usize>,
    message: Option<String>,
    work: Option<Work>,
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
            anonymize: false,
            events: None,
            message: None,
            work: None,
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
                Action::Down => *at = (*at + 1).min(ANONYMIZE_ROW),
                Action::Confirm if *at == ANONYMIZE_ROW => self.anonymize = !self.anonymize,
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
            Action::ShowEvents => self.events = if self.events.is_some() { None } else { Some(0) },
            a if self.events.is_some() && a.moves_in_list() => {
                let len = self.overview.timeline.len();
                self.events = self.events.and_then(|at| super::moved(at, len, &a));
            }
            a if a.moves_in_list() => self.selected = super::moved(self.selected, n, &a).unwrap_or(self.selected),
            Action::Export | Action::Report if self.work.is_some() => {
                self.message = Some("wait for the work under way to end".into())
            }
            Action::Export => self.chooser = Some(0),
            Action::Cancel => match &self.work {
                Some(work) => work.cancel(),
                None => self.message = Some("nothing is running".into()),
            },
            Action::Report => {
                let dir = self.dir.clone();
                let opts = crate::report::summary::ReportOptions {
                    seed: self.overview.info.meta.start.seed,
                    tsne_per_intent: self.tsne_per_intent,
                };
                self.work = Some(Work::Report(Job::start("report", move |p| {
                    crate::report::summary::write_session_report_watched(&dir, &opts, p)
                })));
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
            // The work is not left running unseen (a second report would race the first).
            Action::Back if matches!(self.work, Some(Work::Report(_))) => {
                self.message = Some("the report is still being written: wait for it, or c stops it".into())
            }
            Action::Back if self.work.is_some() => {
                self.message = Some("the export is still being written: wait for it, or c stops it".into())
            }
            Action::Back => return true,
            _ => {}
        }
        self.load_traces();
        false
    }

    /// Background work between frames: the job's progress, and its end.
    pub fn tick(&mut self) {
        let Some(work) = &mut self.work else { return };
        let (doing, job_left, progress) = match work {
            Work::Report(job) => ("writing the report", job.left(), job.progress()),
            Work::Export(job, _) => ("exporting", job.left(), job.progress()),
        };
        let (f, what) = (progress.0, progress.1.to_owned());
        let ended = match work {
            Work::Report(job) => job.poll().map(|r| {
                r.map(|files| {
                    format!(
                        "report written: {} files in {}",
                        files.len(),
                        crate::session::SessionLayout::of(&self.dir).reports().display()
                    )
                })
                .map_err(|e| format!("the report failed: {e:#}"))
            }),
            Work::Export(job, out) => job.poll().map(|r| {
                r.map(|report| {
                    let n = report.files.len();
                    format!("exported {n} file{} to {}", if n == 1 { "" } else { "s" }, out.display())
                })
                .map_err(|e| format!("export failed: {e:#}"))
            }),
        };
        match ended {
            None => {
                let left = job_left.map(|d| format!(", about {} left", crate::jobs::human(d))).unwrap_or_default();
                self.message = Some(format!("{doing}: {:.0} % {what}{left}", f * 100.0));
            }
            Some(result) => {
                self.message = Some(result.unwrap_or_else(|e| e));
                self.work = None;
                self.reload();
            }
        }
    }

    /// Stops the work under way (a cancelled export removes what it wrote) and waits for it:
    /// the console is closing.
    pub fn shut_down(&mut self) {
        let Some(work) = &mut self.work else { return };
        work.cancel();
        work.wait();
        self.tick();
    }

    pub fn busy(&self) -> bool {
        self.work.is_some()
    }

    /// Blocks until the background job has ended, then takes its result (tests drive time so).
    #[cfg(test)]
    pub fn wait_work(&mut self) {
        if let Some(work) = &mut self.work {
            work.wait();
        }
        self.tick();
    }

    fn export(&mut self, format: ExportFormat, data_dir: &Path) {
        let meta = &self.overview.info.meta;
        // An anonymized export's folder is named by the export's own pseudonyms: the subject's
        // id and the session's date stay out of it too.
        let name = if self.anonymize {
            match crate::session::export::PseudonymKey::for_store(data_dir) {
                Ok(key) => format!("{}_{}", key.subject(&meta.start.subject), key.session(&meta.id)),
                Err(e) => {
                    self.message = Some(format!("cannot anonymize: {e:#}"));
                    return;
                }
            }
        } else {
            meta.id.replace('/', "_")
        };
        let tag = if self.anonymize { format!("{}-anon", format.name()) } else { format.name().to_owned() };
        let mut out = data_dir.join("exports").join(format!("{name}-{tag}"));
        let mut n = 2;
        while out.exists() {
            out = data_dir.join("exports").join(format!("{name}-{tag}-{n}"));
            n += 1;
        }
        let opts =
            crate::session::export::ExportOptions { format, out: out.clone(), anonymize: self.anonymize, force: false };
        let dir = self.dir.clone();
        let job = Job::start("export", move |p| crate::session::export::export_session_watched(&dir, &opts, p));
        self.message = Some(format!("exporting to {}…", out.display()));
        self.work = Some(Work::Export(job, out));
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
            format!("subject {} · operator {} · visit {}", m.start.subject, m.start.operator, m.start.day),
            format!("protocol {} · devices {}", m.start.protocol_name, m.start.devices_name),
            format!(
                "started {} · ended {}",
                crate::clock::readable_stamp(&m.start.started_at),
                m.ended_at.as_deref().map_or("—".into(), crate::clock::readable_stamp)
            ),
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
                        _ if r.replaced_by.is_some() => format!(
                            "replaced by {}",
                            r.replaced_by.as_deref().unwrap_or_default().trim_start_matches("recordings/")
                        ),
                        EntryOutcome::Completed => "completed".into(),
                        EntryOutcome::Recovered => "recovered".into(),
                        EntryOutcome::Empty => "empty (killed before its first flush)".into(),
                        EntryOutcome::Skipped => "skipped".into(),
                        EntryOutcome::Discarded | EntryOutcome::Aborted => {
                            o.set_aside.get(&r.file).cloned().unwrap_or_else(|| "set aside".into())
                        }
                    },
                    seconds: format!("{:.0} s", (r.ended_s - r.started_s).max(0.0)),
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
                .chain(
                    o.iterations
                        .last()
                        .map(|(n, e)| confusion_lines(*n, &e.metrics.confusion.counts))
                        .into_iter()
                        .flatten(),
                )
                .collect(),
            notes: o.notes.iter().map(|(t, text)| format!("{} {text}", at(t))).collect(),
            faults: o.faults.iter().map(|(t, text)| format!("{} {text}", at(t))).collect(),
            traces: self.traces.1.clone(),
            events: self.events.map(|offset| orthotact_screens::EventsView {
                lines: o.timeline.iter().map(|(t, line)| format!("{} {line}", at(t))).collect(),
                counted: o.counted.iter().map(|(name, n)| format!("{n} {name}")).collect::<Vec<_>>().join(" · "),
                offset,
            }),
            chooser: self.chooser.map(|at| {
                let mut rows: Vec<String> = FORMATS.iter().map(|(_, d)| (*d).to_owned()).collect();
                rows.push(format!(
                    "[{}] anonymized: a pseudonym, no operator, times or notes",
                    if self.anonymize { "x" } else { " " }
                ));
                (rows, at)
            }),
            message: self.message.clone(),
            help,
        }
    }

    pub fn showing_events(&self) -> bool {
        self.events.is_some()
    }

    pub fn choosing(&self) -> bool {
        self.chooser.is_some()
    }

    /// The chooser is on its anonymize checkbox, where Enter toggles instead of exporting.
    pub fn on_anonymize_row(&self) -> bool {
        self.chooser == Some(ANONYMIZE_ROW)
    }

    /// Interrupted, or with a session.json that recovery rewrites.
    pub fn recoverable(&self) -> bool {
        self.overview.info.crashed || self.overview.info.damaged.is_some()
    }
}

/// The last iteration's confusion matrix as aligned text: rows the truth, columns the prediction.
fn confusion_lines(iteration: u32, counts: &[Vec<u64>]) -> Vec<String> {
    let names = crate::vocab::Intent::ALL.map(|i| i.name());
    // Headed by the iteration: the rows are its truth, the columns its predictions.
    let mut lines = vec![format!(
        "{:<7}{}",
        format!("it. {iteration}"),
        names.iter().map(|n| format!("{n:>8}")).collect::<String>()
    )];
    for (name, row) in names.iter().zip(counts) {
        lines.push(format!("{name:<7}{}", row.iter().map(|c| format!("{c:>8}")).collect::<String>()));
    }
    lines
}

impl super::screen::Screen for Browse {
    fn mode(&self) -> super::Mode {
        super::Mode::Stored
    }

    fn update(&mut self, action: Action, ctx: &super::screen::Ctx) -> super::screen::Transition {
        use super::screen::Transition;
        if action == Action::Quit {
            return Transition::Quit;
        }
        // Back home, whose list of sessions may have changed (a recovery, a report).
        if Browse::update(self, action, ctx.data_dir) {
            return Transition::Back { message: None, refresh: true };
        }
        Transition::Stay
    }

    fn tick(&mut self) {
        Browse::tick(self)
    }

    fn draw(&self, frame: &mut ratatui::Frame, area: ratatui::layout::Rect, app: &super::App) {
        orthotact_screens::session_detail::draw(frame, area, &self.view(super::views::stored_help(app, self)));
    }

    fn shut_down(&mut self, _: super::screen::ShutDown) {
        Browse::shut_down(self)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_confusion_matrix_is_aligned_with_the_truth_in_rows() {
        let lines = super::confusion_lines(2, &[vec![3023, 234, 243], vec![450, 1050, 0], vec![506, 0, 994]]);
        assert_eq!(lines[0], "it. 2     relax    open   close");
        assert_eq!(lines[1], "relax      3023     234     243");
        assert_eq!(lines[3], "close       506       0     994");
    }
}
