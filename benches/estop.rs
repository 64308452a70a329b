//! The emergency stop path: from the operator's key (`EngineAction::EmergencyStop` handed to the
//! engine) to the command reaching the orthosis, the alarm raised and the event logged. Measured
//! idle and under load: the other core trains classifiers the whole time, as a training job or a
//! report would during a session.

use criterion::{Criterion, criterion_group, criterion_main};
use orthotact::clock::{NANOS_PER_SEC, SharedClock, VirtualClock};
use orthotact::config::Library;
use orthotact::engine::{Engine, EngineAction, EngineConfig};
use orthotact::intent::input::Rows;
use orthotact::intent::model::BuildModel as _;
use orthotact::model_spec::ModelConfig;
use orthotact::protocol::OperatorAction;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn engine(data: &std::path::Path) -> (Engine, Arc<VirtualClock>) {
    let lib = Library::load(None).unwrap();
    let clock = Arc::new(VirtualClock::starting_at(1_797_000_000_000_000_000));
    let shared: SharedClock = clock.clone();
    let mut e =
        Engine::start(EngineConfig::from_library(&lib, "four-conditions", "S1", "sim", data, shared).unwrap()).unwrap();
    clock.advance(NANOS_PER_SEC / 100);
    e.tick().unwrap();
    e.handle(EngineAction::Protocol(OperatorAction::Continue)).unwrap();
    (e, clock)
}

/// Keeps one core busy fitting LDA models until dropped.
struct Load(Arc<AtomicBool>, Option<std::thread::JoinHandle<()>>);

impl Load {
    fn start() -> Load {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || {
            let mut rows = Rows::default();
            for i in 0..20_000usize {
                rows.x.push((0..8).map(|c| ((i * 7 + c * 13) % 97) as f64 / 97.0 + (i % 3) as f64).collect());
                rows.y.push(i % 3);
            }
            while !s.load(Ordering::Relaxed) {
                let _ = std::hint::black_box(ModelConfig::default().fit(&rows));
            }
        });
        Load(stop, Some(handle))
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
        if let Some(h) = self.1.take() {
            let _ = h.join();
        }
    }
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir_in(std::env::var("BENCH_DIR").unwrap_or_else(|_| ".".into())).unwrap();
    let mut group = c.benchmark_group("estop");
    group.measurement_time(Duration::from_secs(5));
    for loaded in [false, true] {
        let (mut e, _clock) = engine(dir.path());
        let _load = loaded.then(Load::start);
        group.bench_function(if loaded { "key_to_orthosis_under_load" } else { "key_to_orthosis" }, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let start = Instant::now();
                    e.handle(EngineAction::EmergencyStop).unwrap();
                    total += start.elapsed();
                    assert!(e.snapshot().emergency_stop);
                    e.handle(EngineAction::ReleaseEmergencyStop).unwrap();
                }
                total
            })
        });
        e.finish().unwrap();
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
