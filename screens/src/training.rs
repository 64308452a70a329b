//! Training screen: the background job's progress bar, then the classifier's results — train and
//! test accuracy, per-class accuracy and the confusion matrix — so the OT decides to go on,
//! retrain, or record the iteration again.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Cell, Gauge, Paragraph, Row, Sparkline, Table, TableState, Wrap};

use crate::layout::{Budget, rows, stack};
use crate::{ReviewView, TrainingView, help_bar, theme};

pub fn draw(frame: &mut Frame, area: Rect, view: &TrainingView) {
    let area = area.intersection(frame.area());
    let mut budget = Budget::new(area.height);
    let help = budget.take(1);
    let header = budget.take(1);
    let alarms = budget.take(rows(view.alarms.len()).min(3));
    let message = budget.take(1);
    let body = budget.rest();
    let [header, body, alarms, message, help] = stack(area, [header, body, alarms, message, help]);
    let context = format!("{} · {}", view.protocol, view.stage);
    crate::session_header::draw(frame, header, &view.subject, &context, &view.clock, view.emergency_stop);

    if let Some((name, fraction, what)) = &view.job {
        let block = Block::bordered().title(Line::styled(format!(" {name} "), theme::TITLE));
        let inner = block.inner(body);
        frame.render_widget(block, body);
        let [gauge, text, _] =
            Layout::vertical([Constraint::Length(3), Constraint::Length(1), Constraint::Fill(1)]).areas(inner);
        frame.render_widget(
            Gauge::default()
                .block(Block::bordered())
                .gauge_style(theme::GAUGE)
                .ratio(fraction.clamp(0.0, 1.0))
                .label(format!("{:.0} %", fraction * 100.0)),
            gauge,
        );
        frame.render_widget(Paragraph::new(format!(" {what}")), text);
    } else if let Some(review) = &view.review {
        draw_review(frame, body, review, &view.accuracies);
    } else if let Some(error) = &view.error {
        let block = Block::bordered().title(Line::styled(" training failed ", theme::ALARM));
        frame.render_widget(
            Paragraph::new(vec![
                Line::styled(format!(" {error}"), theme::ALARM),
                Line::raw(""),
                Line::raw(" Retrain, or go back and record the iteration again."),
            ])
            .wrap(Wrap { trim: false })
            .block(block),
            body,
        );
    }
    crate::session_header::alarms(frame, alarms, &view.alarms);
    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    help_bar::draw(frame, help, &view.help);
}

fn pct(v: Option<f64>) -> String {
    v.map(|v| format!("{:.1} %", v * 100.0)).unwrap_or_else(|| "—".into())
}

fn draw_review(frame: &mut Frame, area: Rect, r: &ReviewView, accuracies: &[(u32, f64)]) {
    let title =
        if r.iteration > 0 { format!(" classifier of iteration {} ", r.iteration) } else { " classifier ".into() };
    let block = Block::bordered().title(Line::styled(title, theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let mut lines = vec![
        Line::raw(format!(" {}", r.model)),
        Line::from(vec![
            Span::styled(" train ", theme::DIM),
            Span::styled(pct(Some(r.train_accuracy)), theme::TITLE),
            Span::styled(format!(" on {} samples", r.train_samples), theme::DIM),
        ]),
        Line::from(vec![
            Span::styled(" test  ", theme::DIM),
            Span::styled(pct(r.test_accuracy), theme::TITLE),
            Span::styled(
                if r.test_samples > 0 {
                    format!(" on {} held-out samples", r.test_samples)
                } else {
                    " (no held-out recordings)".into()
                },
                theme::DIM,
            ),
        ]),
    ];
    if !accuracies.is_empty() {
        let earlier: Vec<String> = accuracies.iter().map(|(i, a)| format!("it. {i} {:.1} %", a * 100.0)).collect();
        lines.push(Line::from(vec![Span::styled(" earlier ", theme::DIM), Span::raw(earlier.join(" · "))]));
    }
    // The summary's lines and one blank under them, the tables the rest.
    let [summary, tables] =
        Layout::vertical([Constraint::Length(rows(lines.len() + 1)), Constraint::Fill(1)]).areas(inner);
    frame.render_widget(Paragraph::new(lines), summary);
    // The matrix takes its rows (a header and borders); the recordings what is left.
    let matrix_rows = rows(r.labels.len()) + 3;
    let [tables, recordings] = if r.recordings.is_empty() {
        [tables, Rect::default()]
    } else {
        Layout::vertical([Constraint::Length(matrix_rows), Constraint::Fill(1)]).areas(tables)
    };
    draw_recordings(frame, recordings, r);
    let [confusion, per_class] = Layout::horizontal([Constraint::Fill(3), Constraint::Fill(2)]).areas(tables);
    let mut header = vec![Cell::from("truth \\ predicted")];
    header.extend(r.labels.iter().map(|l| Cell::from(l.clone())));
    let body: Vec<Row> = r
        .confusion
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let mut cells = vec![Cell::from(r.labels.get(i).cloned().unwrap_or_default())];
            cells.extend(row.iter().enumerate().map(|(j, n)| {
                let c = Cell::from(n.to_string());
                if i == j { c.style(theme::TITLE) } else { c }
            }));
            Row::new(cells)
        })
        .collect();
    let widths = std::iter::once(Constraint::Length(18)).chain(r.labels.iter().map(|_| Constraint::Length(8)));
    frame.render_widget(
        Table::new(body, widths)
            .header(Row::new(header).style(theme::DIM))
            .block(Block::bordered().title(" confusion ")),
        confusion,
    );
    let rows: Vec<Row> = r
        .labels
        .iter()
        .zip(&r.per_class)
        .map(|(l, v)| Row::new(vec![Cell::from(l.clone()), Cell::from(pct(*v))]))
        .collect();
    frame.render_widget(
        Table::new(rows, [Constraint::Length(8), Constraint::Length(9)]).block(Block::bordered().title(" per class ")),
        per_class,
    );
}

