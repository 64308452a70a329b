//! Small layout helpers shared by the screens.

use ratatui::layout::Rect;
use ratatui::text::Span;

/// Greedy word wrap to `width` columns; words longer than a line are cut. Done here rather than
/// with `Paragraph::wrap` because popups and the prompt need the line count to size and centre
/// themselves before drawing.
pub(crate) fn wrap(text: &str, width: u16) -> Vec<String> {
    let width = usize::from(width.max(1));
    let mut out = Vec::new();
    for paragraph in text.lines() {
        let mut line = String::new();
        for word in paragraph.split_whitespace() {
            for piece in chunks(word, width) {
                let needed = cols(&line) + usize::from(!line.is_empty()) + cols(&piece);
                if !line.is_empty() && needed > width {
                    out.push(std::mem::take(&mut line));
                }
                if !line.is_empty() {
                    line.push(' ');
                }
                line.push_str(&piece);
            }
        }
        out.push(line);
    }
    out
}

/// A word cut into pieces of at most `width` columns.
fn chunks(word: &str, width: usize) -> Vec<String> {
    let chars: Vec<char> = word.chars().collect();
    chars.chunks(width).map(|c| c.iter().collect()).collect()
}

fn cols(s: &str) -> usize {
    Span::raw(s).width()
}

/// A `width` × `height` rectangle in the middle of `area`, clipped to it.
pub(crate) fn centered(area: Rect, width: u16, height: u16) -> Rect {
    let width = width.min(area.width);
    let height = height.min(area.height);
    Rect::new(area.x + (area.width - width) / 2, area.y + (area.height - height) / 2, width, height)
}

/// Rows handed out in priority order: what the operator must see gets its rows first, and
/// whatever is left when the terminal is short simply gets fewer (possibly none).
pub(crate) struct Budget {
    left: u16,
}

impl Budget {
    pub(crate) fn new(rows: u16) -> Self {
        Self { left: rows }
    }

    /// Up to `want` rows, fewer when the budget runs out.
    pub(crate) fn take(&mut self, want: u16) -> u16 {
        let granted = want.min(self.left);
        self.left -= granted;
        granted
    }

    pub(crate) fn rest(&mut self) -> u16 {
        self.take(self.left)
    }
}

/// Rectangles of the given heights stacked from the top of `area`; the heights must fit (they
/// come from a [`Budget`] of `area.height`).
pub(crate) fn stack<const N: usize>(area: Rect, heights: [u16; N]) -> [Rect; N] {
    let mut y = area.y;
    heights.map(|height| {
        let rect = Rect { y, height, ..area };
        y += height;
        rect
    })
}

/// `u16` from a count, saturating (row counts of a few lists never come near the limit).
pub(crate) fn rows(n: usize) -> u16 {
    u16::try_from(n).unwrap_or(u16::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_on_words_and_cuts_long_ones() {
        assert_eq!(wrap("place the arm off the table", 10), ["place the", "arm off", "the table"]);
        assert_eq!(wrap("abcdefghijkl", 5), ["abcde", "fghij", "kl"]);
        assert_eq!(wrap("", 5), Vec::<String>::new());
    }

    #[test]
    fn budget_grants_in_order_until_empty() {
        let mut budget = Budget::new(5);
        assert_eq!([budget.take(1), budget.take(3), budget.take(3), budget.rest()], [1, 3, 1, 0]);
    }

    #[test]
    fn stacks_top_down() {
        let area = Rect::new(1, 2, 4, 10);
        assert_eq!(stack(area, [1, 0, 3]), [Rect::new(1, 2, 4, 1), Rect::new(1, 3, 4, 0), Rect::new(1, 3, 4, 3)]);
    }

    #[test]
    fn centred_rect_is_clipped() {
        assert_eq!(centered(Rect::new(2, 2, 10, 4), 20, 2), Rect::new(2, 3, 10, 2));
    }
}
