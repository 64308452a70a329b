//! `orthotact sweep` through the real binary: a grid of `trials run` cells on this machine's
//! cores, and the same as a job array on a real single-node Slurm that `scripts/slurm_local.sh`
//! starts (Debian's slurm-wlm with munge; CI runs as root and installs it).

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn orthotact(data: &Path) -> Command {
    let mut c = Command::cargo_bin("orthotact").unwrap();
    c.env_remove("ORTHOTACT_DATA").env_remove("ORTHOTACT_CONFIG").arg("--data-dir").arg(data);
    c
}

fn output(c: &mut Command) -> (bool, String, String) {
    let o = c.output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Two quick cells of TANDEM's edge-ICP (no network to train), and a method that does not exist
/// when `failing`.
fn sweep_file(dir: &Path, failing: bool) -> PathBuf {
    let methods = if failing { r#"["edge-icp", "teleport"]"# } else { r#"["edge-icp"]"# };
    let file = dir.join(if failing { "failing.toml" } else { "seeds.toml" });
    std::fs::write(
        &file,
        format!(
            "command = \"trials run\"\n[flags]\ntask = \"tandem\"\nepisodes = 1\nnoise = 0.001\n\
             [grid]\nmethod = {methods}\nseed = [1, 2]\n[slurm]\ncpus = 1\nmem = \"1G\"\ntime = \"00:10:00\"\n"
        ),
    )
    .unwrap();
    file
}

#[test]
fn a_local_sweep_runs_every_cell_gathers_their_runs_and_goes_on_where_it_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let file = sweep_file(dir.path(), false);
    let (ok, out, err) = output(orthotact(&data).args(["sweep", "--backend", "local", "--jobs", "2"]).arg(&file));
    assert!(ok, "{out}\n{err}");
    let sweep = data.join("sweeps/seeds");
    assert!(out.contains("2 cells: 2 done") && out.contains("(0 finished before)"), "{out}");
    assert!(err.contains("cell 0 of 2 (method=edge-icp seed=1): exit 0") && err.contains("stored in"), "{err}");
    // The dry run names each cell's command line; the folder is unchanged.
    let (ok, out, _) = output(orthotact(&data).args(["sweep", "--dry-run", "--out"]).arg(&sweep).arg(&file));
    assert!(ok && out.is_empty(), "every cell finished: nothing would run: {out}");
    let (ok, out, _) =
        output(orthotact(&data).args(["sweep", "--dry-run", "--out"]).arg(dir.path().join("new")).arg(&file));
    assert!(
        ok && out.lines().count() == 2
            && out.contains("trials run --episodes 1 --noise 0.001 --task tandem --method edge-icp --seed 1"),
        "{out}"
    );
    assert!(!dir.path().join("new").exists());
    // Gathered: both cells and their runs' own table.
    let (ok, out, _) = output(orthotact(&data).args(["sweep", "collect"]).arg(&sweep));
    assert!(ok, "{out}");
    assert!(out.contains("| 1 | edge-icp | 2 | done | stored in "), "{out}");
    // The runs' table pools the two one-episode runs of one method and noise.
    assert!(out.contains("## The runs") && out.contains("| edge-icp | icp | 0.1 % | 2 |"), "{out}");
    assert_eq!(std::fs::read_to_string(sweep.join("results.md")).unwrap(), out);
    // Run again: nothing to do.
    let (ok, out, _) = output(orthotact(&data).args(["sweep", "--backend", "local"]).arg(&file));
    assert!(ok && out.contains("(2 finished before)"), "{out}");
    // A failing cell is named with its log, the sweep exits 1, and a rerun runs only it.
    let failing = sweep_file(dir.path(), true);
    let (ok, out, _) = output(orthotact(&data).args(["sweep", "--jobs", "1"]).arg(&failing));
    assert!(!ok && out.contains("4 cells: 2 done, 2 failed"), "{out}");
    let (ok, out, _) = output(orthotact(&data).args(["sweep", "status"]).arg(data.join("sweeps/failing")));
    assert!(
        !ok && out.contains("| 2 | teleport | 1 | failed (1) | see ") && out.contains("cells/2/stderr.log"),
        "{out}"
    );
    let (_, out, err) = output(orthotact(&data).args(["sweep"]).arg(&failing));
    assert!(out.contains("(2 finished before)") && err.matches("exit 1").count() == 2, "{out}\n{err}");
}

/// Starts the project's one-node Slurm (idempotent) and returns its SLURM_CONF.
fn slurm() -> String {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm_local.sh");
    let started = std::process::Command::new(&script).arg("start").output().unwrap();
    assert!(started.status.success(), "scripts/slurm_local.sh start: {}", String::from_utf8_lossy(&started.stderr));
    let env = std::process::Command::new(&script).arg("env").output().unwrap();
    String::from_utf8(env.stdout).unwrap().trim().strip_prefix("export SLURM_CONF=").unwrap().to_owned()
}

#[test]
fn a_slurm_sweep_is_one_job_array_followed_gathered_and_resubmitted_for_what_failed() {
    let conf = slurm();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let file = sweep_file(dir.path(), true);
    let sweep = dir.path().join("on-slurm");
    let cmd = |args: &[&str]| {
        let mut c = orthotact(&data);
        c.env("SLURM_CONF", &conf).args(args);
        c
    };
    // The script first, as it would be submitted.
    let (ok, script, _) = output(cmd(&["sweep", "--backend", "slurm", "--dry-run", "--out"]).arg(&sweep).arg(&file));
    assert!(ok && script.contains("#SBATCH --array=0-3\n") && script.contains("#SBATCH --mem=1G\n"), "{script}");
    let (ok, out, err) = output(cmd(&["sweep", "--backend", "slurm", "--out"]).arg(&sweep).arg(&file));
    assert!(ok && out.contains("submitted job ") && out.contains(": 0-3 (4 of 4 cells)"), "{out}\n{err}");
    let (ok, out, err) = output(cmd(&["sweep", "status", "--wait", "--timeout", "300"]).arg(&sweep));
    assert!(!ok && out.contains("4 cells: 2 done, 2 failed"), "{out}\n{err}");
    assert!(out.contains("| 0 | edge-icp | 1 | done | stored in "), "{out}");
    assert!(sweep.join("cells/0/slurm.log").exists(), "Slurm's own log of the task");
    let (_, out, _) = output(cmd(&["sweep", "collect"]).arg(&sweep));
    assert!(out.contains("## The runs") && out.contains("| 3 | teleport | 2 | failed (1) |"), "{out}");
    // Submitted again: only the two failed cells.
    let (ok, out, err) = output(cmd(&["sweep", "--backend", "slurm", "--out"]).arg(&sweep).arg(&file));
    assert!(ok && out.contains(": 2-3 (2 of 4 cells)"), "{out}\n{err}");
    let (_, out, _) = output(cmd(&["sweep", "status", "--wait", "--timeout", "300"]).arg(&sweep));
    assert!(out.contains("4 cells: 2 done, 2 failed"), "{out}");
    assert_eq!(std::fs::read_to_string(sweep.join("slurm-jobs")).unwrap().lines().count(), 2);
}
