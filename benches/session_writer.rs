//! Session writer throughput: sustained 8-channel rows at 200 Hz with the fsync policy on.
//! Reported as samples per second; ×-real-time = samples/s ÷ 200.
//!
//! Two policies: the shipped one (fsync at least once per wall second) and a strict one that
//! fsyncs every 200 rows (once per second of 200 Hz data, whatever the wall clock does).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use orthotact::config::Library;
use orthotact::protocol::{Condition, RecordingId, RecordingOutcome};
use orthotact::session::{NewSession, SampleRow, SessionMeta, SessionStatus, SessionStore, SyncPolicy};
use std::time::Duration;

const RATE_HZ: u64 = 200;
const ROWS: u64 = 200 * 60; // one minute of 200 Hz data per iteration

fn meta(lib: &Library) -> SessionMeta {
    SessionMeta::new(NewSession {
        subject: "B1".into(),
        operator: "bench".into(),
        protocol_name: "abbreviated".into(),
        protocol: lib.protocol("abbreviated").unwrap().value.clone(),
        devices_name: "sim".into(),
        devices: lib.device("sim").unwrap().value.clone(),
        seed: 1,
        day: 1,
        clock: orthotact::session::SessionClock::Virtual,
        started_at: "2026-12-13T10:00:00Z".into(),
    })
}

fn bench(c: &mut Criterion) {
    let lib = Library::load(None).unwrap();
    let dir = tempfile::tempdir_in(std::env::var("BENCH_DIR").unwrap_or_else(|_| ".".into())).unwrap();
    let store = SessionStore::open(dir.path()).unwrap();
    let mut group = c.benchmark_group("session_writer");
    group.throughput(Throughput::Elements(ROWS));
    group.sample_size(10).measurement_time(Duration::from_secs(8));
    for (name, every) in [("fsync_each_wall_second", None), ("fsync_every_200_rows", Some(200u64))] {
        group.bench_function(BenchmarkId::new("rows_200hz_8ch", name), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let mut w = store.create(meta(&lib), "2026-12-13", SyncPolicy::default()).unwrap();
                    let id = RecordingId { stage: 0, condition: Condition::ARM_ON_TABLE_MOTOR_OFF, k: 1, iteration: 0 };
                    let start = std::time::Instant::now();
                    w.begin_recording(id, 1, true, 0, false).unwrap();
                    for i in 0..ROWS {
                        let t = i * 1_000_000_000 / RATE_HZ;
                        let emg = [(i % 127) as f32, -3.0, 17.0, 42.0, -88.0, 5.0, 0.0, 101.0];
                        let row = SampleRow {
                            label: (i / 1000 % 3) as u8,
                            task: "open",
                            t,
                            unix_nanos: 1_797_000_000_000_000_000 + t as i128,
                            motor_position: 0.5,
                            emg,
                            ipsilateral: None,
                            stamp_ns: None,
                        };
                        w.write_sample(&row).unwrap();
                        match every {
                            Some(n) if (i + 1) % n == 0 => w.sync().unwrap(),
                            Some(_) => {}
                            None => {
                                w.sync_if_due().unwrap();
                            }
                        }
                    }
                    w.end_recording(RecordingOutcome::Completed, ROWS * 5_000_000).unwrap();
                    total += start.elapsed();
                    w.close(SessionStatus::Completed, 0, String::new()).unwrap();
                }
                total
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
