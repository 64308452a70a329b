//! Legends, and the colours series get (the intents' own, then the palette).

use super::*;

#[derive(Debug, Clone)]
pub(super) enum Mark {
    Line(String),
    Dot(String),
    /// Fill colour and its opacity; swatches are outlined so a white one still shows.
    Swatch(String, f64),
}

#[derive(Debug, Clone)]
pub(super) struct LegendItem {
    pub(super) label: String,
    pub(super) mark: Mark,
}

impl LegendItem {
    pub(super) fn new(label: &str, mark: Mark) -> Self {
        LegendItem { label: truncate(label, LEGEND_CHARS), mark }
    }
}

pub(super) fn legend_width(items: &[LegendItem]) -> f64 {
    if items.is_empty() { 0.0 } else { 32.0 + items.iter().map(|i| text_width(&i.label)).fold(0.0, f64::max) }
}

/// The legend to the right of the plot area, one row per item.
pub(super) fn draw_legend(doc: &mut Doc, plot: &Plot, items: &[LegendItem]) {
    let x = plot.right() + 14.0;
    for (i, item) in items.iter().enumerate() {
        let y = plot.top + 8.0 + i as f64 * 18.0;
        doc.out.push_str(r##"<g class="legend-item">"##);
        match &item.mark {
            Mark::Line(c) => doc.line(x, y, x + 14.0, y, c, r##" stroke-width="2""##),
            Mark::Dot(c) => {
                let _ = write!(doc.out, r##"<circle cx="{}" cy="{}" r="4" fill="{}"/>"##, num(x + 7.0), num(y), esc(c));
            }
            Mark::Swatch(c, opacity) => {
                let extra = format!(r##" fill-opacity="{}" stroke="#d1d5db""##, num(*opacity));
                doc.rect(x, y - 6.0, 14.0, 12.0, c, &extra);
            }
        }
        doc.text(x + 20.0, y, "start", &item.label, r##" dy="0.35em""##);
        doc.out.push_str("</g>\n");
    }
}

/// One colour per series: its own, else its intent's, else the next palette colour.
pub(super) fn assign_colours<'a>(items: impl Iterator<Item = (&'a str, Option<&'a str>)>) -> Vec<String> {
    let mut next = 0;
    items
        .map(|(name, own)| {
            own.or_else(|| intent_colour(name))
                .unwrap_or_else(|| {
                    next += 1;
                    PALETTE[(next - 1) % PALETTE.len()]
                })
                .to_string()
        })
        .collect()
}

pub(super) fn intent_colour(name: &str) -> Option<&'static str> {
    match name.trim().to_ascii_lowercase().as_str() {
        "open" => Some(OPEN),
        "close" => Some(CLOSE),
        "relax" => Some(RELAX),
        _ => None,
    }
}
