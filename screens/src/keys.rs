//! The `?` overlay: every key of the current screen, with what it does, over the screen.

use crate::KeyHint;
use crate::layout::{centered, rows};
use crate::theme;
use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::text::Span;
use ratatui::widgets::{Block, Clear, Padding, Row, Table};

/// The keys of one screen: `keys` joins the keys of one action (`↑ k`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeysView {
    /// The screen's name (`home`, `collect`, …).
    pub screen: String,
    pub keys: Vec<KeyHint>,
}

pub fn draw(frame: &mut Frame, area: Rect, view: &KeysView) {
    let key_width = view.keys.iter().map(|k| k.key.chars().count()).max().unwrap_or(3) as u16;
    let label_width = view.keys.iter().map(|k| k.label.chars().count()).max().unwrap_or(10) as u16;
    let title = format!(" Keys: {} (any key closes) ", view.screen);
    let width = (key_width + label_width + 6).max(title.chars().count() as u16 + 2).min(area.width);
    let popup = centered(area, width, rows(view.keys.len()).saturating_add(2).min(area.height));
    let table = Table::new(
        view.keys.iter().map(|k| Row::new([Span::styled(k.key.as_str(), theme::KEY), Span::raw(k.label.as_str())])),
        [Constraint::Length(key_width), Constraint::Fill(1)],
    )
    .column_spacing(2)
    .block(
        Block::bordered()
            .border_style(theme::border(true))
            .title(Span::styled(title, theme::TITLE))
            .padding(Padding::horizontal(1)),
    );
    frame.render_widget(Clear, popup);
    frame.render_widget(table, popup);
}
