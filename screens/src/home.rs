//! Home screen: pick subject, protocol and device profile; see recent sessions; answer the
//! crash-recovery question.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::{
    Block, BorderType, Borders, Cell, Clear, List, ListState, Padding, Paragraph, Row, Table, TableState,
};

use crate::layout::{centered, rows, wrap};
use crate::{FormView, HomeFocus, HomeView, ListItem, help_bar, theme};

/// Widest the recovery popup gets, so its lines stay short enough to read at a glance.
const POPUP_WIDTH: u16 = 64;
/// Shares of the top row's width; protocols get the rest for their descriptions.
const SUBJECTS_PERCENT: u16 = 20;
const DEVICES_PERCENT: u16 = 30;

pub fn draw(frame: &mut Frame, area: Rect, view: &HomeView) {
    let area = area.intersection(frame.area());
    let [title, panels, message, help] =
        Layout::vertical([Constraint::Length(1), Constraint::Min(0), Constraint::Length(1), Constraint::Length(1)])
            .areas(area);

    draw_title(frame, title, view);
    draw_panels(frame, panels, view);
    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    help_bar::draw(frame, help, &view.help);
    if let Some(prompt) = &view.recovery_prompt {
        draw_popup(frame, area, prompt);
    } else if let Some(form) = &view.form {
        draw_form(frame, area, form);
    }
}

/// The form over the panels: one line per field, the focused one marked and showing its cursor.
fn draw_form(frame: &mut Frame, area: Rect, form: &FormView) {
    let label_width = form.fields.iter().map(|f| f.label.chars().count()).max().unwrap_or(0);
    // Wide enough for the longest hint where the terminal has room (border, padding, marker,
    // the label's column, the value's cursor); never narrower than the popup's usual width.
    let widest = form
        .fields
        .iter()
        .map(|f| 2 + label_width + 2 + f.value.chars().count() + 1 + 2 + f.hint.chars().count() + 4)
        .max()
        .unwrap_or(0);
    let width = rows(widest).clamp(POPUP_WIDTH, area.width.saturating_sub(4).max(POPUP_WIDTH)).min(area.width);
    let mut lines: Vec<Line> = Vec::new();
    for (i, f) in form.fields.iter().enumerate() {
        let focused = i == form.focused;
        let cursor = if focused { "▏" } else { "" };
        lines.push(Line::from(vec![
            Span::styled(if focused { "> " } else { "  " }, theme::TITLE),
            Span::raw(format!("{:<label_width$}  ", f.label)),
            Span::styled(format!("{}{cursor}", f.value), if focused { theme::selected(true) } else { Style::new() }),
            Span::styled(format!("  {}", f.hint), theme::DIM),
        ]));
    }
    if let Some(e) = &form.error {
        lines.push(Line::raw(""));
        lines.extend(wrap(e, width.saturating_sub(4)).into_iter().map(|l| Line::styled(l, theme::paused())));
    }
    let popup = centered(area, width, rows(lines.len()).saturating_add(2));
    let block = Block::bordered()
        .border_style(theme::border(true))
        .title(Span::styled(format!(" {} ", form.title), theme::TITLE))
        .padding(Padding::horizontal(1));
    frame.render_widget(Clear, popup);
    frame.render_widget(Paragraph::new(lines).block(block), popup);
}

fn draw_title(frame: &mut Frame, area: Rect, view: &HomeView) {
    let line = Line::from(vec![
        Span::styled(" orthotact", theme::TITLE),
        Span::raw(" · operator console · "),
        Span::styled("data: ", theme::DIM),
        Span::raw(view.data_dir.as_str()),
        Span::styled(" · operator: ", theme::DIM),
        Span::raw(view.operator.as_str()),
    ]);
    frame.render_widget(Paragraph::new(line), area);
}

