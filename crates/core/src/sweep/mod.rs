//! Sweeps: one orthotact command over a grid of its flags, each combination a *cell*, run on this
//! machine's cores (`local`) or as one Slurm job array (`slurm`), followed and gathered into one
//! table (`status`). The plan is this module's: a sweep file read and checked, its cells
//! expanded, and the sweep's folder, which holds everything a run of it leaves:
//!
//! ```text
//! <dir>/plan.json               the cells' arguments (a rerun must match it)
//! <dir>/cells/<k>/stdout.log    what cell k printed, and stderr.log
//! <dir>/cells/<k>/exit          its exit code, written when it ended: a cell without one did not finish
//! <dir>/cells/<k>/data/         its data folder (unless the file names one for every cell)
//! <dir>/sweep.sbatch, slurm-jobs   the job-array script and the ids submitted (slurm)
//! <dir>/results.md              the table `sweep collect` gathers
//! ```

pub mod cell;
pub mod local;
pub mod slurm;
pub mod status;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Cells a sweep holds at most (a Slurm array's default limit is 1001 tasks).
pub const MAX_CELLS: usize = 1000;

const PLAN_FORMAT: &str = "orthotact-sweep";

/// A sweep file as written (TOML).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    /// The orthotact command the cells run, as words: `"trials run"`.
    command: String,
    /// Flags every cell gets.
    #[serde(default)]
    flags: toml::Table,
    /// Each flag's values: the cells are every combination.
    grid: toml::Table,
    /// One data folder for every cell (default: a folder of each cell's own).
    data_dir: Option<PathBuf>,
    #[serde(default)]
    slurm: Resources,
}

/// What each Slurm task asks for (`#SBATCH` lines); nothing asked is the cluster's default.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resources {
    pub partition: Option<String>,
    pub account: Option<String>,
    pub cpus: Option<u32>,
    /// `--mem`, as Slurm writes it: `2G`, `500M`.
    pub mem: Option<String>,
    /// `--time`: `01:30:00`, `2-00:00:00`.
    pub time: Option<String>,
    /// `--gpus-per-task`.
    pub gpus: Option<u32>,
}

/// One combination of the grid: its values (as shown) and the arguments they make.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub values: Vec<String>,
    pub args: Vec<String>,
}

/// A sweep checked and expanded: what its folder's `plan.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub format: String,
    pub version: u32,
    /// The command's words.
    pub command: Vec<String>,
    /// The grid's flags, in the order the cells vary them (alphabetical, the last fastest).
    pub keys: Vec<String>,
    pub cells: Vec<Cell>,
    pub data_dir: Option<PathBuf>,
    pub slurm: Resources,
}

