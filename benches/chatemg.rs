//! ChatEMG generation throughput on this CPU: the small configuration (cached and not) and the
//! paper's, extrapolated to the onboarding budget of 1000 synthetic sequences per intent.
//!
//! `cargo bench --bench chatemg` prints the table and runs the criterion benches; without
//! `--bench` (`cargo test --benches`) everything is shrunk to a smoke run.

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
