//! Intent inference at the scale of a long session, side by side with LibEMG + scikit-learn.
//!
//! A simulated 90-minute recording (subject S1, 8 channels at 100 Hz, cues every 5 s cycling
//! relax/open/relax/close) goes through what orthotact does with EMG: feature extraction on
//! windows of 200 samples every 25, LDA on those windows and on single time steps, and the live
//! pipeline's per-decision cost. `scripts/bench_intent.sh` runs this and
//! `scripts/compare_libemg.py` on the same data and prints both.
//!
//! Three parts, all printed:
//! - stride 1: the recording's every 200-sample window (one per sample, 539,801 in 90 minutes)
//!   through Hudgins's features (MAV, ZC, SSC, WL; running sums), an LDA fit and `predict_proba`,
//!   with the process's peak RSS over that work (`/proc/self/clear_refs` resets the high-water
//!   mark first; the script measures LibEMG's side the same way);
//! - side by side: each task timed with `Instant`, best of 5 (of 3 when a run takes over 2 s, a
//!   single run over 60 s), as the Python script times its side, and each feature alone over the
//!   first 500 windows; with `ORTHOTACT_BENCH_OUT=DIR` the recording (CSV), the
//!   timings (JSON) and the features and predictions (raw little-endian arrays) go to DIR so the
//!   script can time LibEMG on the same data and check both compute the same numbers;
//! - criterion benches of one live `push` (any sample, and the one that decides), features over
//!   one minute, and the LDA fits and predictions.
//!
//! Without `--bench` (`cargo test --benches`) the recording is 24 s and each task runs once.

use criterion::{BenchmarkId, Criterion, SamplingMode, Throughput};
use orthotact::clock::{NANOS_PER_SEC, Nanos};
use orthotact::config::Library;
use orthotact::device::SubjectLink;
use orthotact::device::armband::sim::SimSubject;
use orthotact::intent::input::{InputBuilder, Rows};
use orthotact::intent::lda::Lda;
use orthotact::intent::live::LivePipeline;
use orthotact::intent::model::BuildModel as _;
use orthotact::intent::model::{CLASSES, argmax};
use orthotact::model_spec::{InputSpec, ModelConfig, Shrinkage};
use orthotact::signal::features::{Feature, Params, extract, extracted_len};
use orthotact::signal::sliding::window_features;
use orthotact::signal::window::windowed;
use orthotact::vocab::{CHANNELS, Intent};
use serde_json::json;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const RATE_HZ: u64 = 100;
const SAMPLE_PERIOD: Nanos = NANOS_PER_SEC / RATE_HZ;
const CUE_EVERY_S: u64 = 5;
const CUES: [Intent; 4] = [Intent::Relax, Intent::Open, Intent::Relax, Intent::Close];
/// LibEMG's reference windowing (and `get_windows(data, 200, 25)` in the script).
const WINDOW: usize = 200;
const INCREMENT: usize = 25;
/// The recording's length in minutes; `ORTHOTACT_BENCH_MINUTES` overrides it (quick looks).
const BENCH_MINUTES: f64 = 90.0;
/// Test mode: one cue cycle and a bit, so every class has windows.
const TEST_SECONDS: f64 = 24.0;
/// Test mode times feature extraction in criterion over this many windows only.
const TEST_FEATURE_WINDOWS: usize = 10;
/// Each feature on its own over the first this many windows: where the time of the full set goes.
const BREAKDOWN_WINDOWS: usize = 500;
/// Live pushes measured one by one for the latency distribution.
const BENCH_PUSHES: usize = 100_000;
const TEST_PUSHES: usize = 2_000;
/// The live pipeline's decision rate (5 Hz: one decision every 20 samples).
const DECISION_HZ: f64 = 5.0;
const SEED: u64 = 20261213;

/// Hudgins's set, LibEMG's "HTD" group, in LibEMG's order.
const HUDGINS: [Feature; 4] = [Feature::Mav, Feature::Zc, Feature::Ssc, Feature::Wl];
/// The stride-1 part's feature values compared with LibEMG's: the first this many windows.
const STRIDE1_CHECKED_WINDOWS: usize = 2000;

/// LibEMG's "HTD" group (MAV, ZC, SSC, WL) plus RMS, in that order on both sides.
const STANDARD: [Feature; 5] = [Feature::Mav, Feature::Zc, Feature::Ssc, Feature::Wl, Feature::Rms];

