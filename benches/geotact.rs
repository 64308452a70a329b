//! GEOTACT's granular bed on one core: how fast the bed runs against the clock while the open
//! gripper is dragged through it (the calibration's drag: simulated seconds per wall-clock
//! second, 1 is real time), for each bed setting, and the criterion bench of one action
//! (`geotact_step`: a 1 cm move, 0.1 s of physics) in the CPU bed.
//!
//! `cargo bench --bench geotact` prints the speeds and runs the criterion bench; `cargo test
//! --benches` shrinks it to a smoke run on a small bed. With `ORTHOTACT_BENCH_OUT=DIR` the speeds
//! go to `DIR/rust_geotact.json` for `scripts/bench_geotact.sh`, which runs the same bed in
//! PyBullet beside it.

use criterion::{Criterion, criterion_group};
use orthotact::tactile::geotact::{BedConfig, Gripper, World, bed, calibrate, world};

fn side_by_side(test_mode: bool) {
    let beds = if test_mode {
        vec![BedConfig { name: "smoke".into(), grains: 60, grain_radius: 0.015, settle_s: 0.2, ..BedConfig::paper() }]
    } else {
        vec![BedConfig::cpu(), BedConfig::paper()]
    };
    let mut rows = Vec::new();
    for config in beds {
        let grains = bed::settle(&config, 1);
        let (forces, real_time) = calibrate::drag(&config, &grains);
        let max = forces.iter().copied().fold(0.0, f32::max);
        println!(
            "geotact {}: {} grains of {:.0} mm, {:.2} × real time on one core, drag max {max:.2} N",
            config.name,
            grains.len(),
            config.grain_radius * 2000.0,
            real_time
        );
        rows.push(serde_json::json!({
            "bed": config.name, "grains": grains.len(), "grain_radius": config.grain_radius,
            "dt": config.dt, "real_time": real_time, "drag_max_n": max,
        }));
    }
    if let Some(dir) = std::env::var_os("ORTHOTACT_BENCH_OUT") {
        let path = std::path::Path::new(&dir).join("rust_geotact.json");
        std::fs::write(path, serde_json::Value::Array(rows).to_string()).expect("writing results");
    }
}

fn benches(c: &mut Criterion) {
    let config = BedConfig::cpu();
    let grains = bed::settle(&config, 1);
    let mut w = World::with_grains(&config, &grains);
    w.place_gripper(Gripper::open(-0.09, -0.1, 0.0));
    w.settle(0.1);
    let mut dy = 1;
    c.bench_function("geotact_step", |b| {
        b.iter(|| {
            // Back and forth across the bed, 1 cm an action.
            let next = w.gripper.moved(0, dy, 0);
            let next = if w.inside(&next) && next.y.abs() < 0.12 {
                next
            } else {
                dy = -dy;
                w.gripper.moved(0, dy, 0)
            };
            w.drive(next, world::MOVE_S)
        })
    });
}

criterion_group!(group, benches);

fn main() {
    let test_mode = !std::env::args().any(|a| a == "--bench");
    side_by_side(test_mode);
    if !test_mode {
        group();
        criterion::Criterion::default().configure_from_args().final_summary();
    }
}