impl Plan {
    /// Reads and checks a sweep file; errors name the file and the line or the flag.
    pub fn from_file(path: &Path) -> Result<Plan> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Plan::parse(&text).with_context(|| path.display().to_string())
    }

    pub fn parse(text: &str) -> Result<Plan> {
        let file: SweepFile = toml::from_str(text)?;
        let command: Vec<String> = file.command.split_whitespace().map(str::to_owned).collect();
        match command.first().map(String::as_str) {
            None => bail!("command: empty; name an orthotact command, e.g. \"trials run\""),
            Some("sweep") => bail!("command: a sweep cannot run sweeps"),
            Some(w) if w.starts_with('-') => bail!("command: `{w}`: the command's words first, its flags in [flags]"),
            _ => {}
        }
        if file.grid.is_empty() {
            bail!("[grid]: no flag to vary; give each flag a list of values, e.g. seed = [1, 2]");
        }
        let mut fixed = Vec::new();
        for (key, value) in &file.flags {
            check_flag(key, "flags")?;
            if file.grid.contains_key(key) {
                bail!("flags.{key}: also in [grid]; keep it in one place");
            }
            fixed.extend(args_of(key, &scalar(value, &format!("flags.{key}"))?));
        }
        let mut axes = Vec::new();
        for (key, values) in &file.grid {
            check_flag(key, "grid")?;
            let at = format!("grid.{key}");
            let toml::Value::Array(values) = values else { bail!("{at}: a list of values, e.g. {key} = [1, 2]") };
            if values.is_empty() {
                bail!("{at}: an empty list makes no cells");
            }
            let values: Vec<Scalar> =
                values.iter().enumerate().map(|(i, v)| scalar(v, &format!("{at}[{i}]"))).collect::<Result<_>>()?;
            axes.push((key.clone(), values));
        }
        let count = axes.iter().try_fold(1usize, |n, (_, v)| n.checked_mul(v.len())).unwrap_or(usize::MAX);
        if count > MAX_CELLS {
            bail!("[grid]: {count} cells; a sweep holds at most {MAX_CELLS} (split it into several files)");
        }
        if let Some(d) = &file.data_dir
            && d.as_os_str().is_empty()
        {
            bail!("data_dir: empty");
        }
        check_resources(&file.slurm)?;
        let cells = (0..count)
            .map(|index| {
                // Mixed radix, the last flag fastest.
                let (mut rest, mut picks) = (index, vec![0; axes.len()]);
                for (a, (_, values)) in axes.iter().enumerate().rev() {
                    picks[a] = rest % values.len();
                    rest /= values.len();
                }
                let chosen: Vec<(&String, &Scalar)> = axes.iter().zip(&picks).map(|((k, v), p)| (k, &v[*p])).collect();
                let mut args = fixed.clone();
                for (key, value) in &chosen {
                    args.extend(args_of(key, value));
                }
                Cell { values: chosen.iter().map(|(_, v)| v.shown()).collect(), args }
            })
            .collect();
        Ok(Plan {
            format: PLAN_FORMAT.into(),
            version: 1,
            command,
            keys: axes.into_iter().map(|(k, _)| k).collect(),
            cells,
            data_dir: file.data_dir,
            slurm: file.slurm,
        })
    }

    /// Writes the plan into `dir` (with every cell's folder), or checks it is the one already
    /// there: a sweep run again goes on in its folder, and another sweep needs another folder.
    pub fn settle_in(&self, dir: &Path) -> Result<()> {
        let path = dir.join("plan.json");
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                let there: Plan = serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?;
                if there != *self {
                    bail!(
                        "{} holds another sweep ({} cells of `{}`): give this one another folder with --out",
                        dir.display(),
                        there.cells.len(),
                        there.command.join(" ")
                    );
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                crate::session::fsutil::create_private_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                crate::session::fsutil::write_atomic(&path, serde_json::to_string_pretty(self)?.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        }
        for k in 0..self.cells.len() {
            let d = cell_dir(dir, k);
            crate::session::fsutil::create_private_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
        }
        Ok(())
    }

    /// The plan a sweep's folder holds.
    pub fn load(dir: &Path) -> Result<Plan> {
        let path = dir.join("plan.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}: is {} a sweep's folder?", path.display(), dir.display()))?;
        let plan: Plan = serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?;
        if plan.format != PLAN_FORMAT {
            bail!("{}: not a sweep's plan (format `{}`)", path.display(), plan.format);
        }
        Ok(plan)
    }

    /// The whole command line of cell `k`, after the program: the data folder, the command's
    /// words and the cell's flags.
    pub fn command_line(&self, dir: &Path, k: usize) -> Vec<String> {
        let data = self.data_dir.clone().unwrap_or_else(|| cell_dir(dir, k).join("data"));
        let mut line = vec!["--data-dir".to_owned(), data.display().to_string()];
        line.extend(self.command.iter().cloned());
        line.extend(self.cells[k].args.iter().cloned());
        line
    }

    /// A cell's values as `key=value` pairs, for messages.
    pub fn describe(&self, k: usize) -> String {
        self.keys.iter().zip(&self.cells[k].values).map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
    }
}

/// Cell `k`'s folder.
pub fn cell_dir(dir: &Path, k: usize) -> PathBuf {
    dir.join("cells").join(k.to_string())
}

/// A flag's value: what the command line gets.
#[derive(Debug, Clone, PartialEq)]
enum Scalar {
    Text(String),
    Switch(bool),
}

impl Scalar {
    fn shown(&self) -> String {
        match self {
            Scalar::Text(t) => t.clone(),
            Scalar::Switch(b) => b.to_string(),
        }
    }
}

fn scalar(v: &toml::Value, at: &str) -> Result<Scalar> {
    Ok(match v {
        toml::Value::String(s) if s.chars().any(char::is_control) => bail!("{at}: a control character in {s:?}"),
        toml::Value::String(s) => Scalar::Text(s.clone()),
        toml::Value::Integer(i) => Scalar::Text(i.to_string()),
        toml::Value::Float(f) if !f.is_finite() => bail!("{at}: {f} is not a number a flag can take"),
        toml::Value::Float(f) => Scalar::Text(f.to_string()),
        toml::Value::Boolean(b) => Scalar::Switch(*b),
        other => bail!("{at}: {} given; a flag's value is a string, a number or true/false", other.type_str()),
    })
}

/// `--key value`; a switch is `--key` when true and nothing when false.
fn args_of(key: &str, value: &Scalar) -> Vec<String> {
    match value {
        Scalar::Text(t) => vec![format!("--{key}"), t.clone()],
        Scalar::Switch(true) => vec![format!("--{key}")],
        Scalar::Switch(false) => Vec::new(),
    }
}

fn check_flag(key: &str, table: &str) -> Result<()> {
    let plain = !key.is_empty() && key.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
    if !plain || key.starts_with('-') || key == "data-dir" {
        let why =
            if key == "data-dir" { "set data_dir at the top instead" } else { "a flag's name without its dashes" };
        bail!("{table}.{key}: {why}, e.g. seed or max-actions");
    }
    Ok(())
}

fn check_resources(r: &Resources) -> Result<()> {
    let words = [("partition", &r.partition), ("account", &r.account), ("mem", &r.mem), ("time", &r.time)];
    for (field, value) in words {
        if let Some(v) = value
            && (v.is_empty() || !v.chars().all(|c| c.is_ascii_alphanumeric() || "-_:.".contains(c)))
        {
            bail!("slurm.{field}: `{v}` is not a Slurm value (letters, digits, - _ : .)");
        }
    }
    if r.cpus == Some(0) {
        bail!("slurm.cpus: 0; a task needs a core");
    }
    Ok(())
}

#[cfg(test)]
mod tests;
