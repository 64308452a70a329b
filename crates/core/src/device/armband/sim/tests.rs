use super::*;
use crate::config::Library;
use crate::device::orthosis::TendonState;

fn profile(id: &str) -> SubjectProfile {
    Library::load(None).unwrap().subject(id).unwrap().value.clone()
}

const S: Nanos = NANOS_PER_SEC;
const TICK: Nanos = S / 100;

/// Samples from `from` to `to` at 100 Hz.
fn stream(s: &mut SimSubject, from: Nanos, to: Nanos) -> Vec<[f32; N]> {
    (0..).map(|i| from + i * TICK).take_while(|t| *t < to).map(|t| s.sample(t)).collect()
}

fn mean(rows: &[[f32; N]], ch: usize) -> f64 {
    rows.iter().map(|r| r[ch] as f64).sum::<f64>() / rows.len() as f64
}

fn argmax(v: &[f64; N]) -> usize {
    (0..N).max_by(|a, b| v[*a].total_cmp(&v[*b])).unwrap()
}

fn corr(a: &[f64; N], b: &[f64; N]) -> f64 {
    let (ma, mb) = (a.iter().sum::<f64>() / N as f64, b.iter().sum::<f64>() / N as f64);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// Activity above rest for full effort of `intent`.
fn drive(s: &SimSubject, intent: Intent) -> [f64; N] {
    let (a, r) = (s.expected(intent, 0), s.expected(Intent::Relax, 0));
    std::array::from_fn(|ch| a[ch] - r[ch])
}

#[test]
fn is_deterministic_for_a_seed_and_the_subject_is_the_same_person_across_seeds() {
    let p = profile("S1");
    let run = |seed| {
        let mut s = SimSubject::new(&p, 1, seed);
        s.on_cue(Intent::Open, S);
        stream(&mut s, 0, 3 * S)
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
    // Identity comes from the subject id, not the seed.
    assert_eq!(
        SimSubject::new(&p, 1, 3).expected(Intent::Open, 0),
        SimSubject::new(&p, 1, 99).expected(Intent::Open, 0)
    );
}

#[test]
fn responds_to_a_cue_after_the_reaction_delay_with_a_ramp() {
    let p = profile("S4"); // reaction delay 0.5 s ± 0.15
    let mut s = SimSubject::new(&p, 1, 7);
    let ext = argmax(&drive(&s, Intent::Open));
    let rest = stream(&mut s, 0, 2 * S);
    s.on_cue(Intent::Open, 2 * S);
    let early = stream(&mut s, 2 * S, 2 * S + S / 3);
    let open = stream(&mut s, 2 * S + S / 3, 5 * S);
    assert!((mean(&early, ext) - mean(&rest, ext)).abs() < 0.2 * mean(&rest, ext) + 10.0, "nothing before the delay");
    assert!(
        mean(&open[150..], ext) > 2.0 * mean(&rest, ext),
        "the extensors fire: {} vs {}",
        mean(&open[150..], ext),
        mean(&rest, ext)
    );
    let first = open[..20].iter().map(|r| r[ext] as f64).sum::<f64>() / 20.0;
    assert!(first < mean(&open[150..], ext), "it ramps up");
}

#[test]
fn the_stream_is_as_smooth_as_the_labs_recordings() {
    let mut s = SimSubject::new(&profile("S2"), 1, 1);
    let mut rows = Vec::new();
    for (k, intent) in [Intent::Relax, Intent::Open, Intent::Relax, Intent::Close].into_iter().enumerate() {
        s.on_cue(intent, k as u64 * 5 * S);
        rows.extend(stream(&mut s, k as u64 * 5 * S, (k as u64 + 1) * 5 * S));
    }
    for ch in 0..N {
        let v: Vec<f64> = rows.iter().map(|r| r[ch] as f64).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let num: f64 = v.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum();
        let den: f64 = v.iter().map(|x| (x - m).powi(2)).sum();
        assert!(num / den > 0.9, "channel {ch}: lag-1 autocorrelation {:.3} (real files: 0.99)", num / den);
    }
}

#[test]
fn stroke_coactivation_grows_with_impairment() {
    // Trying to open, an impaired subject also fires the flexors: open and close look alike.
    let similarity = |id: &str| {
        let s = SimSubject::new(&profile(id), 1, 1);
        corr(&drive(&s, Intent::Open), &drive(&s, Intent::Close))
    };
    let (s1, s4, h1) = (similarity("S1"), similarity("S4"), similarity("H1"));
    assert!(s1 > s4 && s4 > h1, "S1 (FM-UE 27) {s1:.2} > S4 (FM-UE 50) {s4:.2} > healthy {h1:.2}");
    // Without active finger extension the extensors are weak.
    let peak = |id: &str, i| drive(&SimSubject::new(&profile(id), 1, 1), i).into_iter().fold(0.0, f64::max);
    assert!(
        peak("S1", Intent::Open) / peak("S1", Intent::Close) < peak("H1", Intent::Open) / peak("H1", Intent::Close)
    );
}

#[test]
fn a_later_session_moves_the_band_but_keeps_the_person() {
    let p = profile("S4");
    let (first, second) = (SimSubject::new(&p, 1, 1), SimSubject::new(&p, 2, 1));
    let (day1, day2) = (drive(&first, Intent::Open), drive(&second, Intent::Open));
    assert_ne!(day1, day2);
    assert!(corr(&day1, &day2) < 0.999, "not the same placement");
    assert_eq!(format!("{:?}", first.id), format!("{:?}", second.id), "the same muscles, rest levels and impairment");
}

#[test]
fn the_standard_donning_puts_everyones_extensors_near_the_same_electrodes() {
    for id in ["S1", "S2", "S3", "S4", "S5", "H1"] {
        let centre = SimSubject::new(&profile(id), 1, 1).id.extensor.0;
        assert!((1.0..=3.0).contains(&centre), "{id}: extensors centred on electrode {centre:.2}");
    }
    // Where nothing else fires, the open pattern peaks there, as in the lab's files (1 to 3).
    let open = argmax(&drive(&SimSubject::new(&profile("H1"), 1, 1), Intent::Open));
    assert!((1..=3).contains(&open), "a healthy subject's open pattern peaks at electrode {open}");
}

#[test]
fn raising_the_arm_adds_tonic_activity() {
    let p = profile("S2");
    let mut s = SimSubject::new(&p, 1, 1);
    let on_table: f64 = s.expected(Intent::Relax, 0).iter().sum();
    s.on_condition(Condition::ARM_OFF_TABLE_MOTOR_OFF);
    let raised: f64 = s.expected(Intent::Relax, 0).iter().sum();
    assert!(raised > on_table * 1.1, "{raised:.0} vs {on_table:.0}");
}

#[test]
fn an_opening_tendon_stretches_spastic_flexors_in_motor_on_conditions() {
    let p = profile("S2"); // MAS 2
    let mut s = SimSubject::new(&p, 1, 1);
    let flex = argmax(&drive(&s, Intent::Close));
    s.on_condition(Condition::ARM_ON_TABLE_MOTOR_ON);
    let still = s.expected(Intent::Relax, S / 10)[flex];
    let status = |pos: f32| OrthosisStatus {
        tendon: TendonState::Opening,
        motor_position: pos,
        motor_enabled: true,
        last_report: 0,
    };
    s.on_tendon(&status(0.0), 0);
    s.on_tendon(&status(0.1), S / 10); // opening at 1 travel per second
    let moving = s.expected(Intent::Relax, S / 10)[flex];
    assert!(moving > still * 1.3, "velocity-dependent burst: {moving:.0} vs {still:.0}");
    s.on_condition(Condition::ARM_ON_TABLE_MOTOR_OFF);
    assert!((s.expected(Intent::Relax, S / 10)[flex] - still).abs() < 1e-9, "no motor, no stretch");
}

/// Ten minutes of bars at 5 Hz over cues of 5 s (relax, open, relax, close): `bars` gives what
/// the bars show (open, close) for the attempted intent and the step.
fn practise(id: &str, mut bars: impl FnMut(Intent, u64) -> (f32, f32)) -> (f64, f64) {
    let mut s = SimSubject::new(&profile(id), 1, 1);
    let before = corr(&drive(&s, Intent::Open), &drive(&s, Intent::Close));
    let cues = [Intent::Relax, Intent::Open, Intent::Relax, Intent::Close];
    for i in 0..(600 * 5u64) {
        let t = i * S / 5;
        if i % 25 == 0 {
            s.on_cue(cues[(i / 25) as usize % 4], t);
        }
        let (open, close) = bars(s.target.0, i);
        s.on_feedback(open, close, t);
    }
    let after = corr(&drive(&s, Intent::Open), &drive(&s, Intent::Close));
    (s.skill(), before - after)
}

/// Bars that follow the attempted intent, as a classifier that reads it would.
fn following(intent: Intent, _: u64) -> (f32, f32) {
    match intent {
        Intent::Open => (0.8, 0.1),
        Intent::Close => (0.1, 0.8),
        _ => (0.2, 0.2),
    }
}

#[test]
fn practice_with_bars_that_follow_the_subject_makes_it_more_separable() {
    let (s4_skill, s4_gain) = practise("S4", following);
    assert!(s4_skill > 0.3, "S4 learns from bars that follow it: skill {s4_skill:.2}");
    assert!(s4_gain > 0.05, "open and close drift apart: {s4_gain:.2}");
    // One learning rate for the cohort: the ceiling comes from FM-UE (S4 50, S2 26).
    let (s2_skill, _) = practise("S2", following);
    assert!(s2_skill <= 1.0 - (66.0 - 26.0) / 66.0 + 1e-9, "bounded by the impairment: {s2_skill:.2}");
    assert!(s2_skill < s4_skill, "the more impaired subject learns less: {s2_skill:.2} vs {s4_skill:.2}");
}

#[test]
fn frozen_or_shuffled_bars_teach_nothing() {
    let (learnt, _) = practise("S4", following);
    let (frozen, frozen_gain) = practise("S4", |_, _| (0.4, 0.3));
    assert_eq!(frozen, 0.0, "bars that never move teach nothing");
    assert!(frozen_gain.abs() < 1e-9, "{frozen_gain}");
    // Bars that move as usual but with another moment's intent.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (shuffled, _) = practise("S4", |_, _| {
        let other = [Intent::Relax, Intent::Open, Intent::Relax, Intent::Close][rng.random_range(0..4)];
        following(other, 0)
    });
    assert!(shuffled < 0.1 * learnt, "shuffled bars teach (almost) nothing: {shuffled:.3} vs {learnt:.3}");
}

