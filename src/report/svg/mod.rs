//! Standalone SVG figures for session reports, written as strings.
//!
//! Every function takes plain data and returns one complete, well-formed SVG document with the same look: white
//! background, system sans-serif, 12 px labels, a title, axes with ticks on a 1-2-5 step, and a legend when there
//! is more than one series. Intent series named `open`, `close` or `relax` get the lab's intent colours everywhere,
//! so a reader never has to check the legend to tell them apart. Numbers are written with at most two decimals to
//! keep the files small; non-finite values are skipped rather than drawn.

mod decimate;
mod doc;
mod layout;
mod legend;
mod scale;

use decimate::*;
use doc::*;
use layout::*;
use legend::*;
use scale::*;
use std::fmt::Write as _;

/// Colour of the *open* intent.
pub const OPEN: &str = "#2e9e44";
/// Colour of the *close* intent.
pub const CLOSE: &str = "#d03a2f";
/// Colour of the *relax* intent.
pub const RELAX: &str = "#6b7280";
/// Colours handed out in order to series that are not intents and have no colour of their own. Green, red and
/// grey are left out so nothing is mistaken for an intent.
pub const PALETTE: [&str; 6] = ["#2563eb", "#f59e0b", "#7c3aed", "#0891b2", "#db2777", "#92400e"];
/// At most this many points per trace in [`signal_traces`], whatever the recording's length.
pub const MAX_TRACE_POINTS: usize = 2000;

const FONT: &str = "system-ui, -apple-system, 'Segoe UI', Roboto, Helvetica, Arial, sans-serif";
const INK: &str = "#1f2937";
const MUTED: &str = "#6b7280";
const GRID: &str = "#e5e7eb";
const AXIS: &str = "#9ca3af";
/// Approximate advance of one character of 12 px text, for laying out margins without a font.
const CHAR_W: f64 = 6.6;
const MIN_WIDTH: u32 = 160;
const MIN_HEIGHT: u32 = 120;
const LEGEND_CHARS: usize = 28;

/// Title and size of one figure. Sizes below 160×120 are raised to that.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    pub width: u32,
    pub height: u32,
}

impl Figure {
    /// A 640×360 figure.
    pub fn new(title: impl Into<String>) -> Self {
        Figure { title: title.into(), width: 640, height: 360 }
    }

    pub fn with_size(mut self, width: u32, height: u32) -> Self {
        self.width = width;
        self.height = height;
        self
    }

    fn size(&self) -> (f64, f64) {
        (self.width.max(MIN_WIDTH) as f64, self.height.max(MIN_HEIGHT) as f64)
    }
}

impl Default for Figure {
    fn default() -> Self {
        Figure::new("")
    }
}

/// One line of a [`line_chart`]: `(x, y)` points in drawing order. `colour` is any SVG colour; `None` picks the
/// intent colour for `open`/`close`/`relax` and the next [`PALETTE`] colour otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub colour: Option<String>,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, colour: None }
    }

    pub fn with_colour(mut self, colour: impl Into<String>) -> Self {
        self.colour = Some(colour.into());
        self
    }
}

/// One colour of a [`scatter`], e.g. the embeddings of one intent.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterGroup {
    pub name: String,
    pub colour: Option<String>,
    pub points: Vec<[f64; 2]>,
}

impl ScatterGroup {
    pub fn new(name: impl Into<String>, points: Vec<[f64; 2]>) -> Self {
        ScatterGroup { name: name.into(), colour: None, points }
    }

    pub fn with_colour(mut self, colour: impl Into<String>) -> Self {
        self.colour = Some(colour.into());
        self
    }
}

/// One bar per category of a [`bar_chart`]; `values[i]` belongs to `categories[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BarSeries {
    pub name: String,
    pub values: Vec<f64>,
    pub colour: Option<String>,
}

impl BarSeries {
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        BarSeries { name: name.into(), values, colour: None }
    }

    pub fn with_colour(mut self, colour: impl Into<String>) -> Self {
        self.colour = Some(colour.into());
        self
    }
}

