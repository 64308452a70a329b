//! Tactile trials monitor: the occupancy grid as the finger has learnt it (two grid rows per
//! terminal row, with half blocks), the discriminator's probabilities over the objects, the
//! episode's counts, and a running table of finished episodes. Also shows a finished episode
//! being replayed.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Cell, Paragraph, Row, Table};

use crate::layout::{Budget, stack};
use crate::{KeyHint, help_bar, theme};

/// What a grid cell shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridCell {
    Unexplored,
    Free,
    Contact,
    Finger,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FinishedEpisode {
    pub index: usize,
    pub object: String,
    pub prediction: String,
    pub correct: bool,
    pub confident: bool,
    pub actions: usize,
    pub explored: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TrialsView {
    pub method: String,
    pub noise: f64,
    /// `episode 12 of 100`, or `replay of episode 7`.
    pub title: String,
    /// Row-major from the bottom row, `side × side`.
    pub grid: Vec<GridCell>,
    pub side: usize,
    pub actions: usize,
    pub max_actions: usize,
    pub explored: usize,
    /// Object names with their probabilities, in class order; the truth is marked.
    pub probabilities: Vec<(String, f32)>,
    pub truth: Option<usize>,
    pub threshold: f32,
    pub finished: Vec<FinishedEpisode>,
    /// Highlighted row of the finished table (for replay).
    pub selected: Option<usize>,
    pub success: Option<f64>,
    pub mean_actions: Option<f64>,
    pub paused: bool,
    /// Steps per tick.
    pub speed: usize,
    pub stopped: bool,
    pub message: Option<String>,
    pub help: Vec<KeyHint>,
}

fn colour(c: GridCell) -> Color {
    match c {
        GridCell::Unexplored => Color::Black,
        GridCell::Free => Color::DarkGray,
        GridCell::Contact => Color::Yellow,
        GridCell::Finger => Color::Cyan,
    }
}

pub fn draw(frame: &mut Frame, area: Rect, view: &TrialsView) {
    let area = area.intersection(frame.area());
    let mut budget = Budget::new(area.height);
    let help = budget.take(1);
    let header = budget.take(1);
    let message = budget.take(1);
    let body = budget.rest();
    let [header, body, message, help] = stack(area, [header, body, message, help]);

    let state = if view.stopped {
        Span::styled(" STOPPED ", theme::EMERGENCY)
    } else if view.paused {
        Span::styled(" paused ", theme::paused())
    } else {
        Span::styled(format!(" ×{} ", view.speed), theme::DIM)
    };
    frame.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled(format!(" {} ", view.method), theme::TITLE),
            Span::raw(format!("· noise {:.1} % · {} ", view.noise * 100.0, view.title)),
            state,
        ])),
        header,
    );

    // The grid takes side + 2 columns and side / 2 + 2 rows; the rest goes to the panels.
    let grid_w = (view.side as u16 + 2).min(body.width);
    let [grid_area, side_area] = Layout::horizontal([Constraint::Length(grid_w), Constraint::Fill(1)]).areas(body);
    draw_grid(frame, grid_area, view);
    let probs_h = (view.probabilities.len() as u16 + 4).min(side_area.height / 2 + 2);
    let [probs, table] = Layout::vertical([Constraint::Length(probs_h), Constraint::Fill(1)]).areas(side_area);
    draw_probabilities(frame, probs, view);
    draw_finished(frame, table, view);

    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    help_bar::draw(frame, help, &view.help);
}