#[test]
fn sustained_effort_fatigues_the_muscles() {
    let mut s = SimSubject::new(&profile("H1"), 1, 1);
    let fresh: f64 = drive(&s, Intent::Close).iter().sum();
    s.on_cue(Intent::Close, 0);
    stream(&mut s, 0, 1800 * S);
    let tired: f64 = drive(&s, Intent::Close).iter().sum();
    assert!(tired < 0.9 * fresh, "{tired:.0} vs {fresh:.0}");
}

#[test]
fn the_armband_streams_at_the_mode_rate() {
    let subject = Arc::new(Mutex::new(SimSubject::new(&profile("S1"), 1, 1)));
    for (mode, n) in [(EmgMode::Rectified50hz, 50), (EmgMode::Scaled100hz, 100), (EmgMode::Raw200hz, 200)] {
        let mut band = SimArmband::new(subject.clone(), mode);
        band.start(0).unwrap();
        let mut out = Vec::new();
        band.poll(S, &mut out).unwrap();
        assert_eq!(out.len(), n, "{mode:?}");
        if mode == EmgMode::Raw200hz {
            assert!(out.iter().all(|s| s.emg.iter().all(|v| (-128.0..=127.0).contains(v))));
            assert!(out.iter().any(|s| s.emg.iter().any(|v| *v < 0.0)), "raw EMG is signed");
        }
    }
}

