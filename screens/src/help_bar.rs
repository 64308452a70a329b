//! The one-line list of keys the operator can press now.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::KeyHint;
use crate::theme;

/// Draws ` p pause  r redo  … ` with each key highlighted, in the order given; a list too long
/// for the area keeps its kept hints and as many others, in order, as fit.
pub fn draw(frame: &mut Frame, area: Rect, keys: &[KeyHint]) {
    let shown = fit(keys, area.width as usize);
    frame.render_widget(Paragraph::new(line(&shown)), area);
}

/// The hints of `keys` a line of `width` columns shows: all when they fit; else the kept ones
/// and, in order, every other that still fits beside them.
pub fn fit(keys: &[KeyHint], width: usize) -> Vec<KeyHint> {
    let cost = |h: &KeyHint| h.key.chars().count() + h.label.chars().count() + 3;
    let total: usize = 1 + keys.iter().map(cost).sum::<usize>();
    if total <= width {
        return keys.to_vec();
    }
    let mut room = width.saturating_sub(1 + keys.iter().filter(|h| h.keep).map(cost).sum::<usize>());
    keys.iter()
        .filter(|h| {
            if h.keep {
                return true;
            }
            let fits = cost(h) <= room;
            if fits {
                room -= cost(h);
            }
            fits
        })
        .cloned()
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_narrow_bar_drops_other_hints_before_the_kept_ones() {
        let keys = vec![
            KeyHint::new("SPACE", "STOP").kept(),
            KeyHint::new("Enter", "start session"),
            KeyHint::new("Tab", "next panel"),
            KeyHint::new("a", "enrol subject"),
            KeyHint::new("?", "keys").kept(),
            KeyHint::new("q", "quit").kept(),
        ];
        assert_eq!(fit(&keys, 200), keys, "everything fits");
        let labels = |w| fit(&keys, w).into_iter().map(|h| h.label).collect::<Vec<_>>();
        assert_eq!(labels(50), ["STOP", "start session", "keys", "quit"]);
        assert_eq!(labels(45), ["STOP", "next panel", "keys", "quit"], "a later hint that fits is shown");
        assert_eq!(labels(10), ["STOP", "keys", "quit"], "kept hints stay however narrow");
    }
}
