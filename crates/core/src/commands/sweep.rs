//! `orthotact sweep`: one command over a grid of its flags, on this machine or on Slurm
//! (`crate::sweep`), and `sweep status|collect DIR` to follow and gather it.

use crate::sweep::{Plan, cell, local, slurm, status};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// The sweep file (TOML): `command = "trials run"`, `[grid]` with each flag's values, and
    /// optionally `[flags]` for every cell, `data_dir`, and `[slurm]` resources (partition,
    /// account, cpus, mem, time, gpus)
    #[arg(required = true)]
    file: Option<PathBuf>,
    /// Where the cells run: this machine's cores, or one Slurm job array
    #[arg(long, value_enum, default_value = "local")]
    backend: Backend,
    /// The sweep's folder [default: <data-dir>/sweeps/<file's stem>]; run again, it goes on
    /// with the cells that did not finish
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Cells at a time (local) [default: this machine's cores]
    #[arg(long)]
    jobs: Option<usize>,
    /// Print the cells' command lines (local) or the job-array script (slurm); change nothing
    #[arg(long)]
    dry_run: bool,
    #[command(subcommand)]
    command: Option<SweepCmd>,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Local,
    Slurm,
}

#[derive(Subcommand, Debug)]
pub enum SweepCmd {
    /// Where each cell stands: done, failed (with its log), queued or running on Slurm, not run
    Status {
        dir: PathBuf,
        /// Wait until Slurm holds none of the sweep's tasks
        #[arg(long)]
        wait: bool,
        /// Give up waiting after this many seconds (an error naming what is still queued)
        #[arg(long, value_name = "SECONDS", requires = "wait")]
        timeout: Option<u64>,
    },
    /// Every cell's values and result in one table, written to DIR/results.md (a sweep of
    /// `trials run` adds the runs' own table)
    Collect { dir: PathBuf },
    /// Run one cell (what each Slurm task runs)
    #[command(hide = true)]
    Cell { dir: PathBuf, index: usize },
}

pub fn run(args: SweepArgs, data_dir: &Path) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("finding this program's own path for the cells")?;
    match args.command {
        Some(SweepCmd::Status { dir, wait, timeout }) => status_cmd(&dir, wait, timeout),
        Some(SweepCmd::Collect { dir }) => collect_cmd(&dir, &exe),
        Some(SweepCmd::Cell { dir, index }) => {
            let plan = Plan::load(&dir)?;
            let ended = cell::run(&plan, &dir, index, &exe)?;
            Ok(ExitCode::from(ended.code.clamp(0, 255) as u8))
        }
        None => {
            let file = args.file.expect("clap requires the file without a subcommand");
            let plan = Plan::from_file(&file)?;
            let stem = file.file_stem().map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
            let dir = args.out.unwrap_or_else(|| data_dir.join("sweeps").join(stem));
            match args.backend {
                Backend::Local => local_cmd(&plan, &dir, &exe, args.jobs, args.dry_run),
                Backend::Slurm => slurm_cmd(&plan, &dir, &exe, args.dry_run),
            }
        }
    }
}

