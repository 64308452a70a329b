//! Plot areas, frames, grids of panels and the axes drawn around them.

use super::*;

/// The plotting area inside a figure's margins.
#[derive(Debug, Clone, Copy)]
pub(super) struct Plot {
    pub(super) left: f64,
    pub(super) top: f64,
    pub(super) width: f64,
    pub(super) height: f64,
}

impl Plot {
    pub(super) fn right(&self) -> f64 {
        self.left + self.width
    }

    pub(super) fn bottom(&self) -> f64 {
        self.top + self.height
    }
}

/// A new document with its title, and the plot area left by the given margins (top follows the title).
pub(super) fn frame(fig: &Figure, left: f64, right: f64, bottom: f64) -> (Doc, Plot) {
    let (w, h) = fig.size();
    let top = if fig.title.trim().is_empty() { 16.0 } else { 40.0 };
    let plot = Plot { left, top, width: (w - left - right).max(40.0), height: (h - top - bottom).max(40.0) };
    let mut doc = Doc::new(w, h);
    doc.title(&fig.title, w);
    (doc, plot)
}

/// A figure with numeric x and y axes, ready for marks.
pub(super) struct Chart {
    pub(super) doc: Doc,
    pub(super) plot: Plot,
    pub(super) x: Scale,
    pub(super) y: Scale,
    pub(super) legend: Vec<LegendItem>,
}

impl Chart {
    pub(super) fn numeric(
        fig: &Figure,
        x_ticks: &Ticks,
        y_ticks: &Ticks,
        x_label: &str,
        y_label: &str,
        legend: &[LegendItem],
    ) -> Chart {
        let y_tick_w = y_ticks.labels().iter().map(|l| text_width(l)).fold(0.0, f64::max);
        let left = if y_label.is_empty() { 14.0 } else { 30.0 } + y_tick_w;
        let (mut doc, plot) = frame(fig, left, 16.0 + legend_width(legend), 40.0);
        let x = Scale::new(x_ticks.lo, x_ticks.hi, plot.left, plot.right());
        let y = Scale::new(y_ticks.lo, y_ticks.hi, plot.bottom(), plot.top);
        y_axis(&mut doc, &plot, y_ticks, &y, y_label);
        x_axis(&mut doc, &plot, x_ticks, &x, x_label);
        Chart { doc, plot, x, y, legend: legend.to_vec() }
    }

    /// Axis lines and the legend go on top of the marks.
    pub(super) fn finish(mut self) -> String {
        axis_lines(&mut self.doc, &self.plot);
        draw_legend(&mut self.doc, &self.plot, &self.legend);
        self.doc.finish()
    }
}

/// A figure whose plot area is a grid of equal cells with row labels left and column labels below.
pub(super) struct Grid {
    pub(super) doc: Doc,
    pub(super) plot: Plot,
    pub(super) cell_w: f64,
    pub(super) cell_h: f64,
}

impl Grid {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        fig: &Figure,
        row_labels: &[String],
        col_labels: &[String],
        rows: usize,
        cols: usize,
        row_title: &str,
        col_title: &str,
        right: f64,
    ) -> Grid {
        let label_w = row_labels.iter().map(|l| text_width(&truncate(l, LEGEND_CHARS))).fold(0.0, f64::max);
        let left = if row_title.is_empty() { 14.0 } else { 30.0 } + label_w;
        let bottom = if col_title.is_empty() { 26.0 } else { 42.0 };
        let (mut doc, plot) = frame(fig, left, right, bottom);
        let cell_w = plot.width / cols.max(1) as f64;
        let cell_h = plot.height / rows.max(1) as f64;
        for r in 0..rows {
            let label = truncate(row_labels.get(r).map_or("", String::as_str), LEGEND_CHARS);
            doc.text(plot.left - 6.0, plot.top + (r as f64 + 0.5) * cell_h, "end", &label, r##" dy="0.35em""##);
        }
        for c in 0..cols {
            let label = truncate(col_labels.get(c).map_or("", String::as_str), (cell_w / CHAR_W) as usize);
            doc.text(plot.left + (c as f64 + 0.5) * cell_w, plot.bottom() + 16.0, "middle", &label, "");
        }
        if !row_title.is_empty() {
            axis_title_y(&mut doc, &plot, row_title);
        }
        if !col_title.is_empty() {
            doc.text(plot.left + plot.width / 2.0, plot.bottom() + 34.0, "middle", col_title, "");
        }
        Grid { doc, plot, cell_w, cell_h }
    }

    pub(super) fn cell_origin(&self, row: usize, col: usize) -> (f64, f64) {
        (self.plot.left + col as f64 * self.cell_w, self.plot.top + row as f64 * self.cell_h)
    }
}

/// Text size that fits `lines` lines of `chars` characters in a cell, or `None` when even 6 px would not fit.
pub(super) fn fit_font(cell_w: f64, cell_h: f64, chars: usize, lines: usize) -> Option<f64> {
    let by_width = cell_w * 0.9 / (chars.max(1) as f64 * 0.6);
    let by_height = cell_h * 0.85 / (lines.max(1) as f64 * 1.2);
    let size = by_width.min(by_height).min(12.0);
    (size >= 6.0).then_some(size)
}

pub(super) fn x_axis(doc: &mut Doc, plot: &Plot, ticks: &Ticks, x: &Scale, label: &str) {
    for (v, text) in ticks.values().into_iter().zip(ticks.labels()) {
        let px = x.map(v);
        doc.line(px, plot.bottom(), px, plot.bottom() + 4.0, AXIS, "");
        doc.text(px, plot.bottom() + 16.0, "middle", &text, "");
    }
    if !label.is_empty() {
        doc.text(plot.left + plot.width / 2.0, plot.bottom() + 34.0, "middle", label, "");
    }
}

pub(super) fn y_axis(doc: &mut Doc, plot: &Plot, ticks: &Ticks, y: &Scale, label: &str) {
    for (v, text) in ticks.values().into_iter().zip(ticks.labels()) {
        let py = y.map(v);
        doc.line(plot.left, py, plot.right(), py, GRID, "");
        doc.line(plot.left - 4.0, py, plot.left, py, AXIS, "");
        doc.text(plot.left - 7.0, py, "end", &text, r##" dy="0.35em""##);
    }
    if !label.is_empty() {
        axis_title_y(doc, plot, label);
    }
}

pub(super) fn axis_title_y(doc: &mut Doc, plot: &Plot, label: &str) {
    let cy = num(plot.top + plot.height / 2.0);
    let _ = writeln!(
        doc.out,
        r##"<text transform="translate(14,{cy}) rotate(-90)" text-anchor="middle" dy="0.35em">{}</text>"##,
        esc(label)
    );
}

pub(super) fn axis_lines(doc: &mut Doc, plot: &Plot) {
    doc.line(plot.left, plot.bottom(), plot.right(), plot.bottom(), AXIS, "");
    doc.line(plot.left, plot.top, plot.left, plot.bottom(), AXIS, "");
}
