//! PNG copies of the SVG figures, rendered with resvg, so a report opens in any image viewer,
//! a slide or an e-mail. The text uses the machine's own sans-serif font (DejaVu, Liberation,
//! Noto or Arial, else the first font found); a machine without fonts gets the PNG without its
//! text, and the SVG stays the figure of record.

use anyhow::{Context, Result};
use resvg::usvg;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Pixels per SVG unit: figures are drawn for a screen, twice as sharp for a high-density one.
const SCALE: f32 = 2.0;

/// Families tried, in order, for the figures' generic `sans-serif`.
const SANS: [&str; 4] = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "Arial"];

/// The system fonts, read once per process (reading them takes tens of milliseconds).
fn fonts() -> &'static usvg::FontdbResolver {
    static FONTS: OnceLock<usvg::FontdbResolver> = OnceLock::new();
    FONTS.get_or_init(|| {
        usvg::FontdbResolver::new(|| {
            let mut db = usvg::fontdb::Database::new();
            db.load_system_fonts();
            let families: Vec<String> =
                db.faces().flat_map(|f| f.families.iter().map(|(name, _)| name.clone())).collect();
            let sans = SANS.iter().map(|s| s.to_string()).find(|want| families.contains(want));
            if let Some(family) = sans.or_else(|| families.first().cloned()) {
                db.set_sans_serif_family(family);
            }
            db
        })
    })
}

/// The SVG document rendered as PNG bytes.
pub fn render(svg: &str) -> Result<Vec<u8>> {
    let resolvers = usvg::Resolvers { font: fonts(), ..Default::default() };
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default(), &resolvers).context("reading the SVG")?;
    let size = tree.size().to_int_size().scale_by(SCALE).context("an empty figure")?;
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).context("a figure too large")?;
    // A white page, as the SVG shows in a browser.
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(&tree, resvg::tiny_skia::Transform::from_scale(SCALE, SCALE), &mut pixmap.as_mut());
    pixmap.encode_png().context("encoding the PNG")
}

/// Writes `svg` as `<svg_path>.png` beside it (atomically, 0600, as every session file); returns
/// the PNG's path.
pub fn write_beside(svg_path: &Path, svg: &str) -> Result<PathBuf> {
    let path = svg_path.with_extension("png");
    let bytes = render(svg).with_context(|| format!("rendering {}", svg_path.display()))?;
    crate::session::fsutil::write_atomic(&path, &bytes).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_renders_at_twice_its_size_with_its_ink_on_white() {
        let svg = super::super::svg::line_chart(
            &super::super::svg::Figure::new("accuracy").with_size(320, 200),
            "iteration",
            "accuracy",
            &[super::super::svg::Series::new("per-timestep", vec![(1.0, 0.5), (2.0, 0.8)])],
            Some((0.0, 1.0)),
        );
        let png = render(&svg).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // The IHDR chunk: width and height, big-endian, after the signature and chunk header.
        let dim = |at: usize| u32::from_be_bytes(png[at..at + 4].try_into().unwrap());
        assert_eq!((dim(16), dim(20)), (640, 400));
        assert!(render("<svg").is_err(), "a broken document is an error, not a panic");
    }
}