/// The review's recordings, the chosen one marked, beside its signal and its labels (what the
/// subject was cued) so a bad recording can be seen before it is trained on again.
fn draw_recordings(frame: &mut Frame, area: Rect, r: &ReviewView) {
    if area.height < 3 {
        return;
    }
    let [list, signal] = Layout::horizontal([Constraint::Fill(3), Constraint::Fill(2)]).areas(area);
    let body: Vec<Row> = r
        .recordings
        .iter()
        .map(|x| {
            Row::new(vec![
                Cell::from(x.name.clone()),
                Cell::from(if x.training { "train" } else { "test" }),
                Cell::from(format!("{:.0} s", x.seconds)),
                Cell::from(pct(Some(x.accuracy))),
            ])
        })
        .collect();
    let widths = [Constraint::Fill(1), Constraint::Length(5), Constraint::Length(5), Constraint::Length(6)];
    let mut state = TableState::default().with_selected(Some(r.selected.min(r.recordings.len().saturating_sub(1))));
    frame.render_stateful_widget(
        Table::new(body, widths)
            .block(Block::bordered().title(" recordings "))
            .highlight_symbol("> ")
            .row_highlight_style(theme::selected(true)),
        list,
        &mut state,
    );
    let Some(chosen) = r.recordings.get(r.selected) else { return };
    let block = Block::bordered().title(format!(" {} ", chosen.name));
    let inner = block.inner(signal);
    frame.render_widget(block, signal);
    let [spark, strip] = Layout::vertical([Constraint::Fill(1), Constraint::Length(1)]).areas(inner);
    // Each column one span of the recording, stretched or thinned to the room there is.
    let (width, n) = (usize::from(inner.width), chosen.envelope.len().min(chosen.labels.len()));
    let column = |k: usize| k * n / width.max(1);
    let top = chosen.envelope.iter().copied().fold(0.0f32, f32::max).max(f32::MIN_POSITIVE);
    let levels: Vec<u64> = if n == 0 {
        Vec::new()
    } else {
        (0..width).map(|k| (chosen.envelope[column(k)] / top * 100.0) as u64).collect()
    };
    frame.render_widget(Sparkline::default().data(&levels).max(100).style(theme::GAUGE), spark);
    // The cue under the signal: relax a line, an intent its initial.
    let strip_text: String = (0..levels.len())
        .map(|k| match chosen.labels[column(k)] {
            0 => '─',
            l => r.labels.get(usize::from(l)).and_then(|n| n.chars().next()).unwrap_or('?').to_ascii_uppercase(),
        })
        .collect();
    frame.render_widget(Paragraph::new(Span::styled(strip_text, theme::DIM)), strip);
}
