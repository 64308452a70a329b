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
        "4",
        "--seed",
        "3",
    ]));
    assert!(out.contains("| edge-icp | icp | 0.1 % | 4 |"), "{out}");
    let run = Path::new(out.lines().last().unwrap().strip_prefix("stored in ").unwrap()).to_path_buf();
    let episodes = std::fs::read_to_string(run.join("episodes.jsonl")).unwrap();
    assert_eq!(episodes.lines().count(), 4);
    for f in ["episodes.jsonl", "run.json"] {
        assert_eq!(std::fs::metadata(run.join(f)).unwrap().permissions().mode() & 0o777, 0o600, "{f}");
    }
    let list = stdout(orthotact(&data).args(["trials", "list"]));
    assert!(list.contains("completed") && list.contains("edge-icp") && list.contains("4/4"), "{list}");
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
