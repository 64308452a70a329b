//! Tactile trials monitor: what the finger has learnt (TANDEM's occupancy grid, two grid rows per
//! terminal row with half blocks; TANDEM3D's contact cloud projected from the top, the front and
//! the side on braille canvases, with the finger), the discriminator's probabilities over the
//! objects against its threshold, the episode's counts, and a running table of finished
//! episodes. Also shows a finished episode being replayed.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Line as CanvasLine, Points};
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

/// What the finger has learnt, as the task keeps it.
#[derive(Debug, Clone, PartialEq)]
pub enum Scene {
    /// TANDEM: row-major from the bottom row, `side × side`; `explored` cells known.
    Grid { grid: Vec<GridCell>, side: usize, explored: usize },
    /// TANDEM3D.
    Cloud(CloudView),
    /// GEOTACT: the bin from the top.
    Bin(BinView),
}

/// GEOTACT's bin from the top, and what the fingers feel (metres, the bin's centre at 0).
#[derive(Debug, Clone, PartialEq)]
pub struct BinView {
    /// Grains per cell relative to the fullest (0 to 1), `side × side`, row-major from the bottom
    /// row (−y), each cell `2 · half / side` wide.
    pub density: Vec<f32>,
    pub side: usize,
    pub half: f32,
    /// The fingers' centres (finger 0 first).
    pub fingers: [[f32; 2]; 2],
    /// The object's true position: only once the episode is over.
    pub object: Option<[f32; 2]>,
    /// Each finger's net force over the last steps, oldest first (N).
    pub forces: [Vec<f32>; 2],
    /// The force filter's threshold (N): above it a contact is a push.
    pub threshold: f32,
    /// The action just taken, as words (`forward`, `left · turn +15°`, `grasp`).
    pub action: String,
    /// Set once the grasp is over.
    pub lifted: Option<bool>,
}

/// TANDEM3D's contacts and finger, in the area's frame (metres; z up from the table).
#[derive(Debug, Clone, PartialEq)]
pub struct CloudView {
    pub contacts: Vec<[f32; 3]>,
    /// The finger's sensing tip.
    pub tip: [f32; 3],
    /// The far end of its body.
    pub top: [f32; 3],
    /// The reach drawn: x and y within ±`half`, z from 0 to `height`.
    pub half: f32,
    pub height: f32,
    /// 1 cm voxels the tip has been in.
    pub explored: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TrialsView {
    pub method: String,
    /// As the tables write it: `0.5 %`, `0.025 %`, `real robot`.
    pub noise: String,
    /// `episode 12 of 100`, or `replay of episode 7`.
    pub title: String,
    pub scene: Scene,
    pub actions: usize,
    pub max_actions: usize,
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
            Span::raw(format!("· noise {} · {} ", view.noise, view.title)),
            state,
        ])),
        header,
    );

    // The grid takes side / scale + 2 columns and side / 2 / scale + 2 rows (scaled down to the
    // room there is), the cloud's views about half the width; the rest goes to the panels.
    let scene_w = match &view.scene {
        Scene::Grid { side, .. } => (side.div_ceil(grid_scale(*side, body)) as u16 + 2).min(body.width),
        Scene::Cloud(_) => body.width / 2,
        // Two columns a cell: terminal cells are about twice as tall as wide.
        Scene::Bin(bin) => 2 * bin.side as u16 + 2,
    };
    let [scene_area, side_area] =
        Layout::horizontal([Constraint::Length(scene_w.min(body.width)), Constraint::Fill(1)]).areas(body);
    match &view.scene {
        Scene::Grid { grid, side, .. } => draw_grid(frame, scene_area, grid, *side),
        Scene::Cloud(cloud) => draw_cloud(frame, scene_area, cloud),
        Scene::Bin(bin) => draw_bin(frame, scene_area, bin),
    }
    if let Scene::Bin(bin) = &view.scene {
        let [forces, table] = Layout::vertical([Constraint::Length(8), Constraint::Fill(1)]).areas(side_area);
        draw_forces(frame, forces, view, bin);
        draw_finished(frame, table, view);
    } else {
        let probs_h = (view.probabilities.len() as u16 + 4).min(side_area.height / 2 + 2);
        let [probs, table] = Layout::vertical([Constraint::Length(probs_h), Constraint::Fill(1)]).areas(side_area);
        draw_probabilities(frame, probs, view);
        draw_finished(frame, table, view);
    }

    if let Some(text) = &view.message {
        frame.render_widget(Paragraph::new(format!(" {text}")), message);
    }
    help_bar::draw(frame, help, &view.help);
}

