//! The `orthotact trials` commands through the real binary: runs stored as they go, the table
//! beside the paper's, resuming, objects, and the errors an experimenter meets first.

use assert_cmd::Command;
use predicates::prelude::*;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

fn orthotact(data: &Path) -> Command {
    let mut c = Command::cargo_bin("orthotact").unwrap();
    c.env_remove("ORTHOTACT_DATA").env_remove("ORTHOTACT_CONFIG").arg("--data-dir").arg(data);
    c
}

fn stdout(c: &mut Command) -> String {
    let out = c.assert().success().get_output().stdout.clone();
    String::from_utf8(out).unwrap()
}

#[test]
fn a_run_is_stored_episode_by_episode_and_tabulated_beside_the_paper() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let out = stdout(orthotact(&data).args([
        "trials",
        "run",
        "--task",
        "tandem",
        "--method",
        "edge-icp",
        "--noise",
        "0.001",
        "--episodes",
        "8",
        "--seed",
        "3",
    ]));
    assert!(out.contains("| edge-icp | icp | 0.1 % | 8 |"), "{out}");
    let run = Path::new(out.lines().last().unwrap().strip_prefix("stored in ").unwrap()).to_path_buf();
    let episodes = std::fs::read_to_string(run.join("episodes.jsonl")).unwrap();
    assert_eq!(episodes.lines().count(), 8);
    // What the run must earn, not print: edge-ICP names the object far more often than a guess
    // among the ten would (docs/results.md: 0.97 at this noise); 4 of 8 right is p = 0.005.
    let right = episodes.lines().filter(|l| l.contains(r#""correct":true"#)).count();
    let p = orthotact::stats::binomial_at_least(right, 8, 0.1);
    assert!(p < 0.01, "{right} of 8 identified, p = {p:.3} against guessing one of ten");
    for f in ["episodes.jsonl", "run.json"] {
        assert_eq!(std::fs::metadata(run.join(f)).unwrap().permissions().mode() & 0o777, 0o600, "{f}");
    }
    let list = stdout(orthotact(&data).args(["trials", "list"]));
    assert!(list.contains("completed") && list.contains("edge-icp") && list.contains("8/8"), "{list}");
    let table = stdout(orthotact(&data).args(["trials", "table"]));
    assert!(table.contains("| 136 | 0.94 |"), "the paper's row beside ours: {table}");
    // A complete run does not resume; an unknown method names the known ones.
    orthotact(&data)
        .args(["trials", "run", "--resume"])
        .arg(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains("complete"));
    orthotact(&data)
        .args(["trials", "run", "--method", "teleport"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("edge-follower"));
}

#[test]
fn a_cnn_method_needs_a_trained_discriminator_and_runs_with_one() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    // A discriminator named but missing is an error that says how to make one. (Without
    // --discriminator, a fresh store trains its default once: `first_use_discriminator`.)
    orthotact(&data)
        .args(["trials", "run", "--method", "edge-follower", "--episodes", "1", "--discriminator"])
        .arg(dir.path().join("missing.json"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("trials train-discriminator"));
    let model = dir.path().join("cnn.json");
    let out = stdout(
        orthotact(&data)
            .args(["trials", "train-discriminator", "--episodes", "8", "--per-episode", "4", "--epochs", "1", "--out"])
            .arg(&model),
    );
    assert!(out.contains("held-out accuracy"), "{out}");
    let out = stdout(
        orthotact(&data)
            .args(["trials", "run", "--method", "edge-follower", "--episodes", "2", "--discriminator"])
            .arg(&model),
    );
    assert!(out.contains("| edge-follower | cnn | 0.5 % | 2 |"), "{out}");
    orthotact(&data)
        .args(["trials", "run", "--method", "tandem", "--episodes", "1"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("--policy"));
}

#[test]
fn objects_are_listed_and_a_random_set_is_written_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let built_in = stdout(orthotact(&data).args(["trials", "objects"]));
    assert_eq!(built_in.lines().count(), 11, "a header and the paper's ten: {built_in}");
    let set = dir.path().join("set");
    stdout(orthotact(&data).args(["trials", "objects", "--generate", "3", "--seed", "5", "--out"]).arg(&set));
    let listed = stdout(orthotact(&data).args(["trials", "objects", "--objects"]).arg(&set));
    assert_eq!(listed.lines().count(), 4, "{listed}");
    orthotact(&data)
        .args(["trials", "objects", "--generate", "3", "--out"])
        .arg(&set)
        .assert()
        .failure()
        .stderr(predicate::str::contains("exists"));
}

#[test]
fn co_trained_checkpoints_run_as_the_tandem_and_all_in_one_methods() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    for (variant, method) in [("tandem", "tandem"), ("all-in-one", "all-in-one")] {
        let ckpt = dir.path().join(variant);
        let out = stdout(
            orthotact(&data)
                .args(["trials", "train-tandem", "--variant", variant, "--steps", "512", "--prefill", "8", "--out"])
                .arg(&ckpt),
        );
        assert!(out.contains("512 steps"), "{out}");
        let out = stdout(
            orthotact(&data)
                .args(["trials", "run", "--method", method, "--episodes", "2", "--noise", "0.005", "--policy"])
                .arg(&ckpt),
        );
        assert!(out.contains(&format!("| {method} |")) && out.contains("| 2 |"), "{out}");
        if method == "tandem" {
            assert!(out.contains("| tandem | tandem/discriminator |"), "named by its checkpoint: {out}");
        }
    }
    // A checkpoint of one variant is not another method's.
    orthotact(&data)
        .args(["trials", "run", "--method", "tandem", "--episodes", "1", "--policy"])
        .arg(dir.path().join("all-in-one"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("AllInOne"));
}

#[test]
fn real_robot_logs_import_as_a_run_tabulate_beside_the_papers_robot_and_are_judged_again() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/real-trials");
    // A copy with one trial whose stat.json is cut short: the import refuses it all, naming it.
    let logs = dir.path().join("logs");
    for t in ["trial_0", "trial_2", "trial_10"] {
        std::fs::create_dir_all(logs.join(t)).unwrap();
        for f in ["obs.npy", "actions.npy", "stat.json"] {
            std::fs::copy(fixtures.join(t).join(f), logs.join(t).join(f)).unwrap();
        }
    }
    std::fs::create_dir_all(logs.join("trial_11")).unwrap();
    std::fs::copy(fixtures.join("trial_0/obs.npy"), logs.join("trial_11/obs.npy")).unwrap();
    std::fs::write(logs.join("trial_11/stat.json"), r#"{"0_actions": "12""#).unwrap();
    orthotact(&data).args(["trials", "import"]).arg(&logs).assert().failure().stderr(
        predicate::str::contains("trial_11/stat.json: not JSON").and(predicate::str::contains("nothing written")),
    );
    assert!(!data.join("trials").exists() || std::fs::read_dir(data.join("trials")).unwrap().count() == 0);
    let out = stdout(orthotact(&data).args(["trials", "import", "--skip-bad"]).arg(&logs));
    assert!(out.contains("| tandem | recorded | real robot | 3 | 13 ± 1 |"), "{out}");
    assert!(
        out.contains("| 0.67 | 0.21–0.94 | 1.00 | 67 | 0.90 |"),
        "two of three right (and how little three tell), beside the paper's 27 of 30: {out}"
    );
    let run = Path::new(out.lines().last().unwrap().rsplit(" into ").next().unwrap()).to_path_buf();
    let episodes = std::fs::read_to_string(run.join("episodes.jsonl")).unwrap();
    assert!(episodes.contains(r#""source":"trial_10""#) && episodes.lines().count() == 3);
    assert_eq!(std::fs::metadata(run.join("episodes.jsonl")).unwrap().permissions().mode() & 0o777, 0o600);
    // Any CNN of the ten objects judges every stored grid again.
    let model = dir.path().join("cnn.json");
    stdout(
        orthotact(&data)
            .args(["trials", "train-discriminator", "--episodes", "8", "--per-episode", "4", "--epochs", "1", "--out"])
            .arg(&model),
    );
    let judged = stdout(orthotact(&data).args(["trials", "judge", "--json", "--discriminator"]).arg(&model).arg(&run));
    let j: serde_json::Value = serde_json::from_str(&judged).unwrap();
    assert_eq!((j["episodes"].as_u64(), j["grids"].as_u64()), (Some(3), Some(12 + 14 + 13)), "{judged}");
    assert!((j["recorded_success"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-9);
    let text = stdout(orthotact(&data).args(["trials", "judge", "--discriminator"]).arg(&model).arg(&run));
    assert!(text.contains("real robot logs: logs") && text.contains("| recorded (recorded) | 0.67 |"), "{text}");
    // `run` sends --replay to `watch`.
    orthotact(&data)
        .args(["trials", "run", "--replay"])
        .arg(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains("trials watch --replay"));
}

#[test]
fn a_pointnet_is_trained_for_tandem3d_with_a_budget_of_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let out = stdout(orthotact(&data).args([
        "trials",
        "train-discriminator",
        "--task",
        "tandem3d",
        "--episodes",
        "4",
        "--per-episode",
        "2",
        "--max-actions",
        "40",
        "--epochs",
        "1",
    ]));
    assert!(out.contains("pointnet-small.json (small)") && out.contains("held-out accuracy"), "{out}");
    assert!(data.join("trials/models/pointnet-small.json").exists());
    orthotact(&data)
        .args(["trials", "train-discriminator", "--task", "tandem3d", "--objects", "somewhere"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("built-in YCB objects"));
}

#[test]
fn tandem3d_checkpoints_run_as_its_learnt_methods_and_edge_icp_needs_no_network() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    for (variant, method) in [("tandem", "tandem"), ("all-in-one", "all-in-one")] {
        let ckpt = dir.path().join(variant);
        let out = stdout(
            orthotact(&data)
                .args(["trials", "train-tandem", "--task", "tandem3d", "--variant", variant])
                .args(["--steps", "256", "--prefill", "2", "--out"])
                .arg(&ckpt),
        );
        assert!(out.contains("256 steps"), "{out}");
        assert!(ckpt.join("checkpoint.json").exists() && ckpt.join("curve.csv").exists());
        let out = stdout(
            orthotact(&data)
                .args(["trials", "run", "--task", "tandem3d", "--method", method, "--episodes", "1", "--policy"])
                .arg(&ckpt),
        );
        assert!(out.contains(&format!("| {method} (tandem3d) |")) && out.contains("| 1 |"), "{out}");
        if method == "tandem" {
            assert!(out.contains("| tandem/discriminator |"), "its own PointNet++ judges: {out}");
        }
    }
    // A 2D checkpoint is not a 3D one.
    let flat = dir.path().join("flat");
    stdout(
        orthotact(&data)
            .args(["trials", "train-tandem", "--variant", "all-in-one", "--steps", "64", "--prefill", "0", "--out"])
            .arg(&flat),
    );
    orthotact(&data)
        .args(["trials", "run", "--task", "tandem3d", "--method", "all-in-one", "--episodes", "1", "--policy"])
        .arg(&flat)
        .assert()
        .failure()
        .stderr(predicate::str::contains("orthotact-tandem3d-checkpoint"));
    // Edge-ICP fits the contacts itself: no PointNet++ is trained for it.
    let out = stdout(orthotact(&data).args([
        "trials",
        "run",
        "--task",
        "tandem3d",
        "--method",
        "edge-icp",
        "--episodes",
        "1",
        "--noise",
        "0.00025",
    ]));
    assert!(out.contains("| edge-icp (tandem3d) | icp | 0.025 % |"), "{out}");
    assert!(!data.join("trials/models/pointnet-small.json").exists());
}

#[test]
fn geotact_calibrates_its_filter_runs_a2g_on_the_tabletop_and_tables_it_beside_the_paper() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let cal = stdout(orthotact(&data).args(["trials", "calibrate-geotact", "--bed", "tabletop"]));
    assert!(cal.contains("| tabletop | 0 |") && cal.contains("0.02 N"), "nothing drags on the table: {cal}");
    let out = stdout(orthotact(&data).args([
        "trials",
        "run",
        "--task",
        "geotact",
        "--method",
        "a2g",
        "--bed",
        "tabletop",
        "--episodes",
        "3",
    ]));
    assert!(out.contains("| a2g | tabletop | 3 |") && out.contains("| 0.65 |"), "{out}");
    let run = Path::new(out.lines().last().unwrap().strip_prefix("stored in ").unwrap()).to_path_buf();
    let meta = std::fs::read_to_string(run.join("run.json")).unwrap();
    assert!(meta.contains("\"bed\": \"tabletop\"") && meta.contains("\"task\": \"geotact\""), "{meta}");
    let table = stdout(orthotact(&data).args(["trials", "table"]));
    assert!(table.contains("first pushing contact") && table.contains("| a2g | tabletop | 3 |"), "{table}");
    // The learnt methods need their checkpoint; TANDEM's options are refused with the reason.
    orthotact(&data)
        .args(["trials", "run", "--task", "geotact", "--method", "geotact", "--episodes", "1"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("train-geotact"));
    orthotact(&data)
        .args(["trials", "run", "--task", "geotact", "--method", "a2g", "--bed", "sand", "--episodes", "1"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("paper, cpu or tabletop"));
    orthotact(&data)
        .args(["trials", "run", "--task", "tandem", "--method", "edge-icp", "--bed", "cpu", "--episodes", "1"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("--bed"));
}

#[test]
fn the_device_is_chosen_once_for_the_command_and_a_missing_gpu_is_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let run = ["trials", "run", "--task", "tandem", "--method", "edge-icp", "--episodes", "1"];
    let err = orthotact(&data).arg("--device").arg("gpu").args(run).assert().failure().get_output().stderr.clone();
    assert!(String::from_utf8_lossy(&err).contains("--device gpu: auto, cpu, cuda or cuda:N"));
    // As the binary does, with libtorch's CUDA backend loaded (none in CI).
    if !(orthotact::learn::load_cuda_backend() && tch::Cuda::is_available()) {
        let err =
            orthotact(&data).args(["--device", "cuda:0"]).args(run).assert().failure().get_output().stderr.clone();
        assert!(String::from_utf8_lossy(&err).contains("libtorch sees 0 GPU(s)"), "{}", String::from_utf8_lossy(&err));
        assert!(!data.join("trials").exists(), "refused before the run began");
    }
    let out = stdout(orthotact(&data).args(["--device", "cpu"]).args(run));
    assert!(out.contains("stored in"), "{out}");
}
