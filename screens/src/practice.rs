//! Practice screen: two tall bars the subject can read from across the room (open green, close
//! red), a relax lamp, the decision history, and what the OT needs: the cue, time left, the
//! orthosis and the emergency stop.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

use crate::big_text::{self, BigText};
use crate::layout::{Budget, rows, stack};
use crate::{IntentKind, PracticeView, help_bar, theme};

const SIDE_WIDTH: u16 = 32;
const SIDE_MIN_WIDTH: u16 = 72;
const MAX_ALARM_LINES: u16 = 3;

pub fn draw(frame: &mut Frame, area: Rect, view: &PracticeView) {
    let area = area.intersection(frame.area());
    let mut budget = Budget::new(area.height);
    let help = budget.take(1);
    let header = budget.take(1);
    let alarms = budget.take(rows(view.alarms.len()).min(MAX_ALARM_LINES));
    let message = budget.take(1);
    let history = budget.take(3);
    let body = budget.rest();
    let [header, body, history, alarms, message, help] = stack(area, [header, body, history, alarms, message, help]);
    draw_header(frame, header, view);
    let side = if area.width >= SIDE_MIN_WIDTH { SIDE_WIDTH } else { 0 };
    let [bars, info] = Layout::horizontal([Constraint::Fill(1), Constraint::Length(side)]).areas(body);
    draw_bars(frame, bars, view);
    draw_info(frame, info, view);
    draw_history(frame, history, &view.history);
    crate::session_header::alarms(frame, alarms, &view.alarms);
    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    help_bar::draw(frame, help, &view.help);
}

fn draw_header(frame: &mut Frame, area: Rect, view: &PracticeView) {
    let context = format!("{} · {}", view.protocol, view.stage);
    crate::session_header::draw(frame, area, &view.subject, &context, &view.clock, view.orthosis.emergency_stop);
}

/// A vertical bar filled from the bottom, with its percentage under it.
fn bar(frame: &mut Frame, area: Rect, label: &str, value: f64, style: Style, lit: bool) {
    let title_style = if lit { style.add_modifier(Modifier::BOLD | Modifier::REVERSED) } else { style };
    let block = Block::bordered().title(Line::styled(format!(" {label} "), title_style).centered());
    let inner = block.inner(area);
    frame.render_widget(block, area);
    if inner.height < 2 || inner.width == 0 {
        return;
    }
    let [column, number] = Layout::vertical([Constraint::Fill(1), Constraint::Length(1)]).areas(inner);
    let eighths = (value.clamp(0.0, 1.0) * column.height as f64 * 8.0).round() as u32;
    let width = column.width.saturating_sub(2).max(1) as usize;
    let mut lines = Vec::with_capacity(column.height as usize);
    for row in (0..column.height as u32).rev() {
        let filled = eighths.saturating_sub(row * 8).min(8);
        let glyph = [" ", "▁", "▂", "▃", "▄", "▅", "▆", "▇", "█"][filled as usize];
        lines.push(Line::styled(format!(" {} ", glyph.repeat(width)), style));
    }
    frame.render_widget(Paragraph::new(lines), column);
    frame
        .render_widget(Paragraph::new(Line::styled(format!("{:.0} %", value * 100.0), title_style).centered()), number);
}

fn draw_bars(frame: &mut Frame, area: Rect, view: &PracticeView) {
    let title = format!(" {} ", view.title);
    let block = Block::bordered().title(Line::styled(title, theme::TITLE));
    let mut inner = block.inner(area);
    frame.render_widget(block, area);
    // The cue the OT gives, large above the bars (in block letters where there is room), so it
    // reads from across the room as the bars do.
    if let Some(cue) = &view.cue {
        let tall = inner.height >= big_text::HEIGHT + 14 && big_text::width(&cue.label) <= inner.width;
        let rows = if tall { big_text::HEIGHT + 1 } else { 1 };
        let [cue_area, rest] = Layout::vertical([Constraint::Length(rows), Constraint::Fill(1)]).areas(inner);
        frame.render_widget(BigText::new(&cue.label).style(theme::intent(cue.intent)), cue_area);
        inner = rest;
    }
    if !view.feedback {
        frame.render_widget(
            Paragraph::new(vec![
                Line::raw(""),
                Line::styled(" Feedback is off: the subject does not see the bars.", theme::DIM),
            ]),
            inner,
        );
    }
    let [relax, open, gap, close] = Layout::horizontal([
        Constraint::Percentage(22),
        Constraint::Percentage(38),
        Constraint::Length(1),
        Constraint::Fill(1),
    ])
    .areas(if view.feedback {
        inner
    } else {
        Rect { y: inner.y + 2, height: inner.height.saturating_sub(2), ..inner }
    });
    let _ = gap; // one column between the two bars
    let [p_relax, p_open, p_close] = view.probs;
    let leader = if p_open >= p_relax && p_open >= p_close {
        IntentKind::Open
    } else if p_close >= p_relax && p_close >= p_open {
        IntentKind::Close
    } else {
        IntentKind::Relax
    };
    bar(frame, open, "OPEN", p_open, Style::new().fg(theme::OPEN), leader == IntentKind::Open);
    bar(frame, close, "CLOSE", p_close, Style::new().fg(theme::CLOSE), leader == IntentKind::Close);
    // Relax is a lamp, not a bar: the subject works on the two bars; relax only says "resting".
    let lamp = Block::bordered().title(Line::styled(" relax ", theme::DIM).centered());
    let inner_lamp = lamp.inner(relax);
    frame.render_widget(lamp, relax);
    let lit = leader == IntentKind::Relax;
    let text = if lit { "● RELAX" } else { "○ relax" };
    let style = if lit { theme::intent(IntentKind::Relax).add_modifier(Modifier::REVERSED) } else { theme::DIM };
    let mid = inner_lamp.height / 2;
    let mut lines: Vec<Line> = (0..mid).map(|_| Line::raw("")).collect();
    lines.push(Line::styled(text, style).centered());
    lines.push(Line::styled(format!("{:.0} %", p_relax * 100.0), theme::DIM).centered());
    frame.render_widget(Paragraph::new(lines), inner_lamp);
}

