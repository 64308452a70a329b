//! What a stored session holds, read once for the console's session screen: its manifest, the
//! operator's notes, the faults, why each set-aside attempt was set aside, and the evaluated
//! iterations' metrics. Reading never changes the session.

use super::records::IterationMetrics;
use crate::protocol::{OperatorAction, RecordingOutcome};
use crate::session::{EventLog, SessionEvent, SessionInfo, SessionLayout, SessionStore};
use anyhow::Result;
use std::collections::HashMap;
use std::path::Path;

pub struct Overview {
    pub info: SessionInfo,
    /// (session seconds, text), oldest first.
    pub notes: Vec<(Option<f64>, String)>,
    pub faults: Vec<(Option<f64>, String)>,
    /// Why an attempt kept in `recordings/discarded/` was set aside, by its file.
    pub set_aside: HashMap<String, String>,
    pub iterations: Vec<(u32, IterationMetrics)>,
    /// Lines of `events.jsonl` that could not be read (a crash can leave one).
    pub unreadable_events: usize,
}

impl Overview {
    pub fn read(dir: &Path) -> Result<Overview> {
        let info = SessionStore::load(dir)?;
        let log = EventLog::read(dir)?;
        let (mut notes, mut faults, mut set_aside) = (Vec::new(), Vec::new(), HashMap::new());
        // The last operator action or fault since the recording under way started: its reason.
        let mut cause: Option<String> = None;
        for e in &log.events {
            match &e.event {
                SessionEvent::Note { text } => notes.push((e.t, text.clone())),
                SessionEvent::Fault { what, motor } => {
                    let text = match motor {
                        Some(m) => format!("{what} (motor {m})"),
                        None => what.clone(),
                    };
                    cause = Some(format!("fault: {text}"));
                    faults.push((e.t, text));
                }
                SessionEvent::RecordingStarted { .. } => cause = None,
                SessionEvent::Operator { action } => {
                    let why = match action {
                        OperatorAction::Redo => Some("redone by the operator"),
                        OperatorAction::Pause => Some("paused: the recording is taken again"),
                        OperatorAction::Abort => Some("the session was aborted"),
                        _ => None,
                    };
                    if let Some(why) = why {
                        cause = Some(why.into());
                    }
                }
                SessionEvent::RecordingEnded { outcome, file, .. }
                    if matches!(outcome, RecordingOutcome::Discarded | RecordingOutcome::Aborted) =>
                {
                    let why = cause.take().unwrap_or_else(|| match outcome {
                        RecordingOutcome::Aborted => "the session ended during it".into(),
                        _ => "set aside".into(),
                    });
                    set_aside.insert(file.clone(), why);
                }
                _ => {}
            }
        }
        let iterations = super::summary::numbered(&SessionLayout::of(dir).reports(), "iteration-")?;
        Ok(Overview { info, notes, faults, set_aside, iterations, unreadable_events: log.unreadable.len() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_session_reads_back_with_its_notes_and_why_an_attempt_was_set_aside() {
        let data = tempfile::tempdir().unwrap();
        let lib = crate::config::Library::load(None).unwrap();
        use crate::config::Definition;
        let script = crate::headless::Script::parse(
            "script.toml",
            "[[step]]\nrecording = 2\ncue = 5\naction = \"redo\"\n[[step]]\nat = 400.0\naction = \"note\"\nnote = \"subject reports fatigue\"\n",
        )
        .unwrap();
        let opts = crate::headless::HeadlessOptions {
            protocol: "four-conditions".into(),
            subject: "S1".into(),
            devices: "sim".into(),
            data_dir: data.path().to_path_buf(),
            script: Some(script),
            ..Default::default()
        };
        let report = crate::headless::run(&lib, opts).unwrap();
        let o = Overview::read(&report.session).unwrap();
        assert_eq!(o.info.meta.id, report.session_id);
        assert_eq!(o.notes.len(), 1);
        assert_eq!(o.notes[0].1, "subject reports fatigue");
        let aside: Vec<&String> = o.set_aside.keys().collect();
        assert_eq!(aside.len(), 1, "{:?}", o.set_aside);
        assert!(aside[0].starts_with("recordings/discarded/"), "{aside:?}");
        assert_eq!(o.set_aside[aside[0]], "redone by the operator");
        assert_eq!((o.faults.len(), o.unreadable_events), (0, 0));
    }
}
