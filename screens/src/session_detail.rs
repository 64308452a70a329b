//! One stored session: its facts and evaluated iterations on top, the recordings (with why an
//! attempt was set aside) or the session's events in the middle, the selected recording's channels and the session's
//! notes and faults below; the export chooser over everything when it is open.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Block, Cell, Clear, List, ListState, Padding, Paragraph, Row, Sparkline, Table, TableState, Wrap,
};

use crate::layout::{centered, rows};
use crate::{SessionDetailView, help_bar, theme};

/// Rows of the facts and metrics panels (borders included).
const TOP_HEIGHT: u16 = 7;
/// Columns from which the recordings table has room for the samples per label.
const WIDE: u16 = 110;

pub fn draw(frame: &mut Frame, area: Rect, view: &SessionDetailView) {
    let area = area.intersection(frame.area());
    // Room for the confusion matrix under the iterations, when there is one.
    // (One more row for an iteration's line that wraps.)
    let top_rows = (view.metrics.len() as u16).saturating_add(3).clamp(TOP_HEIGHT, TOP_HEIGHT + 4);
    // The recordings take the rows they need (a header and borders), at most two thirds of the
    // middle; the channels, notes and faults below get the rest. The events fill two thirds.
    let middle = area.height.saturating_sub(top_rows + 3);
    let table_rows = match &view.events {
        Some(_) => middle * 2 / 3,
        // Not `clamp`: on a short terminal its floor would pass its ceiling.
        None => (rows(view.recordings.len()).saturating_add(3)).min(middle * 2 / 3).max(middle.min(5)),
    };
    let [title, top, table, bottom, message, help] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(top_rows),
        Constraint::Length(table_rows),
        Constraint::Fill(1),
        Constraint::Length(1),
        Constraint::Length(1),
    ])
    .areas(area);
    frame.render_widget(Paragraph::new(Line::styled(format!(" {}", view.title), theme::TITLE)), title);
    let [facts, metrics] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(top);
    lines_panel(frame, facts, " Session ", &view.facts, "");
    lines_panel(frame, metrics, " Evaluated iterations ", &view.metrics, "(none evaluated)");
    match &view.events {
        Some(events) => draw_events(frame, table, events),
        None => draw_recordings(frame, table, view),
    }
    let [traces, notes] = Layout::horizontal([Constraint::Fill(1), Constraint::Fill(1)]).areas(bottom);
    draw_traces(frame, traces, &view.traces);
    // One timeline: notes and faults merged by the session time each line starts with
    // (`HH:MM:SS`, so the text orders as the times do); a stable sort keeps a note before a
    // fault of the same second.
    let mut timeline: Vec<(&str, bool)> =
        view.notes.iter().map(|n| (n.as_str(), false)).chain(view.faults.iter().map(|f| (f.as_str(), true))).collect();
    timeline.sort_by_key(|(text, _)| text.split(' ').next().unwrap_or_default().to_owned());
    let mut noted: Vec<Line> = timeline
        .into_iter()
        .map(|(text, fault)| if fault { Line::styled(text, theme::ALARM) } else { Line::raw(text) })
        .collect();
    let block = Block::bordered()
        .title(Span::styled(" Notes and faults ", theme::TITLE))
        .padding(ratatui::widgets::Padding::new(1, 0, 0, 0));
    if noted.is_empty() {
        noted.push(Line::styled("(none)", theme::DIM));
    }
    // A long note wraps rather than being cut at the border.
    frame.render_widget(Paragraph::new(noted).block(block).wrap(Wrap { trim: false }), notes);
    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    help_bar::draw(frame, help, &view.help);
    if let Some((formats, at)) = &view.chooser {
        draw_chooser(frame, area, formats, *at);
    }
}

fn lines_panel(frame: &mut Frame, area: Rect, title: &str, lines: &[String], empty: &str) {
    let mut shown: Vec<Line> = lines.iter().map(|l| Line::raw(l.as_str())).collect();
    if shown.is_empty() {
        shown.push(Line::styled(empty.to_owned(), theme::DIM));
    }
    // A column of space inside the border, for wrapped lines too.
    let block = Block::bordered()
        .title(Span::styled(title.to_owned(), theme::TITLE))
        .padding(ratatui::widgets::Padding::new(1, 0, 0, 0));
    // Not trimmed: a table's rows keep their leading spaces.
    frame.render_widget(Paragraph::new(shown).block(block).wrap(Wrap { trim: false }), area);
}

