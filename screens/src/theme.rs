//! Colours and styles shared by the screens.
//!
//! The lab's convention is fixed: open is green, close is red, relax is neutral. Everything that
//! means "stop and look" (alarms, the emergency stop) is red and bold; paused is yellow.

use ratatui::style::{Color, Modifier, Style};

use crate::IntentKind;

pub const OPEN: Color = Color::Green;
pub const CLOSE: Color = Color::Red;
pub const RELAX: Color = Color::White;
pub const PAUSED: Color = Color::Yellow;
/// Breaks are neither a cue nor a fault, so they get a colour of their own.
pub const BREAK: Color = Color::Cyan;

/// Faults and safety alarms.
pub const ALARM: Style = Style::new().fg(Color::Red).add_modifier(Modifier::BOLD);
/// The emergency-stop banner: inverted so it reads as a solid red block from a distance.
pub const EMERGENCY: Style = Style::new().fg(Color::White).bg(Color::Red).add_modifier(Modifier::BOLD);
/// Titles and the header line.
pub const TITLE: Style = Style::new().add_modifier(Modifier::BOLD);
/// Secondary text: descriptions, labels in front of values, placeholders.
pub const DIM: Style = Style::new().fg(Color::DarkGray);
/// The key of a help-bar hint.
pub const KEY: Style = Style::new().fg(Color::Black).bg(Color::Cyan).add_modifier(Modifier::BOLD);
/// Gauges and sparklines.
pub const GAUGE: Style = Style::new().fg(Color::Cyan);

/// Bold text in one colour: cues and phase banners.
pub const fn banner(color: Color) -> Style {
    Style::new().fg(color).add_modifier(Modifier::BOLD)
}

/// Style of a cue in the given intent.
pub const fn intent(kind: IntentKind) -> Style {
    banner(match kind {
        IntentKind::Relax => RELAX,
        IntentKind::Open => OPEN,
        IntentKind::Close => CLOSE,
    })
}

pub const fn paused() -> Style {
    banner(PAUSED)
}

/// Border of a panel; the focused one is highlighted so the operator knows where the arrow keys go.
pub const fn border(focused: bool) -> Style {
    if focused { Style::new().fg(Color::Cyan).add_modifier(Modifier::BOLD) } else { Style::new() }
}

/// Selected row of a list: inverted in the focused panel, only bold elsewhere.
pub const fn selected(focused: bool) -> Style {
    if focused {
        Style::new().add_modifier(Modifier::REVERSED.union(Modifier::BOLD))
    } else {
        Style::new().add_modifier(Modifier::BOLD)
    }
}

/// Colour of a session status in the recent-sessions table.
pub fn session_status(status: &str) -> Style {
    match status {
        "completed" | "recovered" => Style::new().fg(OPEN),
        "aborted" => Style::new().fg(CLOSE),
        "interrupted" => Style::new().fg(PAUSED),
        "running" => Style::new().fg(BREAK),
        _ => Style::new(),
    }
}
