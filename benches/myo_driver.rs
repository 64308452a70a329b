//! The full Myo driver path on one core: reads, BGAPI parsing, decoding, timestamping and loss
//! estimation of a stream of EMG notifications, after the real start-up against the simulated
//! dongle. Reported as samples per second; ×-real-time = samples/s ÷ 200.

use criterion::{Criterion, Throughput, criterion_group};
use orthotact::config::profile::EmgMode;
use orthotact::device::armband::bgapi::{ATT_TYPE_NOTIFY, Event, handle};
use orthotact::device::armband::dongle::SimDongle;
use orthotact::device::armband::myo::{MyoArmband, MyoState};
use orthotact::device::armband::{Armband, EmgSample};
use orthotact::device::loopback::{self, Port};
use std::hint::black_box;
use std::io::Write;
use std::time::{Duration, Instant};

const NOTIFICATIONS: usize = 20_000; // 100 s of 200 Hz EMG
const MS: u64 = 1_000_000;

/// A driver that has gone through the real start-up and is streaming.
fn streaming_driver() -> (MyoArmband<Port>, Port) {
    let (host, mut line) = loopback::pair();
    let mut band = MyoArmband::new(host, "bench", EmgMode::Raw200hz, None);
    let mut dongle = SimDongle::new(Box::new(|_| [0; 8]));
    band.start(0).unwrap();
    let mut out = Vec::new();
    let mut t = 0;
    while band.state() != MyoState::Streaming {
        let incoming = line.drain();
        let mut bytes = dongle.receive(&incoming, t);
        bytes.extend(dongle.tick(t));
        line.write_all(&bytes).unwrap();
        band.poll(t, &mut out).unwrap();
        t += 5 * MS;
        assert!(t < 10_000 * MS, "start-up did not finish");
    }
    band.poll(t, &mut out).unwrap(); // take what the dongle sent last, so timing starts on an empty line
    (band, line)
}

fn stream() -> Vec<Vec<u8>> {
    // One poll's worth of arrivals: a notification every 10 ms, polled every 10 ms.
    (0..NOTIFICATIONS)
        .map(|i| {
            let value = (0..16).map(|c| (i as u8).wrapping_add(c)).collect();
            Event::AttAttributeValue { connection: 0, handle: handle::EMG[i % 4], att_type: ATT_TYPE_NOTIFY, value }
                .to_frame()
                .encode()
        })
        .collect()
}

fn run(band: &mut MyoArmband<Port>, line: &mut Port, stream: &[Vec<u8>], out: &mut Vec<EmgSample>) -> usize {
    let mut n = 0;
    for (i, bytes) in stream.iter().enumerate() {
        line.write_all(bytes).unwrap();
        out.clear();
        band.poll(10_000 * MS + i as u64 * 10 * MS, out).unwrap();
        n += out.len();
    }
    n
}

fn bench(c: &mut Criterion) {
    let s = stream();
    let mut group = c.benchmark_group("myo_driver");
    group.throughput(Throughput::Elements(2 * NOTIFICATIONS as u64));
    group.sample_size(10).measurement_time(Duration::from_secs(5));
    group.bench_function("emg_samples_through_the_driver", |b| {
        b.iter_with_setup(streaming_driver, |(mut band, mut line)| {
            let mut out = Vec::new();
            assert_eq!(run(&mut band, &mut line, black_box(&s), &mut out), 2 * NOTIFICATIONS);
        })
    });
    group.finish();
}

fn real_time_summary() {
    let s = stream();
    let (mut band, mut line) = streaming_driver();
    let mut out = Vec::new();
    let start = Instant::now();
    let n = run(&mut band, &mut line, &s, &mut out);
    let per_s = n as f64 / start.elapsed().as_secs_f64();
    println!("myo driver: {per_s:.0} samples/s = {:.0}× the armband's 200 Hz", per_s / 200.0);
}

criterion_group!(benches, bench);

fn main() {
    real_time_summary();
    benches();
    criterion::Criterion::default().configure_from_args().final_summary();
}