fn draw_info(frame: &mut Frame, area: Rect, view: &PracticeView) {
    if area.width == 0 {
        return;
    }
    let mut lines = Vec::new();
    match &view.cue {
        Some(cue) => {
            lines.push(Line::from(vec![
                Span::styled("cue   ", theme::DIM),
                Span::styled(cue.label.clone(), theme::intent(cue.intent)),
            ]));
            lines.push(Line::from(vec![
                Span::styled("      ", theme::DIM),
                Span::raw(format!("{:.0} s left", view.cue_remaining_s.ceil())),
            ]));
        }
        None => lines.push(Line::from(vec![Span::styled("cue   ", theme::DIM), Span::raw("free")])),
    }
    if let Some(left) = view.stage_remaining_s {
        let (m, s) = ((left.ceil() as u64) / 60, (left.ceil() as u64) % 60);
        lines.push(Line::from(vec![Span::styled("stage ", theme::DIM), Span::raw(format!("{m}:{s:02} left"))]));
    }
    if view.paused {
        lines.push(Line::styled("PAUSED", theme::paused()));
    }
    lines.push(Line::raw(""));
    let o = &view.orthosis;
    lines.push(Line::from(vec![
        Span::styled("hand  ", theme::DIM),
        Span::raw(format!("{} {:.0} %", o.tendon, o.position * 100.0)),
    ]));
    lines.push(Line::from(vec![
        Span::styled("motor ", theme::DIM),
        if o.emergency_stop {
            Span::styled("E-STOP", theme::EMERGENCY)
        } else if !view.motor {
            Span::raw("not driven")
        } else if o.motor_enabled {
            Span::raw("classifier")
        } else {
            Span::styled("disabled", theme::ALARM)
        },
    ]));
    if let Some(c) = &o.last_command {
        lines.push(Line::from(vec![Span::styled("last  ", theme::DIM), Span::raw(c.clone())]));
    }
    lines.push(Line::raw(""));
    lines.push(Line::styled("classifier", theme::DIM));
    lines.push(Line::raw(view.model.clone()));
    lines.push(Line::from(vec![Span::styled("latency ", theme::DIM), Span::raw(view.latency.clone())]));
    if let Some(text) = &view.instructions {
        lines.push(Line::raw(""));
        lines.push(Line::styled(text.clone(), theme::DIM));
    }
    // A column of space inside the border: wrapped lines start there too.
    let block = Block::bordered().title(" session ").padding(ratatui::widgets::Padding::new(1, 0, 0, 0));
    frame.render_widget(Paragraph::new(lines).wrap(ratatui::widgets::Wrap { trim: false }).block(block), area);
}

/// The last decisions as coloured cells, newest on the right.
fn draw_history(frame: &mut Frame, area: Rect, history: &[IntentKind]) {
    let block = Block::bordered().title(Line::styled(" decisions (5 Hz) ", theme::DIM));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let fit = (inner.width as usize).saturating_sub(1);
    let shown = &history[history.len().saturating_sub(fit)..];
    let mut spans = vec![Span::raw(" ")];
    for kind in shown {
        let (glyph, style) = match kind {
            IntentKind::Open => ("▲", Style::new().fg(theme::OPEN)),
            IntentKind::Close => ("▼", Style::new().fg(theme::CLOSE)),
            IntentKind::Relax => ("·", theme::DIM),
        };
        spans.push(Span::styled(glyph, style));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), inner);
}