/// The name LibEMG's `FeatureExtractor` knows the feature by (its AR and CC default to order 4).
fn libemg_name(feature: Feature) -> &'static str {
    match feature {
        Feature::Ar4 => "AR",
        Feature::Cc4 => "CC",
        f => f.name(),
    }
}

/// A simulated recording with its cue labels (the lab's ground truth: the cued intent).
struct Recording {
    emg: Vec<[f32; CHANNELS]>,
    labels: Vec<usize>,
}

fn simulate(seconds: f64) -> Recording {
    let lib = Library::load(None).expect("built-in profiles");
    let profile = &lib.subject("S1").expect("subject S1").value;
    let mut subject = SimSubject::new(profile, 1, SEED);
    let n = (seconds * RATE_HZ as f64).round() as usize;
    let per_cue = (CUE_EVERY_S * RATE_HZ) as usize;
    let mut rec = Recording { emg: Vec::with_capacity(n), labels: Vec::with_capacity(n) };
    let mut intent = Intent::Relax;
    for i in 0..n {
        let t = i as Nanos * SAMPLE_PERIOD;
        if i % per_cue == 0 {
            intent = CUES[(i / per_cue) % CUES.len()];
            subject.on_cue(intent, t);
        }
        rec.emg.push(subject.sample(t));
        rec.labels.push(intent.label() as usize);
    }
    rec
}

/// The model rows of every time step (the thesis scaling), as reciprocal learning trains on.
fn step_rows(rec: &Recording) -> Rows {
    let mut input = InputBuilder::new(InputSpec::Emg);
    let x = rec
        .emg
        .iter()
        .enumerate()
        .map(|(i, e)| input.row(i as f64 / RATE_HZ as f64, e, None).expect("EMG rows need no other sensor"))
        .collect();
    Rows { x, y: rec.labels.clone() }
}

fn features(emg: &[[f32; CHANNELS]], set: &[Feature]) -> Vec<Vec<f64>> {
    windowed(emg, WINDOW, INCREMENT).map(|w| extract(set, w)).collect()
}

/// [`window_features`] (streamable sets at a stride of 3 or more: cumulative sums), as rows.
fn features_by_sums(emg: &[[f32; CHANNELS]], set: &[Feature]) -> Vec<Vec<f64>> {
    let flat = window_features(emg, set, WINDOW, INCREMENT, &Params::default());
    flat.chunks(extracted_len(set)).map(<[f64]>::to_vec).collect()
}

/// The label of each window: the label at its last sample.
fn window_labels(rec: &Recording) -> Vec<usize> {
    orthotact::signal::window::windows(rec.emg.len(), WINDOW, INCREMENT).map(|r| rec.labels[r.end - 1]).collect()
}

/// Every row's probabilities into one buffer, as scikit-learn's `predict_proba` gives an array.
fn predict_all(lda: &Lda, x: &[Vec<f64>]) -> Vec<f64> {
    let mut out = vec![0.0; x.len() * lda.classes];
    for (row, p) in x.iter().zip(out.chunks_exact_mut(lda.classes)) {
        lda.predict_proba_into(row, p);
    }
    out
}

/// A task's timing: the best of `runs`, and the output of the last run.
struct Timed<T> {
    best: Duration,
    runs: usize,
    out: T,
}

/// Best of 5, of 3 when the first run takes over 2 s, a single run over 60 s (the Python script's
/// rule); one run in test mode.
fn best_of<T>(test_mode: bool, mut f: impl FnMut() -> T) -> Timed<T> {
    let start = Instant::now();
    let mut out = f();
    let mut best = start.elapsed();
    let runs = if test_mode || best > Duration::from_secs(60) {
        1
    } else if best > Duration::from_secs(2) {
        3
    } else {
        5
    };
    for _ in 1..runs {
        let start = Instant::now();
        out = black_box(f());
        best = best.min(start.elapsed());
    }
    Timed { best, runs, out }
}

/// Percentile `q` (0..=1) of sorted values, nearest rank.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

struct Distribution {
    count: usize,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
}

impl Distribution {
    fn of(mut us: Vec<f64>) -> Distribution {
        us.sort_by(f64::total_cmp);
        Distribution {
            count: us.len(),
            p50_us: percentile(&us, 0.5),
            p99_us: percentile(&us, 0.99),
            max_us: us[us.len() - 1],
        }
    }

    fn to_json(&self) -> serde_json::Value {
        json!({ "count": self.count, "p50_us": self.p50_us, "p99_us": self.p99_us, "max_us": self.max_us })
    }
}

