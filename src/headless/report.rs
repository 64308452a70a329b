//! The headless report: JSON for machines, text for people.

use crate::session::{EntryOutcome, SessionMeta};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ReportFormat {
    Json,
    Text,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub session: PathBuf,
    pub session_id: String,
    pub status: String,
    pub protocol: String,
    pub subject: String,
    pub seed: u64,
    /// Session time covered, seconds.
    pub session_seconds: f64,
    pub wall_seconds: f64,
    pub recordings: Vec<RecordingReport>,
    /// Recordings that were redone, skipped or aborted (kept on disk).
    pub other_attempts: Vec<RecordingReport>,
    pub events: u64,
    pub motor_commands: u64,
    pub faults: Vec<String>,
    /// What became of the hand at the end, e.g. `orthosis at rest (released)`.
    pub orthosis_at_end: String,
    /// Reciprocal learning: one entry per evaluated iteration.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub iterations: Vec<IterationReport>,
    /// Files written into `reports/`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub report_files: Vec<String>,
    /// Script steps whose trigger never held (each described).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub unfired_steps: Vec<String>,
    /// The signal that ended the session, if one did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub signal: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct IterationReport {
    pub iteration: u32,
    pub model: String,
    pub train_accuracy: Option<f64>,
    pub test_accuracy: f64,
    pub motor_command_accuracy: f64,
    pub open_weight_variance: Option<f64>,
    pub fisher_ratio: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct RecordingReport {
    pub file: String,
    pub condition: String,
    pub k: u32,
    pub training: bool,
    pub outcome: EntryOutcome,
    pub samples: u64,
    pub samples_per_label: LabelCounts,
}

#[derive(Debug, Clone, Serialize)]
pub struct LabelCounts {
    pub relax: u64,
    pub open: u64,
    pub close: u64,
}

impl Report {
    pub fn new(
        session: PathBuf,
        meta: &SessionMeta,
        events: u64,
        motor_commands: u64,
        faults: Vec<String>,
        session_seconds: f64,
        wall_seconds: f64,
    ) -> Self {
        let to_report = |r: &crate::session::RecordingEntry| RecordingReport {
            file: r.file.clone(),
            condition: r.condition.name().to_owned(),
            k: r.k,
            training: r.training,
            outcome: r.outcome,
            samples: r.samples,
            samples_per_label: LabelCounts { relax: r.samples_of(0), open: r.samples_of(1), close: r.samples_of(2) },
        };
        let (done, other): (Vec<_>, Vec<_>) =
            meta.recordings.iter().partition(|r| r.outcome == EntryOutcome::Completed);
        Report {
            session,
            session_id: meta.id.clone(),
            status: meta.status.name().to_owned(),
            protocol: meta.start.protocol_name.clone(),
            subject: meta.start.subject.clone(),
            seed: meta.start.seed,
            session_seconds,
            wall_seconds,
            recordings: done.into_iter().map(to_report).collect(),
            other_attempts: other.into_iter().map(to_report).collect(),
            events,
            motor_commands,
            faults,
            orthosis_at_end: String::new(),
            iterations: Vec::new(),
            report_files: Vec::new(),
            unfired_steps: Vec::new(),
            signal: None,
        }
    }

    pub fn render(&self, format: ReportFormat) -> String {
        match format {
            ReportFormat::Json => serde_json::to_string_pretty(self).expect("report serialises") + "\n",
            ReportFormat::Text => self.text(),
        }
    }

    fn text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "session   {} ({})", self.session_id, self.status);
        let _ = writeln!(s, "folder    {}", self.session.display());
        let _ = writeln!(s, "protocol  {}   subject {}   seed {}", self.protocol, self.subject, self.seed);
        let _ = writeln!(s, "time      {:.1} s of session in {:.2} s wall", self.session_seconds, self.wall_seconds);
        let _ = writeln!(
            s,
            "\n{:<44} {:>5} {:>8} {:>7} {:>7} {:>7}",
            "recording", "train", "samples", "relax", "open", "close"
        );
        for r in self.recordings.iter().chain(&self.other_attempts) {
            let name = if r.outcome == EntryOutcome::Completed {
                r.file.clone()
            } else {
                format!("{} ({:?})", r.file, r.outcome).to_lowercase()
            };
            let _ = writeln!(
                s,
                "{:<44} {:>5} {:>8} {:>7} {:>7} {:>7}",
                name,
                if r.training { "yes" } else { "no" },
                r.samples,
                r.samples_per_label.relax,
                r.samples_per_label.open,
                r.samples_per_label.close
            );
        }
        let _ = writeln!(
            s,
            "\nevents {}   motor commands {}   faults {}",
            self.events,
            self.motor_commands,
            self.faults.len()
        );
        for f in &self.faults {
            let _ = writeln!(s, "  fault: {f}");
        }
        if !self.orthosis_at_end.is_empty() {
            let _ = writeln!(s, "{}", self.orthosis_at_end);
        }
        if !self.iterations.is_empty() {
            let _ = writeln!(
                s,
                "\n{:<10} {:>9} {:>9} {:>9} {:>13} {:>8}  model",
                "iteration", "train", "test", "motor", "open-w. var", "Fisher"
            );
            for it in &self.iterations {
                let _ = writeln!(
                    s,
                    "{:<10} {:>9} {:>9.3} {:>9.3} {:>13} {:>8.3}  {}",
                    it.iteration,
                    it.train_accuracy.map(|v| format!("{v:.3}")).unwrap_or("—".into()),
                    it.test_accuracy,
                    it.motor_command_accuracy,
                    it.open_weight_variance.map(|v| format!("{v:.4}")).unwrap_or("—".into()),
                    it.fisher_ratio,
                    it.model
                );
            }
        }
        for f in &self.report_files {
            let _ = writeln!(s, "report    {f}");
        }
        for step in &self.unfired_steps {
            let _ = writeln!(s, "warning   script step never fired: {step}");
        }
        if let Some(sig) = &self.signal {
            let _ = writeln!(s, "stopped   by {sig}: the session was closed as an abort, everything saved");
        }
        s
    }
}