fn draw_recordings(frame: &mut Frame, area: Rect, view: &SessionDetailView) {
    let block = Block::bordered().title(Span::styled(" Recordings ", theme::TITLE));
    if view.recordings.is_empty() {
        frame.render_widget(Paragraph::new(Span::styled(" (none)", theme::DIM)).block(block), area);
        return;
    }
    // Below WIDE columns the samples per label give way, so why an attempt was set aside shows.
    let wide = area.width >= WIDE;
    let mut names = vec!["file", "condition", "length"];
    if wide {
        names.push("samples relax/open/close");
    }
    names.push("outcome");
    let header = Row::new(names).style(theme::DIM);
    let file_width = view.recordings.iter().map(|r| r.file.chars().count()).max().unwrap_or(4);
    let file_column = rows(file_width).min(area.width / 3);
    let body = view.recordings.iter().map(|r| {
        let style = if r.outcome == "completed" || r.outcome == "recovered" { Style::new() } else { theme::DIM };
        let mut cells = vec![
            Cell::from(middle_cut(&r.file, file_column as usize)),
            Cell::from(r.condition.as_str()),
            Cell::from(Line::from(r.seconds.as_str()).right_aligned()),
        ];
        if wide {
            cells.push(Cell::from(r.samples.as_str()));
        }
        cells.push(Cell::from(r.outcome.as_str()));
        Row::new(cells).style(style)
    });
    let mut widths = vec![Constraint::Length(file_column), Constraint::Length(22), Constraint::Length(6)];
    if wide {
        widths.push(Constraint::Length(24));
    }
    widths.push(Constraint::Fill(1));
    // Two spaces between columns: the length's seconds and the samples never run together.
    let table = Table::new(body, widths)
        .column_spacing(2)
        .header(header)
        .block(block)
        .highlight_symbol("> ")
        .row_highlight_style(theme::selected(true));
    let mut state = TableState::default().with_selected(Some(view.selected.min(view.recordings.len() - 1)));
    frame.render_stateful_widget(table, area, &mut state);
}

/// `text` in `width` columns: its start and its end, which tell attempts apart
/// (`discarded/arm-on-…_2_attempt1.csv`), with an ellipsis between.
fn middle_cut(text: &str, width: usize) -> String {
    let n = text.chars().count();
    if n <= width || width < 5 {
        return text.to_owned();
    }
    let tail = (width - 1) / 2;
    let head = width - 1 - tail;
    let chars: Vec<char> = text.chars().collect();
    chars[..head].iter().chain(['…'].iter()).chain(chars[n - tail..].iter()).collect()
}

fn draw_events(frame: &mut Frame, area: Rect, events: &crate::EventsView) {
    let title = match events.lines.len() {
        0 => " Events (none) ".to_owned(),
        n => format!(" Events ({} of {n}) ", events.offset.min(n - 1) + 1),
    };
    let block = Block::bordered().title(Span::styled(title, theme::TITLE));
    let mut lines = vec![Line::styled(events.counted.as_str(), theme::DIM)];
    lines.extend(events.lines.iter().skip(events.offset).map(|l| Line::raw(l.as_str())));
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// One sparkline per channel, as many as fit.
fn draw_traces(frame: &mut Frame, area: Rect, traces: &[Vec<u64>]) {
    let block = Block::bordered().title(Span::styled(" Selected recording ", theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    if traces.is_empty() {
        frame.render_widget(Paragraph::new(Span::styled("(no samples)", theme::DIM)), inner);
        return;
    }
    for (ch, data) in traces.iter().enumerate().take(usize::from(inner.height)) {
        let row = Rect { y: inner.y + rows(ch), height: 1, ..inner };
        let [label, line] = Layout::horizontal([Constraint::Length(6), Constraint::Fill(1)]).areas(row);
        frame.render_widget(Paragraph::new(Span::styled(format!("emg{ch}"), theme::DIM)), label);
        frame.render_widget(Sparkline::default().data(data).max(1000).style(theme::GAUGE), line);
    }
}

fn draw_chooser(frame: &mut Frame, area: Rect, formats: &[String], at: usize) {
    let width = formats.iter().map(|f| f.chars().count()).max().unwrap_or(10).max(24) as u16 + 6;
    let popup = centered(area, width.min(area.width), rows(formats.len()).saturating_add(2));
    let block = Block::bordered()
        .border_style(theme::border(true))
        .title(Span::styled(" Export as ", theme::TITLE))
        .padding(Padding::horizontal(1));
    let list = List::new(formats.iter().map(|f| Line::raw(f.as_str())))
        .block(block)
        .highlight_symbol("> ")
        .highlight_style(theme::selected(true));
    frame.render_widget(Clear, popup);
    frame.render_stateful_widget(list, popup, &mut ListState::default().with_selected(Some(at)));
}