#[test]
fn the_ipsilateral_sensors_follow_grasp_posture_and_compensation() {
    let mut s = SimSubject::new(&profile("S1"), 1, 1);
    let read = |s: &mut SimSubject, from: Nanos, to: Nanos| {
        let mut last = Ipsilateral::default();
        for t in (from..to).step_by(TICK as usize) {
            s.sample(t);
            last = s.ipsilateral();
        }
        last
    };
    let rest = read(&mut s, 0, 3 * S);
    s.on_cue(Intent::Close, 3 * S);
    let grasp = read(&mut s, 3 * S, 6 * S);
    assert!(grasp.pressure[0] > rest.pressure[0] + 200.0, "closing presses the fingertips: {rest:?} → {grasp:?}");
    s.on_cue(Intent::Relax, 6 * S);
    s.on_condition(Condition::ARM_OFF_TABLE_MOTOR_OFF);
    let raised = read(&mut s, 6 * S, 10 * S);
    assert!(raised.imu_roll < rest.imu_roll - 4.0, "the raised forearm rolls: {raised:?}");
    assert!(raised.shoulder_tension > rest.shoulder_tension + 15.0, "the shoulder holds the arm up: {raised:?}");
}

#[test]
fn the_armband_reads_the_sensors_only_when_asked() {
    let subject = Arc::new(Mutex::new(SimSubject::new(&profile("S2"), 1, 1)));
    let mut plain = SimArmband::new(subject.clone(), EmgMode::Scaled100hz);
    let mut multi = SimArmband::new(subject, EmgMode::Scaled100hz).with_ipsilateral(true);
    assert!(!plain.info().ipsilateral && multi.info().ipsilateral);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    plain.start(0).unwrap();
    multi.start(0).unwrap();
    plain.poll(S / 10, &mut a).unwrap();
    multi.poll(S / 10, &mut b).unwrap();
    assert!(a.iter().all(|s| s.ipsilateral.is_none()) && b.iter().all(|s| s.ipsilateral.is_some()));
}

