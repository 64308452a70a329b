//! What a stored session holds, read once for the console's session screen: its manifest, the
//! operator's notes, the faults, why each set-aside attempt was set aside, the evaluated
//! iterations' metrics, and the session's events as a timeline (the many cues, decisions and
//! motor commands counted, not listed). Reading never changes the session.

use super::records::IterationMetrics;
use crate::protocol::{OperatorAction, RecordingOutcome};
use crate::session::{DecisionMotor, EventLog, SessionEvent, SessionInfo, SessionLayout, SessionStore};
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
    /// (session seconds, what happened), oldest first: everything but the frequent events.
    pub timeline: Vec<(Option<f64>, String)>,
    /// The frequent events, counted: `cue`, `decision`, `motor`, …, in the order first seen.
    pub counted: Vec<(&'static str, usize)>,
}

/// One line of the timeline for an event; `None` for the frequent ones (counted instead).
fn milestone(event: &SessionEvent) -> Option<String> {
    use SessionEvent as E;
    Some(match event {
        E::SessionStarted { protocol, .. } => format!("session started: {protocol}"),
        E::ArmbandStreaming { armband, after_s } => format!("{armband} streaming after {after_s:.1} s"),
        E::ArmbandResumed { gap_s } => format!("armband back after a {gap_s:.1} s gap"),
        E::OrthosisReport { report } => format!("orthosis: {report}"),
        E::Alarm { hazard } => format!("alarm: {}", hazard.describe()),
        E::AlarmCleared { hazard } => format!("cleared: {}", hazard.describe()),
        E::ReplayLooped { pass } => format!("replay started again (pass {pass})"),
        E::EmergencyStop { ok } => format!("EMERGENCY STOP{}", if *ok { "" } else { " (did not reach the orthosis)" }),
        E::EmergencyStopReleased {} => "emergency stop released".into(),
        E::Drill { fault } => format!("drill: {fault}"),
        E::DrillRefused { fault } => format!("drill refused: {fault}"),
        E::Terminated { signal } => format!("ended by {signal}"),
        E::Operator { action: OperatorAction::Note(_) } => return None,
        E::Operator { action } => format!("operator: {}", serde_json::to_value(action).ok()?.as_str()?),
        E::Fault { what, .. } => format!("fault: {what}"),
        E::StageStarted { stage, title, .. } => format!("stage {stage}: {title}"),
        E::StageFinished { .. } | E::Cue { .. } | E::LiveCue { .. } | E::Decision { .. } | E::Motor { .. } => {
            return None;
        }
        E::MotorSuppressed { .. } | E::Unknown => return None,
        E::OrthosisToRest { motor, why } => match (motor, why) {
            (DecisionMotor::Sent, _) => "orthosis sent to rest".into(),
            (DecisionMotor::NoChange, _) => "orthosis at rest already".into(),
            (_, Some(why)) => format!("orthosis not sent to rest: {why}"),
            (_, None) => "orthosis not sent to rest".into(),
        },
        E::Prompt { question } => format!("prompt: {question}"),
        E::RecordingStarted { recording, attempt, .. } if *attempt > 1 => format!("{recording}, attempt {attempt}"),
        E::RecordingStarted { recording, .. } => format!("{recording} started"),
        E::RecordingImported { recording, rows, bad_rows, .. } => {
            format!("{recording} imported: {rows} rows, {bad_rows} skipped")
        }
        E::RecordingEnded { recording, outcome, samples, .. } => {
            format!("{recording} {}: {samples} samples", format!("{outcome:?}").to_lowercase())
        }
        E::RecordingReplaced { recording, replaced, by } => {
            format!("{recording} recorded again: {by} replaces {}", replaced.join(", "))
        }
        E::TrainingStarted { iteration } => format!("training iteration {iteration}"),
        E::TrainingFailed { error } => format!("training failed: {error}"),
        E::ModelTrained { iteration, model, train_accuracy, test_accuracy, .. } => format!(
            "iteration {iteration}: {model}, train {:.1} %{}",
            train_accuracy * 100.0,
            test_accuracy.map(|a| format!(", test {:.1} %", a * 100.0)).unwrap_or_default()
        ),
        E::Evaluated { iteration, accuracy, motor_command_accuracy, .. } => format!(
            "iteration {iteration} evaluated: per-timestep {:.1} %, motor-command {:.1} %",
            accuracy * 100.0,
            motor_command_accuracy * 100.0
        ),
        E::EvaluationFailed { error } => format!("evaluation failed: {error}"),
        E::GenerationStarted { iteration, per_intent } => {
            format!("ChatEMG generating {per_intent} s per intent (iteration {iteration})")
        }
        E::GenerationCancelled {} => "ChatEMG generation cancelled".into(),
        E::GenerationFailed { error } => format!("ChatEMG generation failed: {error}"),
        E::SyntheticGenerated { files, samples } => {
            format!("ChatEMG generated {} files, {samples} samples", files.len())
        }
        E::LiveStarted { kind, seconds, feedback, motor, .. } => format!(
            "live {kind} for {seconds:.0} s (bars {}, motor {})",
            if *feedback { "on" } else { "off" },
            if *motor { "on" } else { "off" }
        ),
        E::LiveRefused { reason } => format!("live control refused: {reason}"),
        E::LiveSummary { decisions, latency_p50_us, latency_p99_us, forward_p99_us, .. } => {
            let forward = forward_p99_us.map(|f| format!(" (forwards on a worker: p99 {f:.0} µs)")).unwrap_or_default();
            format!("{decisions} decisions, latency p50 {latency_p50_us:.0} µs, p99 {latency_p99_us:.0} µs{forward}")
        }
        E::LiveEnded {} => "live control ended".into(),
        E::BreakStarted { seconds, .. } => format!("break of {seconds:.0} s"),
        E::Paused {} => "paused".into(),
        E::Resumed {} => "resumed".into(),
        E::Note { text } => format!("note: {text}"),
        E::Marker { label: Some(l) } => format!("marker: {l}"),
        E::Marker { label: None } => "marker".into(),
        E::SessionFinished { aborted: true } => "session aborted".into(),
        E::SessionFinished { aborted: false } => "session finished".into(),
        E::SamplesDropped { reason, samples } => format!("{samples} samples dropped: {reason}"),
        E::Recovered { samples_kept, bytes_dropped } => {
            format!("recovered: {samples_kept} samples kept, {bytes_dropped} bytes dropped")
        }
    })
}

