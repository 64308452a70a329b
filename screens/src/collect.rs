//! Collection screen: the cue the OT reads aloud, the countdown, where the session stands, live
//! EMG and the orthosis.
//!
//! Rows are handed out by priority so a short terminal loses the EMG before the cue: the help
//! bar and the cue with its countdown always come first, then alarms and the note being typed,
//! then the header and the message, then the full-size cue panel, and the panels below get the
//! rest.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Sparkline};

use crate::big_text::{self, BigText};
use crate::layout::{Budget, rows, stack, wrap};
use crate::{CollectPhase, CollectProgress, CollectView, OrthosisView, help_bar, theme};

/// Rows of the cue panel at full size: borders, big letters, countdown, gauge and two info lines.
const CUE_HEIGHT: u16 = 11;
/// Rows of the cue panel that are never given up to anything but the help bar: borders, the cue
/// (plain text) and the countdown.
const CUE_MIN: u16 = 4;
/// Alarms beyond this many are summarised on the last line.
const MAX_ALARM_LINES: u16 = 3;
/// Width of the progress and orthosis column; below `SIDE_MIN_WIDTH` columns the cue gets the
/// whole width and progress is dropped.
const SIDE_WIDTH: u16 = 30;
const SIDE_MIN_WIDTH: u16 = 70;
/// Channels always drawn, even before the first sample arrives, so the panel does not jump.
const EMG_CHANNELS: usize = 8;
/// Full scale of the EMG values, and the smallest scale the traces zoom to (rest is ~30).
const EMG_MAX: u64 = 1000;
const EMG_MIN_SCALE: u64 = 100;
/// Rows of the orthosis panel when it sits above the EMG on a narrow terminal.
const ORTHOSIS_HEIGHT: u16 = 6;
const ESTOP_BANNER_HEIGHT: u16 = 3;

pub fn draw(frame: &mut Frame, area: Rect, view: &CollectView) {
    let area = area.intersection(frame.area());
    let alarm_rows = rows(view.alarms.len()).min(MAX_ALARM_LINES);

    let mut budget = Budget::new(area.height);
    let help = budget.take(1);
    let cue_min = budget.take(CUE_MIN);
    let alarms = budget.take(alarm_rows);
    let note = budget.take(u16::from(view.note_input.is_some()));
    let header = budget.take(1);
    let message = budget.take(1);
    let cue = cue_min + budget.take(CUE_HEIGHT - CUE_MIN);
    let body = budget.rest();
    let [header, cue, body, alarms, message, note, help] =
        stack(area, [header, cue, body, alarms, message, note, help]);

    draw_header(frame, header, view);
    let side = if area.width >= SIDE_MIN_WIDTH { SIDE_WIDTH } else { 0 };
    let [cue, progress] = Layout::horizontal([Constraint::Fill(1), Constraint::Length(side)]).areas(cue);
    draw_cue(frame, cue, view);
    draw_progress(frame, progress, &view.progress, &view.notes);
    draw_body(frame, body, view, side);
    draw_alarms(frame, alarms, &view.alarms);
    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    if let Some(text) = &view.note_input {
        draw_note(frame, note, text);
    }
    help_bar::draw(frame, help, &view.help);
}

fn draw_header(frame: &mut Frame, area: Rect, view: &CollectView) {
    let context = format!("{} · {}", view.protocol, view.stage);
    crate::session_header::draw(frame, area, &view.subject, &context, &view.clock, view.orthosis.emergency_stop);
}

/// What the cue panel shows in a phase.
struct CueContent {
    title: &'static str,
    border: Style,
    /// Text in block letters and its style.
    banner: Option<(String, Style)>,
    /// Countdown and gauge of the cue (or break).
    timer: bool,
    info: Vec<Line<'static>>,
}

