//! The neural models on this CPU: ChatEMG generation throughput (the small configuration, cached
//! and not, and the paper's, extrapolated to the onboarding budget of 1000 synthetic sequences per
//! intent) and MetaEMG's fine-tuning (3 epochs on one support set, the paper's network).
//!
//! `cargo bench --bench chatemg` prints the table and runs the criterion benches; without
//! `--bench` (`cargo test --benches`) everything is shrunk to a smoke run. With
//! `ORTHOTACT_BENCH_OUT=DIR` the timings go to `DIR/rust_neural.json` for
//! `scripts/bench_torch.sh`, which runs the same models in PyTorch beside them.

use criterion::{Criterion, criterion_group};
use orthotact::learn::chatemg::{ChatEmg, ChatEmgConfig, Sampling};
use orthotact::learn::tokens::Frame;
use std::time::Instant;
use tch::Device;

/// The paper's prompt (1.5 s) and full length (2.56 s) at 100 Hz.
const PROMPT: usize = 150;
const LEN: usize = 256;

fn prompts(batch: usize, len: usize) -> Vec<Vec<Frame>> {
    (0..batch)
        .map(|b| (0..len).map(|t| std::array::from_fn(|c| ((t * 7 + c * 13 + b * 3) % 900 + 50) as u16)).collect())
        .collect()
}

/// Seconds for one batched generation, and the synthetic frames per second it gives.
fn measure(model: &ChatEmg, batch: usize, prompt: usize, len: usize, cache: bool) -> (f64, f64) {
    let p = prompts(batch, prompt);
    let start = Instant::now();
    let out = model.generate_batch(&p, len, Sampling::default(), cache).expect("generation");
    let s = start.elapsed().as_secs_f64();
    assert_eq!(out[0].len(), len);
    (s, (batch * (len - prompt)) as f64 / s)
}

/// MetaEMG's test-time fine-tuning: 3 epochs of Adam in batches of 32 on one support set (the
/// first round at the paper's 10 ms stride: 1,801 windows of 200 × 8).
fn finetune_seconds(test_mode: bool) -> f64 {
    use orthotact::learn::corpus::WindowSet;
    use orthotact::learn::maml::FunctionalMlp;
    use orthotact::learn::mlp::MlpConfig;
    let n = if test_mode { 64 } else { 1801 };
    tch::manual_seed(0);
    let set = WindowSet {
        x: tch::Tensor::rand([n, 200, 8], (tch::Kind::Float, Device::Cpu)) * 2.0 - 1.0,
        y: tch::Tensor::randint(3, [n], (tch::Kind::Int64, Device::Cpu)),
    };
    let mut m = FunctionalMlp::new(MlpConfig::paper(), 0, Device::Cpu);
    let start = Instant::now();
    m.fit(&set, 3, 1e-4, 32, 0).expect("fine-tuning");
    start.elapsed().as_secs_f64()
}

fn report(test_mode: bool) {
    tch::set_num_threads(1);
    let (prompt, len, batch) = if test_mode { (8, 12, 2) } else { (PROMPT, LEN, 16) };
    let small = ChatEmg::new(ChatEmgConfig::small(), 0, Device::Cpu);
    let (t_cached, fps_cached) = measure(&small, batch, prompt, len, true);
    let (t_plain, fps_plain) = measure(&small, batch, prompt, len, false);
    println!("chatemg generation on one CPU thread, {batch} prompts of {prompt} frames continued to {len}:");
    println!("  small, KV cache:    {t_cached:.2} s, {fps_cached:.0} frames/s");
    println!("  small, no cache:    {t_plain:.2} s, {fps_plain:.0} frames/s ({:.1}× slower)", t_plain / t_cached);
    let per_intent = 1000.0 / batch as f64 * t_cached;
    println!("  small: 1000 sequences per intent ≈ {per_intent:.0} s, 3 intents ≈ {:.1} min", 3.0 * per_intent / 60.0);
    // The paper's model: a few steps, extrapolated (a cached step's cost grows only slowly).
    let paper = ChatEmg::new(ChatEmgConfig::paper(), 0, Device::Cpu);
    let steps = if test_mode { 2 } else { 8 };
    let (t_paper, _) = measure(&paper, batch, prompt, prompt + steps, true);
    let per_sequence_batch = t_paper / steps as f64 * (LEN - PROMPT) as f64;
    println!(
        "  paper, KV cache:    {:.3} s per step of {batch} prompts; 1000 sequences per intent ≈ {:.0} min on this CPU",
        t_paper / steps as f64,
        1000.0 / batch as f64 * per_sequence_batch / 60.0
    );
    let finetune = finetune_seconds(test_mode);
    println!("metaemg fine-tuning, paper network, 3 epochs on one support set: {finetune:.2} s");
    if let Some(dir) = std::env::var_os("ORTHOTACT_BENCH_OUT") {
        let dir = std::path::PathBuf::from(dir);
        std::fs::create_dir_all(&dir).expect("bench output folder");
        let json = serde_json::json!({
            "threads": 1,
            "chatemg_small": {"prompts": batch, "prompt": prompt, "len": len,
                              "cached_s": t_cached, "uncached_s": t_plain},
            "chatemg_paper": {"prompts": batch, "prompt": prompt, "steps": steps, "cached_s": t_paper},
            "metaemg_finetune_s": finetune,
            "metaemg_support_windows": if test_mode { 64 } else { 1801 },
        });
        std::fs::write(dir.join("rust_neural.json"), serde_json::to_vec_pretty(&json).unwrap()).expect("write");
    }
}

fn bench_steps(c: &mut Criterion) {
    let small = ChatEmg::new(ChatEmgConfig::small(), 0, Device::Cpu);
    let p = prompts(4, 32);
    let mut g = c.benchmark_group("chatemg");
    g.sample_size(10);
    g.bench_function("small_generate_16_frames_cached", |b| {
        b.iter(|| small.generate_batch(&p, 48, Sampling::default(), true).unwrap())
    });
    g.bench_function("small_generate_16_frames_uncached", |b| {
        b.iter(|| small.generate_batch(&p, 48, Sampling::default(), false).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench_steps);

fn main() {
    let test_mode = !std::env::args().any(|a| a == "--bench");
    report(test_mode);
    benches();
    Criterion::default().configure_from_args().final_summary();
}