/// Spread across channels of the log ratio of the mean rest level in two windows.
fn rest_change(s: &mut SimSubject, a: (Nanos, Nanos), b: (Nanos, Nanos)) -> f64 {
    let (first, second) = (stream(s, a.0, a.1), stream(s, b.0, b.1));
    let r: Vec<f64> = (0..N).map(|ch| (mean(&second, ch) / mean(&first, ch)).ln()).collect();
    let m = r.iter().sum::<f64>() / N as f64;
    (r.iter().map(|v| (v - m).powi(2)).sum::<f64>() / N as f64).sqrt()
}

#[test]
fn contact_drift_is_opt_in_and_moves_each_electrode_on_its_own() {
    let p = profile("H1");
    let drift = crate::config::profile::ContactDrift { spread: 0.22, tau_s: 120.0 };
    let (early, late) = ((0, 30 * S), (300 * S, 330 * S));
    let steady = rest_change(&mut SimSubject::new(&p, 1, 5), early, late);
    let drifting = rest_change(&mut SimSubject::new(&p, 1, 5).with_contact_drift(Some(drift)), early, late);
    // Five minutes apart, more than two time constants: each gain moved by about 0.3.
    assert!(steady < 0.03, "without drift the rest pattern holds: {steady}");
    assert!(drifting > 0.1, "with drift the electrodes part ways: {drifting}");
    // Off, it is exactly the simulator without the knob; on, it is deterministic for a seed.
    let run = |d| stream(&mut SimSubject::new(&p, 1, 5).with_contact_drift(d), 0, 2 * S);
    assert_eq!(run(None), stream(&mut SimSubject::new(&p, 1, 5), 0, 2 * S));
    assert_eq!(run(Some(drift)), run(Some(drift)));
    assert_ne!(run(Some(drift)), run(None));
}
