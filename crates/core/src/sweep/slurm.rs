//! The Slurm backend: the cells that have not finished as one job array (`#SBATCH --array`, one
//! task per cell, each running `orthotact sweep cell DIR K`), submitted with `sbatch`; the queue
//! read back with `squeue`.

use super::{Plan, cell_dir, status};
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// The job-array script for `cells` of the sweep in `dir`, run by `exe`.
pub fn script(plan: &Plan, dir: &Path, cells: &[usize], exe: &Path) -> String {
    let name = dir.file_name().map_or("sweep".into(), |n| n.to_string_lossy().into_owned());
    let mut s = String::from("#!/bin/bash\n");
    s += &format!(
        "# Written by `orthotact sweep`: {} cells of `{}`, one task each.\n",
        cells.len(),
        plan.command.join(" ")
    );
    s += &format!("#SBATCH --job-name=orthotact-{}\n", safe(&name));
    s += &format!("#SBATCH --array={}\n", ranges(cells));
    s += &format!("#SBATCH --output={}/%a/slurm.log\n", dir.join("cells").display());
    // A task preempted or lost with its node runs again, and a training cell resumes from the
    // checkpoint in its own data folder; its log goes on.
    s += "#SBATCH --requeue\n#SBATCH --open-mode=append\n";
    let r = &plan.slurm;
    for (flag, value) in [
        ("partition", r.partition.clone()),
        ("account", r.account.clone()),
        ("cpus-per-task", r.cpus.map(|c| c.to_string())),
        ("mem", r.mem.clone()),
        ("time", r.time.clone()),
        ("gpus-per-task", r.gpus.map(|g| g.to_string())),
    ] {
        if let Some(v) = value {
            s += &format!("#SBATCH --{flag}={v}\n");
        }
    }
    s += "set -u\n";
    s += &format!(
        "exec {} sweep cell {} \"$SLURM_ARRAY_TASK_ID\"\n",
        quote(&exe.display().to_string()),
        quote(&dir.display().to_string())
    );
    s
}

/// `0-3,5,7-8`: the cells as Slurm writes an array.
pub fn ranges(cells: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cells.len() {
        let mut j = i;
        while j + 1 < cells.len() && cells[j + 1] == cells[j] + 1 {
            j += 1;
        }
        out.push(if i == j { cells[i].to_string() } else { format!("{}-{}", cells[i], cells[j]) });
        i = j + 1;
    }
    out.join(",")
}

/// Writes the script for the unfinished cells and submits it; returns the job id and the cells.
/// Nothing is submitted when every cell has finished.
pub fn submit(plan: &Plan, dir: &Path, exe: &Path) -> Result<Option<(String, Vec<usize>)>> {
    plan.settle_in(dir)?;
    let queued = queue(dir).unwrap_or_default();
    // Cells still queued or running are left to their task.
    let cells: Vec<usize> = status::unfinished(plan, dir).into_iter().filter(|k| !queued.contains_key(k)).collect();
    if cells.is_empty() {
        return Ok(None);
    }
    let path = dir.join("sweep.sbatch");
    crate::session::fsutil::write_atomic(&path, script(plan, dir, &cells, exe).as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    let out = Command::new("sbatch").arg("--parsable").arg(&path).output().map_err(|e| {
        anyhow::anyhow!(
            "sbatch: {e}; is this a Slurm cluster's login node? (scripts/slurm_local.sh start runs a one-node Slurm \
             here; --backend local runs the cells on this machine)"
        )
    })?;
    if !out.status.success() {
        bail!("sbatch {} refused the array: {}", path.display(), String::from_utf8_lossy(&out.stderr).trim());
    }
    // `--parsable` prints `id` or `id;cluster`.
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_owned();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch answered `{}`, not a job id", text.trim());
    }
    let jobs = dir.join("slurm-jobs");
    let mut ids = std::fs::read_to_string(&jobs).unwrap_or_default();
    ids += &format!("{id}\n");
    crate::session::fsutil::write_atomic(&jobs, ids.as_bytes())
        .with_context(|| format!("writing {}", jobs.display()))?;
    Ok(Some((id, cells)))
}

/// The sweep's tasks Slurm still holds, by cell: their state (`PENDING`, `RUNNING`, …). An
/// error when `squeue` cannot be asked; empty when nothing was submitted.
pub fn queue(dir: &Path) -> Result<BTreeMap<usize, String>> {
    let ids: Vec<String> = std::fs::read_to_string(dir.join("slurm-jobs"))
        .unwrap_or_default()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && l.chars().all(|c| c.is_ascii_digit()))
        .map(str::to_owned)
        .collect();
    if ids.is_empty() {
        return Ok(BTreeMap::new());
    }
    // `-r`: one line per array task, `%i %T`: `12_3 RUNNING`.
    let out = Command::new("squeue")
        .args(["-h", "-r", "-o", "%i %T", "-j", &ids.join(",")])
        .output()
        .map_err(|e| anyhow::anyhow!("squeue: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        // Jobs that left the queue long ago make squeue refuse their ids: nothing is queued.
        let err = String::from_utf8_lossy(&out.stderr);
        if err.contains("Invalid job id") {
            return Ok(BTreeMap::new());
        }
        bail!("squeue: {}", err.trim());
    }
    Ok(parse_queue(&text, &ids))
}

/// `squeue -h -r -o "%i %T"` lines of the jobs `ids`: array task → state. Other lines are
/// skipped.
pub fn parse_queue(text: &str, ids: &[String]) -> BTreeMap<usize, String> {
    let mut tasks = BTreeMap::new();
    for line in text.lines() {
        let mut words = line.split_whitespace();
        let (Some(id), Some(state)) = (words.next(), words.next()) else { continue };
        let Some((job, task)) = id.split_once('_') else { continue };
        if !ids.iter().any(|i| i == job) {
            continue;
        }
        // A pending array not yet split reads `12_[4-7]`.
        let task = task.trim_start_matches('[').trim_end_matches(']');
        for part in task.split(',') {
            let part = part.split('%').next().unwrap_or("");
            let (lo, hi) = part.split_once('-').unwrap_or((part, part));
            if let (Ok(lo), Ok(hi)) = (lo.parse::<usize>(), hi.parse::<usize>())
                && hi >= lo
                && hi - lo < super::MAX_CELLS
            {
                for k in lo..=hi {
                    tasks.insert(k, state.to_owned());
                }
            }
        }
    }
    tasks
}

/// The Slurm log of cell `k` (what the task itself printed, beside the command's own logs).
pub fn log_of(dir: &Path, k: usize) -> std::path::PathBuf {
    cell_dir(dir, k).join("slurm.log")
}

fn safe(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '-' }).collect()
}

/// A word for bash, in single quotes.
fn quote(word: &str) -> String {
    format!("'{}'", word.replace('\'', r"'\''"))
}
