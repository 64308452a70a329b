use super::*;
use std::collections::BTreeMap;

const FILE: &str = r#"
command = "trials run"
[flags]
task = "tandem"
[grid]
method = ["edge-icp", "not-go-back"]
seed = [1, 2]
episodes = [5]
[slurm]
cpus = 1
mem = "2G"
time = "00:30:00"
"#;

#[test]
fn the_grid_expands_to_every_combination_the_last_flag_fastest() {
    let plan = Plan::parse(FILE).unwrap();
    assert_eq!(plan.command, ["trials", "run"]);
    assert_eq!(plan.keys, ["episodes", "method", "seed"], "alphabetical");
    let shown: Vec<String> = (0..plan.cells.len()).map(|k| plan.describe(k)).collect();
    assert_eq!(
        shown,
        [
            "episodes=5 method=edge-icp seed=1",
            "episodes=5 method=edge-icp seed=2",
            "episodes=5 method=not-go-back seed=1",
            "episodes=5 method=not-go-back seed=2"
        ]
    );
    assert_eq!(
        plan.cells[1].args,
        ["--task", "tandem", "--episodes", "5", "--method", "edge-icp", "--seed", "2"],
        "the fixed flags first"
    );
    let dir = Path::new("/sweeps/s");
    assert_eq!(
        plan.command_line(dir, 3)[..4],
        ["--data-dir".to_owned(), "/sweeps/s/cells/3/data".into(), "trials".into(), "run".into()]
    );
    // A switch is its flag when true, nothing when false; floats as written.
    let plan = Plan::parse("command = \"x\"\n[grid]\nquick = [true, false]\nnoise = [0.001]\n").unwrap();
    assert_eq!(plan.cells[0].args, ["--noise", "0.001", "--quick"]);
    assert_eq!(plan.cells[1].args, ["--noise", "0.001"]);
    // One data folder for every cell when the file names one.
    let plan = Plan::parse("command = \"x\"\ndata_dir = \"/store\"\n[grid]\nseed = [1]\n").unwrap();
    assert_eq!(plan.command_line(dir, 0)[1], "/store");
}

#[test]
fn a_bad_sweep_file_is_refused_naming_the_line_or_the_flag() {
    for (text, expected) in [
        ("command = \"trials run\"\n[grid]\nseed = [1,\n", "line 3"),
        ("command = \"trials run\"\n", "grid"),
        ("command = \"\"\n[grid]\nseed = [1]\n", "command: empty"),
        ("command = \"sweep\"\n[grid]\nseed = [1]\n", "cannot run sweeps"),
        ("command = \"x\"\n[grid]\nseed = 1\n", "grid.seed: a list"),
        ("command = \"x\"\n[grid]\nseed = []\n", "grid.seed: an empty list"),
        ("command = \"x\"\n[grid]\nnoise = [0.1, nan]\n", "grid.noise[1]: NaN"),
        ("command = \"x\"\n[grid]\nnoise = [inf]\n", "grid.noise[0]: inf"),
        ("command = \"x\"\n[grid]\nseed = [[1]]\n", "grid.seed[0]: array given"),
        ("command = \"x\"\n[grid]\n\"--seed\" = [1]\n", "grid.--seed"),
        ("command = \"x\"\n[grid]\ndata-dir = [\"a\"]\n", "data_dir at the top"),
        ("command = \"x\"\n[flags]\nseed = 1\n[grid]\nseed = [1]\n", "flags.seed: also in [grid]"),
        ("command = \"x\"\n[grid]\nseed = [1]\n[slurm]\nmem = \"2G; rm -rf /\"\n", "slurm.mem"),
        ("command = \"x\"\n[grid]\nseed = [1]\n[slurm]\ncpus = 0\n", "slurm.cpus"),
        ("command = \"x\"\n[grid]\nseed = [1]\n[slurm]\nqueue = \"a\"\n", "queue"),
        ("command = \"x\"\nspeed = 1\n[grid]\nseed = [1]\n", "speed"),
    ] {
        let err = format!("{:#}", Plan::parse(text).unwrap_err());
        assert!(err.contains(expected), "{text:?}: {err}");
    }
    let big = format!(
        "command = \"x\"\n[grid]\na = [{0}]\nb = [{0}]\n",
        (0..40).map(|k| k.to_string()).collect::<Vec<_>>().join(",")
    );
    assert!(Plan::parse(&big).unwrap_err().to_string().contains("1600 cells"));
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("grid.toml");
    std::fs::write(&file, "command = 3\n").unwrap();
    assert!(format!("{:#}", Plan::from_file(&file).unwrap_err()).contains("grid.toml"));
}

#[test]
fn a_sweep_goes_on_in_its_folder_and_another_needs_another() {
    let dir = tempfile::tempdir().unwrap();
    let plan = Plan::parse(FILE).unwrap();
    plan.settle_in(dir.path()).unwrap();
    assert!(cell_dir(dir.path(), 3).is_dir());
    assert_eq!(Plan::load(dir.path()).unwrap(), plan);
    plan.settle_in(dir.path()).unwrap();
    let other = Plan::parse(&FILE.replace("seed = [1, 2]", "seed = [1, 2, 3]")).unwrap();
    let err = other.settle_in(dir.path()).unwrap_err().to_string();
    assert!(err.contains("another sweep (4 cells of `trials run`)"), "{err}");
    assert!(Plan::load(&dir.path().join("nothing")).unwrap_err().to_string().contains("a sweep's folder"));
}

