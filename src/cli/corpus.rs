//! `orthotact corpus`: the offline corpus of the neural models, listed from the store.

use anyhow::Result;
use clap::Subcommand;
use std::path::Path;
use std::process::ExitCode;

#[derive(Subcommand, Debug)]
pub enum CorpusCmd {
    /// Subjects, visits and conditions with their recordings
    List,
    /// Support and query windows per intent
    Stats {
        /// Samples per window
        #[arg(long, default_value_t = 200)]
        window: usize,
        /// Samples between window starts
        #[arg(long, default_value_t = 10)]
        stride: usize,
        #[arg(long)]
        subject: Option<String>,
    },
}

pub(super) fn run(cmd: CorpusCmd, data_dir: &Path) -> Result<ExitCode> {
    use crate::learn::corpus;
    let refs = corpus::recordings(data_dir)?;
    if refs.is_empty() {
        println!("no completed recordings in {}", data_dir.display());
        return Ok(ExitCode::SUCCESS);
    }
    match cmd {
        CorpusCmd::List => {
            println!("{:<10} {:>5} {:<26} {:>10}", "subject", "visit", "condition", "recordings");
            let mut groups: Vec<(String, u32, String, usize)> = Vec::new();
            for r in &refs {
                let key = (r.subject.clone(), r.day, r.condition.name().to_owned());
                match groups.last_mut() {
                    Some(g) if (g.0.as_str(), g.1, g.2.as_str()) == (key.0.as_str(), key.1, key.2.as_str()) => g.3 += 1,
                    _ => groups.push((key.0, key.1, key.2, 1)),
                }
            }
            for (s, d, c, n) in groups {
                println!("{s:<10} {d:>5} {c:<26} {n:>10}");
            }
            println!("{} recordings of {} subjects", refs.len(), {
                let mut s: Vec<&str> = refs.iter().map(|r| r.subject.as_str()).collect();
                s.dedup();
                s.len()
            });
        }
        CorpusCmd::Stats { window, stride, subject } => {
            if window == 0 || stride == 0 {
                anyhow::bail!("--window and --stride must be at least 1");
            }
            let spec = corpus::WindowSpec { window, stride };
            println!(
                "{:<58} {:>7} {:>6} {:>6} {:>6}   {:>7} {:>6} {:>6} {:>6}",
                "recording", "support", "relax", "open", "close", "query", "relax", "open", "close"
            );
            for r in refs.iter().filter(|r| subject.as_ref().is_none_or(|s| &r.subject == s)) {
                let name = r.path.strip_prefix(data_dir).unwrap_or(&r.path).display().to_string();
                match corpus::task(r.clone(), spec) {
                    Ok(t) => {
                        let counts = |y: &tch::Tensor| -> [i64; 3] {
                            let v: Vec<i64> = Vec::try_from(y).unwrap_or_default();
                            [0, 1, 2].map(|k| v.iter().filter(|l| **l == k).count() as i64)
                        };
                        let (s, q) = (counts(&t.support.y), counts(&t.query.y));
                        println!(
                            "{name:<58} {:>7} {:>6} {:>6} {:>6}   {:>7} {:>6} {:>6} {:>6}",
                            t.support.len(),
                            s[0],
                            s[1],
                            s[2],
                            t.query.len(),
                            q[0],
                            q[1],
                            q[2]
                        );
                    }
                    Err(e) => println!("{name:<58} skipped: {e:#}"),
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
