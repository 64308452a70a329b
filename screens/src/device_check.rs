//! The device check before a session: is every stream alive, does the orthosis respond?
//!
//! ```text
//!  Device check · sim · S1 · four-conditions
//! ┌ Armband ─────────────────────────────┐┌ Orthosis ─────────────┐
//! │ simulated armband                    ││ tendon   released     │
//! │ 100 Hz (100 expected) · lost 0       ││ position ░░░░░░   0%  │
//! │ emg0 ██████░░░░░░  212               ││ position ░░░░░░   0%  │
//! │ …                                    ││ last test open: sent  │
//! └──────────────────────────────────────┘└───────────────────────┘
//!  ✓ ready: press enter to start  |  ! problems, in red
//!  help bar
//! ```

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

use crate::{DeviceCheckView, help_bar, theme};

/// Width of a level bar in cells.
const BAR: usize = 24;

pub fn draw(frame: &mut Frame, area: Rect, view: &DeviceCheckView) {
    if area.width < 10 || area.height < 4 {
        help_bar::draw(frame, area, &view.help);
        return;
    }
    let [header, body, status, help] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Fill(1),
        Constraint::Length(status_height(view)),
        Constraint::Length(1),
    ])
    .areas(area);
    frame.render_widget(
        Paragraph::new(Line::from(Span::styled(format!(" Device check · {}", view.title), theme::TITLE))),
        header,
    );
    let [armband, orthosis] = Layout::horizontal([Constraint::Fill(3), Constraint::Fill(2)]).areas(body);
    draw_armband(frame, armband, view);
    draw_orthosis(frame, orthosis, view);
    let lines: Vec<Line> = if view.problems.is_empty() {
        vec![Line::from(Span::styled(
            " ✓ every stream is alive: press enter to start the session",
            Style::new().fg(theme::OPEN),
        ))]
    } else {
        view.problems.iter().map(|p| Line::from(Span::styled(format!(" ! {p}"), theme::ALARM))).collect()
    };
    frame.render_widget(Paragraph::new(lines), status);
    help_bar::draw(frame, help, &view.help);
}

fn status_height(view: &DeviceCheckView) -> u16 {
    (view.problems.len().max(1) as u16).min(4)
}

fn bar(fraction: f64) -> String {
    let filled = (fraction.clamp(0.0, 1.0) * BAR as f64).round() as usize;
    format!("{}{}", "█".repeat(filled), "░".repeat(BAR - filled))
}

fn draw_armband(frame: &mut Frame, area: Rect, view: &DeviceCheckView) {
    let block = Block::bordered().title(Span::styled(" Armband ", theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let mut lines = vec![Line::from(format!(" {}", view.armband))];
    lines.push(Line::from(format!(
        " {:.0} Hz ({} expected) · lost {}",
        view.measured_rate, view.expected_rate, view.lost_samples
    )));
    let mut facts = Vec::new();
    if let Some(state) = &view.state {
        facts.push(state.clone());
    }
    if let Some(b) = view.battery_percent {
        facts.push(format!("battery {b}%"));
    }
    if let Some(fw) = &view.firmware {
        facts.push(format!("firmware {fw}"));
    }
    if !facts.is_empty() {
        lines.push(Line::from(Span::styled(format!(" {}", facts.join(" · ")), theme::DIM)));
    }
    let full = view.levels.iter().copied().fold(view.full_scale.max(1.0), f64::max);
    for (ch, level) in view.levels.iter().enumerate() {
        let style = if *level <= 0.0 { theme::ALARM } else { theme::GAUGE };
        lines.push(Line::from(vec![
            Span::raw(format!(" emg{ch} ")),
            Span::styled(bar(level / full), style),
            Span::raw(format!(" {level:>5.0}")),
        ]));
    }
    if let Some(cue) = &view.calibration {
        lines.push(Line::from(Span::styled(format!(" {cue}"), theme::TITLE)));
    }
    if let Some(band) = &view.band {
        lines.push(Line::from(Span::styled(format!(" band: {band}"), theme::DIM)));
    }
    frame.render_widget(Paragraph::new(lines), inner);
}

fn draw_orthosis(frame: &mut Frame, area: Rect, view: &DeviceCheckView) {
    let block = Block::bordered().title(Span::styled(" Orthosis ", theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let o = &view.orthosis;
    let mut lines = vec![Line::from(format!(" {}", view.orthosis_name))];
    if o.tendon.is_empty() {
        // Before the device's first status nothing is known of its motor: not "disabled".
        lines.push(Line::from(Span::styled(" waiting for its first status", theme::DIM)));
    } else {
        lines.extend([
            Line::from(format!(" tendon    {}", o.tendon)),
            Line::from(format!(
                " position  {} {:>3.0}%",
                bar(o.position).chars().take(12).collect::<String>(),
                o.position * 100.0
            )),
            Line::from(format!(" motor     {}", if o.motor_enabled { "enabled" } else { "disabled" })),
        ]);
    }
    if let Some(t) = &view.last_test {
        lines.push(Line::from(format!(" last test {t}")));
    }
    frame.render_widget(Paragraph::new(lines), inner);
}
