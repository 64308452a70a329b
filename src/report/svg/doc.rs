//! The SVG document being written, and how numbers and text go into it.

use super::*;
pub(super) use crate::text::xml_escape as esc;

/// Path command before the `k`-th point of a subpath: move, line, then implicit repeats of the line.
pub(super) fn path_command(k: usize) -> &'static str {
    match k {
        0 => "M",
        1 => "L",
        _ => " ",
    }
}

pub(super) struct Doc {
    pub(super) out: String,
}

impl Doc {
    pub(super) fn new(width: f64, height: f64) -> Doc {
        let (w, h) = (num(width), num(height));
        let mut out = String::with_capacity(8192);
        let _ = writeln!(
            out,
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{FONT}" font-size="12" fill="{INK}">"##
        );
        let _ = writeln!(out, r##"<rect width="{w}" height="{h}" fill="#ffffff"/>"##);
        Doc { out }
    }

    pub(super) fn title(&mut self, title: &str, width: f64) {
        if !title.trim().is_empty() {
            self.text(width / 2.0, 22.0, "middle", title, r##" class="title" font-size="14" font-weight="600""##);
        }
    }

    /// `extra` is raw attribute text, starting with a space; callers escape anything from outside.
    pub(super) fn text(&mut self, x: f64, y: f64, anchor: &str, body: &str, extra: &str) {
        let anchor = if anchor == "start" { String::new() } else { format!(r##" text-anchor="{anchor}""##) };
        let _ = writeln!(self.out, r##"<text x="{}" y="{}"{anchor}{extra}>{}</text>"##, num(x), num(y), esc(body));
    }

    pub(super) fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, stroke: &str, extra: &str) {
        let _ = writeln!(
            self.out,
            r##"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{}"{extra}/>"##,
            num(x1),
            num(y1),
            num(x2),
            num(y2),
            esc(stroke)
        );
    }

    pub(super) fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, extra: &str) {
        let _ = writeln!(
            self.out,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="{}"{extra}/>"##,
            num(x),
            num(y),
            num(w.max(0.0)),
            num(h.max(0.0)),
            esc(fill)
        );
    }

    pub(super) fn no_data(&mut self, plot: &Plot, note: &str) {
        let (x, y) = (plot.left + plot.width / 2.0, plot.top + plot.height / 2.0);
        self.text(x, y, "middle", note, &format!(r##" class="no-data" dy="0.35em" fill="{MUTED}""##));
    }

    /// Marks inside are clipped to the plot area grown by `pad` (so markers on the edge stay whole). A nested
    /// viewport whose viewBox equals its position keeps the outer coordinates and needs no clip-path id.
    pub(super) fn open_clip(&mut self, plot: &Plot, pad: f64) {
        let (x, y, w, h) =
            (num(plot.left - pad), num(plot.top - pad), num(plot.width + 2.0 * pad), num(plot.height + 2.0 * pad));
        let _ = writeln!(
            self.out,
            r##"<svg x="{x}" y="{y}" width="{w}" height="{h}" viewBox="{x} {y} {w} {h}" overflow="hidden">"##
        );
    }

    pub(super) fn close_clip(&mut self) {
        self.out.push_str("</svg>\n");
    }

    pub(super) fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

/// The document without a leading XML declaration, if it is an `<svg>` document at all.
pub(super) fn svg_body(doc: &str) -> Option<&str> {
    let mut body = doc.trim();
    if body.starts_with("<?xml") {
        body = body[body.find("?>")? + 2..].trim_start();
    }
    (body.starts_with("<svg") && body.ends_with("</svg>")).then_some(body)
}

/// Width and height from the root `<svg>` tag.
pub(super) fn root_size(doc: &str) -> Option<(f64, f64)> {
    let tag = &doc[..doc.find('>')?];
    let attr = |name: &str| -> Option<f64> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        let value = &tag[start..start + tag[start..].find('"')?];
        value.trim_end_matches("px").parse().ok().filter(|v: &f64| v.is_finite() && *v > 0.0)
    };
    Some((attr("width")?, attr("height")?))
}

/// A coordinate or size with at most two decimals and no trailing zeros.
pub(super) fn num(v: f64) -> String {
    if !v.is_finite() {
        return "0".to_string();
    }
    trim_number(format!("{v:.2}"))
}

pub(super) fn trim_number(mut s: String) -> String {
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" { "0".to_string() } else { s }
}

/// A tick label with as many decimals as the step needs (at most two; finer or huge steps use exponents).
pub(super) fn tick_label(v: f64, step: f64) -> String {
    if v.abs() < step * 1e-6 {
        return "0".to_string();
    }
    if step < 0.01 || v.abs() >= 1e6 {
        return format!("{v:.1e}");
    }
    let decimals = if step >= 1.0 { 0 } else { (-step.log10() - 1e-9).ceil() as usize };
    format!("{v:.decimals$}")
}

/// A free-standing value (colour-bar ends): two decimals, exponents where that would read 0 or run long.
pub(super) fn fmt_value(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else if v.abs() < 0.01 || v.abs() >= 1e6 {
        format!("{v:.1e}")
    } else {
        trim_number(format!("{v:.2}"))
    }
}

pub(super) fn text_width(s: &str) -> f64 {
    s.chars().count() as f64 * CHAR_W
}

pub(super) fn truncate(s: &str, max_chars: usize) -> String {
    if s.chars().count() <= max_chars {
        s.to_string()
    } else if max_chars == 0 {
        String::new()
    } else {
        s.chars().take(max_chars - 1).chain(['…']).collect()
    }
}

/// Blue below 0, white at 0, red above, for `t` in [−1, 1].
pub(super) fn diverging(t: f64) -> String {
    let t = t.clamp(-1.0, 1.0);
    if t < 0.0 {
        lerp_colour((255, 255, 255), (33, 102, 172), -t)
    } else {
        lerp_colour((255, 255, 255), (178, 24, 43), t)
    }
}

pub(super) fn lerp_colour(from: (u8, u8, u8), to: (u8, u8, u8), t: f64) -> String {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * t).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(from.0, to.0), mix(from.1, to.1), mix(from.2, to.2))
}
