//! The trials home: a new run's settings on the left (each with its choices and what it means),
//! the background run's progress below them, and on the right the stored runs and the
//! paper-style table over them.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::{Block, Cell, Gauge, Paragraph, Row, Table, TableState, Wrap};

use crate::layout::{Budget, stack};
use crate::{KeyHint, help_bar, theme};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrialsFocus {
    #[default]
    Settings,
    Runs,
}

/// One setting of the new run: `method  ‹ edge-follower ›`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SettingRow {
    pub label: String,
    pub value: String,
    /// Greyed out: the chosen method does not use it.
    pub unused: bool,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct StoredRun {
    pub id: String,
    pub status: String,
    pub method: String,
    pub discriminator: String,
    /// `0.5 %`
    pub noise: String,
    /// `120/1000`
    pub episodes: String,
}

/// A row of the paper-style table.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResultRow {
    pub method: String,
    pub discriminator: String,
    pub noise: String,
    pub episodes: String,
    /// Mean and standard deviation of the actions.
    pub actions: (String, String),
    pub success: String,
    /// The success rate's 95 % interval (`0.09–0.91`), shown where there is room.
    pub interval: String,
    /// The paper's actions and success, or `—`.
    pub paper: (String, String),
}

/// The run in the background.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JobLine {
    pub title: String,
    pub fraction: f64,
    pub what: String,
    /// `about 3 min left`
    pub left: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrialsHomeView {
    pub title: String,
    pub settings: Vec<SettingRow>,
    pub selected_setting: usize,
    /// What the selected setting's value means, in full.
    pub about: String,
    pub runs: Vec<StoredRun>,
    pub selected_run: usize,
    pub results: Vec<ResultRow>,
    pub focus: TrialsFocus,
    pub job: Option<JobLine>,
    pub data_dir: String,
    pub message: Option<String>,
    pub help: Vec<KeyHint>,
}

/// Columns from which the tables show the discriminator and the noise of each run.
const WIDE: u16 = 70;

pub fn draw(frame: &mut Frame, area: Rect, view: &TrialsHomeView) {
    let area = area.intersection(frame.area());
    let mut budget = Budget::new(area.height);
    let help = budget.take(1);
    let title = budget.take(1);
    let message = budget.take(1);
    let body = budget.rest();
    let [title, body, message, help] = stack(area, [title, body, message, help]);
    let head = Line::from(vec![
        Span::styled(format!(" {}", view.title), theme::TITLE),
        Span::styled(format!("   runs in {}", view.data_dir), theme::DIM),
    ]);
    frame.render_widget(Paragraph::new(head), title);
    let left_width = (area.width * 2 / 5).clamp(34.min(area.width), 46);
    let [left, right] = Layout::horizontal([Constraint::Length(left_width), Constraint::Fill(1)]).areas(body);
    draw_left(frame, left, view);
    let [runs, results] = Layout::vertical([Constraint::Fill(1), Constraint::Fill(1)]).areas(right);
    draw_runs(frame, runs, view);
    draw_results(frame, results, view);
    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    help_bar::draw(frame, help, &view.help);
}

fn draw_left(frame: &mut Frame, area: Rect, view: &TrialsHomeView) {
    let mut budget = Budget::new(area.height);
    let settings = budget.take(view.settings.len() as u16 + 2);
    let job = budget.take(if view.job.is_some() { 4 } else { 0 });
    let about = budget.rest();
    let [settings, job, about] = stack(area, [settings, job, about]);
    let focused = view.focus == TrialsFocus::Settings;
    let block = Block::bordered().border_style(theme::border(focused)).title(Span::styled(" New run ", theme::TITLE));
    let label_width = view.settings.iter().map(|s| s.label.chars().count()).max().unwrap_or(0);
    let lines: Vec<Line> = view
        .settings
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let selected = i == view.selected_setting;
            let value = if selected && focused { format!("‹ {} ›", s.value) } else { format!("  {}", s.value) };
            let style = if s.unused { theme::DIM } else { theme::selected(selected && focused) };
            Line::from(vec![
                Span::styled(format!("{}{:<label_width$} ", if selected { ">" } else { " " }, s.label), theme::DIM),
                Span::styled(value, style),
            ])
        })
        .collect();
    frame.render_widget(Paragraph::new(lines).block(block), settings);
    if let Some(j) = &view.job {
        let block = Block::bordered().title(Span::styled(format!(" {} ", j.title), theme::TITLE));
        let inner = block.inner(job);
        frame.render_widget(block, job);
        let [gauge, what] = Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(inner);
        let label = match &j.left {
            Some(left) => format!("{:.0} % · {left}", j.fraction * 100.0),
            None => format!("{:.0} %", j.fraction * 100.0),
        };
        frame.render_widget(
            Gauge::default().gauge_style(theme::GAUGE).ratio(j.fraction.clamp(0.0, 1.0)).label(label),
            gauge,
        );
        frame.render_widget(Paragraph::new(Span::styled(j.what.as_str(), theme::DIM)), what);
    }
    let block = Block::bordered().title(Span::styled(" About ", theme::TITLE));
    frame.render_widget(Paragraph::new(view.about.as_str()).block(block).wrap(Wrap { trim: true }), about);
}

