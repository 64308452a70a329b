//! The one-line list of keys the operator can press now.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::KeyHint;
use crate::theme;

/// Draws ` p pause  r redo  … ` with each key highlighted, in the order given; a list too long
/// for the area is cut at the right edge.
pub fn draw(frame: &mut Frame, area: Rect, keys: &[KeyHint]) {
    frame.render_widget(Paragraph::new(line(keys)), area);
}

/// The help bar as a line, for screens that compose it with something else.
pub fn line(keys: &[KeyHint]) -> Line<'_> {
    let mut spans = vec![Span::raw(" ")];
    for (i, hint) in keys.iter().enumerate() {
        if i > 0 {
            spans.push(Span::raw("  "));
        }
        spans.push(Span::styled(hint.key.as_str(), theme::KEY));
        spans.push(Span::raw(format!(" {}", hint.label)));
    }
    Line::from(spans)
}