/// Grid cells per screen cell along each side, so the whole grid fits `body` in height (two
/// rows a screen row) and in two thirds of its width: 1 where there is room.
fn grid_scale(side: usize, body: Rect) -> usize {
    let rows = (body.height as usize).saturating_sub(2).max(1) * 2;
    let cols = (body.width as usize * 2 / 3).saturating_sub(2).max(1);
    side.div_ceil(rows).max(side.div_ceil(cols)).max(1)
}

fn draw_grid(frame: &mut Frame, area: Rect, grid: &[GridCell], side: usize) {
    let (w, h) = ((area.width as usize).saturating_sub(2).max(1), (area.height as usize).saturating_sub(2).max(1));
    let scale = side.div_ceil(w).max(side.div_ceil(2 * h)).max(1);
    let title = if scale > 1 { format!(" grid · 1:{scale} ") } else { " grid ".into() };
    let block = Block::bordered().title(Line::styled(title, theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    // A block of scale × scale cells shows what matters most in it: the finger, a contact,
    // free space, then unexplored.
    let rank = |c: GridCell| match c {
        GridCell::Unexplored => 0,
        GridCell::Free => 1,
        GridCell::Contact => 2,
        GridCell::Finger => 3,
    };
    let at = |i: usize, j: usize| grid.get(j * side + i).copied().unwrap_or(GridCell::Unexplored);
    let block_at = |bi: usize, bj: usize| {
        (0..scale * scale)
            .map(|k| (bi * scale + k % scale, bj * scale + k / scale))
            .filter(|(i, j)| *i < side && *j < side)
            .map(|(i, j)| at(i, j))
            .max_by_key(|c| rank(*c))
            .unwrap_or(GridCell::Unexplored)
    };
    let n = side.div_ceil(scale);
    let rows = n.div_ceil(2).min(inner.height as usize);
    let lines: Vec<Line> = (0..rows)
        .map(|r| {
            // Terminal row r shows block rows top-down: upper half bj = n-1-2r, lower bj-1.
            let upper = n - 1 - 2 * r;
            let spans: Vec<Span> = (0..n.min(inner.width as usize))
                .map(|i| {
                    let top = block_at(i, upper);
                    let bottom = if upper > 0 { block_at(i, upper - 1) } else { GridCell::Unexplored };
                    Span::styled("▀", Style::new().fg(colour(top)).bg(colour(bottom)))
                })
                .collect();
            Line::from(spans)
        })
        .collect();
    frame.render_widget(Paragraph::new(lines), inner);
}

/// The cloud from the top (x–y), the front (x–z) and the side (y–z): contacts in yellow, the
/// finger's body in cyan with its tip as a point.
fn draw_cloud(frame: &mut Frame, area: Rect, cloud: &CloudView) {
    let [top, below] = Layout::vertical([Constraint::Percentage(55), Constraint::Fill(1)]).areas(area);
    let [front, side] = Layout::horizontal([Constraint::Percentage(50), Constraint::Fill(1)]).areas(below);
    let (h, z) = (f64::from(cloud.half), f64::from(cloud.height));
    let top_title = format!(" top · x → y ↑ · contacts {} · voxels {} ", cloud.contacts.len(), cloud.explored);
    let views: [(Rect, &str, usize, usize, [f64; 2]); 3] = [
        (top, top_title.as_str(), 0, 1, [-h, h]),
        (front, " front · x → z ↑ ", 0, 2, [0.0, z]),
        (side, " side · y → z ↑ ", 1, 2, [0.0, z]),
    ];
    for (area, title, a, b, vertical) in views {
        let points: Vec<(f64, f64)> = cloud.contacts.iter().map(|p| (f64::from(p[a]), f64::from(p[b]))).collect();
        let (tip, end) =
            ((f64::from(cloud.tip[a]), f64::from(cloud.tip[b])), (f64::from(cloud.top[a]), f64::from(cloud.top[b])));
        let canvas = Canvas::default()
            .block(Block::bordered().title(Line::styled(title, theme::TITLE)))
            .marker(Marker::Braille)
            .x_bounds([-h, h])
            .y_bounds(vertical)
            .paint(move |ctx| {
                ctx.draw(&Points { coords: &points, color: Color::Yellow });
                ctx.draw(&CanvasLine { x1: tip.0, y1: tip.1, x2: end.0, y2: end.1, color: Color::Cyan });
                ctx.draw(&Points { coords: &[tip], color: Color::LightCyan });
            });
        frame.render_widget(canvas, area);
    }
}

/// The bin from the top: grains as shading (denser is brighter), the fingers as `●` (finger 0
/// cyan, 1 blue), the object as `◆` once the episode is over.
fn draw_bin(frame: &mut Frame, area: Rect, bin: &BinView) {
    let title = match bin.lifted {
        Some(true) => " bin · top · lifted ".to_string(),
        Some(false) => " bin · top · not lifted ".to_string(),
        None => " bin · top · x → y ↑ ".to_string(),
    };
    let block = Block::bordered().title(Line::styled(title, theme::TITLE));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let side = bin.side.max(1);
    let cell_of = |p: [f32; 2]| -> Option<(usize, usize)> {
        let f = |v: f32| ((v + bin.half) / (2.0 * bin.half) * side as f32).floor();
        let (i, j) = (f(p[0]), f(p[1]));
        (i >= 0.0 && j >= 0.0 && (i as usize) < side && (j as usize) < side).then_some((i as usize, j as usize))
    };
    let fingers = bin.fingers.map(cell_of);
    let object = bin.object.and_then(cell_of);
    const SHADES: [&str; 5] = ["  ", "░░", "▒▒", "▓▓", "██"];
    let lines: Vec<Line> = (0..side.min(inner.height as usize))
        .map(|r| {
            let j = side - 1 - r;
            let spans: Vec<Span> = (0..side.min(inner.width as usize / 2))
                .map(|i| {
                    if fingers[0] == Some((i, j)) {
                        Span::styled("●", Style::new().fg(Color::Cyan))
                    } else if fingers[1] == Some((i, j)) {
                        Span::styled("●", Style::new().fg(Color::LightBlue))
                    } else if object == Some((i, j)) {
                        Span::styled("◆", Style::new().fg(Color::Magenta))
                    } else {
                        let d = bin.density.get(j * side + i).copied().unwrap_or(0.0).clamp(0.0, 1.0);
                        let k = (d * (SHADES.len() - 1) as f32).round() as usize;
                        Span::styled(SHADES[k], Style::new().fg(Color::DarkGray))
                    }
                })
                .flat_map(|s| {
                    // A marker takes one column of its cell's two.
                    if s.content.chars().count() == 1 { vec![s, Span::raw(" ")] } else { vec![s] }
                })
                .collect();
            Line::from(spans)
        })
        .collect();
    frame.render_widget(Paragraph::new(lines), inner);
}

/// Each finger's force over the last steps against the filter's threshold (a bar per step,
/// yellow above it), the action just taken and the step count.
fn draw_forces(frame: &mut Frame, area: Rect, view: &TrialsView, bin: &BinView) {
    let block = Block::bordered().title(Line::styled(
        format!(" fingers · filter {:.2} N · step {} / {} ", bin.threshold, view.actions, view.max_actions),
        theme::TITLE,
    ));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];
    // Bars to twice the threshold, so the threshold sits mid-height.
    let top = (2.0 * bin.threshold).max(1e-3);
    let width = inner.width.saturating_sub(22) as usize;
    let mut lines: Vec<Line> = Vec::new();
    for (k, forces) in bin.forces.iter().enumerate() {
        let shown = &forces[forces.len().saturating_sub(width)..];
        let mut spans = vec![Span::raw(format!(" finger {k} "))];
        spans.extend(shown.iter().map(|f| {
            let level = ((f / top).clamp(0.0, 1.0) * (BARS.len() - 1) as f32).round() as usize;
            let style = if *f > bin.threshold { Style::new().fg(Color::Yellow) } else { theme::DIM };
            Span::styled(BARS[level].to_string(), style)
        }));
        let now = shown.last().copied().unwrap_or(0.0);
        let state = if now > bin.threshold { "push" } else { "    " };
        spans.push(Span::raw(format!(" {now:>5.2} N {state}")));
        lines.push(Line::from(spans));
    }
    lines.push(Line::raw(""));
    lines.push(Line::from(vec![Span::styled(" action ", theme::DIM), Span::raw(bin.action.clone())]));
    frame.render_widget(Paragraph::new(lines), inner);
}

fn draw_probabilities(frame: &mut Frame, area: Rect, view: &TrialsView) {
    // The cloud's counts are in its top view's title.
    let explored = match &view.scene {
        Scene::Grid { explored, .. } => format!(" · explored {explored}"),
        Scene::Cloud(_) | Scene::Bin(_) => String::new(),
    };
    let block = Block::bordered().title(Line::styled(
        format!(
            " discriminator · stops at {:.0} % · actions {} / {}{explored} ",
            view.threshold * 100.0,
            view.actions,
            view.max_actions,
        ),
        theme::TITLE,
    ));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    // Names as wide as the longest (TANDEM's are digits, TANDEM3D's words).
    let name_w = view.probabilities.iter().map(|(n, _)| n.chars().count()).max().unwrap_or(0).max(4);
    let width = inner.width.saturating_sub(name_w as u16 + 12) as f32;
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
                Span::raw(format!("{mark}{name:>name_w$} ")),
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
    // A retrieval (GEOTACT) names no object and explores no grid: it lifts the object or not.
    let retrieval = matches!(view.scene, Scene::Bin(_));
    let name_w = view
        .finished
        .iter()
        .flat_map(|e| [e.object.chars().count(), if retrieval { 0 } else { e.prediction.chars().count() }])
        .max()
        .unwrap_or(0)
        .clamp(6, 14) as u16;
    // The columns a task has, widest last: those that do not fit the panel go, from the right,
    // rather than every column being cut.
    let mut columns: Vec<(&str, u16)> = if retrieval {
        vec![("ep", 3), ("object", name_w), ("", 12), ("steps", 5)]
    } else {
        vec![("ep", 3), ("object", name_w), ("guess", name_w), ("", 10), ("actions", 7), ("explored", 8)]
    };
    let room = area.width.saturating_sub(2);
    while columns.len() > 4 && columns.iter().map(|(_, w)| w + 1).sum::<u16>() > room {
        columns.pop();
    }
    let header = Row::new(columns.iter().map(|(name, _)| *name)).style(theme::DIM);
    // The newest at the top; as many as fit.
    let rows: Vec<Row> = view
        .finished
        .iter()
        .enumerate()
        .rev()
        .take(area.height.saturating_sub(3) as usize)
        .map(|(k, e)| {
            let verdict = match (e.correct, e.confident) {
                (true, _) if retrieval => Span::styled("✓ lifted", theme::intent(crate::IntentKind::Open)),
                (false, _) if retrieval => Span::styled("✗ not lifted", theme::ALARM),
                (true, true) => Span::styled("✓", theme::intent(crate::IntentKind::Open)),
                (true, false) => Span::styled("✓ at limit", theme::DIM),
                (false, _) => Span::styled("✗", theme::ALARM),
            };
            let mut cells = vec![Cell::from(e.index.to_string()), Cell::from(e.object.clone())];
            if retrieval {
                cells.extend([Cell::from(Line::from(verdict)), Cell::from(e.actions.to_string())]);
            } else {
                cells.extend([
                    Cell::from(e.prediction.clone()),
                    Cell::from(Line::from(verdict)),
                    Cell::from(e.actions.to_string()),
                    Cell::from(e.explored.to_string()),
                ]);
            }
            cells.truncate(columns.len());
            let row = Row::new(cells);
            if view.selected == Some(k) { row.style(theme::selected(true)) } else { row }
        })
        .collect();
    let widths: Vec<Constraint> = columns.iter().map(|(_, w)| Constraint::Length(*w)).collect();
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
            noise: "0.5 %".into(),
            title: "episode 3 of 10".into(),
            scene: Scene::Grid { grid, side, explored: 21 },
            actions: 42,
            max_actions: 2000,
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
    fn a_contact_cloud_is_drawn_from_the_top_the_front_and_the_side() {
        // Contacts around a can at the area's centre, the finger upright beside it.
        let contacts: Vec<[f32; 3]> = (0..24)
            .map(|k| {
                let a = k as f32 * std::f32::consts::TAU / 24.0;
                [0.035 * a.cos(), 0.035 * a.sin(), 0.02 + 0.004 * (k % 5) as f32]
            })
            .collect();
        let cloud = CloudView {
            contacts,
            tip: [-0.05, 0.0, 0.03],
            top: [-0.05, 0.0, 0.11],
            half: 0.15,
            height: 0.2,
            explored: 88,
        };
        let v = TrialsView {
            method: "not-go-back".into(),
            noise: "0.025 %".into(),
            scene: Scene::Cloud(cloud),
            probabilities: vec![("MustardBottle".into(), 0.3), ("TomatoSoupCan".into(), 0.99)],
            ..view()
        };
        let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
        terminal.draw(|f| draw(f, f.area(), &v)).unwrap();
        insta::assert_snapshot!(terminal.backend());
        let text: String = terminal.backend().buffer().content().iter().map(|c| c.symbol()).collect();
        assert!(text.contains("top · x → y ↑") && text.contains("front") && text.contains("side"));
        assert!(text.contains("contacts 24 · voxels 88") && text.contains("TomatoSoupCan"));
        assert!(text.contains("noise 0.025 %"));
    }

    #[test]
    fn the_bin_shows_grains_fingers_forces_against_the_filter_and_the_object_only_at_the_end() {
        let side = 16;
        let density: Vec<f32> = (0..side * side).map(|k| if k % side < 8 { 1.0 } else { 0.25 }).collect();
        let bin = BinView {
            density,
            side,
            half: 0.2,
            fingers: [[-0.05, -0.1], [0.09, -0.1]],
            object: None,
            forces: [vec![1.0, 2.0, 9.5, 12.0], vec![0.5, 0.8, 1.0, 1.2]],
            threshold: 8.5,
            action: "forward".into(),
            lifted: None,
        };
        let v = TrialsView {
            method: "a2g".into(),
            noise: "none".into(),
            scene: Scene::Bin(bin.clone()),
            probabilities: vec![],
            truth: None,
            ..view()
        };
        let mut terminal = Terminal::new(TestBackend::new(100, 26)).unwrap();
        terminal.draw(|f| draw(f, f.area(), &v)).unwrap();
        insta::assert_snapshot!(terminal.backend());
        let text: String = terminal.backend().buffer().content().iter().map(|c| c.symbol()).collect();
        assert!(text.contains("filter 8.50 N · step 42 / 2000") && text.contains("12.00 N push"), "{text}");
        assert!(text.contains("1.20 N     ") && text.contains("action forward"));
        assert_eq!(text.matches('●').count(), 2);
        assert!(!text.contains('◆'), "the object is hidden while the episode runs");
        let done =
            TrialsView { scene: Scene::Bin(BinView { object: Some([0.0, 0.0]), lifted: Some(true), ..bin }), ..v };
        terminal.draw(|f| draw(f, f.area(), &done)).unwrap();
        let text: String = terminal.backend().buffer().content().iter().map(|c| c.symbol()).collect();
        assert!(text.contains('◆') && text.contains("lifted"));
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