fn cue_content(view: &CollectView, width: u16) -> CueContent {
    let up_next = || view.up_next.as_deref().map(up_next_line);
    match &view.phase {
        CollectPhase::Recording => {
            let banner = view.cue.as_ref().map(|cue| (cue.label.clone(), theme::intent(cue.intent)));
            let waiting = banner.is_none().then(|| Line::styled("between recordings", theme::DIM));
            CueContent {
                title: " Cue ",
                border: Style::new(),
                banner,
                timer: true,
                info: waiting.into_iter().chain(up_next()).collect(),
            }
        }
        CollectPhase::Paused => CueContent {
            title: " Paused ",
            border: theme::paused(),
            banner: Some(("PAUSED".into(), theme::paused())),
            timer: true,
            info: up_next().into_iter().collect(),
        },
        CollectPhase::EmergencyStop => CueContent {
            title: " Emergency stop ",
            border: theme::ALARM,
            banner: Some(("STOP".into(), theme::ALARM)),
            timer: false,
            info: vec![Line::styled("EMERGENCY STOP: the motor is cut; release it (e) before going on", theme::ALARM)],
        },
        CollectPhase::Prompt(question) => {
            let mut info: Vec<Line> =
                wrap(question, width).into_iter().map(|l| Line::styled(l, theme::paused())).collect();
            info.push(Line::raw(""));
            info.push(Line::from(vec![
                Span::raw("press "),
                Span::styled("Enter", theme::KEY),
                Span::raw(" to continue"),
            ]));
            CueContent { title: " Prompt ", border: theme::paused(), banner: None, timer: false, info }
        }
        CollectPhase::Break(what) => CueContent {
            title: " Break ",
            border: Style::new(),
            banner: Some(("BREAK".into(), theme::banner(theme::BREAK))),
            timer: true,
            info: std::iter::once(Line::raw(what.clone())).chain(up_next()).collect(),
        },
        // Not a break: the subject settles for the recording about to start again.
        CollectPhase::GetReady(what) => CueContent {
            title: " Get ready ",
            border: theme::paused(),
            banner: Some(("GET READY".into(), theme::paused())),
            // Its seconds are in its text: the cue's countdown has not started.
            timer: false,
            info: wrap(what, width).into_iter().map(Line::from).chain(up_next()).collect(),
        },
        CollectPhase::Finished { aborted, summary } => {
            let (label, style) =
                if *aborted { ("ABORTED", theme::ALARM) } else { ("DONE", theme::banner(theme::OPEN)) };
            CueContent {
                title: " Finished ",
                border: Style::new(),
                banner: Some((label.into(), style)),
                timer: false,
                info: wrap(summary, width).into_iter().map(Line::from).collect(),
            }
        }
    }
}

fn up_next_line(next: &str) -> Line<'static> {
    Line::from(vec![Span::styled("up next: ", theme::DIM), Span::styled(next.to_string(), theme::TITLE)])
}

fn draw_cue(frame: &mut Frame, area: Rect, view: &CollectView) {
    // Borders only when they leave room for content; a tiny terminal gets the bare cue.
    let bordered = area.height >= 3 && area.width >= 10;
    let inner = if bordered { Block::bordered().inner(area) } else { area };
    let content = cue_content(view, inner.width);
    if bordered {
        let block = Block::bordered().border_style(content.border).title(Span::styled(content.title, theme::TITLE));
        frame.render_widget(block, area);
    }

    let mut budget = Budget::new(inner.height);
    let mut banner = budget.take(u16::from(content.banner.is_some()));
    let countdown = budget.take(u16::from(content.timer));
    // Block letters only when the whole word fits across; otherwise the plain line keeps one row.
    let fits_across = |(text, _): &(String, Style)| big_text::width(text) <= inner.width;
    if banner > 0 && content.banner.as_ref().is_some_and(fits_across) {
        banner += budget.take(big_text::HEIGHT - 1);
    }
    let gauge = budget.take(u16::from(content.timer));
    let info = budget.take(rows(content.info.len()));
    // Centre the block of content so a tall panel does not leave it stuck to the top border.
    let used = banner + countdown + gauge + info;
    let top = (inner.height - used) / 2;
    let [_, banner, countdown, gauge, info] = stack(inner, [top, banner, countdown, gauge, info]);

    if let Some((text, style)) = &content.banner {
        frame.render_widget(BigText::new(text).style(*style), banner);
    }
    let timer_style = content.banner.as_ref().map_or(theme::TITLE, |(_, style)| *style);
    if content.timer {
        let text = Line::styled(seconds(view.countdown_s), theme::TITLE).centered();
        frame.render_widget(Paragraph::new(text), countdown);
        frame.render_widget(Paragraph::new(bar(view.cue_fraction, gauge.width, timer_style)), gauge);
    }
    let info_lines: Vec<Line> = content.info.into_iter().map(Line::centered).collect();
    frame.render_widget(Paragraph::new(info_lines), info);
}

