//! `orthotact import`: the lab's recordings (or a LibEMG collection) as a session of the store.

use crate::session::SessionStore;
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    #[arg(long, value_enum)]
    pub format: ImportFormat,
    /// The lab's CSV files (100 Hz or 200 Hz layouts); for libemg, the collection's folders
    /// (or its files and collection_details.json)
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Pseudonym of the subject the session belongs to
    #[arg(long)]
    pub subject: String,
    /// One condition for every file (`hanging/motor-on`, `open-only`); without it each file's
    /// comes from its name (`p9_motor_hanging.csv`), and `arm-on-table/motor-off` when its name
    /// says none (the older files' numeric codes are kept as `code`)
    #[arg(long)]
    pub condition: Option<crate::protocol::Condition>,
    /// A TOML file of file-name patterns and conditions, in place of the built-in one
    #[arg(long, value_name = "FILE")]
    pub conditions: Option<PathBuf>,
    /// The time zone of the files' `current_time` (local wall time): UTC, local, or an offset
    /// such as +02:00
    #[arg(long, default_value = "local", allow_hyphen_values = true)]
    pub tz: String,
    /// The rate the files were recorded at, Hz (default: 200 for raw EMG, 100 for envelopes;
    /// libemg: collection_details.json's sampling_rate); the measured rate is used, and a
    /// difference is reported. A file whose measured rate is outside 1–10,000 Hz (stamps that
    /// do not advance as samples do) is refused unless this is given, and then imported at it
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Import files whose content the store already holds
    #[arg(long)]
    pub allow_duplicate: bool,
    /// Names of the labels 0, 1, 2, … when the data set has its own (comma separated, e.g.
    /// rest,open,close,pinch,point); default relax,open,close, or a LibEMG collection's names
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub classes: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ImportFormat {
    /// The lab's MyHand CSVs
    Myhand,
    /// LibEMG's offline layout: R_<rep>_C_<class>_EMG.csv (or C_<class>_R_<rep>_emg.csv) and
    /// collection_details.json; one recording per rep, any number of classes
    Libemg,
}

/// `import`: a summary per file; skipped rows go to stderr as `file:line: why`.
pub(super) fn run(args: ImportArgs, data_dir: &Path) -> Result<ExitCode> {
    use crate::session::import::{ImportOptions, import_libemg, import_myhand};
    let utc_offset = crate::session::import::parse_utc_offset(&args.tz)?;
    if let Some(rate) = args.rate
        && !(1.0..=10_000.0).contains(&rate)
    {
        anyhow::bail!("--rate {rate}: give the recording rate in Hz, 1 to 10000");
    }
    let conditions = match &args.conditions {
        Some(file) => crate::config::parse_file(file)?,
        None => crate::session::conditions::ConditionMap::builtin(),
    };
    let store = SessionStore::open(data_dir)?;
    let interrupt = crate::signals::Interrupt::install()?;
    let opts = ImportOptions {
        interrupt: Some(interrupt.clone()),
        condition: args.condition,
        conditions,
        utc_offset,
        local_zone: args.tz.trim().eq_ignore_ascii_case("local"),
        declared_rate_hz: args.rate,
        allow_duplicate: args.allow_duplicate,
        classes: class_names(&args.classes)?,
        ..ImportOptions::new(&args.subject)
    };
    let imported = match args.format {
        ImportFormat::Myhand => import_myhand(&store, &args.files, &opts),
        ImportFormat::Libemg => import_libemg(&store, &args.files, &opts),
    };
    let opts_local = args.tz.trim().eq_ignore_ascii_case("local");
    let report = match (imported, interrupt.received()) {
        (Ok(report), _) => report,
        // Stopped by a signal: the staged session is removed, the store is as it was.
        (Err(e), Some(sig)) => {
            eprintln!("{e:#}");
            return Ok(ExitCode::from(crate::signals::exit_code(sig)));
        }
        (Err(e), None) => return Err(e),
    };
    let meta = SessionStore::load(&report.session_dir)?.meta;
    let when = match args.format {
        ImportFormat::Myhand => {
            let mut offsets: Vec<&str> = report
                .recordings
                .iter()
                .filter_map(|r| r.entry.info.source.as_ref())
                .map(|s| s.utc_offset.as_str())
                .collect();
            offsets.sort_unstable();
            offsets.dedup();
            let offsets =
                if offsets.is_empty() { crate::session::import::offset_name(utc_offset) } else { offsets.join(" / ") };
            format!(
                "current_time read as local time at UTC{offsets} ({})",
                if opts_local { "this machine's zone at each file's date: --tz to change" } else { "--tz" }
            )
        }
        ImportFormat::Libemg => "LibEMG's files hold no times: samples evenly spaced at the rate".to_owned(),
    };
    println!(
        "imported {} recording(s) into {} ({}); {when}",
        report.recordings.len(),
        report.session_id,
        report.session_dir.display(),
    );
    for r in &report.recordings {
        let counts: Vec<String> = (0..r.entry.samples_per_label.len())
            .map(|k| format!("{} {}", meta.class_name(k), r.entry.samples_of(k)))
            .collect();
        let signal = r.entry.info.signal.unwrap_or_default();
        let extra = if r.entry.info.extra_columns.is_empty() {
            String::new()
        } else {
            format!(", kept {}", r.entry.info.extra_columns.join(" "))
        };
        println!(
            "  {} -> {}: {} ({}), {} samples, {signal} at {:.1} Hz ({}), code {}{extra}, {} bad row(s) skipped",
            r.source.display(),
            r.entry.file,
            r.entry.condition,
            r.condition_from,
            r.entry.samples,
            r.entry.info.rate_hz.unwrap_or_default(),
            counts.join(", "),
            r.entry.info.source.as_ref().and_then(|s| s.code.as_deref()).unwrap_or("-"),
            r.bad_row_count
        );
        if let Some(w) = &r.rate_warning {
            eprintln!("{}: {w}", r.source.display());
        }
        // A summary, never a line per row: a damaged file may have millions.
        if let Some(summary) = crate::session::summarize_bad_rows(r.bad_row_count, &r.bad_rows) {
            eprintln!("{}: {summary}", r.source.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `--classes`: names a table can show (1–32 characters, no control characters), at most
/// [`crate::session::MAX_CLASSES`]; relax,open,close is the default and stored as none.
fn class_names(given: &[String]) -> Result<Vec<String>> {
    let names: Vec<String> = given.iter().map(|n| n.trim().to_owned()).collect();
    if names.len() > crate::session::MAX_CLASSES {
        anyhow::bail!("--classes: {} names; at most {}", names.len(), crate::session::MAX_CLASSES);
    }
    if let Some(bad) = names.iter().find(|n| !crate::vocab::is_valid_class_name(n)) {
        anyhow::bail!(
            "--classes: `{}` is not a class name (1 to 32 characters, no control characters)",
            crate::text::escape_control(bad)
        );
    }
    let intents: Vec<String> = crate::vocab::Intent::ALL.iter().map(|i| i.name().to_owned()).collect();
    Ok(if names == intents { Vec::new() } else { names })
}