/// Lines with a marker at every point. `y_range` fixes the y axis (e.g. `(0.0, 1.0)` for accuracies) and clips
/// what falls outside; `None`, or a range that is empty or not finite, fits the axis to the data. When every x is
/// a whole number (iterations, sessions) the x ticks are whole numbers too.
pub fn line_chart(
    fig: &Figure,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    y_range: Option<(f64, f64)>,
) -> String {
    let colours = assign_colours(series.iter().map(|s| (s.name.as_str(), s.colour.as_deref())));
    let points = || series.iter().flat_map(|s| s.points.iter().copied()).filter(|&(x, y)| finite2(x, y));
    let whole_x = points().all(|(x, _)| x.fract() == 0.0);
    let x_ticks = extent(points().map(|p| p.0)).map_or(Ticks::UNIT, |(lo, hi)| Ticks::nice(lo, hi, 6.0, whole_x));
    let y_ticks = match valid_range(y_range) {
        Some((lo, hi)) => Ticks::fixed(lo, hi, 5.0),
        None => extent(points().map(|p| p.1)).map_or(Ticks::UNIT, |(lo, hi)| Ticks::nice(lo, hi, 5.0, false)),
    };
    let legend: Vec<LegendItem> = if series.len() > 1 {
        series.iter().zip(&colours).map(|(s, c)| LegendItem::new(&s.name, Mark::Line(c.clone()))).collect()
    } else {
        Vec::new()
    };

    let mut chart = Chart::numeric(fig, &x_ticks, &y_ticks, x_label, y_label, &legend);
    if points().next().is_none() {
        chart.doc.no_data(&chart.plot, "no data");
    }
    chart.doc.open_clip(&chart.plot, 4.0);
    for (s, colour) in series.iter().zip(&colours) {
        let mut d = String::new();
        let mut run = 0;
        for &(x, y) in &s.points {
            if !finite2(x, y) {
                run = 0;
                continue;
            }
            let _ = write!(d, "{}{},{}", path_command(run), num(chart.x.map(x)), num(chart.y.map(y)));
            run += 1;
        }
        let colour = esc(colour);
        if d.contains('L') {
            let _ = writeln!(
                chart.doc.out,
                r##"<path class="line" d="{d}" fill="none" stroke="{colour}" stroke-width="1.8" stroke-linejoin="round"/>"##
            );
        }
        let _ = write!(chart.doc.out, r##"<g fill="{colour}">"##);
        for &(x, y) in s.points.iter().filter(|&&(x, y)| finite2(x, y)) {
            let _ = write!(
                chart.doc.out,
                r##"<circle class="marker" cx="{}" cy="{}" r="2.5"/>"##,
                num(chart.x.map(x)),
                num(chart.y.map(y))
            );
        }
        chart.doc.out.push_str("</g>\n");
    }
    chart.doc.close_clip();
    chart.finish()
}

/// A grid of values on a diverging blue–white–red scale centred on 0 (white is 0, full colour is the largest
/// magnitude), with each value printed in its cell to two decimals and a colour bar beside it. Rows are
/// `values[i]`, e.g. one intent's LDA weights over electrodes e0..e7; ragged or missing values are grey cells.
pub fn heat_map(fig: &Figure, row_labels: &[String], col_labels: &[String], values: &[Vec<f64>]) -> String {
    let rows = row_labels.len().max(values.len());
    let cols = col_labels.len().max(values.iter().map(Vec::len).max().unwrap_or(0));
    let value = |r: usize, c: usize| values.get(r).and_then(|row| row.get(c)).copied().filter(|v| v.is_finite());
    let max_abs = values.iter().flatten().filter(|v| v.is_finite()).fold(0.0_f64, |m, v| m.max(v.abs()));
    let scale = if max_abs > 0.0 { max_abs } else { 1.0 };

    let mut grid = Grid::new(fig, row_labels, col_labels, rows, cols, "", "", 72.0);
    if rows == 0 || cols == 0 {
        grid.doc.no_data(&grid.plot, "no data");
        return grid.doc.finish();
    }
    let font = fit_font(grid.cell_w, grid.cell_h, 5, 1);
    for r in 0..rows {
        for c in 0..cols {
            let (x, y) = grid.cell_origin(r, c);
            let (fill, label, ink) = match value(r, c) {
                Some(v) => {
                    let t = v / scale;
                    (diverging(t), format!("{v:.2}"), if t.abs() > 0.55 { "#ffffff" } else { INK })
                }
                None => ("#f3f4f6".to_string(), "n/a".to_string(), MUTED),
            };
            grid.doc.rect(x, y, grid.cell_w, grid.cell_h, &fill, r##" class="cell" stroke="#ffffff""##);
            if let Some(font) = font {
                grid.doc.text(
                    x + grid.cell_w / 2.0,
                    y + grid.cell_h / 2.0,
                    "middle",
                    &label,
                    &format!(r##" dy="0.35em" font-size="{}" fill="{ink}""##, num(font)),
                );
            }
        }
    }

    // Colour bar: stacked steps rather than a gradient, so no ids can clash when figures are composed.
    let (bar_x, steps) = (grid.plot.right() + 16.0, 24);
    let step_h = grid.plot.height / steps as f64;
    for i in 0..steps {
        let t = 1.0 - (i as f64 + 0.5) / steps as f64 * 2.0;
        grid.doc.rect(bar_x, grid.plot.top + i as f64 * step_h, 12.0, step_h + 0.3, &diverging(t), "");
    }
    grid.doc.rect(bar_x, grid.plot.top, 12.0, grid.plot.height, "none", &format!(r##" stroke="{AXIS}""##));
    for (label, y) in [
        (fmt_value(scale), grid.plot.top),
        ("0".to_string(), grid.plot.top + grid.plot.height / 2.0),
        (fmt_value(-scale), grid.plot.bottom()),
    ] {
        grid.doc.text(bar_x + 16.0, y, "start", &label, r##" dy="0.35em""##);
    }
    grid.doc.finish()
}

/// Small translucent circles, one colour per group, e.g. t-SNE embeddings per intent. The axes are labelled
/// `t-SNE 1` and `t-SNE 2`; their values carry no units.
pub fn scatter(fig: &Figure, groups: &[ScatterGroup]) -> String {
    let colours = assign_colours(groups.iter().map(|g| (g.name.as_str(), g.colour.as_deref())));
    let points = || groups.iter().flat_map(|g| g.points.iter().copied()).filter(|&[x, y]| finite2(x, y));
    let x_ticks = extent(points().map(|p| p[0])).map_or(Ticks::UNIT, |(lo, hi)| Ticks::nice(lo, hi, 6.0, false));
    let y_ticks = extent(points().map(|p| p[1])).map_or(Ticks::UNIT, |(lo, hi)| Ticks::nice(lo, hi, 5.0, false));
    let legend: Vec<LegendItem> = if groups.len() > 1 {
        groups.iter().zip(&colours).map(|(g, c)| LegendItem::new(&g.name, Mark::Dot(c.clone()))).collect()
    } else {
        Vec::new()
    };

    let mut chart = Chart::numeric(fig, &x_ticks, &y_ticks, "t-SNE 1", "t-SNE 2", &legend);
    if points().next().is_none() {
        chart.doc.no_data(&chart.plot, "no data");
    }
    for (g, colour) in groups.iter().zip(&colours) {
        let _ = write!(chart.doc.out, r##"<g fill="{}" fill-opacity="0.6">"##, esc(colour));
        for &[x, y] in g.points.iter().filter(|&&[x, y]| finite2(x, y)) {
            let _ = write!(
                chart.doc.out,
                r##"<circle class="point" cx="{}" cy="{}" r="3"/>"##,
                num(chart.x.map(x)),
                num(chart.y.map(y))
            );
        }
        chart.doc.out.push_str("</g>\n");
    }
    chart.finish()
}

/// Several figures in one document, `columns` to a row, each in a nested `<svg>` at its offset, under a common
/// title; e.g. the t-SNE embeddings before and after adaptation. Each cell is as large as the largest panel.
/// Panels are meant to be documents from this module; anything that is not an `<svg>` document becomes an
/// empty panel saying so, never raw text in the output.
pub fn panels(title: &str, panels: &[String], columns: usize) -> String {
    let columns = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(columns).max(1);
    let bodies: Vec<Option<&str>> = panels.iter().map(|p| svg_body(p)).collect();
    let sizes: Vec<(f64, f64)> = bodies.iter().map(|b| b.and_then(root_size).unwrap_or((640.0, 360.0))).collect();
    let cell_w = sizes.iter().map(|s| s.0).fold(if panels.is_empty() { 640.0 } else { 0.0 }, f64::max);
    let cell_h = sizes.iter().map(|s| s.1).fold(if panels.is_empty() { 360.0 } else { 0.0 }, f64::max);
    let top = if title.trim().is_empty() { 0.0 } else { 36.0 };
    let (width, height) = (cell_w * columns as f64, top + cell_h * rows as f64);

    let mut doc = Doc::new(width, height);
    doc.title(title, width);
    if panels.is_empty() {
        let plot = Plot { left: 0.0, top, width, height: height - top };
        doc.no_data(&plot, "no panels");
    }
    for (i, (body, &(w, h))) in bodies.iter().zip(&sizes).enumerate() {
        let x = (i % columns) as f64 * cell_w + (cell_w - w) / 2.0;
        let y = top + (i / columns) as f64 * cell_h;
        let _ = writeln!(
            doc.out,
            r##"<svg class="panel" x="{}" y="{}" width="{}" height="{}">"##,
            num(x),
            num(y),
            num(w),
            num(h)
        );
        match body {
            Some(body) => doc.out.push_str(body),
            None => doc.no_data(&Plot { left: 0.0, top: 0.0, width: w, height: h }, "not an SVG document"),
        }
        doc.out.push_str("\n</svg>\n");
    }
    doc.finish()
}

/// EMG as one stacked trace per channel, each scaled to its own lane, over a time axis in seconds, with the
/// cue's label shaded behind (`1` open light green, `2` close light red; `0` relax and other labels unshaded).
/// Each trace keeps the minimum and maximum of every bucket of samples, at most [`MAX_TRACE_POINTS`] points, so
/// spikes survive and a 90-minute recording stays a small file. Channels without a name are called `emg<i>`; a
/// rate that is not positive puts the axis in samples.
pub fn signal_traces(fig: &Figure, rate_hz: f64, channels: &[Vec<f32>], labels: &[u8], names: &[String]) -> String {
    let rate_ok = rate_hz.is_finite() && rate_hz > 0.0;
    let (rate, x_label) = if rate_ok { (rate_hz, "time (s)") } else { (1.0, "sample") };
    let samples = channels.iter().map(Vec::len).max().unwrap_or(0).max(labels.len());
    let lane_names: Vec<String> =
        (0..channels.len()).map(|i| names.get(i).cloned().unwrap_or_else(|| format!("emg{i}"))).collect();
    let x_ticks = Ticks::fixed(0.0, samples.saturating_sub(1) as f64 / rate, 8.0);
    let legend = [
        LegendItem::new("relax", Mark::Swatch("#ffffff".into(), 1.0)),
        LegendItem::new("open", Mark::Swatch(OPEN.into(), 0.18)),
        LegendItem::new("close", Mark::Swatch(CLOSE.into(), 0.18)),
    ];
    let name_w = lane_names.iter().map(|n| text_width(n)).fold(0.0, f64::max);
    let (mut doc, plot) = frame(fig, 16.0 + name_w, 16.0 + legend_width(&legend), 40.0);
    let x = Scale::new(x_ticks.lo, x_ticks.hi, plot.left, plot.right());

    for (label, start, end) in crate::session::label_runs(labels.iter().copied()) {
        let fill = match label {
            1 => OPEN,
            2 => CLOSE,
            _ => continue,
        };
        let x0 = x.map(start as f64 / rate).clamp(plot.left, plot.right());
        let x1 = x.map(end as f64 / rate).clamp(plot.left, plot.right());
        doc.rect(x0, plot.top, x1 - x0, plot.height, fill, r##" class="band" fill-opacity="0.18""##);
    }

    if channels.is_empty() || samples == 0 {
        doc.no_data(&plot, "no data");
    }
    let lane_h = plot.height / channels.len().max(1) as f64;
    for (i, (channel, name)) in channels.iter().zip(&lane_names).enumerate() {
        let lane_top = plot.top + i as f64 * lane_h;
        if i > 0 {
            doc.line(plot.left, lane_top, plot.right(), lane_top, GRID, "");
        }
        doc.text(plot.left - 8.0, lane_top + lane_h / 2.0, "end", name, r##" dy="0.35em""##);
        let (lo, hi) = extent(channel.iter().map(|&v| v as f64)).unwrap_or((0.0, 1.0));
        let (lo, hi) = widen(lo, hi);
        let y = Scale::new(lo, hi, lane_top + lane_h * 0.9, lane_top + lane_h * 0.1);
        let mut d = String::new();
        for segment in decimate(channel, MAX_TRACE_POINTS) {
            for (k, &(sample, value)) in segment.iter().enumerate() {
                let _ =
                    write!(d, "{}{},{}", path_command(k), num(x.map(sample as f64 / rate)), num(y.map(value as f64)));
            }
        }
        if !d.is_empty() {
            let _ =
                writeln!(doc.out, r##"<path class="trace" d="{d}" fill="none" stroke="{INK}" stroke-width="0.8"/>"##);
        }
    }
    x_axis(&mut doc, &plot, &x_ticks, &x, x_label);
    axis_lines(&mut doc, &plot);
    draw_legend(&mut doc, &plot, &legend);
    doc.finish()
}

/// Grouped bars: one group per category, one bar per series, e.g. per-class accuracy of several methods. Bars
/// start at 0 (or at the edge of `y_range` nearest 0); values outside `y_range` are cut at its edge and
/// non-finite values leave a gap.
pub fn bar_chart(
    fig: &Figure,
    y_label: &str,
    categories: &[String],
    series: &[BarSeries],
    y_range: Option<(f64, f64)>,
) -> String {
    let colours = assign_colours(series.iter().map(|s| (s.name.as_str(), s.colour.as_deref())));
    let count = categories.len().max(series.iter().map(|s| s.values.len()).max().unwrap_or(0));
    let values = || series.iter().flat_map(|s| s.values.iter().copied()).filter(|v| v.is_finite());
    let y_ticks = match valid_range(y_range) {
        Some((lo, hi)) => Ticks::fixed(lo, hi, 5.0),
        None => extent(values().chain([0.0])).map_or(Ticks::UNIT, |(lo, hi)| Ticks::nice(lo, hi, 5.0, false)),
    };
    let legend: Vec<LegendItem> = if series.len() > 1 {
        series.iter().zip(&colours).map(|(s, c)| LegendItem::new(&s.name, Mark::Swatch(c.clone(), 1.0))).collect()
    } else {
        Vec::new()
    };
    let y_tick_w = y_ticks.labels().iter().map(|l| text_width(l)).fold(0.0, f64::max);
    let left = if y_label.is_empty() { 14.0 } else { 30.0 } + y_tick_w;
    let (mut doc, plot) = frame(fig, left, 16.0 + legend_width(&legend), 40.0);
    let y = Scale::new(y_ticks.lo, y_ticks.hi, plot.bottom(), plot.top);
    y_axis(&mut doc, &plot, &y_ticks, &y, y_label);

    let band = plot.width / count.max(1) as f64;
    let bar_w = band * 0.8 / series.len().max(1) as f64;
    let baseline = y.map(0.0_f64.clamp(y_ticks.lo, y_ticks.hi));
    if count == 0 || values().next().is_none() {
        doc.no_data(&plot, "no data");
    }
    for (k, (s, colour)) in series.iter().zip(&colours).enumerate() {
        let _ = write!(doc.out, r##"<g fill="{}">"##, esc(colour));
        for (i, &v) in s.values.iter().enumerate().filter(|(_, v)| v.is_finite()) {
            let top = y.map(v).clamp(plot.top, plot.bottom());
            let bar_x = plot.left + i as f64 * band + band * 0.1 + k as f64 * bar_w;
            let _ = write!(
                doc.out,
                r##"<rect class="bar" x="{}" y="{}" width="{}" height="{}"/>"##,
                num(bar_x),
                num(top.min(baseline)),
                num((bar_w - 1.0).max(0.5)),
                num((top - baseline).abs())
            );
        }
        doc.out.push_str("</g>\n");
    }
    for i in 0..count {
        let label = categories.get(i).map_or("", String::as_str);
        let centre = plot.left + (i as f64 + 0.5) * band;
        doc.line(centre, plot.bottom(), centre, plot.bottom() + 4.0, AXIS, "");
        doc.text(centre, plot.bottom() + 16.0, "middle", &truncate(label, (band / CHAR_W) as usize), "");
    }
    axis_lines(&mut doc, &plot);
    draw_legend(&mut doc, &plot, &legend);
    doc.finish()
}

/// True intents down, predicted across; each cell is shaded by its share of its row and shows the count and
/// that share as a percentage. A row with no samples shows `–` for its shares.
pub fn confusion_matrix(fig: &Figure, labels: &[String], counts: &[Vec<u64>]) -> String {
    let n = labels.len().max(counts.len()).max(counts.iter().map(Vec::len).max().unwrap_or(0));
    let count = |r: usize, c: usize| counts.get(r).and_then(|row| row.get(c)).copied().unwrap_or(0);
    let mut grid = Grid::new(fig, labels, labels, n, n, "true", "predicted", 16.0);
    if n == 0 {
        grid.doc.no_data(&grid.plot, "no data");
        return grid.doc.finish();
    }
    let font = fit_font(grid.cell_w, grid.cell_h, 6, 2);
    for r in 0..n {
        let total: u64 = (0..n).map(|c| count(r, c)).sum();
        for c in 0..n {
            let (x, y) = grid.cell_origin(r, c);
            let k = count(r, c);
            let share = (total > 0).then(|| k as f64 / total as f64);
            let fraction = share.unwrap_or(0.0);
            let fill = lerp_colour((255, 255, 255), (33, 102, 172), fraction);
            grid.doc.rect(x, y, grid.cell_w, grid.cell_h, &fill, r##" class="cell" stroke="#ffffff""##);
            if let Some(font) = font {
                let ink = if fraction > 0.5 { "#ffffff" } else { INK };
                let percent =
                    share.map_or("–".to_string(), |s| format!("{}%", trim_number(format!("{:.1}", s * 100.0))));
                let (cx, cy) = (x + grid.cell_w / 2.0, y + grid.cell_h / 2.0);
                let attrs = format!(r##" font-size="{}" fill="{ink}""##, num(font));
                grid.doc.text(cx, cy - font * 0.2, "middle", &k.to_string(), &attrs);
                grid.doc.text(cx, cy + font * 1.0, "middle", &percent, &attrs);
            }
        }
    }
    grid.doc.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks what these figures rely on for well-formed XML: one root element, balanced and correctly nested
    /// tags, quoted and unique attributes, no text outside the root, and no `<` or stray `&` in text or values.
    fn check_xml(doc: &str) -> Result<(), String> {
        let mut stack: Vec<&str> = Vec::new();
        let mut roots = 0;
        let mut rest = doc;
        while !rest.is_empty() {
            let Some(open) = rest.find('<') else {
                check_text(rest, stack.is_empty())?;
                break;
            };
            check_text(&rest[..open], stack.is_empty())?;
            rest = &rest[open..];
            if let Some(body) = rest.strip_prefix("<!--") {
                rest = &body[body.find("-->").ok_or("unclosed comment")? + 3..];
                continue;
            }
            let close = tag_end(rest).ok_or_else(|| format!("unclosed tag at {:?}", &rest[..rest.len().min(40)]))?;
            let tag = &rest[1..close];
            rest = &rest[close + 1..];
            if let Some(name) = tag.strip_prefix('/') {
                let name = name.trim();
                match stack.pop() {
                    Some(open) if open == name => {}
                    other => return Err(format!("</{name}> closes {other:?}")),
                }
                continue;
            }
            let self_closing = tag.ends_with('/');
            let inner = tag.trim_end_matches('/');
            let name_end = inner.find(char::is_whitespace).unwrap_or(inner.len());
            let name = &inner[..name_end];
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == ':') {
                return Err(format!("bad tag name {name:?}"));
            }
            check_attributes(&inner[name_end..])?;
            if stack.is_empty() {
                roots += 1;
                if roots > 1 {
                    return Err("more than one root element".into());
                }
            }
            if !self_closing {
                stack.push(name);
            }
        }
        match (stack.last(), roots) {
            (Some(open), _) => Err(format!("<{open}> never closed")),
            (None, 1) => Ok(()),
            (None, n) => Err(format!("{n} root elements")),
        }
    }

    /// The `>` ending the tag that starts `s`, skipping quoted values.
    fn tag_end(s: &str) -> Option<usize> {
        let mut quote = None;
        for (i, c) in s.char_indices().skip(1) {
            match (quote, c) {
                (None, '"' | '\'') => quote = Some(c),
                (Some(q), c) if c == q => quote = None,
                (None, '>') => return Some(i),
                (None, '<') => return None,
                _ => {}
            }
        }
        None
    }

    fn check_attributes(mut s: &str) -> Result<(), String> {
        let mut seen = Vec::new();
        loop {
            s = s.trim_start();
            if s.is_empty() {
                return Ok(());
            }
            let eq = s.find('=').ok_or_else(|| format!("attribute without value: {s:?}"))?;
            let name = &s[..eq];
            if name.is_empty() || name.contains(char::is_whitespace) || seen.contains(&name) {
                return Err(format!("bad or repeated attribute name {name:?}"));
            }
            seen.push(name);
            let after = &s[eq + 1..];
            let quote = after.chars().next().filter(|c| *c == '"' || *c == '\'').ok_or("unquoted attribute")?;
            let end = after[1..].find(quote).ok_or("unterminated attribute")? + 1;
            check_entities(&after[1..end])?;
            if after[1..end].contains('<') {
                return Err("'<' in attribute value".into());
            }
            s = &after[end + 1..];
            if !(s.is_empty() || s.starts_with(char::is_whitespace)) {
                return Err(format!("no space after attribute {name}"));
            }
        }
    }

    fn check_text(text: &str, outside_root: bool) -> Result<(), String> {
        if outside_root && !text.trim().is_empty() {
            return Err(format!("text outside the root: {text:?}"));
        }
        check_entities(text)
    }

    fn check_entities(text: &str) -> Result<(), String> {
        for (i, _) in text.match_indices('&') {
            let entity = &text[i..text[i..].find(';').map_or(text.len(), |e| i + e + 1)];
            let known = ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"].contains(&entity)
                || entity
                    .strip_prefix("&#")
                    .and_then(|e| e.strip_suffix(';'))
                    .is_some_and(|n| n.parse::<u32>().is_ok());
            if !known {
                return Err(format!("stray & at {entity:?}"));
            }
        }
        Ok(())
    }

    /// Well-formed, nothing non-finite written out, and no number with more than two decimals.
    fn assert_clean(doc: &str) {
        if let Err(e) = check_xml(doc) {
            panic!("not well-formed: {e}\n{doc}");
        }
        assert!(!doc.contains("NaN") && !doc.contains("inf"), "non-finite number in\n{doc}");
        let bytes = doc.as_bytes();
        for (i, _) in doc.match_indices('.') {
            if i > 0 && bytes[i - 1].is_ascii_digit() {
                let decimals = bytes[i + 1..].iter().take_while(|b| b.is_ascii_digit()).count();
                assert!(decimals <= 2, "{decimals} decimals near {:?}", &doc[i.saturating_sub(12)..i + 8]);
            }
        }
    }

    fn count(doc: &str, needle: &str) -> usize {
        doc.matches(needle).count()
    }

    /// The `d` values of every `<path class="{class}"`.
    fn path_data<'a>(doc: &'a str, class: &str) -> Vec<&'a str> {
        let key = format!(r#"<path class="{class}" d=""#);
        doc.match_indices(&key)
            .map(|(i, _)| {
                let start = i + key.len();
                &doc[start..start + doc[start..].find('"').unwrap()]
            })
            .collect()
    }

    fn names(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_checker_rejects_what_is_not_well_formed() {
        assert_eq!(check_xml(r#"<svg a="1"><g><rect/></g><text>a &amp; b</text></svg>"#), Ok(()));
        for bad in [
            "<svg><g></svg>",
            "<svg></g></svg>",
            "<svg><text>a & b</text></svg>",
            "<svg><text>a < b</text></svg>",
            "<svg a=1></svg>",
            r#"<svg a="1" a="2"></svg>"#,
            r#"<svg a="x&y"></svg>"#,
            "<svg></svg><svg></svg>",
            "hello<svg></svg>",
            "<svg>",
        ] {
            assert!(check_xml(bad).is_err(), "accepted {bad:?}");
        }
    }

    #[test]
    fn ticks_step_by_one_two_or_five() {
        assert_eq!(nice_step(1.0, 5.0), 0.2);
        assert_eq!(nice_step(100.0, 5.0), 20.0);
        assert_eq!(nice_step(23.0, 5.0), 5.0);
        assert_eq!(nice_step(7.0, 5.0), 2.0);
        assert_eq!(nice_step(0.03, 6.0), 0.005);
        let ticks = Ticks::nice(0.13, 0.87, 5.0, false);
        assert_eq!((ticks.lo, ticks.hi, ticks.step), (0.0, 1.0, 0.2));
        assert_eq!(ticks.labels(), ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        assert_eq!(Ticks::nice(1.0, 3.0, 6.0, true).labels(), ["1", "2", "3"]);
    }

    #[test]
    fn a_constant_or_non_finite_interval_gets_room() {
        assert_eq!(widen(0.0, 0.0), (-1.0, 1.0));
        assert_eq!(widen(5.0, 5.0), (4.5, 5.5));
        assert_eq!(widen(f64::NAN, 1.0), (0.0, 1.0));
        assert_eq!(widen(2.0, 1.0), (1.0, 2.0));
    }

    #[test]
    fn numbers_keep_at_most_two_decimals() {
        assert_eq!([num(1.0 / 3.0), num(2.5), num(-0.001), num(10.0), num(f64::NAN)], ["0.33", "2.5", "0", "10", "0"]);
        assert_eq!(
            [tick_label(0.25, 0.05), tick_label(1500.0, 500.0), tick_label(0.004, 0.002)],
            ["0.25", "1500", "4.0e-3"]
        );
    }

    #[test]
    fn text_is_escaped_for_xml() {
        assert_eq!(esc(r#"a<b & "c" 'd'>"#), "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;");
        assert_eq!(esc("bell\u{7}"), "bell ");
    }

    #[test]
    fn line_chart_draws_a_marker_per_finite_point_and_a_legend() {
        let series = [
            Series::new("train", vec![(1.0, 0.5), (2.0, 0.7), (3.0, 0.9)]),
            Series::new("test", vec![(1.0, 0.4), (2.0, f64::NAN), (3.0, 0.6), (4.0, 0.65)]),
        ];
        let doc =
            line_chart(&Figure::new("Accuracy per iteration"), "iteration", "accuracy", &series, Some((0.0, 1.0)));
        assert_clean(&doc);
        assert!(doc.contains("Accuracy per iteration") && doc.contains(">iteration<") && doc.contains(">accuracy<"));
        assert_eq!(count(&doc, r#"class="marker""#), 6);
        assert_eq!(count(&doc, r#"class="legend-item""#), 2);
        assert!(doc.contains(">train<") && doc.contains(">test<"));
        assert!(doc.contains(">0<") && doc.contains(">1.0<"), "the fixed y range sets the ticks");
        assert_eq!(count(&doc, r#"overflow="hidden""#), 1, "marks are clipped to the fixed range");
        // The NaN splits the test line in two pieces (the first a lone point) rather than bridging the gap.
        assert_eq!(path_data(&doc, "line").iter().map(|d| count(d, "M")).collect::<Vec<_>>(), [1, 2]);
        assert!(doc.contains(r##"fill="#2563eb""##) && doc.contains(r##"fill="#f59e0b""##), "palette colours in order");
    }

    #[test]
    fn intent_series_get_the_intent_colours_and_a_single_series_no_legend() {
        let series = [Series::new("Open", vec![(0.0, 1.0)]), Series::new("close", vec![(0.0, 2.0)])];
        let doc = line_chart(&Figure::new("intents"), "x", "y", &series, None);
        assert!(doc.contains(&format!(r#"fill="{OPEN}""#)) && doc.contains(&format!(r#"fill="{CLOSE}""#)));
        let own = [Series::new("relax", vec![(0.0, 1.0)]).with_colour("#123456")];
        let doc = line_chart(&Figure::new("one"), "x", "y", &own, None);
        assert!(doc.contains(r##"fill="#123456""##) && !doc.contains(RELAX));
        assert_eq!(count(&doc, "legend-item"), 0);
    }

    #[test]
    fn line_chart_without_data_still_draws_axes_and_says_so() {
        for series in [vec![], vec![Series::new("empty", vec![]), Series::new("nan", vec![(f64::NAN, 1.0)])]] {
            let doc = line_chart(&Figure::new("nothing yet"), "iteration", "accuracy", &series, None);
            assert_clean(&doc);
            assert!(doc.contains(">no data<") && doc.contains("<line "));
            assert_eq!(count(&doc, "class=\"marker\""), 0);
        }
    }

    #[test]
    fn line_chart_copes_with_one_point_and_constant_values() {
        let one = line_chart(&Figure::new("one"), "x", "y", &[Series::new("s", vec![(3.0, 0.8)])], None);
        assert_clean(&one);
        assert_eq!(count(&one, "class=\"marker\""), 1);
        assert!(!one.contains("no data"));
        let flat = [Series::new("s", vec![(0.0, 2.0), (1.0, 2.0), (2.0, 2.0)])];
        let doc = line_chart(&Figure::new("flat"), "x", "y", &flat, Some((1.0, 1.0)));
        assert_clean(&doc);
        assert_eq!(count(&doc, "class=\"marker\""), 3);
    }

    #[test]
    fn titles_and_names_are_escaped() {
        let title = "LDA <weights> & 'drift'";
        let docs = [
            line_chart(&Figure::new(title), "x<", "y&", &[Series::new("a&b", vec![(0.0, 1.0)])], None),
            heat_map(&Figure::new(title), &names(&["<r>"]), &names(&["&c"]), &[vec![1.0]]),
            scatter(&Figure::new(title), &[ScatterGroup::new("<g>", vec![[0.0, 0.0]])]),
            bar_chart(&Figure::new(title), "y", &names(&["a<b"]), &[BarSeries::new("s", vec![1.0])], None),
            confusion_matrix(&Figure::new(title), &names(&["\"q\""]), &[vec![1]]),
            signal_traces(&Figure::new(title), 100.0, &[vec![1.0, 2.0]], &[0, 1], &names(&["e<0>"])),
            panels(title, &[], 2),
        ];
        for doc in docs {
            assert_clean(&doc);
            assert!(doc.contains("LDA &lt;weights&gt; &amp; &apos;drift&apos;"), "{doc}");
        }
    }

    #[test]
    fn figures_take_their_size_from_the_figure() {
        let doc = scatter(&Figure::new("s").with_size(300, 200), &[]);
        assert!(
            doc.starts_with(
                r#"<svg xmlns="http://www.w3.org/2000/svg" width="300" height="200" viewBox="0 0 300 200""#
            )
        );
        assert_eq!(root_size(&scatter(&Figure::default(), &[])), Some((640.0, 360.0)));
        assert_eq!(root_size(&scatter(&Figure::new("tiny").with_size(0, 0), &[])), Some((160.0, 120.0)));
    }

    #[test]
    fn heat_map_prints_every_value_on_a_scale_centred_on_zero() {
        let rows = names(&["relax", "open", "close"]);
        let cols: Vec<String> = (0..8).map(|e| format!("e{e}")).collect();
        let mut values = vec![vec![0.0; 8], vec![0.5; 8], vec![-1.0; 8]];
        values[1][3] = f64::NAN;
        let doc = heat_map(&Figure::new("LDA weights"), &rows, &cols, &values);
        assert_clean(&doc);
        assert_eq!(count(&doc, r#"class="cell""#), 24);
        assert!(doc.contains(">e7<") && doc.contains(">close<"));
        assert!(doc.contains(">0.50<") && doc.contains(">-1.00<") && doc.contains(">0.00<") && doc.contains(">n/a<"));
        assert!(doc.contains(r##"fill="#ffffff" class="cell""##), "zero is white");
        assert!(doc.contains(&format!(r#"fill="{}" class="cell""#, diverging(-1.0))), "most negative is full blue");
        assert_eq!(diverging(-1.0), "#2166ac");
        assert_eq!(diverging(1.0), "#b2182b");
        assert!(doc.contains(">1.00<") || doc.contains(">1<"), "colour bar shows the largest magnitude");
    }

    #[test]
    fn heat_map_of_zeros_or_nothing_is_still_a_figure() {
        let doc = heat_map(&Figure::new("zeros"), &names(&["a"]), &names(&["b", "c"]), &[vec![0.0, 0.0]]);
        assert_clean(&doc);
        assert_eq!(count(&doc, r#"class="cell""#), 2);
        let doc = heat_map(&Figure::new("empty"), &[], &[], &[]);
        assert_clean(&doc);
        assert!(doc.contains("no data"));
    }

    #[test]
    fn scatter_draws_one_circle_per_finite_point_per_group() {
        let groups = [
            ScatterGroup::new("relax", vec![[0.0, 0.0], [1.0, 1.0]]),
            ScatterGroup::new("open", vec![[2.0, -1.0], [f64::INFINITY, 0.0], [3.0, 2.0]]),
            ScatterGroup::new("close", vec![[-4.0, 5.0]]),
        ];
        let doc = scatter(&Figure::new("t-SNE before"), &groups);
        assert_clean(&doc);
        assert_eq!(count(&doc, r#"class="point""#), 5);
        assert_eq!(count(&doc, r#"class="legend-item""#), 3);
        assert!(doc.contains(">t-SNE 1<") && doc.contains(">t-SNE 2<") && doc.contains("fill-opacity=\"0.6\""));
        assert!(doc.contains(&format!(r#"fill="{OPEN}" fill-opacity"#)));
    }

    #[test]
    fn panels_place_each_figure_in_a_nested_svg() {
        let before = scatter(&Figure::new("before"), &[ScatterGroup::new("open", vec![[0.0, 1.0]])]);
        let after = scatter(&Figure::new("after").with_size(400, 300), &[ScatterGroup::new("open", vec![[1.0, 0.0]])]);
        let doc = panels("t-SNE before/after", &[before, after, "not svg".to_string()], 2);
        assert_clean(&doc);
        assert!(doc.contains("t-SNE before/after") && doc.contains(">before<") && doc.contains(">after<"));
        assert_eq!(count(&doc, r#"class="panel""#), 3);
        assert_eq!(count(&doc, r#"class="point""#), 2);
        assert_eq!(root_size(&doc), Some((1280.0, 36.0 + 2.0 * 360.0)));
        assert!(doc.contains(r#"<svg class="panel" x="760" y="36" width="400" height="300">"#), "centred in its cell");
        assert!(doc.contains(r#"<svg class="panel" x="0" y="396" width="640" height="360">"#));
        assert!(doc.contains("not an SVG document") && !doc.contains(">not svg<"));
        let one_column = panels("", &[scatter(&Figure::new("a"), &[]), scatter(&Figure::new("b"), &[])], 0);
        assert_clean(&one_column);
        assert_eq!(root_size(&one_column), Some((640.0, 720.0)));
    }

    #[test]
    fn decimation_keeps_spikes_and_respects_the_bound() {
        let mut values = vec![0.0_f32; 100_000];
        values[54_321] = 900.0;
        values[77_777] = -300.0;
        let segments = decimate(&values, 2000);
        let points: Vec<(usize, f32)> = segments.concat();
        assert!(points.len() <= 2000 && points.len() >= 1000);
        assert!(points.contains(&(54_321, 900.0)) && points.contains(&(77_777, -300.0)));
        assert!(points.windows(2).all(|w| w[0].0 < w[1].0), "time order");
        let short = decimate(&[1.0, f32::NAN, 2.0, 3.0], 2000);
        assert_eq!(short, vec![vec![(0, 1.0)], vec![(2, 2.0), (3, 3.0)]]);
    }

    #[test]
    fn a_ninety_minute_recording_makes_a_small_file() {
        let rate = 200.0;
        let n = 90 * 60 * 200;
        let channels: Vec<Vec<f32>> = (0..8)
            .map(|c| (0..n).map(|i| ((i * (c + 3)) % 997) as f32 + if i == n / 2 { 5000.0 } else { 0.0 }).collect())
            .collect();
        let labels: Vec<u8> = (0..n).map(|i| [0, 1, 0, 2][(i / 1000) % 4]).collect();
        let doc = signal_traces(&Figure::new("EMG, 90 minutes"), rate, &channels, &labels, &names(&["e0", "e1"]));
        assert_clean(&doc);
        let traces = path_data(&doc, "trace");
        assert_eq!(traces.len(), 8);
        for d in &traces {
            assert!(count(d, ",") <= MAX_TRACE_POINTS, "{} points", count(d, ","));
        }
        assert_eq!(count(&doc, r#"class="band""#), n / 1000 / 2, "one band per open or close cue");
        assert!(doc.contains(">e1<") && doc.contains(">emg2<") && doc.contains(">emg7<"));
        assert!(doc.contains(">time (s)<") && doc.contains(">5000<"), "axis ends at 5400 s with 1-2-5 ticks");
        assert!(doc.len() < 400_000, "{} bytes", doc.len());
    }

    #[test]
    fn signal_traces_shade_cues_and_show_the_legend() {
        let channels = vec![vec![1.0, 5.0, 2.0, 2.0, f32::NAN, 3.0], vec![4.0; 6]];
        let doc = signal_traces(&Figure::new("cue"), 100.0, &channels, &[0, 1, 1, 2, 2, 0], &names(&["emg0", "emg1"]));
        assert_clean(&doc);
        assert_eq!(count(&doc, r#"class="band""#), 2);
        assert_eq!(count(&doc, r#"class="legend-item""#), 3);
        assert!(doc.contains(">relax<") && doc.contains(">open<") && doc.contains(">close<"));
        let traces = path_data(&doc, "trace");
        assert_eq!(traces.iter().map(|d| count(d, ",")).collect::<Vec<_>>(), [5, 6]);
        assert_eq!(count(traces[0], "M"), 2, "the NaN breaks the trace");
        let empty = signal_traces(&Figure::new("none"), 0.0, &[], &[], &[]);
        assert_clean(&empty);
        assert!(empty.contains("no data") && empty.contains(">sample<"));
    }

    #[test]
    fn bar_chart_groups_one_bar_per_finite_value() {
        let categories = names(&["relax", "open", "close"]);
        let series = [
            BarSeries::new("LDA", vec![0.9, 0.7, 0.8]),
            BarSeries::new("MetaEMG", vec![0.95, f64::NAN, 0.85]),
            BarSeries::new("drift", vec![-0.2, 0.1]),
        ];
        let doc = bar_chart(&Figure::new("Per-class accuracy"), "accuracy", &categories, &series, None);
        assert_clean(&doc);
        assert_eq!(count(&doc, r#"class="bar""#), 7);
        assert_eq!(count(&doc, r#"class="legend-item""#), 3);
        assert!(doc.contains(">MetaEMG<") && doc.contains(">close<") && doc.contains(">-0.5<"));
        let capped = bar_chart(&Figure::new("capped"), "", &categories, &series[..1], Some((0.5, 1.0)));
        assert_clean(&capped);
        assert_eq!(count(&capped, "legend-item"), 0);
        let none = bar_chart(&Figure::new("none"), "accuracy", &[], &[], None);
        assert_clean(&none);
        assert!(none.contains("no data"));
    }

    #[test]
    fn confusion_matrix_shows_counts_and_row_shares() {
        let labels = names(&["relax", "open", "close"]);
        let counts = vec![vec![3, 1, 0], vec![0, 4, 0], vec![0, 0, 0]];
        let doc = confusion_matrix(&Figure::new("Confusion"), &labels, &counts);
        assert_clean(&doc);
        assert_eq!(count(&doc, r#"class="cell""#), 9);
        for text in [">75%<", ">25%<", ">100%<", ">0%<", ">–<", ">3<", ">4<", ">predicted<", ">true<"] {
            assert!(doc.contains(text), "missing {text}");
        }
        assert!(doc.contains(r##"fill="#2166ac" class="cell""##), "a full row share is full colour");
        let thirds = confusion_matrix(&Figure::new("thirds"), &names(&["a", "b", "c"]), &[vec![1, 1, 1]]);
        assert_clean(&thirds);
        assert!(thirds.contains(">33.3%<"));
    }
}