/// A live pipeline on an LDA trained on `rows` (what reciprocal learning runs).
fn live_pipeline(rows: &Rows) -> LivePipeline {
    LivePipeline::new(ModelConfig::default().fit(rows).expect("LDA trains on the simulated steps"), DECISION_HZ)
}

/// Wall time of each of `pushes` live pushes replaying the recording, split into the pushes that
/// produced a decision and all of them.
fn push_latencies(rows: &Rows, rec: &Recording, pushes: usize) -> (Distribution, Distribution) {
    let mut live = live_pipeline(rows);
    let (mut deciding, mut all) = (Vec::new(), Vec::with_capacity(pushes));
    for i in 0..pushes {
        let emg = &rec.emg[i % rec.emg.len()];
        let start = Instant::now();
        let step = live.push(i as Nanos * SAMPLE_PERIOD, emg, None).expect("EMG input");
        let us = start.elapsed().as_secs_f64() * 1e6;
        black_box(&step);
        all.push(us);
        if step.decision.is_some() {
            deciding.push(us);
        }
    }
    (Distribution::of(deciding), Distribution::of(all))
}

fn write_f64s(path: &Path, rows: &[Vec<f64>]) {
    let bytes: Vec<u8> = rows.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

fn write_recording_csv(path: &Path, rec: &Recording) {
    use std::fmt::Write;
    let mut text = String::from("label,e1,e2,e3,e4,e5,e6,e7,e8\n");
    for (label, emg) in rec.labels.iter().zip(&rec.emg) {
        write!(text, "{label}").unwrap();
        for v in emg {
            write!(text, ",{v}").unwrap();
        }
        text.push('\n');
    }
    std::fs::write(path, text).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

fn bench_minutes() -> f64 {
    match std::env::var("ORTHOTACT_BENCH_MINUTES") {
        Ok(v) => v.parse().unwrap_or_else(|e| panic!("ORTHOTACT_BENCH_MINUTES={v:?}: not a number of minutes: {e}")),
        Err(_) => BENCH_MINUTES,
    }
}

/// Forgets the process's peak RSS so far (Linux: the high-water mark becomes the current RSS).
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The process's peak RSS in MiB since the last [`reset_peak_rss`] (`VmHWM`).
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// The stride-1 part: every window of the recording, streamed. Returns the JSON for the script
/// and writes the predictions and the first windows' features when `dir` is given.
fn stride_one(test_mode: bool, rec: &Recording, dir: Option<&Path>) -> serde_json::Value {
    let reset = reset_peak_rss();
    let width = extracted_len(&HUDGINS);
    let features = best_of(test_mode, || window_features(&rec.emg, &HUDGINS, WINDOW, 1, &Params::default()));
    let windows = features.out.len() / width;
    let labels = &rec.labels[WINDOW - 1..];
    assert_eq!(labels.len(), windows, "one window ends at every sample from the {WINDOW}th");
    let fit =
        best_of(test_mode, || Lda::fit_flat(&features.out, width, labels, CLASSES, Shrinkage::None).expect("LDA fit"));
    let proba = best_of(test_mode, || fit.out.predict_proba_flat(&features.out));
    let peak = if reset { peak_rss_mib() } else { None };
    let total = features.best + fit.best + proba.best;
    println!(
        "intent/stride1: {windows} windows of {WINDOW} at stride 1, Hudgins features {:.3} s + LDA fit {:.3} s + predict_proba {:.3} s = {:.3} s; peak RSS {}",
        features.best.as_secs_f64(),
        fit.best.as_secs_f64(),
        proba.best.as_secs_f64(),
        total.as_secs_f64(),
        peak.map_or("unmeasured (no /proc/self/clear_refs)".into(), |m| format!("{m:.0} MiB"))
    );
    if let Some(dir) = dir {
        let pred: Vec<u8> = proba.out.chunks_exact(CLASSES).map(|p| argmax(p) as u8).collect();
        std::fs::write(dir.join("rust_stride1_pred.u8"), pred).expect("writing rust_stride1_pred.u8");
        let head: Vec<u8> =
            features.out[..STRIDE1_CHECKED_WINDOWS.min(windows) * width].iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(dir.join("rust_stride1_features_head.f64"), head).expect("writing the stride-1 features");
    }
    json!({
        "windows": windows, "window": WINDOW, "increment": 1,
        "names": HUDGINS.iter().map(|f| libemg_name(*f)).collect::<Vec<_>>(), "columns": width,
        "checked_windows": STRIDE1_CHECKED_WINDOWS.min(windows),
        "features_s": features.best.as_secs_f64(), "fit_s": fit.best.as_secs_f64(),
        "predict_proba_s": proba.best.as_secs_f64(), "total_s": total.as_secs_f64(),
        "runs": features.runs, "peak_rss_mib": peak,
    })
}

/// Everything the criterion benches reuse from the side-by-side part.
struct Prepared {
    test_mode: bool,
    rec: Recording,
    steps: Rows,
    standard: Vec<Vec<f64>>,
    window_labels: Vec<usize>,
}

/// The side-by-side part: times each task as the Python script does, prints it and, with
/// `ORTHOTACT_BENCH_OUT`, writes the data, the timings and the results for the script.
fn side_by_side(test_mode: bool, out_dir: Option<PathBuf>) -> Prepared {
    let seconds = if test_mode { TEST_SECONDS } else { bench_minutes() * 60.0 };
    let start = Instant::now();
    let rec = simulate(seconds);
    let simulate_s = start.elapsed().as_secs_f64();
    if let Some(dir) = &out_dir {
        std::fs::create_dir_all(dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
    }
    // First, while the process holds little but the recording: its peak RSS is this part's.
    let stride1 = stride_one(test_mode, &rec, out_dir.as_deref());
    let common: Vec<Feature> = Feature::ALL.to_vec();
    let labels = window_labels(&rec);
    println!(
        "intent: {} samples × {CHANNELS} channels at {RATE_HZ} Hz ({seconds} s, simulated in {simulate_s:.2} s), \
         {} windows of {WINDOW} every {INCREMENT}",
        rec.emg.len(),
        labels.len()
    );

    let mut timings = serde_json::Map::new();
    let mut report = |key: &str, what: String, best: Duration, runs: usize| {
        println!("intent/{key}: {:.4} s (best of {runs}) — {what}", best.as_secs_f64());
        timings.insert(key.into(), json!({ "best_s": best.as_secs_f64(), "runs": runs, "what": what }));
    };

    // The library's path for many windows: cumulative sums read at each window's ends.
    let standard = best_of(test_mode, || features_by_sums(&rec.emg, &STANDARD));
    report(
        "features_htd_rms",
        format!("{} windows × {} values", labels.len(), extracted_len(&STANDARD)),
        standard.best,
        standard.runs,
    );
    let all = best_of(test_mode, || features(&rec.emg, &common));
    report(
        "features_common",
        format!("{} windows × {} values ({} features)", labels.len(), extracted_len(&common), common.len()),
        all.best,
        all.runs,
    );

    let breakdown_windows = if test_mode { TEST_FEATURE_WINDOWS } else { BREAKDOWN_WINDOWS };
    let head = &rec.emg[..rec.emg.len().min(WINDOW + (breakdown_windows - 1) * INCREMENT)];
    let breakdown_windows = windowed(head, WINDOW, INCREMENT).len();
    let mut breakdown = serde_json::Map::new();
    for &feature in &common {
        let one = best_of(test_mode, || features(head, &[feature]));
        breakdown.insert(libemg_name(feature).into(), json!(one.best.as_secs_f64()));
    }
    let (slowest, slowest_s) = breakdown
        .iter()
        .map(|(name, s)| (name.clone(), s.as_f64().unwrap_or(0.0)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("features");
    println!(
        "intent/features_breakdown: each feature alone over {breakdown_windows} windows; slowest {slowest} at {:.1} µs per window",
        slowest_s * 1e6 / breakdown_windows as f64
    );

    let fit = best_of(test_mode, || Lda::fit(&standard.out, &labels, CLASSES, Shrinkage::None).expect("LDA fit"));
    report("lda_windows_fit", format!("{} × {}", labels.len(), extracted_len(&STANDARD)), fit.best, fit.runs);
    let proba = best_of(test_mode, || predict_all(&fit.out, &standard.out));
    report("lda_windows_predict_proba", format!("{} windows", labels.len()), proba.best, proba.runs);

    let steps = step_rows(&rec);
    let step_fit = best_of(test_mode, || Lda::fit(&steps.x, &steps.y, CLASSES, Shrinkage::None).expect("LDA fit"));
    report("lda_steps_fit", format!("{} × {CHANNELS}", steps.len()), step_fit.best, step_fit.runs);
    let step_proba = best_of(test_mode, || predict_all(&step_fit.out, &steps.x));
    report("lda_steps_predict_proba", format!("{} steps", steps.len()), step_proba.best, step_proba.runs);

    let pushes = if test_mode { TEST_PUSHES } else { BENCH_PUSHES };
    let (deciding, all_pushes) = push_latencies(&steps, &rec, pushes);
    println!(
        "intent/live_push deciding: p50 {:.2} µs, p99 {:.2} µs, max {:.1} µs over {} decisions \
         (all {} pushes: p50 {:.2} µs, p99 {:.2} µs, max {:.1} µs); target p99 < 1 ms: {}",
        deciding.p50_us,
        deciding.p99_us,
        deciding.max_us,
        deciding.count,
        all_pushes.count,
        all_pushes.p50_us,
        all_pushes.p99_us,
        all_pushes.max_us,
        if deciding.p99_us < 1000.0 { "met" } else { "NOT met" }
    );

    let train_accuracy = fit.out.accuracy(&standard.out, &labels);
    println!("intent: window LDA training accuracy {:.1} %", 100.0 * train_accuracy);

    if let Some(dir) = out_dir {
        write_recording_csv(&dir.join("recording.csv"), &rec);
        write_f64s(&dir.join("rust_features_htd_rms.f64"), &standard.out);
        write_f64s(&dir.join("rust_features_common.f64"), &all.out);
        write_f64s(&dir.join("rust_windows_proba.f64"), std::slice::from_ref(&proba.out));
        let step_pred: Vec<u8> = step_proba.out.chunks_exact(CLASSES).map(|p| argmax(p) as u8).collect();
        std::fs::write(dir.join("rust_steps_pred.u8"), step_pred).expect("writing rust_steps_pred.u8");
        let names = |set: &[Feature]| set.iter().map(|f| libemg_name(*f)).collect::<Vec<_>>();
        let values_per_channel = |set: &[Feature]| set.iter().map(|f| f.values_per_channel()).collect::<Vec<_>>();
        let doc = json!({
            "recording": {
                "samples": rec.emg.len(), "channels": CHANNELS, "rate_hz": RATE_HZ,
                "window": WINDOW, "increment": INCREMENT, "windows": labels.len(),
                "subject": "S1", "seed": SEED, "cue_every_s": CUE_EVERY_S,
            },
            "feature_sets": {
                "htd_rms": { "names": names(&STANDARD), "values_per_channel": values_per_channel(&STANDARD),
                             "columns": extracted_len(&STANDARD) },
                "common": { "names": names(&common), "values_per_channel": values_per_channel(&common),
                            "columns": extracted_len(&common) },
            },
            "timings": timings,
            "feature_breakdown": { "windows": breakdown_windows, "best_s": breakdown },
            "live": {
                "decision_hz": DECISION_HZ, "deciding_push": deciding.to_json(), "any_push": all_pushes.to_json(),
            },
            "window_lda_train_accuracy": train_accuracy,
            "stride1": stride1,
        });
        let path = dir.join("rust_intent.json");
        std::fs::write(&path, serde_json::to_vec_pretty(&doc).expect("JSON"))
            .unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
        println!("intent: wrote the recording, timings and results to {}", dir.display());
    }
    Prepared { test_mode, rec, steps, standard: standard.out, window_labels: labels }
}

fn bench_live(c: &mut Criterion, p: &Prepared) {
    let mut group = c.benchmark_group("intent_live");
    group.sample_size(50).measurement_time(Duration::from_secs(5));
    let mut live = live_pipeline(&p.steps);
    let mut i: usize = 0;
    group.bench_function("push", |b| {
        b.iter(|| {
            i += 1;
            live.push(i as Nanos * SAMPLE_PERIOD, black_box(&p.rec.emg[i % p.rec.emg.len()]), None).expect("EMG")
        })
    });
    // One decision every 20 samples at 5 Hz: push the 19 in between untimed, time the deciding one.
    let mut live = live_pipeline(&p.steps);
    let mut i: usize = 0;
    let mut push = move |live: &mut LivePipeline| {
        i += 1;
        live.push(i as Nanos * SAMPLE_PERIOD, &p.rec.emg[i % p.rec.emg.len()], None).expect("EMG")
    };
    while push(&mut live).decision.is_none() {}
    group.bench_function("deciding_push", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                for _ in 0..(RATE_HZ as f64 / DECISION_HZ) as usize - 1 {
                    assert!(push(&mut live).decision.is_none(), "a decision between two due ones");
                }
                let start = Instant::now();
                let step = push(&mut live);
                total += start.elapsed();
                assert!(black_box(step).decision.is_some(), "the 20th push decides");
            }
            total
        })
    });
    group.finish();
}

/// ChatEMG's window classifiers in the same pipeline: each push builds a window row (256 samples
/// pooled by 8) and runs a forest or a transformer on it.
fn bench_window_models(c: &mut Criterion, p: &Prepared) {
    let input = InputSpec::Window { samples: 256, pool: 8 };
    let n = p.rec.emg.len().min(if p.test_mode { 600 } else { 6000 });
    let mut builder = InputBuilder::new(input);
    let mut rows = Rows::default();
    for i in 0..n {
        rows.x.push(builder.row(i as f64 / RATE_HZ as f64, &p.rec.emg[i], None).expect("EMG input"));
        rows.y.push(p.steps.y[i]);
    }
    let (trees, epochs) = if p.test_mode { (5, 1) } else { (50, 3) };
    let mut group = c.benchmark_group("intent_live_window");
    group.sample_size(20).measurement_time(Duration::from_secs(5));
    for (name, config) in [
        ("forest_push", ModelConfig::Forest { trees, seed: 1, input }),
        ("transformer_push", ModelConfig::Transformer { width: 32, epochs, seed: 1, input }),
    ] {
        let mut live = LivePipeline::new(config.fit(&rows).expect("the window model trains"), DECISION_HZ);
        let mut i: usize = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                i += 1;
                live.push(i as Nanos * SAMPLE_PERIOD, black_box(&p.rec.emg[i % p.rec.emg.len()]), None).expect("EMG")
            })
        });
    }
    group.finish();
}