fn local_cmd(plan: &Plan, dir: &Path, exe: &Path, jobs: Option<usize>, dry_run: bool) -> Result<ExitCode> {
    if dry_run {
        for k in status::unfinished(plan, dir) {
            println!("{} {}", exe.display(), plan.command_line(dir, k).join(" "));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        bail!("--jobs 0: at least one cell at a time");
    }
    let interrupt = crate::signals::Interrupt::install()?;
    let n = plan.cells.len();
    let report = |k: usize, ended: &Result<cell::Ended>| match ended {
        Ok(e) => eprintln!(
            "cell {k} of {n} ({}): exit {} in {}{}",
            plan.describe(k),
            e.code,
            crate::jobs::human(std::time::Duration::from_secs_f64(e.seconds)),
            match cell::last_line(dir, k, 80) {
                l if l.is_empty() => String::new(),
                l => format!(": {l}"),
            }
        ),
        Err(e) => eprintln!("cell {k} of {n} ({}): {e:#}", plan.describe(k)),
    };
    let stop = || interrupt.received().is_some();
    let outcome = local::run(plan, dir, exe, jobs, &stop, &report)?;
    let states = status::states(plan, dir, &Default::default());
    println!("{} in {} ({} finished before)", status::summary(&states), dir.display(), outcome.skipped);
    if interrupt.received().is_some() {
        println!("stopped: run the same command again to go on with the cells not finished");
    }
    Ok(exit_of(&states))
}

fn slurm_cmd(plan: &Plan, dir: &Path, exe: &Path, dry_run: bool) -> Result<ExitCode> {
    if dry_run {
        print!("{}", slurm::script(plan, dir, &status::unfinished(plan, dir), exe));
        return Ok(ExitCode::SUCCESS);
    }
    match slurm::submit(plan, dir, exe)? {
        None => println!("every cell of {} has finished or is queued: nothing submitted", dir.display()),
        Some((id, cells)) => println!(
            "submitted job {id}: {} ({} of {} cells); follow with `orthotact sweep status {}`",
            slurm::ranges(&cells),
            cells.len(),
            plan.cells.len(),
            dir.display()
        ),
    }
    Ok(ExitCode::SUCCESS)
}

fn status_cmd(dir: &Path, wait: bool, timeout: Option<u64>) -> Result<ExitCode> {
    let plan = Plan::load(dir)?;
    let mut last = String::new();
    let started = std::time::Instant::now();
    loop {
        let states = status::states(&plan, dir, &slurm::queue(dir)?);
        let summary = status::summary(&states);
        if !wait || status::settled(&states) {
            print!("{}", status::table(&plan, dir, &states));
            println!("{summary}");
            return Ok(exit_of(&states));
        }
        if let Some(t) = timeout
            && started.elapsed().as_secs() >= t
        {
            bail!("still queued after {t} s: {summary}");
        }
        if summary != last {
            eprintln!("{summary}");
            last = summary;
        }
        std::thread::sleep(std::time::Duration::from_secs(2));
    }
}

fn collect_cmd(dir: &Path, exe: &Path) -> Result<ExitCode> {
    let plan = Plan::load(dir)?;
    let states = status::states(&plan, dir, &slurm::queue(dir).unwrap_or_default());
    let mut out = format!("# Sweep of `{}` ({})\n\n", plan.command.join(" "), dir.display());
    out += &status::table(&plan, dir, &states);
    out += &format!("\n{}\n", status::summary(&states));
    if plan.command.join(" ") == "trials run" {
        out += &trials_table(&plan, dir, &states, exe);
    }
    let path = dir.join("results.md");
    crate::session::fsutil::write_atomic(&path, out.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    print!("{out}");
    eprintln!("written to {}", path.display());
    Ok(exit_of(&states))
}

/// The stored runs of a `trials run` sweep's finished cells in the runs' own table.
fn trials_table(plan: &Plan, dir: &Path, states: &[status::State], exe: &Path) -> String {
    let runs: Vec<String> = (0..plan.cells.len())
        .filter(|k| states[*k] == status::State::Done)
        .filter_map(|k| {
            let log = std::fs::read_to_string(crate::sweep::cell_dir(dir, k).join("stdout.log")).ok()?;
            let line = log.lines().rev().find(|l| l.contains("stored in "))?;
            Some(line.rsplit("stored in ").next()?.trim().to_owned())
        })
        .collect();
    if runs.is_empty() {
        return String::new();
    }
    let mut line = plan.command_line(dir, 0);
    line.truncate(2);
    line.extend(["trials".into(), "table".into()]);
    line.extend(runs);
    match std::process::Command::new(exe).args(&line).output() {
        Ok(o) if o.status.success() => format!("\n## The runs\n\n{}", String::from_utf8_lossy(&o.stdout)),
        Ok(o) => format!("\n(trials table failed: {})\n", String::from_utf8_lossy(&o.stderr).trim()),
        Err(e) => format!("\n(trials table could not start: {e})\n"),
    }
}

/// 0 when every cell is done, 1 otherwise.
fn exit_of(states: &[status::State]) -> ExitCode {
    if states.iter().all(|s| *s == status::State::Done) { ExitCode::SUCCESS } else { ExitCode::from(1) }
}
