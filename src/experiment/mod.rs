//! Experiments as commands: each reruns a thesis comparison on the simulated cohort through the
//! same headless engine, and prints its table beside the paper's numbers.

pub mod chatemg;
pub mod evaluate;
pub mod metaemg;
pub mod reciprocal;
pub mod semiemg;

use crate::config::Library;
use crate::headless::{HeadlessOptions, Report};
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// The thesis's five stroke subjects, simulated.
pub const SIM_COHORT: [&str; 5] = ["S1", "S2", "S3", "S4", "S5"];

/// Resolves `--cohort`: only the simulated cohort for now.
pub fn cohort(name: &str) -> Result<Vec<String>> {
    match name {
        "sim" => Ok(SIM_COHORT.iter().map(|s| s.to_string()).collect()),
        other => bail!(
            "cohort `{other}`: only `sim` (the simulated S1–S5) is available; the lab's recordings carry no \
             held-out multimodal sessions to run this on"
        ),
    }
}

/// A headless session under the virtual clock, in `data`, on the subject's first visit.
pub fn options(protocol: &str, subject: &str, devices: &str, seed: u64, data: &Path) -> HeadlessOptions {
    HeadlessOptions {
        protocol: protocol.into(),
        subject: subject.into(),
        devices: devices.into(),
        seed,
        data_dir: data.to_path_buf(),
        operator: "experiment".into(),
        tsne_per_intent: 0,
        ..Default::default()
    }
}

pub fn session(lib: &Library, protocol: &str, subject: &str, devices: &str, seed: u64, data: &Path) -> Result<Report> {
    crate::headless::run(lib, options(protocol, subject, devices, seed, data))
}

/// The simulated four-condition corpus (two visits per subject) that the neural experiments
/// share, kept and reused: the same seed gives the same sessions.
pub fn corpus_dir(data: &Path, seed: u64) -> PathBuf {
    data.join("corpus").join(format!("four-conditions-seed{seed}"))
}

pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

pub fn sd(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().saturating_sub(1)).max(1) as f64).sqrt()
}