fn draw_grid(frame: &mut Frame, area: Rect, view: &TrialsView) {
    let block = Block::bordered().title(Line::styled(" grid ", theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let side = view.side;
    let at = |i: usize, j: usize| view.grid.get(j * side + i).copied().unwrap_or(GridCell::Unexplored);
    let rows = (side.div_ceil(2)).min(inner.height as usize);
    let lines: Vec<Line> = (0..rows)
        .map(|r| {
            // Terminal row r shows grid rows top-down: upper half j = side-1-2r, lower j-1.
            let upper = side - 1 - 2 * r;
            let spans: Vec<Span> = (0..side.min(inner.width as usize))
                .map(|i| {
                    let top = at(i, upper);
                    let bottom = if upper > 0 { at(i, upper - 1) } else { GridCell::Unexplored };
                    Span::styled("▀", Style::new().fg(colour(top)).bg(colour(bottom)))
                })
                .collect();
            Line::from(spans)
        })
        .collect();
    frame.render_widget(Paragraph::new(lines), inner);
}

fn draw_probabilities(frame: &mut Frame, area: Rect, view: &TrialsView) {
    let block = Block::bordered().title(Line::styled(
        format!(
            " discriminator · stops at {:.0} % · actions {} / {} · explored {} ",
            view.threshold * 100.0,
            view.actions,
            view.max_actions,
            view.explored
        ),
        theme::TITLE,
    ));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let width = inner.width.saturating_sub(16) as f32;
    let lines: Vec<Line> = view
        .probabilities
        .iter()
        .enumerate()
        .take(inner.height as usize)
        .map(|(k, (name, p))| {
            let n = (p.clamp(0.0, 1.0) * width).round() as usize;
            let style = if *p >= view.threshold { theme::intent(crate::IntentKind::Open) } else { theme::GAUGE };
            let mark = if view.truth == Some(k) { "▶" } else { " " };
            Line::from(vec![
                Span::raw(format!("{mark}{name:>4} ")),
                Span::styled("█".repeat(n), style),
                Span::raw(format!(" {:>5.1} %", p * 100.0)),
            ])
        })
        .collect();
    frame.render_widget(Paragraph::new(lines), inner);
}

fn draw_finished(frame: &mut Frame, area: Rect, view: &TrialsView) {
    let summary = match (view.success, view.mean_actions) {
        (Some(s), Some(a)) => format!(" finished {} · success {:.2} · actions {:.0} ", view.finished.len(), s, a),
        _ => " finished: none yet ".into(),
    };
    let block = Block::bordered().title(Line::styled(summary, theme::TITLE));
    let header = Row::new(["ep", "object", "guess", "", "actions", "explored"]).style(theme::DIM);
    // The newest at the top; as many as fit.
    let rows: Vec<Row> = view
        .finished
        .iter()
        .enumerate()
        .rev()
        .take(area.height.saturating_sub(3) as usize)
        .map(|(k, e)| {
            let verdict = match (e.correct, e.confident) {
                (true, true) => Span::styled("✓", theme::intent(crate::IntentKind::Open)),
                (true, false) => Span::styled("✓ at limit", theme::DIM),
                (false, _) => Span::styled("✗", theme::ALARM),
            };
            let row = Row::new(vec![
                Cell::from(e.index.to_string()),
                Cell::from(e.object.clone()),
                Cell::from(e.prediction.clone()),
                Cell::from(Line::from(verdict)),
                Cell::from(e.actions.to_string()),
                Cell::from(e.explored.to_string()),
            ]);
            if view.selected == Some(k) { row.style(theme::selected(true)) } else { row }
        })
        .collect();
    let widths = [
        Constraint::Length(5),
        Constraint::Length(7),
        Constraint::Length(6),
        Constraint::Length(11),
        Constraint::Length(8),
        Constraint::Length(9),
    ];
    frame.render_widget(Table::new(rows, widths).header(header).block(block), area);
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn view() -> TrialsView {
        let side = 20;
        let mut grid = vec![GridCell::Unexplored; side * side];
        for i in 5..15 {
            grid[10 * side + i] = GridCell::Contact;
            grid[9 * side + i] = GridCell::Free;
        }
        grid[9 * side + 4] = GridCell::Finger;
        TrialsView {
            method: "edge-follower".into(),
            noise: 0.005,
            title: "episode 3 of 10".into(),
            grid,
            side,
            actions: 42,
            max_actions: 2000,
            explored: 21,
            probabilities: vec![("0".into(), 0.1), ("1".into(), 0.85), ("2".into(), 0.05)],
            truth: Some(1),
            threshold: 0.98,
            finished: vec![
                FinishedEpisode {
                    index: 0,
                    object: "2".into(),
                    prediction: "2".into(),
                    correct: true,
                    confident: true,
                    actions: 61,
                    explored: 80,
                },
                FinishedEpisode {
                    index: 1,
                    object: "0".into(),
                    prediction: "1".into(),
                    correct: false,
                    confident: true,
                    actions: 30,
                    explored: 41,
                },
            ],
            selected: Some(1),
            success: Some(0.5),
            mean_actions: Some(45.5),
            paused: true,
            speed: 5,
            stopped: false,
            message: Some("paused: s steps, p resumes".into()),
            help: vec![KeyHint::new("p", "run"), KeyHint::new("s", "step"), KeyHint::new("enter", "replay")],
        }
    }

    #[test]
    fn the_monitor_draws_grid_probabilities_and_finished_episodes() {
        let mut terminal = Terminal::new(TestBackend::new(90, 20)).unwrap();
        terminal.draw(|f| draw(f, f.area(), &view())).unwrap();
        insta::assert_snapshot!(terminal.backend());
    }

    #[test]
    fn the_monitor_at_80x24_and_120x40() {
        for (w, h) in [(80, 24), (120, 40)] {
            let mut terminal = Terminal::new(TestBackend::new(w, h)).unwrap();
            terminal.draw(|f| draw(f, f.area(), &view())).unwrap();
            insta::assert_snapshot!(format!("monitor_{w}x{h}"), terminal.backend());
        }
    }

    #[test]
    fn the_grid_puts_two_rows_in_one_line_and_marks_the_finger() {
        let mut terminal = Terminal::new(TestBackend::new(90, 20)).unwrap();
        let v = view();
        terminal.draw(|f| draw(f, f.area(), &v)).unwrap();
        let buf = terminal.backend().buffer();
        // Terminal row r (below the header and the border, y = 2 + r) shows grid rows 19 − 2r
        // (upper half) and 18 − 2r (lower); column x = 1 + i. Grid row 10 (contact) is the lower
        // half of r = 4, row 9 (free, the finger at i = 4) the upper half of r = 5.
        let cell = &buf[(1 + 6, 2 + 4)];
        assert_eq!(cell.symbol(), "▀");
        assert_eq!((cell.fg, cell.bg), (Color::Black, Color::Yellow));
        assert_eq!(buf[(1 + 6, 2 + 5)].fg, Color::DarkGray);
        assert_eq!(buf[(1 + 4, 2 + 5)].fg, Color::Cyan);
    }
}