#[test]
fn states_come_from_the_exit_files_and_the_queue_and_only_unfinished_cells_run_again() {
    let dir = tempfile::tempdir().unwrap();
    let plan = Plan::parse(FILE).unwrap();
    plan.settle_in(dir.path()).unwrap();
    std::fs::write(cell_dir(dir.path(), 0).join("exit"), "0\n").unwrap();
    std::fs::write(cell_dir(dir.path(), 0).join("stdout.log"), "10 episodes\nsuccess 0.90 | stored in /r/a\n\n")
        .unwrap();
    std::fs::write(cell_dir(dir.path(), 1).join("exit"), "2\n").unwrap();
    std::fs::write(cell_dir(dir.path(), 2).join("exit"), "garbage").unwrap();
    assert_eq!(status::unfinished(&plan, dir.path()), [1, 2, 3]);
    let queue = BTreeMap::from([(3, "RUNNING".to_owned())]);
    let states = status::states(&plan, dir.path(), &queue);
    assert_eq!(
        states,
        [status::State::Done, status::State::Failed(2), status::State::NotRun, status::State::Queued("RUNNING".into())]
    );
    assert_eq!(status::summary(&states), "4 cells: 1 done, 1 failed, 1 running, 1 not run");
    assert!(!status::settled(&states));
    let table = status::table(&plan, dir.path(), &states);
    assert!(table.starts_with("| cell | episodes | method | seed | state | result |\n"), "{table}");
    assert!(table.contains("| 0 | 5 | edge-icp | 1 | done | success 0.90 \\| stored in /r/a |"), "{table}");
    assert!(table.contains("| failed (2) | see ") && table.contains("cells/1/stderr.log"), "{table}");
}

#[test]
fn the_job_array_script_asks_for_the_resources_and_runs_each_cell() {
    let plan = Plan::parse(FILE).unwrap();
    let script = slurm::script(&plan, Path::new("/s/my sweep"), &[0, 1, 3], Path::new("/opt/o'tact/orthotact"));
    assert!(script.starts_with("#!/bin/bash\n"), "{script}");
    for line in [
        "#SBATCH --array=0-1,3\n",
        "#SBATCH --output=/s/my sweep/cells/%a/slurm.log\n",
        "#SBATCH --cpus-per-task=1\n",
        "#SBATCH --mem=2G\n",
        "#SBATCH --time=00:30:00\n",
        "#SBATCH --job-name=orthotact-my-sweep\n",
        "exec '/opt/o'\\''tact/orthotact' sweep cell '/s/my sweep' \"$SLURM_ARRAY_TASK_ID\"\n",
    ] {
        assert!(script.contains(line), "{line:?} in\n{script}");
    }
    assert!(!script.contains("partition"), "nothing asked, nothing written");
    assert_eq!(slurm::ranges(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
    assert_eq!(slurm::ranges(&[4]), "4");
}

#[test]
fn squeue_lines_map_to_cells_of_this_sweep_only() {
    let ids = vec!["12".to_owned(), "15".to_owned()];
    let text =
        "12_3 RUNNING\n15_[4-6,9] PENDING\n15_[10-12%2] PENDING\n99_1 RUNNING\nnonsense\n12_x RUNNING\n16 RUNNING\n";
    let q = slurm::parse_queue(text, &ids);
    let expected: BTreeMap<usize, String> =
        [(3, "RUNNING"), (4, "PENDING"), (5, "PENDING"), (6, "PENDING"), (9, "PENDING")]
            .into_iter()
            .chain((10..=12).map(|k| (k, "PENDING")))
            .map(|(k, s)| (k, s.to_owned()))
            .collect();
    assert_eq!(q, expected);
    // A range too wide to be one of ours is not expanded.
    assert!(slurm::parse_queue("12_[0-99999999] PENDING\n", &ids).is_empty());
}

#[test]
fn local_cells_run_as_processes_keep_their_logs_and_exit_codes_and_failures_rerun() {
    let dir = tempfile::tempdir().unwrap();
    // `sh -c 'echo …; exit $2' sh` as the program: the cell's arguments are the script's.
    let script = dir.path().join("fake.sh");
    std::fs::write(&script, "#!/bin/sh\n# --data-dir D x --code C\necho \"cell $5\"\nexit \"$5\"\n").unwrap();
    std::fs::set_permissions(&script, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let plan = Plan::parse("command = \"x\"\n[grid]\ncode = [0, 3, 0]\n").unwrap();
    let sweep = dir.path().join("sweep");
    let seen = std::sync::Mutex::new(Vec::new());
    let report = |k: usize, e: &Result<cell::Ended>| seen.lock().unwrap().push((k, e.as_ref().unwrap().code));
    let out = local::run(&plan, &sweep, &script, 2, &|| false, &report).unwrap();
    assert_eq!(out.skipped, 0);
    assert_eq!(out.ran.iter().map(|(k, e)| (*k, e.code)).collect::<Vec<_>>(), [(0, 0), (1, 3), (2, 0)]);
    assert_eq!(seen.lock().unwrap().len(), 3);
    assert_eq!(cell::last_line(&sweep, 1, 80), "cell 3");
    assert_eq!(cell::exit_code(&sweep, 1), Some(3));
    // Again: only the failed cell runs.
    let out = local::run(&plan, &sweep, &script, 2, &|| false, &|_, _| {}).unwrap();
    assert_eq!((out.skipped, out.ran.len(), out.ran[0].0), (2, 1, 1));
    // Stopped before any cell starts: none runs, and none is marked.
    let fresh = dir.path().join("stopped");
    let out = local::run(&plan, &fresh, &script, 1, &|| true, &|_, _| {}).unwrap();
    assert!(out.ran.is_empty() && cell::exit_code(&fresh, 0).is_none());
    // A program that cannot start is an error, not a failed cell.
    let err = local::run(&plan, &fresh, &dir.path().join("missing"), 1, &|| false, &|_, _| {}).unwrap_err();
    assert!(format!("{err:#}").contains("starting"), "{err:#}");
}