/// `3.2 s`; never negative, so a late tick cannot show `-0.0 s`.
fn seconds(s: f64) -> String {
    let s = if s > 0.0 { s } else { 0.0 };
    format!("{s:.1} s")
}

/// A horizontal bar of a fraction clamped to 0..=1, in eighths of a cell, over a dim track.
///
/// Drawn by hand rather than with `Gauge`, which blanks a cell in the middle of the bar when its
/// label is empty (and `Gauge::ratio` panics outside 0..=1, NaN included).
fn bar(fraction: f64, width: u16, style: Style) -> Line<'static> {
    const PARTIAL: [&str; 8] = ["", "▏", "▎", "▍", "▌", "▋", "▊", "▉"];
    let eighths = (unit(fraction) * f64::from(width) * 8.0).round() as usize;
    let (full, partial) = (eighths / 8, eighths % 8);
    let filled = format!("{}{}", "█".repeat(full), PARTIAL[partial]);
    let track = usize::from(width) - full - usize::from(partial > 0);
    Line::from(vec![
        Span::styled(filled, style.remove_modifier(Modifier::BOLD)),
        Span::styled("░".repeat(track), theme::DIM),
    ])
}

/// A fraction as a whole percentage, e.g. `45%`.
fn percent(fraction: f64) -> String {
    format!("{:.0}%", unit(fraction) * 100.0)
}

/// A fraction clamped to 0..=1 (NaN and infinities as 0), so odd engine values cannot break a bar.
fn unit(fraction: f64) -> f64 {
    if fraction.is_finite() { fraction.clamp(0.0, 1.0) } else { 0.0 }
}