fn draw_runs(frame: &mut Frame, area: Rect, view: &TrialsHomeView) {
    let focused = view.focus == TrialsFocus::Runs;
    let block =
        Block::bordered().border_style(theme::border(focused)).title(Span::styled(" Stored runs ", theme::TITLE));
    if view.runs.is_empty() {
        let text = Span::styled(" (none yet: choose the settings and start one)", theme::DIM);
        frame.render_widget(Paragraph::new(text).block(block), area);
        return;
    }
    let wide = area.width >= WIDE;
    let mut header = vec!["run", "status", "method"];
    let method = if wide { Constraint::Length(18) } else { Constraint::Fill(1) };
    let mut widths = vec![Constraint::Length(12), Constraint::Length(9), method];
    if wide {
        header.extend(["discriminator", "noise"]);
        widths.extend([Constraint::Fill(1), Constraint::Length(6)]);
    }
    header.push("episodes");
    widths.push(Constraint::Length(9));
    let rows = view.runs.iter().map(|r| {
        let mut cells = vec![Cell::from(r.id.as_str()), Cell::from(r.status.as_str()), Cell::from(r.method.as_str())];
        if wide {
            cells.extend([Cell::from(r.discriminator.as_str()), Cell::from(r.noise.as_str())]);
        }
        cells.push(Cell::from(Line::from(r.episodes.as_str()).right_aligned()));
        let style = if r.status == "completed" { Style::new() } else { theme::DIM };
        Row::new(cells).style(style)
    });
    let table = Table::new(rows, widths)
        .header(Row::new(header).style(theme::DIM))
        .block(block)
        .highlight_symbol("> ")
        .row_highlight_style(theme::selected(focused));
    let selected = focused.then_some(view.selected_run.min(view.runs.len() - 1));
    frame.render_stateful_widget(table, area, &mut TableState::default().with_selected(selected));
}

fn draw_results(frame: &mut Frame, area: Rect, view: &TrialsHomeView) {
    let block = Block::bordered().title(Span::styled(" Results beside the paper ", theme::TITLE));
    if view.results.is_empty() {
        frame.render_widget(Paragraph::new(Span::styled(" (no episodes yet)", theme::DIM)).block(block), area);
        return;
    }
    // Narrow: the means alone, the success with its interval under it, and the paper's success.
    let wide = area.width >= WIDE;
    let ci = area.width >= WIDE + 20;
    let (header, widths): (Vec<&str>, Vec<Constraint>) = if wide {
        let mut header = vec!["method", "discriminator", "noise", "n", "actions", "success", "paper"];
        let mut widths = vec![18, 0, 6, 5, 11, 7, 11];
        // The success's interval where the discriminator keeps its room.
        if ci {
            header.insert(6, "95 % CI");
            widths.insert(6, 9);
        }
        (header, widths.into_iter().map(|w| if w == 0 { Constraint::Fill(1) } else { Constraint::Length(w) }).collect())
    } else {
        let header = vec!["method", "noise", "acts", "success", "paper"];
        (
            header,
            vec![
                Constraint::Fill(1),
                Constraint::Length(5),
                Constraint::Length(5),
                Constraint::Length(9),
                Constraint::Length(5),
            ],
        )
    };
    let right = |text: String| Cell::from(Line::from(text).right_aligned());
    let rows = view.results.iter().map(|r| {
        let mut cells = vec![Cell::from(r.method.as_str())];
        if wide {
            cells.extend([
                Cell::from(r.discriminator.as_str()),
                Cell::from(r.noise.as_str()),
                right(r.episodes.clone()),
                right(format!("{} ± {}", r.actions.0, r.actions.1)),
                right(r.success.clone()),
            ]);
            if ci {
                cells.push(Cell::from(Span::styled(r.interval.as_str(), theme::DIM)));
            }
            cells.push(Cell::from(Span::styled(format!("{} · {}", r.paper.0, r.paper.1), theme::DIM)));
        } else {
            // A small run's success is read with its uncertainty, even where there is no room
            // for a column of it.
            let success = vec![
                Line::from(r.success.clone()).right_aligned(),
                Line::from(Span::styled(r.interval.clone(), theme::DIM)).right_aligned(),
            ];
            cells.extend([
                Cell::from(r.noise.as_str()),
                right(r.actions.0.clone()),
                Cell::from(Text::from(success)),
                Cell::from(Span::styled(r.paper.1.as_str(), theme::DIM)),
            ]);
        }
        Row::new(cells).height(if wide { 1 } else { 2 })
    });
    frame.render_widget(Table::new(rows, widths).header(Row::new(header).style(theme::DIM)).block(block), area);
}
