//! BGAPI parse + decode throughput on a stream of Myo EMG notifications (event 4.5 on the four EMG
//! characteristics, round-robin, 16 bytes = two samples each).
//! Reported as frames per second; ×-real-time = frames/s ÷ 100 (200 samples/s at 2 per notification).
//!
//! Two read sizes: 64-byte chunks (one USB full-speed bulk packet, what a busy read loop sees) and
//! 4096-byte chunks (a backlog read after the host stalled).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group};
use orthotact::device::armband::bgapi::{Event, Parser, decode_emg, handle, is_emg_handle};
use std::hint::black_box;
use std::time::{Duration, Instant};

const FRAMES: u64 = 100_000;
/// Notifications per second at 200 Hz: each carries two samples.
const REAL_RATE: f64 = 100.0;

fn emg_stream() -> Vec<u8> {
    let mut bytes = Vec::new();
    for i in 0..FRAMES {
        let value = (0..16).map(|c| (i as u8).wrapping_mul(7).wrapping_add(c)).collect();
        let evt = Event::AttAttributeValue { connection: 0, handle: handle::EMG[i as usize % 4], att_type: 1, value };
        evt.to_frame().encode_into(&mut bytes);
    }
    bytes
}

/// Parses and decodes the whole stream; returns a checksum of the samples so nothing is optimised out.
fn parse(stream: &[u8], chunk: usize) -> i64 {
    let mut parser = Parser::new();
    let mut sum = 0i64;
    for (i, bytes) in stream.chunks(chunk).enumerate() {
        parser.push(bytes, i as u64 * 1_000_000);
        for frame in parser.frames() {
            if let Ok(Event::AttAttributeValue { handle, value, .. }) = Event::from_frame(&frame)
                && is_emg_handle(handle)
                && let Some(samples) = decode_emg(&value)
            {
                sum += samples.iter().flatten().map(|&v| i64::from(v)).sum::<i64>();
            }
        }
    }
    assert_eq!(parser.stats().frames, FRAMES);
    sum
}

fn bench(c: &mut Criterion) {
    let stream = emg_stream();
    let mut group = c.benchmark_group("bgapi");
    group.throughput(Throughput::Elements(FRAMES));
    group.sample_size(20).measurement_time(Duration::from_secs(5));
    for chunk in [64, 4096] {
        group.bench_with_input(BenchmarkId::new("emg_notifications", chunk), &chunk, |b, &chunk| {
            b.iter(|| parse(black_box(&stream), chunk))
        });
    }
    group.finish();
}

/// One timed pass per read size, printed as ×-real-time (criterion itself reports elements/s).
fn real_time_summary() {
    let stream = emg_stream();
    for chunk in [64, 4096] {
        let start = Instant::now();
        black_box(parse(&stream, chunk));
        let per_s = FRAMES as f64 / start.elapsed().as_secs_f64();
        println!("bgapi/{chunk}-byte reads: {per_s:.0} notifications/s = {:.0}× the armband's rate", per_s / REAL_RATE);
    }
}

criterion_group!(benches, bench);

fn main() {
    real_time_summary();
    benches();
    criterion::Criterion::default().configure_from_args().final_summary();
}