fn draw_progress(frame: &mut Frame, area: Rect, progress: &CollectProgress, notes: &[String]) {
    let label = |text: &str| Span::styled(format!("{text:<11}"), theme::DIM);
    let pair = |text: &str, (i, n): (usize, usize)| Line::from(vec![label(text), Span::raw(format!("{i}/{n}"))]);
    let mut lines = vec![
        Line::styled(progress.condition_name.clone(), theme::TITLE),
        pair("condition", progress.condition),
        pair("recording", progress.recording),
        pair("round", progress.round),
        pair("cue", progress.cue),
        pair("session", progress.session),
    ];
    if let Some(left) = &progress.left {
        let style = if progress.ending_soon { theme::paused() } else { Style::new() };
        lines.push(Line::from(vec![label("time left"), Span::styled(left.clone(), style)]));
    }
    if let Some(b) = &progress.next_break {
        lines.push(Line::from(vec![label("next break"), Span::raw(b.clone())]));
    }
    // The file on lines of its own, broken where the panel ends rather than cut.
    if let Some(file) = &progress.file {
        lines.push(Line::from(label("recordings/")));
        let width = usize::from(area.width.saturating_sub(2)).max(8);
        let chars: Vec<char> = file.chars().collect();
        lines.extend(chars.chunks(width).map(|c| Line::styled(c.iter().collect::<String>(), theme::DIM)));
    }
    // The newest notes in the rows left, so the operator sees what was written down.
    let room = usize::from(area.height.saturating_sub(2)).saturating_sub(lines.len());
    lines.extend(notes.iter().take(room).map(|n| Line::styled(n.clone(), theme::DIM)));
    let block = Block::bordered().title(Span::styled(" Progress ", theme::TITLE));
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// EMG beside the orthosis on a wide terminal; on a narrow one the orthosis goes on top, since
/// its state matters more than the traces.
fn draw_body(frame: &mut Frame, area: Rect, view: &CollectView, side: u16) {
    if side > 0 {
        let [emg, orthosis] = Layout::horizontal([Constraint::Fill(1), Constraint::Length(side)]).areas(area);
        draw_emg(frame, emg, &view.emg);
        draw_orthosis(frame, orthosis, &view.orthosis);
    } else {
        let extra = if view.orthosis.emergency_stop { ESTOP_BANNER_HEIGHT } else { 0 };
        let mut budget = Budget::new(area.height);
        let orthosis = budget.take(ORTHOSIS_HEIGHT + extra);
        let [orthosis, emg] = stack(area, [orthosis, budget.rest()]);
        draw_orthosis(frame, orthosis, &view.orthosis);
        draw_emg(frame, emg, &view.emg);
    }
}

fn draw_emg(frame: &mut Frame, area: Rect, emg: &[Vec<u64>]) {
    let block = Block::bordered().title(Span::styled(" EMG ", theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);

    let channels = emg.len().max(EMG_CHANNELS);
    // Equal heights for every channel keep the traces comparable; spare rows stay blank.
    let per = (inner.height / rows(channels)).max(1);
    let shown = usize::from(inner.height / per).min(channels);
    let scale = emg_scale(emg, inner.width);
    for channel in 0..shown {
        let row = Rect { y: inner.y + rows(channel) * per, height: per, ..inner };
        let samples = emg.get(channel).map_or(&[][..], Vec::as_slice);
        draw_channel(frame, row, channel, samples, scale);
    }
}

/// One scale for all channels (so they compare), fitted to what is on screen: rest-level EMG
/// on the 0–1000 scale would otherwise draw as an empty line. Rounded up to a multiple of 100.
fn emg_scale(emg: &[Vec<u64>], width: u16) -> u64 {
    let visible = usize::from(width);
    let peak = emg.iter().flat_map(|ch| ch[ch.len().saturating_sub(visible)..].iter()).copied().max().unwrap_or(0);
    peak.div_ceil(EMG_MIN_SCALE).max(1).saturating_mul(EMG_MIN_SCALE).clamp(EMG_MIN_SCALE, EMG_MAX)
}

/// `emgN  ▂▃▅▇…  512`: the trace scrolls in from the right, the latest value is printed.
fn draw_channel(frame: &mut Frame, area: Rect, channel: usize, samples: &[u64], scale: u64) {
    let [label, trace, value] =
        Layout::horizontal([Constraint::Length(6), Constraint::Fill(1), Constraint::Length(6)]).areas(area);
    frame.render_widget(Paragraph::new(Span::styled(format!("emg{channel}"), theme::DIM)), label);
    // Sparkline draws from the first sample, so keep only the newest that fit.
    let newest = &samples[samples.len().saturating_sub(usize::from(trace.width))..];
    let sparkline = Sparkline::default().data(newest).max(scale).style(theme::GAUGE);
    frame.render_widget(sparkline, trace);
    if let Some(last) = samples.last() {
        frame.render_widget(Paragraph::new(Line::raw(last.to_string()).right_aligned()), value);
    }
}

fn draw_orthosis(frame: &mut Frame, area: Rect, orthosis: &OrthosisView) {
    let border = if orthosis.emergency_stop { theme::ALARM } else { Style::new() };
    let block = Block::bordered().border_style(border).title(Span::styled(" Orthosis ", theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);

    // The stop banner comes first so it is the last thing a short panel loses.
    let mut budget = Budget::new(inner.height);
    let estop = budget.take(if orthosis.emergency_stop { ESTOP_BANNER_HEIGHT } else { 0 });
    let [estop, tendon, position, motor, last] =
        stack(inner, [estop, budget.take(1), budget.take(1), budget.take(1), budget.take(1)]);

    if orthosis.emergency_stop {
        // The middle row of the red block carries the words; a one-row block is just the words.
        let banner = vec![Line::raw(""); usize::from(estop.height / 2)]
            .into_iter()
            .chain([Line::raw("EMERGENCY STOP")])
            .collect::<Vec<_>>();
        frame.render_widget(Paragraph::new(banner).style(theme::EMERGENCY).centered(), estop);
    }
    frame.render_widget(Paragraph::new(field("tendon", Span::raw(orthosis.tendon.clone()))), tendon);
    let [label, gauge, value] =
        Layout::horizontal([Constraint::Length(10), Constraint::Fill(1), Constraint::Length(5)]).areas(position);
    frame.render_widget(Paragraph::new(Span::styled("position", theme::DIM)), label);
    frame.render_widget(Paragraph::new(bar(orthosis.position, gauge.width, theme::GAUGE)), gauge);
    let value_text = Line::raw(percent(orthosis.position)).right_aligned();
    frame.render_widget(Paragraph::new(value_text), value);
    let motor_state = if orthosis.motor_enabled {
        Span::styled("enabled", Style::new().fg(theme::OPEN))
    } else {
        Span::styled("disabled", Style::new().fg(theme::PAUSED))
    };
    frame.render_widget(Paragraph::new(field("motor", motor_state)), motor);
    let command = orthosis.last_command.clone().unwrap_or_else(|| "–".into());
    frame.render_widget(Paragraph::new(field("last cmd", Span::raw(command))), last);
}

/// `label     value`, labels dimmed and padded to one column.
fn field(label: &str, value: Span<'static>) -> Line<'static> {
    Line::from(vec![Span::styled(format!("{label:<10}"), theme::DIM), value])
}

fn draw_alarms(frame: &mut Frame, area: Rect, alarms: &[String]) {
    let shown = usize::from(area.height).min(alarms.len());
    let hidden = alarms.len() - shown;
    let lines: Vec<Line> = alarms[..shown]
        .iter()
        .enumerate()
        .map(|(i, alarm)| {
            let more = if i + 1 == shown && hidden > 0 { format!("  (+{hidden} more)") } else { String::new() };
            Line::styled(format!(" ! {alarm}{more}"), theme::ALARM)
        })
        .collect();
    frame.render_widget(Paragraph::new(lines), area);
}

fn draw_note(frame: &mut Frame, area: Rect, text: &str) {
    let line = Line::from(vec![Span::styled(" note: ", theme::paused()), Span::raw(format!("{text}_"))]);
    frame.render_widget(Paragraph::new(line), area);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn emg_traces_zoom_to_what_is_on_screen() {
        assert_eq!(emg_scale(&[vec![25, 31, 40]], 80), 100, "rest-level EMG still fills the trace");
        assert_eq!(emg_scale(&[vec![30], vec![20, 240]], 80), 300, "one scale for all channels");
        assert_eq!(emg_scale(&[vec![900, 10, 10]], 2), 100, "only the visible samples count");
        assert_eq!(emg_scale(&[vec![5000]], 80), EMG_MAX);
        assert_eq!(emg_scale(&[], 80), 100);
    }

    fn text(line: &Line) -> String {
        line.spans.iter().map(|s| s.content.as_ref()).collect()
    }

    #[test]
    fn bar_fills_in_eighths_and_keeps_its_width() {
        let style = Style::new();
        assert_eq!(text(&bar(0.0, 4, style)), "░░░░");
        assert_eq!(text(&bar(0.5, 4, style)), "██░░");
        assert_eq!(text(&bar(0.3, 4, style)), "█▎░░");
        assert_eq!(text(&bar(1.0, 4, style)), "████");
        assert_eq!(text(&bar(f64::NAN, 2, style)), "░░");
        assert_eq!(text(&bar(7.0, 0, style)), "");
    }

    #[test]
    fn countdown_never_shows_negative_time() {
        assert_eq!(seconds(3.24), "3.2 s");
        assert_eq!(seconds(-0.01), "0.0 s");
        assert_eq!(seconds(f64::NAN), "0.0 s");
    }
}