/// Subjects, protocols and device profiles side by side, in `HomeFocus` order; recent
/// sessions below at full width, since their table needs the columns.
fn draw_panels(frame: &mut Frame, area: Rect, view: &HomeView) {
    // The detail pane takes what its text needs (borders included), up to DETAIL_ROWS lines.
    let detail_text = view.detail.as_ref().map(|d| wrap(&d.text, area.width.saturating_sub(4))).unwrap_or_default();
    let detail_rows = if view.detail.is_some() { rows(detail_text.len().clamp(1, DETAIL_ROWS)) + 2 } else { 0 };
    let [top, detail, sessions] =
        Layout::vertical([Constraint::Fill(1), Constraint::Length(detail_rows), Constraint::Fill(1)]).areas(area);
    if let Some(d) = &view.detail {
        draw_detail(frame, detail, &d.title, detail_text);
    }
    let [subjects, protocols, devices] = Layout::horizontal([
        Constraint::Percentage(SUBJECTS_PERCENT),
        Constraint::Fill(1),
        Constraint::Percentage(DEVICES_PERCENT),
    ])
    .areas(top);

    let focused = |panel| view.focus == panel;
    let picks = [
        Pick {
            title: "Subjects",
            items: view.subjects.iter().map(|s| Text::raw(s.as_str())).collect(),
            selected: view.selected_subject,
            focused: focused(HomeFocus::Subject),
        },
        Pick {
            title: "Protocols",
            items: described(&view.protocols, protocols),
            selected: view.selected_protocol,
            focused: focused(HomeFocus::Protocol),
        },
        Pick {
            title: "Device profiles",
            items: described(&view.devices, devices),
            selected: view.selected_device,
            focused: focused(HomeFocus::Devices),
        },
    ];
    for (pick, area) in picks.into_iter().zip([subjects, protocols, devices]) {
        draw_list(frame, area, pick);
    }
    draw_sessions(frame, sessions, view, focused(HomeFocus::Sessions));
}

/// Most lines the detail pane shows; a longer text ends in `…`.
const DETAIL_ROWS: usize = 4;

fn draw_detail(frame: &mut Frame, area: Rect, title: &str, mut text: Vec<String>) {
    if text.len() > DETAIL_ROWS {
        text.truncate(DETAIL_ROWS);
        text[DETAIL_ROWS - 1].push_str(" …");
    }
    let block = Block::bordered()
        .border_style(theme::border(false))
        .title(Span::styled(format!(" {title} "), theme::TITLE))
        .padding(Padding::horizontal(1));
    let lines: Vec<Line> = text.into_iter().map(Line::from).collect();
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// One of the pick lists.
struct Pick<'a> {
    title: &'static str,
    items: Vec<Text<'a>>,
    selected: usize,
    focused: bool,
}

/// `name  description`, the description dimmed so the names line up as the thing to read.
/// Where every item's whole text fits the panel (a tall terminal), each wraps onto the lines it
/// needs; otherwise each keeps one line, cut at the border.
fn described(items: &[ListItem], area: Rect) -> Vec<Text<'_>> {
    // Two columns of border, two of the selection marker, one for the second space after the
    // name (wrapping joins words with one).
    let width = area.width.saturating_sub(5);
    let room = usize::from(area.height.saturating_sub(2));
    let wrapped: Vec<Vec<String>> =
        items.iter().map(|item| wrap(&format!("{}  {}", item.name, item.description), width)).collect();
    let fits = wrapped.iter().map(Vec::len).sum::<usize>() <= room;
    items
        .iter()
        .zip(wrapped)
        .map(|(item, lines)| {
            let name = Span::raw(item.name.as_str());
            match lines.split_first() {
                Some((first, rest)) if fits && first.starts_with(&item.name) => {
                    let mut text = Text::from(Line::from(vec![
                        name,
                        Span::raw(" "),
                        Span::styled(first[item.name.len()..].to_owned(), theme::DIM),
                    ]));
                    text.extend(rest.iter().map(|l| Line::styled(l.clone(), theme::DIM)));
                    text
                }
                _ => Text::from(Line::from(vec![
                    name,
                    Span::raw("  "),
                    Span::styled(item.description.as_str(), theme::DIM),
                ])),
            }
        })
        .collect()
}