fn bench_features(c: &mut Criterion, p: &Prepared) {
    // One minute of data, 233 windows (a few in test mode, where the crate is unoptimised).
    let samples = if p.test_mode { WINDOW + (TEST_FEATURE_WINDOWS - 1) * INCREMENT } else { 60 * RATE_HZ as usize };
    let minute = &p.rec.emg[..p.rec.emg.len().min(samples)];
    let count = windowed(minute, WINDOW, INCREMENT).len() as u64;
    let mut group = c.benchmark_group("intent_features");
    group.throughput(Throughput::Elements(count)).sample_size(10).sampling_mode(SamplingMode::Flat);
    for (name, set) in [("htd_rms", STANDARD.to_vec()), ("libemg_common", Feature::ALL.to_vec())] {
        group.bench_with_input(BenchmarkId::new(name, format!("{count}_windows")), &set, |b, set| {
            b.iter(|| features(black_box(minute), set))
        });
    }
    group.finish();
}

fn bench_lda(c: &mut Criterion, p: &Prepared) {
    let mut group = c.benchmark_group("intent_lda");
    group.sample_size(10).sampling_mode(SamplingMode::Flat).measurement_time(Duration::from_secs(10));
    let (wx, wy) = (&p.standard, &p.window_labels);
    let windows_lda = Lda::fit(wx, wy, CLASSES, Shrinkage::None).expect("LDA fit");
    group.bench_function("windows_fit", |b| b.iter(|| Lda::fit(black_box(wx), wy, CLASSES, Shrinkage::None)));
    group.bench_function("windows_predict_proba", |b| b.iter(|| predict_all(&windows_lda, black_box(wx))));
    let (sx, sy) = (&p.steps.x, &p.steps.y);
    let steps_lda = Lda::fit(sx, sy, CLASSES, Shrinkage::None).expect("LDA fit");
    group.bench_function("steps_fit", |b| b.iter(|| Lda::fit(black_box(sx), sy, CLASSES, Shrinkage::None)));
    group.bench_function("steps_predict_proba", |b| b.iter(|| predict_all(&steps_lda, black_box(sx))));
    group.finish();
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` does not (criterion's test mode).
    let test_mode = !std::env::args().any(|a| a == "--bench");
    let out_dir = std::env::var_os("ORTHOTACT_BENCH_OUT").map(PathBuf::from);
    let prepared = side_by_side(test_mode, out_dir);
    let mut c = Criterion::default().configure_from_args();
    bench_live(&mut c, &prepared);
    bench_window_models(&mut c, &prepared);
    bench_features(&mut c, &prepared);
    bench_lda(&mut c, &prepared);
    c.final_summary();
}
