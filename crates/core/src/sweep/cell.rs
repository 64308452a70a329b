//! One cell run: the command as a child of this process, its output into the cell's logs and its
//! exit code into `exit` once it ended. Both backends run cells so: the local one from its worker
//! threads, a Slurm task through `orthotact sweep cell DIR K`.

use super::{Plan, cell_dir};
use anyhow::{Context, Result, bail};
use std::path::Path;
use std::process::{Command, Stdio};

/// How a cell ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ended {
    pub code: i32,
    pub seconds: f64,
}

/// Runs cell `k` of the sweep in `dir` with the program `exe`; a cell run before is run again
/// (its logs replaced). The exit file is written last, so a cell killed on the way has none.
pub fn run(plan: &Plan, dir: &Path, k: usize, exe: &Path) -> Result<Ended> {
    if k >= plan.cells.len() {
        bail!("cell {k}: the sweep in {} has cells 0 to {}", dir.display(), plan.cells.len().saturating_sub(1));
    }
    let d = cell_dir(dir, k);
    crate::session::fsutil::create_private_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    let exit = d.join("exit");
    match std::fs::remove_file(&exit) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing {}", exit.display()));
        }
        _ => {}
    }
    // A rerun's logs replace the last run's.
    let log = |name: &str| {
        let path = d.join(name);
        let _ = std::fs::remove_file(&path);
        crate::session::fsutil::create_private_file(&path).with_context(|| format!("creating {}", path.display()))
    };
    let started = std::time::Instant::now();
    let status = Command::new(exe)
        .args(plan.command_line(dir, k))
        .stdin(Stdio::null())
        .stdout(log("stdout.log")?)
        .stderr(log("stderr.log")?)
        .status()
        .with_context(|| format!("starting {}", exe.display()))?;
    // A signal's death reads as the shell's 128 + signal.
    let code = status.code().unwrap_or_else(|| {
        use std::os::unix::process::ExitStatusExt;
        128 + status.signal().unwrap_or(0)
    });
    crate::session::fsutil::write_atomic(&exit, format!("{code}\n").as_bytes())
        .with_context(|| format!("writing {}", exit.display()))?;
    Ok(Ended { code, seconds: started.elapsed().as_secs_f64() })
}

/// The exit code a cell wrote, if it finished; a file that is not a code reads as not finished.
pub fn exit_code(dir: &Path, k: usize) -> Option<i32> {
    let text = std::fs::read_to_string(cell_dir(dir, k).join("exit")).ok()?;
    text.trim().parse().ok()
}

/// The last line a cell printed (its result, for most commands), at most `width` characters.
pub fn last_line(dir: &Path, k: usize, width: usize) -> String {
    let text = std::fs::read_to_string(cell_dir(dir, k).join("stdout.log")).unwrap_or_default();
    let line = crate::text::escape_control(text.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").trim());
    if line.chars().count() > width {
        line.chars().take(width.saturating_sub(1)).collect::<String>() + "…"
    } else {
        line
    }
}