/// A titled panel; the focused one gets a thick, coloured border (thick so it also shows in
/// plain-text snapshots and on monochrome terminals).
fn panel(title: &str, focused: bool) -> Block<'_> {
    let border_type = if focused { BorderType::Thick } else { BorderType::Plain };
    Block::new()
        .borders(Borders::ALL)
        .border_type(border_type)
        .border_style(theme::border(focused))
        .title(Span::styled(format!(" {title} "), theme::TITLE))
}

/// The selected row clamped to the list, `None` for an empty list.
fn selection(selected: usize, len: usize) -> Option<usize> {
    (len > 0).then(|| selected.min(len - 1))
}

fn draw_list(frame: &mut Frame, area: Rect, pick: Pick) {
    let block = panel(pick.title, pick.focused);
    if pick.items.is_empty() {
        frame.render_widget(placeholder().block(block), area);
        return;
    }
    let mut state = ListState::default().with_selected(selection(pick.selected, pick.items.len()));
    let list = List::new(pick.items).block(block).highlight_symbol("> ").highlight_style(theme::selected(pick.focused));
    frame.render_stateful_widget(list, area, &mut state);
}

fn draw_sessions(frame: &mut Frame, area: Rect, view: &HomeView, focused: bool) {
    let sessions = &view.recent_sessions;
    let title = match &view.session_filter {
        Some((text, true)) => format!("Recent sessions · filter: {text}▏"),
        Some((text, false)) => format!("Recent sessions · filter: {text} (/ changes, esc clears)"),
        None => "Recent sessions".into(),
    };
    let block = panel(&title, focused);
    if sessions.is_empty() {
        frame.render_widget(placeholder().block(block), area);
        return;
    }
    let header = Row::new(["id", "protocol", "status", "started", "recordings"]).style(theme::DIM);
    let body = sessions.iter().map(|s| {
        let status = Span::styled(s.status.as_str(), theme::session_status(&s.status));
        Row::new([
            Cell::from(s.id.as_str()),
            Cell::from(s.protocol.as_str()),
            Cell::from(status),
            Cell::from(s.started.as_str()),
            Cell::from(Line::from(s.recordings.to_string()).right_aligned()),
        ])
    });
    // Ids are what the operator types to resume or inspect a session, so they are never cut;
    // the protocol name takes whatever is left.
    let id_width = sessions.iter().map(|s| Span::raw(s.id.as_str()).width()).max().unwrap_or(0);
    let widths = [
        Constraint::Length(rows(id_width.max(2))),
        Constraint::Fill(1),
        Constraint::Length(11),
        Constraint::Length(16),
        Constraint::Length(10),
    ];
    let table = Table::new(body, widths)
        .header(header)
        .block(block)
        .highlight_symbol("> ")
        .row_highlight_style(theme::selected(focused));
    let selected = selection(view.selected_session, sessions.len());
    let mut state = TableState::default().with_selected(selected);
    frame.render_stateful_widget(table, area, &mut state);
}

fn placeholder() -> Paragraph<'static> {
    Paragraph::new(Span::styled(" (none)", theme::DIM))
}

/// The recovery question over everything else, so it cannot be missed at start-up.
fn draw_popup(frame: &mut Frame, area: Rect, prompt: &str) {
    let width = POPUP_WIDTH.min(area.width);
    // Two columns of border and two of padding.
    let text = wrap(prompt, width.saturating_sub(4));
    let popup = centered(area, width, rows(text.len()).saturating_add(2));
    let block = Block::bordered()
        .border_style(theme::paused())
        .title(Span::styled(" Recovery ", theme::paused()))
        .padding(Padding::horizontal(1));
    let lines: Vec<Line> = text.into_iter().map(Line::from).collect();
    frame.render_widget(Clear, popup);
    frame.render_widget(Paragraph::new(lines).block(block), popup);
}
