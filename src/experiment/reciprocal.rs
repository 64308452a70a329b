//! Reciprocal learning on the simulated cohort: two iterations per subject at the thesis's 50 Hz
//! (filtered, rectified), test accuracy and open-intent weight variance per iteration beside the
//! thesis's table, and a control: the same session with frozen bars, which show the subject
//! nothing of the classifier.

use crate::config::Library;
use crate::jobs::Progress;
use crate::report::summary::paper_reciprocal;
use anyhow::{Result, bail};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub subject: String,
    pub seed: u64,
    /// Per iteration: test accuracy, open-intent weight variance.
    pub accuracy: Vec<f64>,
    pub open_weight_variance: Vec<Option<f64>>,
    pub session: String,
    /// The frozen-bars control's test accuracy per iteration (simulated cohort only).
    pub frozen_bars: Option<Vec<f64>>,
}

/// The device profile reciprocal learning runs on: the armband's 50 Hz rectified stream.
pub const DEVICES: &str = "sim-50hz";
/// The reciprocal protocol with frozen bars, as the control runs it.
pub const FROZEN_PROTOCOL: &str = "reciprocal-frozen-bars";

/// `lib` with [`FROZEN_PROTOCOL`]: the reciprocal protocol, its bars frozen.
fn with_frozen_bars(lib: &Library) -> Result<Library> {
    let mut entry = lib.protocol("reciprocal")?.clone();
    entry.name = FROZEN_PROTOCOL.into();
    entry.value.bars = crate::protocol::Bars::Frozen;
    entry.value.description = format!("{} — control: the bars are frozen", entry.value.description);
    let mut out = lib.clone();
    out.protocols.retain(|p| p.name != FROZEN_PROTOCOL);
    out.protocols.push(entry);
    Ok(out)
}

pub fn run(lib: &Library, subjects: &[String], seed: u64, data: &Path, progress: &Progress) -> Result<Vec<Row>> {
    let frozen_lib = with_frozen_bars(lib)?;
    let mut out = Vec::new();
    for (i, s) in subjects.iter().enumerate() {
        progress.stop_if_cancelled()?;
        progress.report(
            i as f64 / subjects.len() as f64,
            format!("{s}: reciprocal learning, two iterations, then the frozen-bars control"),
        );
        let r = super::session(lib, "reciprocal", s, DEVICES, seed, data)?;
        let frozen = super::session(&frozen_lib, FROZEN_PROTOCOL, s, DEVICES, seed, data)?;
        for x in [&r, &frozen] {
            if x.iterations.len() < 2 {
                bail!(
                    "{s}: the session evaluated {} iteration(s), not 2 ({})",
                    x.iterations.len(),
                    x.session.display()
                );
            }
        }
        out.push(Row {
            subject: s.clone(),
            seed,
            accuracy: r.iterations.iter().map(|i| i.test_accuracy).collect(),
            open_weight_variance: r.iterations.iter().map(|i| i.open_weight_variance).collect(),
            session: r.session.display().to_string(),
            frozen_bars: Some(frozen.iterations.iter().map(|i| i.test_accuracy).collect()),
        });
    }
    Ok(out)
}

/// Reciprocal learning as the store's sessions ran it: every session of `subjects` with two or
/// more evaluated iterations (`reports/iteration-N.json`, written by the reciprocal protocol),
/// one row each. A subject with none is an error that says what its sessions hold.
pub fn run_store(data: &Path, subjects: &[String], progress: &Progress) -> Result<Vec<Row>> {
    use crate::report::records::IterationMetrics;
    let sessions = crate::session::SessionStore::open(data)?.list()?;
    let mut out = Vec::new();
    for s in subjects {
        let mut held = Vec::new();
        for info in sessions.iter().filter(|i| &i.meta.start.subject == s) {
            let its: Vec<(u32, IterationMetrics)> = crate::report::summary::numbered(
                &crate::session::SessionLayout::of(&info.dir).reports(),
                "iteration-",
            )?;
            if its.len() < 2 {
                held.push(format!("{}: {} evaluated iteration(s)", info.meta.id, its.len()));
                continue;
            }
            progress.note(format!("{s}: {} ({} iterations)", info.meta.id, its.len()));
            out.push(Row {
                subject: s.clone(),
                seed: info.meta.start.seed,
                accuracy: its.iter().map(|(_, m)| m.metrics.accuracy).collect(),
                open_weight_variance: its.iter().map(|(_, m)| m.separability.open_weight_variance).collect(),
                session: info.dir.display().to_string(),
                frozen_bars: None,
            });
        }
        if !out.iter().any(|r| &r.subject == s) {
            bail!(
                "reciprocal learning needs a session with two evaluated iterations (the reciprocal protocol, run \
                 live or as a replay); none of {s}'s has them ({}); imported recordings carry no iterations",
                held.join("; ")
            );
        }
    }
    Ok(out)
}

pub fn render(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Reciprocal learning — per-timestep test accuracy, iteration 1 → 2\n");
    let _ = writeln!(
        s,
        "{:<8} {:>8} {:>8} {:>8}   {:>8} {:>8}   {:>14} {:>14}   {:>15}",
        "subject",
        "it. 1",
        "it. 2",
        "change",
        "paper 1",
        "paper 2",
        "open-w. var 1",
        "open-w. var 2",
        "frozen bars 1→2"
    );
    for r in rows {
        let (p1, p2) = paper_reciprocal(&r.subject).unwrap_or((f64::NAN, f64::NAN));
        let var = |i: usize| {
            r.open_weight_variance.get(i).copied().flatten().map(|v| format!("{v:.1}")).unwrap_or("—".into())
        };
        let frozen = match r.frozen_bars.as_deref() {
            Some([a, b, ..]) => format!("{a:.3}→{b:.3}"),
            _ => "—".into(),
        };
        let _ = writeln!(
            s,
            "{:<8} {:>8.3} {:>8.3} {:>+8.3}   {:>8.2} {:>8.2}   {:>14} {:>14}   {:>15}",
            r.subject,
            r.accuracy[0],
            r.accuracy[1],
            r.accuracy[1] - r.accuracy[0],
            p1,
            p2,
            var(0),
            var(1),
            frozen
        );
    }
    let _ = writeln!(s, "\nSessions are kept; `orthotact sessions report PATH` redraws their figures.");
    s
}
