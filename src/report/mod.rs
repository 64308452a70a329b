//! Session reports: the figures and the markdown summary written into a session's `reports/` folder.
//!
//! Figures are standalone SVG documents built as plain strings by [`svg`], so a report opens in any browser
//! and diffs as text, with no plotting crate. Each figure function is pure: plain data in, one complete document
//! out; the caller decides the file name and writes it, and [`png`] renders a PNG copy beside it.

pub mod overview;
pub mod png;
pub mod records;
pub mod summary;
pub mod svg;

pub use summary::{
    ReportOptions, TSNE_PER_INTENT, has_results, write_final_report, write_session_report,
    write_session_report_watched, write_session_report_with,
};
