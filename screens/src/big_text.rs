//! A hand-rolled block font, five rows high, for the cue an occupational therapist reads aloud
//! from across the table.
//!
//! Only what cues and phase banners need is drawn: A–Z, 0–9, space, `- : ! . ?`. Lower case is
//! shown as upper case and any other character as `?`, so an unexpected label is visibly wrong
//! rather than silently missing.

use ratatui::buffer::Buffer;
use ratatui::layout::{Alignment, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Paragraph, Widget};

/// Rows of every glyph.
pub const HEIGHT: u16 = 5;
/// The cell a set pixel is drawn with.
pub const FILL: char = '█';
/// Blank columns between two glyphs.
const GAP: usize = 1;

/// Pixel rows of one glyph, `#` for set; every row of a glyph has the same width.
type Glyph = [&'static str; HEIGHT as usize];

#[rustfmt::skip]
fn glyph(c: char) -> Glyph {
    match c.to_ascii_uppercase() {
        'A' => [" ### ", "#   #", "#####", "#   #", "#   #"],
        'B' => ["#### ", "#   #", "#### ", "#   #", "#### "],
        'C' => [" ####", "#    ", "#    ", "#    ", " ####"],
        'D' => ["#### ", "#   #", "#   #", "#   #", "#### "],
        'E' => ["#####", "#    ", "#### ", "#    ", "#####"],
        'F' => ["#####", "#    ", "#### ", "#    ", "#    "],
        'G' => [" ####", "#    ", "#  ##", "#   #", " ####"],
        'H' => ["#   #", "#   #", "#####", "#   #", "#   #"],
        'I' => ["#####", "  #  ", "  #  ", "  #  ", "#####"],
        'J' => ["#####", "   # ", "   # ", "#  # ", " ##  "],
        'K' => ["#   #", "#  # ", "###  ", "#  # ", "#   #"],
        'L' => ["#    ", "#    ", "#    ", "#    ", "#####"],
        'M' => ["#   #", "## ##", "# # #", "#   #", "#   #"],
        'N' => ["#   #", "##  #", "# # #", "#  ##", "#   #"],
        'O' => [" ### ", "#   #", "#   #", "#   #", " ### "],
        'P' => ["#### ", "#   #", "#### ", "#    ", "#    "],
        'Q' => [" ### ", "#   #", "# # #", "#  # ", " ## #"],
        'R' => ["#### ", "#   #", "#### ", "#  # ", "#   #"],
        'S' => [" ####", "#    ", " ### ", "    #", "#### "],
        'T' => ["#####", "  #  ", "  #  ", "  #  ", "  #  "],
        'U' => ["#   #", "#   #", "#   #", "#   #", " ### "],
        'V' => ["#   #", "#   #", "#   #", " # # ", "  #  "],
        'W' => ["#   #", "#   #", "# # #", "## ##", "#   #"],
        'X' => ["#   #", " # # ", "  #  ", " # # ", "#   #"],
        'Y' => ["#   #", " # # ", "  #  ", "  #  ", "  #  "],
        'Z' => ["#####", "   # ", "  #  ", " #   ", "#####"],
        '0' => [" ### ", "#  ##", "# # #", "##  #", " ### "],
        '1' => ["  #  ", " ##  ", "  #  ", "  #  ", " ### "],
        '2' => ["#### ", "    #", " ### ", "#    ", "#####"],
        '3' => ["#### ", "    #", " ### ", "    #", "#### "],
        '4' => ["#   #", "#   #", "#####", "    #", "    #"],
        '5' => ["#####", "#    ", "#### ", "    #", "#### "],
        '6' => [" ### ", "#    ", "#### ", "#   #", " ### "],
        '7' => ["#####", "    #", "   # ", "  #  ", "  #  "],
        '8' => [" ### ", "#   #", " ### ", "#   #", " ### "],
        '9' => [" ### ", "#   #", " ####", "    #", " ### "],
        ' ' => ["   ", "   ", "   ", "   ", "   "],
        '-' => ["   ", "   ", "###", "   ", "   "],
        ':' => [" ", "#", " ", "#", " "],
        '!' => ["#", "#", "#", " ", "#"],
        '.' => [" ", " ", " ", " ", "#"],
        _ => ["#### ", "    #", "  ## ", "     ", "  #  "],
    }
}

/// The text in block letters: [`HEIGHT`] rows of equal width (trailing blanks kept, so centring
/// each row keeps the columns aligned).
pub fn lines(text: &str) -> Vec<String> {
    (0..HEIGHT as usize)
        .map(|row| {
            let pieces: Vec<&str> = text.chars().map(|c| glyph(c)[row]).collect();
            pieces.join(&" ".repeat(GAP)).replace('#', &FILL.to_string())
        })
        .collect()
}

/// Columns the text takes in block letters.
pub fn width(text: &str) -> u16 {
    let glyphs: usize = text.chars().map(|c| glyph(c)[0].len()).sum();
    let gaps = text.chars().count().saturating_sub(1) * GAP;
    u16::try_from(glyphs + gaps).unwrap_or(u16::MAX)
}

/// Whether the text fits an area in block letters.
pub fn fits(text: &str, area: Rect) -> bool {
    area.height >= HEIGHT && area.width >= width(text)
}

/// Text in block letters, centred in its area; plain bold text when the area is too small.
#[derive(Debug, Clone, Default)]
pub struct BigText<'a> {
    text: &'a str,
    style: Style,
}

impl<'a> BigText<'a> {
    pub fn new(text: &'a str) -> Self {
        Self { text, style: Style::new() }
    }

    pub fn style(mut self, style: impl Into<Style>) -> Self {
        self.style = style.into();
        self
    }
}

impl Widget for BigText<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let (rows, height): (Vec<Line>, u16) = if fits(self.text, area) {
            (lines(self.text).into_iter().map(Line::from).collect(), HEIGHT)
        } else {
            let style = self.style.add_modifier(Modifier::BOLD);
            (vec![Line::styled(self.text.to_uppercase(), style)], 1)
        };
        Paragraph::new(rows).style(self.style).alignment(Alignment::Center).render(vertical_middle(area, height), buf);
    }
}

/// The `height` rows in the middle of `area` (all of it when it is shorter).
fn vertical_middle(area: Rect, height: u16) -> Rect {
    let height = height.min(area.height);
    Rect { y: area.y + (area.height - height) / 2, height, ..area }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_glyph_has_rows_of_equal_width() {
        let all = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 -:!.?";
        for c in all.chars() {
            let g = glyph(c);
            assert!(g.iter().all(|row| row.len() == g[0].len()), "glyph {c:?}");
        }
        let rows = lines(all);
        assert!(rows.iter().all(|r| r.chars().count() == usize::from(width(all))));
    }

    #[test]
    fn lower_case_is_upper_case() {
        assert_eq!(lines("open"), lines("OPEN"));
    }

    #[test]
    fn open_in_block_letters() {
        insta::assert_snapshot!(lines("OPEN").join("\n"));
    }

    #[test]
    fn empty_text_is_blank_rows() {
        assert_eq!(lines(""), vec![String::new(); HEIGHT as usize]);
        assert_eq!(width(""), 0);
    }

    #[test]
    fn falls_back_to_plain_text_when_narrow() {
        let area = Rect::new(0, 0, 10, 5);
        let mut buf = Buffer::empty(area);
        BigText::new("close").render(area, &mut buf);
        let middle: String = (0..10).map(|x| buf[(x, 2)].symbol().to_string()).collect();
        assert_eq!(middle.trim(), "CLOSE");
        assert_eq!(buf[(4, 2)].modifier, Modifier::BOLD);
    }
}