/// The name a frequent event is counted under.
fn counted_as(event: &SessionEvent) -> Option<&'static str> {
    use SessionEvent as E;
    Some(match event {
        E::Cue { .. } => "cues",
        E::LiveCue { .. } => "live cues",
        E::Decision { .. } => "decisions",
        E::Motor { .. } => "motor commands",
        E::MotorSuppressed { .. } => "motor commands held",
        E::StageFinished { .. } => "stages finished",
        _ => return None,
    })
}

impl Overview {
    pub fn read(dir: &Path) -> Result<Overview> {
        let info = SessionStore::load(dir)?;
        let log = EventLog::read(dir)?;
        let (mut notes, mut faults, mut set_aside) = (Vec::new(), Vec::new(), HashMap::new());
        // The last operator action or fault since the recording under way started: its reason.
        let mut cause: Option<String> = None;
        let (mut timeline, mut counted): (Vec<_>, Vec<(&'static str, usize)>) = (Vec::new(), Vec::new());
        for e in &log.events {
            if let Some(name) = counted_as(&e.event) {
                match counted.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, n)) => *n += 1,
                    None => counted.push((name, 1)),
                }
            } else if let Some(line) = milestone(&e.event) {
                timeline.push((e.t, line));
            }
            match &e.event {
                SessionEvent::Note { text } => notes.push((e.t, text.clone())),
                SessionEvent::Marker { label } => {
                    notes.push((e.t, label.as_ref().map_or_else(|| "marker".to_owned(), |l| format!("marker: {l}"))))
                }
                SessionEvent::Fault { what, motor } => {
                    let text = match motor {
                        Some(m) => format!("{what} (motor {m})"),
                        None => what.clone(),
                    };
                    cause = Some(format!("fault: {text}"));
                    faults.push((e.t, text));
                }
                SessionEvent::EmergencyStop { ok } => {
                    let text = if *ok { "EMERGENCY STOP" } else { "EMERGENCY STOP (it did not reach the orthosis)" };
                    cause = Some(text.to_lowercase());
                    faults.push((e.t, text.to_owned()));
                }
                SessionEvent::EmergencyStopReleased {} => faults.push((e.t, "emergency stop released".into())),
                SessionEvent::Alarm { hazard } => faults.push((e.t, format!("alarm: {}", hazard.describe()))),
                SessionEvent::DrillRefused { fault } => faults.push((e.t, format!("drill {fault} refused"))),
                SessionEvent::Drill { fault } => faults.push((e.t, format!("drill: {fault}"))),
                SessionEvent::Terminated { signal } => faults.push((e.t, format!("ended by {signal}"))),
                SessionEvent::OrthosisToRest { motor, why }
                    if !matches!(motor, DecisionMotor::Sent | DecisionMotor::NoChange) =>
                {
                    faults.push((e.t, format!("orthosis not sent to rest: {}", why.as_deref().unwrap_or("?"))))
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
                    faults.push((e.t, format!("{file} set aside: {why}")));
                    set_aside.insert(file.clone(), why);
                }
                _ => {}
            }
        }
        let iterations = super::summary::numbered(&SessionLayout::of(dir).reports(), "iteration-")?;
        Ok(Overview {
            info,
            notes,
            faults,
            set_aside,
            iterations,
            unreadable_events: log.unreadable.len(),
            timeline,
            counted,
        })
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
        assert_eq!(o.unreadable_events, 0);
        assert_eq!(o.faults.len(), 1, "{:?}", o.faults);
        assert!(o.faults[0].1.ends_with("set aside: redone by the operator"), "{:?}", o.faults);
        // The timeline: milestones listed, the many cues counted.
        let lines: Vec<&str> = o.timeline.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(lines.first().copied(), Some("session started: four-conditions"), "{lines:?}");
        assert!(lines.iter().any(|l| l.starts_with("operator: redo")), "{lines:?}");
        assert!(lines.iter().any(|l| l.ends_with("attempt 2")), "{lines:?}");
        assert!(lines.contains(&"note: subject reports fatigue") && lines.contains(&"session finished"), "{lines:?}");
        let cues = o.counted.iter().find(|(n, _)| *n == "cues").map(|(_, n)| *n);
        assert!(cues.is_some_and(|n| n > 50), "{:?}", o.counted);
    }

    /// Every stop, alarm and set-aside attempt is in the record: the browser's faults and the
    /// summary's section, each with its time.
    #[test]
    fn an_emergency_stop_its_release_and_the_attempt_it_discarded_are_in_the_record() {
        let data = tempfile::tempdir().unwrap();
        let lib = crate::config::Library::load(None).unwrap();
        use crate::config::Definition;
        let script = crate::headless::Script::parse(
            "script.toml",
            "[[step]]\nrecording = 3\ncue = 2\naction = \"emergency-stop\"\n[[step]]\nat = 300.0\naction = \"release-emergency-stop\"\n[[step]]\nat = 301.0\naction = \"resume\"\n",
        )
        .unwrap();
        let opts = crate::headless::HeadlessOptions {
            protocol: "four-conditions".into(),
            subject: "S1".into(),
            data_dir: data.path().to_path_buf(),
            script: Some(script),
            tsne_per_intent: 0,
            ..Default::default()
        };
        let report = crate::headless::run(&lib, opts).unwrap();
        let o = Overview::read(&report.session).unwrap();
        let faults: Vec<&str> = o.faults.iter().map(|(_, f)| f.as_str()).collect();
        assert_eq!(faults.first(), Some(&"EMERGENCY STOP"), "{faults:?}");
        assert!(faults.contains(&"emergency stop released"), "{faults:?}");
        assert!(
            faults.iter().any(|f| f.contains("set aside: emergency stop")),
            "the attempt the stop discarded says why: {faults:?}"
        );
        assert!(o.faults.iter().all(|(t, _)| t.is_some()), "each with its time");
        let opts = crate::report::ReportOptions { tsne_per_intent: 0, seed: 1 };
        crate::report::summary::write_session_report_with(&report.session, &opts).unwrap();
        let summary = std::fs::read_to_string(report.session.join("reports/summary.md")).unwrap();
        let section = summary.split("## Faults and alarms").nth(1).unwrap_or_else(|| panic!("{summary}"));
        assert!(section.contains("EMERGENCY STOP") && section.contains("emergency stop released"), "{section}");
    }
}
