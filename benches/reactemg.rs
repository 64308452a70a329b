//! One live decision of the ReactEMG-style sequence model (`intent::reactemg`, the default
//! configuration: 3 s windows at 100 Hz, patches of 4, 2 layers of width 128, 4 heads) on one
//! libtorch thread, as the console would run it beside the engine. Prints the latency
//! distribution of single decisions (p50, p99, max) and runs a criterion bench of one.
//!
//! `cargo bench --bench reactemg`; without `--bench` (`cargo test --benches`) it decides 50
//! times and checks the probabilities.

use criterion::Criterion;
use orthotact::intent::reactemg::{ReactConfig, ReactEmg};
use orthotact::vocab::CHANNELS;
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let bench = std::env::args().any(|a| a == "--bench");
    let _threads = orthotact::learn::TorchThreads::set(1);
    let model = ReactEmg::new(ReactConfig::default(), 100.0, 1, tch::Device::Cpu).expect("the default configuration");
    let t = model.window() as usize;
    let recent: Vec<[f32; CHANNELS]> =
        (0..t).map(|i| std::array::from_fn(|c| ((i * 7 + c * 13) % 200) as f32 / 100.0 - 1.0)).collect();
    let n = if bench { 2000 } else { 50 };
    let mut took: Vec<f64> = (0..n)
        .map(|_| {
            let start = Instant::now();
            let p = model.decide(black_box(&recent)).expect("a decision");
            let ms = start.elapsed().as_secs_f64() * 1e3;
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-4, "probabilities: {p:?}");
            ms
        })
        .collect();
    took.sort_by(f64::total_cmp);
    let at = |q: f64| took[((took.len() - 1) as f64 * q).round() as usize];
    println!(
        "reactemg decision on one thread, {t}-sample window: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms ({n} decisions)",
        at(0.5),
        at(0.99),
        took[took.len() - 1]
    );
    if bench {
        let mut c = Criterion::default().configure_from_args();
        c.bench_function("reactemg/decision", |b| b.iter(|| model.decide(black_box(&recent)).expect("a decision")));
        c.final_summary();
    }
}
