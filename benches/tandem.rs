//! TANDEM's 2D world on one core: environment steps per second (random moves against one of the
//! paper's polygons, exact contact by parry2d), and the CNN discriminator's judgements per second;
//! TANDEM3D's world: steps per second of random actions of the 6-DOF finger, each swept against
//! a YCB object's convex decomposition (parry3d).
//!
//! `cargo bench --bench tandem` prints steps/s and runs the criterion benches; `cargo test
//! --benches` shrinks it to a smoke run. With `ORTHOTACT_BENCH_OUT=DIR` the numbers go to
//! `DIR/rust_tandem.json` for `scripts/bench_tandem.sh`, which runs the same environment written
//! with PyBullet beside it.

use criterion::{Criterion, criterion_group};
use orthotact::tactile::discriminator::Discriminator;
use orthotact::tactile::tandem::cnn::{Cnn, CnnConfig};
use orthotact::tactile::tandem::world::{Action, Episode, Shape};
use orthotact::tactile::tandem3d::{Action3, Episode3, Noise3, Object3};
use rand::{RngExt, SeedableRng};
use std::time::Instant;

/// Random moves over fresh episodes (a new one every 2000 actions, as an episode ends).
fn steps_per_second(shapes: &[Shape], steps: usize) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut episode = Episode::new(shapes, 0, 0, 0.005).expect("episode");
    let start = Instant::now();
    for k in 0..steps {
        if episode.finished() {
            episode = Episode::new(shapes, k % shapes.len(), k as u64, 0.005).expect("episode");
        }
        episode.step(Action::ALL[rng.random_range(0..4)]).unwrap();
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// Random actions of the twelve over fresh TANDEM3D episodes (a new one every 2000 actions).
fn steps_per_second_3d(objects: &[Object3], steps: usize) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut episode = Episode3::new(objects, 0, 0, Noise3::REAL).expect("episode");
    let start = Instant::now();
    for k in 0..steps {
        if episode.finished() {
            episode = Episode3::new(objects, k % objects.len(), k as u64, Noise3::REAL).expect("episode");
        }
        episode.step(Action3::from_index(rng.random_range(0..Action3::COUNT)));
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

fn judgements_per_second(config: CnnConfig, batch: usize, rounds: usize) -> f64 {
    let shapes = Shape::paper_set();
    let mut cnn = Cnn::new(config, 1, tch::Device::Cpu);
    let episode = Episode::new(&shapes, 3, 3, 0.0).expect("episode");
    let grids: Vec<_> = (0..batch).map(|_| episode.grid()).collect();
    cnn.judge(&grids).expect("warm-up");
    let start = Instant::now();
    for _ in 0..rounds {
        cnn.judge(&grids).expect("judge");
    }
    (batch * rounds) as f64 / start.elapsed().as_secs_f64()
}

fn side_by_side(test_mode: bool) {
    tch::set_num_threads(1);
    let shapes = Shape::paper_set();
    let steps = if test_mode { 2_000 } else { 200_000 };
    let rate = steps_per_second(&shapes, steps);
    let rounds = if test_mode { 1 } else { 20 };
    let small = judgements_per_second(CnnConfig::small(10), 32, rounds);
    let paper = judgements_per_second(CnnConfig::paper(10), 32, rounds.div_ceil(4));
    let objects = Object3::paper_set();
    let steps_3d = steps / 10;
    let rate_3d = steps_per_second_3d(&objects, steps_3d);
    println!("tandem2d: {rate:.0} environment steps/s on one core ({steps} random moves, 0.5 % noise)");
    println!("tandem3d: {rate_3d:.0} environment steps/s on one core ({steps_3d} random actions, 0.1 % / 2 mm noise)");
    println!("CNN discriminator, batches of 32, one thread: small {small:.0} grids/s, paper {paper:.0} grids/s");
    if let Some(dir) = std::env::var_os("ORTHOTACT_BENCH_OUT") {
        let json = serde_json::json!({
            "steps": steps, "steps_per_second": rate,
            "tandem3d_steps": steps_3d, "tandem3d_steps_per_second": rate_3d,
            "cnn_small_grids_per_second": small, "cnn_paper_grids_per_second": paper,
        });
        std::fs::write(std::path::Path::new(&dir).join("rust_tandem.json"), json.to_string()).expect("writing results");
    }
}

fn benches(c: &mut Criterion) {
    let shapes = Shape::paper_set();
    let mut episode = Episode::new(&shapes, 0, 0, 0.005).expect("episode");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    c.bench_function("tandem2d_step", |b| {
        b.iter(|| {
            if episode.finished() {
                episode = Episode::new(&shapes, 1, 1, 0.005).expect("episode");
            }
            episode.step(Action::ALL[rng.random_range(0..4)]).unwrap()
        })
    });
    let objects = Object3::paper_set();
    let mut episode = Episode3::new(&objects, 0, 0, Noise3::REAL).expect("episode");
    c.bench_function("tandem3d_step", |b| {
        b.iter(|| {
            if episode.finished() {
                episode = Episode3::new(&objects, 1, 1, Noise3::REAL).expect("episode");
            }
            episode.step(Action3::from_index(rng.random_range(0..Action3::COUNT)))
        })
    });
}

criterion_group!(group, benches);

fn main() {
    let test_mode = !std::env::args().any(|a| a == "--bench");
    side_by_side(test_mode);
    group();
    criterion::Criterion::default().configure_from_args().final_summary();
}
