//! The first line of every session screen — `subject · protocol · stage` on the left, the E-STOP
//! badge and the session clock on the right, so the stop stays visible whatever the screen — and
//! the alarm lines those screens show above their help bar.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::layout::rows;
use crate::theme;

pub(crate) fn draw(frame: &mut Frame, area: Rect, subject: &str, context: &str, clock: &str, emergency_stop: bool) {
    let mut right = Vec::new();
    if emergency_stop {
        right.push(Span::styled(" E-STOP ", theme::EMERGENCY));
        right.push(Span::raw(" "));
    }
    right.push(Span::styled(format!("{clock} "), theme::TITLE));
    let right = Line::from(right);
    // A column between the two, so a long stage never runs into the clock.
    let [left_area, right_area] =
        Layout::horizontal([Constraint::Fill(1), Constraint::Length(rows(right.width() + 1))]).areas(area);
    let subject = format!(" {subject}");
    let room = usize::from(left_area.width).saturating_sub(Span::raw(subject.as_str()).width());
    let context = cut(&format!(" · {context}"), room);
    let left = Line::from(vec![Span::styled(subject, theme::TITLE), Span::raw(context)]);
    frame.render_widget(Paragraph::new(left), left_area);
    frame.render_widget(Paragraph::new(right.right_aligned()), right_area);
}

/// `text` in at most `width` columns, ending in `…` when cut.
fn cut(text: &str, width: usize) -> String {
    if Span::raw(text).width() <= width {
        return text.to_owned();
    }
    let mut out = String::new();
    for c in text.chars() {
        if Span::raw(format!("{out}{c}…")).width() > width {
            break;
        }
        out.push(c);
    }
    if width > 0 {
        out.push('…');
    }
    out
}

/// As many alarms as fit, newest first, in red.
pub(crate) fn alarms(frame: &mut Frame, area: Rect, alarms: &[String]) {
    let lines: Vec<Line> =
        alarms.iter().take(area.height as usize).map(|a| Line::styled(format!(" {a}"), theme::ALARM)).collect();
    frame.render_widget(Paragraph::new(lines), area);
}
