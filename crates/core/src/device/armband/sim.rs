//! The simulated subject and armband, deterministic for a seed.
//!
//! Three sources of variation are kept apart, as in real data:
//! - who the subject is (electrode patterns, rest levels, impairment): from the subject id, the
//!   same every day;
//! - the session (`day`): band rotation by a fraction of an electrode and per-channel gains;
//! - the moment (`seed`): noise, per-cue effort, reaction-time jitter.
//!
//! Output is the 100 Hz envelope on the lab's 0–1000 scale (smooth: lag-1 autocorrelation near
//! 0.99 as in the lab's files), subsampled for 50 Hz, or raw int8 noise under that envelope at 200 Hz.
//! `docs/simulator.md` compares its statistics with the real recordings.

use super::{Armband, ArmbandInfo, EmgSample};
use crate::clock::{NANOS_PER_SEC, Nanos, as_secs, secs};
use crate::config::profile::{ContactDrift, EmgMode, SubjectProfile};
use crate::device::orthosis::OrthosisStatus;
use crate::device::{DeviceError, SubjectLink};
use crate::protocol::Condition;
use crate::stats::standard_normal;
use crate::vocab::{CHANNELS, Intent, Ipsilateral};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, Mutex};

const N: usize = CHANNELS;
/// Where the standard donning puts the middle of the extensor (open) group.
const EXTENSOR_ELECTRODE: f64 = 2.0;

/// Who the subject is: fixed by the profile and the subject id.
#[derive(Debug, Clone)]
struct Identity {
    /// Centre (in electrodes, circular) and width of the extensor (open) and flexor (close) groups.
    extensor: (f64, f64),
    flexor: (f64, f64),
    extensor_peak: f64,
    flexor_peak: f64,
    rest: [f64; N],
    /// Where the arm-raised tonic activity shows, and how strong it is.
    arm: (f64, f64),
    coactivation: f64,
    /// Stretch reflex gain of the flexors (from MAS) per unit of tendon speed.
    spasticity: f64,
    /// Most separable the subject can become through practice, 0..1.
    skill_max: f64,
    learning_rate: f64,
    delay_s: f64,
    ramp_s: f64,
    noise: f64,
    /// 0 for a healthy subject, 1 for the most impaired (from FM-UE): less reproducible effort.
    impairment: f64,
}

/// What differs between two sessions of the same subject.
#[derive(Debug, Clone)]
struct Placement {
    rotation: f64,
    gain: [f64; N],
    /// Electrode contact: how the rest floor of each channel changed from day 1.
    contact: [f64; N],
    /// Slow migration of the band during the session, electrodes per hour.
    migration_per_hour: f64,
}

pub struct SimSubject {
    id: Identity,
    place: Placement,
    seed: u64,
    rng: ChaCha8Rng,
    /// Intent being attempted, from when, and with which effort.
    target: (Intent, Nanos, f64),
    previous: (Intent, f64),
    activation: [f64; 2],
    ar: [f64; N],
    last_t: Nanos,
    condition: Condition,
    /// Tendon speed (position per second, > 0 while opening).
    tendon_speed: f64,
    last_tendon: Option<(f32, Nanos)>,
    skill: f64,
    last_feedback: Option<Nanos>,
    /// How well the bars the subject sees follow what the subject attempts.
    contingency: Contingency,
    /// Seconds of effort so far (fatigue).
    effort_s: f64,
    /// Opt-in slow drift of each electrode's contact (a log gain), with its own generator so
    /// that turning it on leaves the seed's other noise as it was.
    contact_drift: Option<(ContactDrift, [f64; N], ChaCha8Rng)>,
}

/// The cohort's one learning rate (per second of bars that follow the subject perfectly); a
/// subject's ceiling comes from its FM-UE (`skill_max`), its pace from how well its own
/// classifier's bars follow it. (Chosen so that two practice stages of 120 s and two feedback
/// recordings move a subject a few tenths of the way to its ceiling, not from the thesis's table.)
const LEARNING_RATE: f64 = 0.004;

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, b| (h ^ *b as u64).wrapping_mul(0x100000001b3))
}

/// A bump of activity centred on electrode `c` (circular over the 8 electrodes).
fn bump(ch: f64, (c, width): (f64, f64)) -> f64 {
    let d = (ch - c).rem_euclid(N as f64);
    let d = d.min(N as f64 - d);
    (-d * d / (2.0 * width * width)).exp()
}

impl Identity {
    fn new(p: &SubjectProfile) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(fnv(p.id.as_bytes()));
        let sim = &p.sim;
        let impairment = p.clinical.fm_ue.map(|fm| (66.0 - fm as f64) / 66.0).unwrap_or(0.0);
        let mas = p.clinical.mas.unwrap_or(0.0);
        // The lab dons the band the same way on everyone, so the extensors land near the same
        // electrodes: the open peak is at electrode 1-3 in dm_12, jx_00, ss_00 and p7_131.
        let ext_c = EXTENSOR_ELECTRODE + rng.random_range(-1.0..1.0);
        let flex_c = ext_c + 4.0 + rng.random_range(-0.7..0.7);
        let mut rest = [0.0; N];
        for (ch, r) in rest.iter_mut().enumerate() {
            // Tonic flexor activity grows with spasticity, as in the stroke recording p7_131.
            *r = sim.rest_level * rng.random_range(0.6..1.6)
                + sim.rest_level * 1.5 * mas * bump(ch as f64, (flex_c, 1.0));
        }
        // Stroke weakens the extensors, most where no active finger extension is left
        // (calibrated on p7_131, S4 of the thesis: open and close contrast both near 3).
        let stroke = p.clinical.fm_ue.is_some();
        let extension = match (stroke, p.clinical.active_finger_extension.unwrap_or(true)) {
            (false, _) => 1.0,
            (true, true) => 0.7,
            (true, false) => 0.35,
        };
        Identity {
            extensor: (ext_c, rng.random_range(0.9..1.4)),
            flexor: (flex_c, rng.random_range(0.9..1.4)),
            extensor_peak: sim.peak_level * extension * rng.random_range(0.8..1.2),
            flexor_peak: sim.peak_level * rng.random_range(0.9..1.3),
            rest,
            arm: (ext_c + 2.0 + rng.random_range(-0.5..0.5), sim.rest_level * (0.8 + impairment)),
            // Even mild stroke coactivates (p7_131: open/close similarity 0.33).
            coactivation: sim.coactivation.unwrap_or(if stroke { (0.35 + 0.45 * impairment).min(0.85) } else { 0.05 }),
            spasticity: 0.3 * mas,
            skill_max: sim.skill_max.unwrap_or(1.0 - impairment).clamp(0.0, 1.0).max(0.2),
            learning_rate: sim.learning_rate.unwrap_or(LEARNING_RATE),
            delay_s: sim.reaction_delay_s,
            ramp_s: sim.ramp_s,
            // Impaired subjects are noisier and less reproducible from one cue to the next.
            noise: sim.noise * (1.0 + 1.5 * impairment),
            impairment,
        }
    }
}

impl Placement {
    fn new(p: &SubjectProfile, day: u32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(fnv(p.id.as_bytes()) ^ (day as u64).wrapping_mul(0x9e3779b97f4a7c15));
        let first = day <= 1;
        let (mut gain, mut contact) = ([1.0; N], [1.0; N]);
        if !first {
            for (g, c) in gain.iter_mut().zip(&mut contact) {
                *g = (0.25 * standard_normal(&mut rng)).exp();
                *c = (0.3 * standard_normal(&mut rng)).exp();
            }
        }
        Placement {
            // Day 1 is the reference placement; later donnings land a fraction of an electrode off.
            // As between the lab's jx_00, jx_30 and jx_60: one or two electrodes off is common.
            rotation: if first { 0.0 } else { standard_normal(&mut rng).clamp(-2.0, 2.0) },
            gain,
            contact,
            migration_per_hour: 0.25 * standard_normal(&mut rng),
        }
    }
}

impl SimSubject {
    /// `day` is the session index of this subject (1 = first visit); `seed` drives the noise.
    pub fn new(profile: &SubjectProfile, day: u32, seed: u64) -> Self {
        SimSubject {
            id: Identity::new(profile),
            place: Placement::new(profile, day),
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            target: (Intent::Relax, 0, 1.0),
            previous: (Intent::Relax, 1.0),
            activation: [0.0; 2],
            ar: [0.0; N],
            last_t: 0,
            condition: Condition::ARM_ON_TABLE_MOTOR_OFF,
            tendon_speed: 0.0,
            last_tendon: None,
            skill: 0.0,
            last_feedback: None,
            contingency: Contingency::default(),
            effort_s: 0.0,
            contact_drift: None,
        }
    }

    /// Let each electrode's contact drift (device profile `contact_drift`); the session starts
    /// somewhere in the drift's stationary spread.
    pub fn with_contact_drift(mut self, drift: Option<ContactDrift>) -> Self {
        self.contact_drift = drift.map(|d| {
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x05ee_dc01_7ac7);
            let gains = std::array::from_fn(|_| d.spread * standard_normal(&mut rng));
            (d, gains, rng)
        });
        self
    }

    /// How far practice has moved the subject towards separable patterns, 0..1.
    pub fn skill(&self) -> f64 {
        self.skill
    }

    /// Expected level per channel for full effort of `intent`, without noise (for tests and docs).
    pub fn expected(&self, intent: Intent, t: Nanos) -> [f64; N] {
        let a = match intent {
            Intent::Relax => [0.0, 0.0],
            Intent::Open => [1.0, 0.0],
            Intent::Close => [0.0, 1.0],
        };
        self.level(a, t)
    }

    fn level(&self, a: [f64; 2], t: Nanos) -> [f64; N] {
        let hours = as_secs(t) / 3600.0;
        let shift = self.place.rotation + self.place.migration_per_hour * hours;
        let fatigue = 1.0 - 0.15 * (self.effort_s / 1800.0).min(1.0);
        let coact = self.id.coactivation * (1.0 - self.skill);
        let open_gain = 1.0 + 0.5 * self.skill;
        let stretch = if self.condition.motor_on() { self.id.spasticity * self.tendon_speed.max(0.0) } else { 0.0 };
        let flex_drive = a[1] + coact * a[0] + stretch;
        let mut out = [0.0; N];
        for (ch, v) in out.iter_mut().enumerate() {
            // The band turned by `shift` electrodes: electrode `ch` now sits where `ch - shift` was.
            let x = ch as f64 - shift;
            let i = x.floor().rem_euclid(N as f64) as usize;
            let frac = x - x.floor();
            let rest = (self.id.rest[i] * (1.0 - frac) + self.id.rest[(i + 1) % N] * frac) * self.place.contact[ch];
            let arm = if self.condition.arm_raised() { self.id.arm.1 * bump(x, (self.id.arm.0, 1.2)) } else { 0.0 };
            let drive = fatigue
                * (a[0] * open_gain * self.id.extensor_peak * bump(x, self.id.extensor)
                    + flex_drive * self.id.flexor_peak * bump(x, self.id.flexor));
            *v = (rest + arm + drive) * self.place.gain[ch];
        }
        out
    }

    /// EMG on the 0–1000 scale at time `t` (called with increasing `t`).
    pub fn sample(&mut self, t: Nanos) -> [f32; N] {
        let dt = as_secs(t.saturating_sub(self.last_t));
        self.last_t = t;
        let (intent, effort) = if t >= self.target.1 { (self.target.0, self.target.2) } else { self.previous };
        let goal = match intent {
            Intent::Relax => [0.0, 0.0],
            Intent::Open => [effort, 0.0],
            Intent::Close => [0.0, effort],
        };
        let k = 1.0 - (-dt / self.id.ramp_s).exp();
        for (a, g) in self.activation.iter_mut().zip(goal) {
            *a += (g - *a) * k;
        }
        if self.activation[0].max(self.activation[1]) > 0.5 {
            self.effort_s += dt;
        }
        let level = self.level(self.activation, t);
        // Smooth multiplicative noise: AR(1) at φ = 0.97 per 10 ms.
        let phi = 0.97f64.powf((dt * 100.0).max(0.0));
        let contact = self.drift_contact(dt);
        let mut out = [0.0f32; N];
        for ch in 0..N {
            self.ar[ch] = phi * self.ar[ch] + (1.0 - phi * phi).sqrt() * standard_normal(&mut self.rng);
            // Practice makes the patterns more reproducible too.
            let noise = self.id.noise * (1.0 - 0.5 * self.skill);
            let v = level[ch] * contact[ch] * (1.0 + noise * self.ar[ch]) + 2.0 * standard_normal(&mut self.rng);
            out[ch] = v.clamp(0.0, 1000.0).round() as f32;
        }
        out
    }

    /// Moves the contact drift on by `dt` seconds (an exact Ornstein–Uhlenbeck step) and returns
    /// each electrode's gain; 1 without drift.
    fn drift_contact(&mut self, dt: f64) -> [f64; N] {
        let Some((d, gains, rng)) = &mut self.contact_drift else { return [1.0; N] };
        let decay = (-dt / d.tau_s).exp();
        let step = d.spread * (1.0 - decay * decay).sqrt();
        for g in gains.iter_mut() {
            *g = decay * *g + step * standard_normal(rng);
        }
        gains.map(f64::exp)
    }

    /// A 200 Hz raw sample for the simulated dongle whose rectified, pair-averaged and scaled
    /// form (what the Myo driver's 100 Hz mode computes) is the envelope again.
    pub fn raw_for_dongle(&mut self, t: Nanos) -> [i8; N] {
        let envelope = self.sample(t);
        let sign = if (t / (NANOS_PER_SEC / 200)).is_multiple_of(2) { 1.0 } else { -1.0 };
        envelope.map(|e| (sign * e * 0.128).clamp(-128.0, 127.0).round() as i8)
    }

    /// The ipsilateral sensors at the last sample: fingertip pressure follows flexion (including
    /// the flexion of coactivation when trying to open), the forearm rolls when the arm is raised
    /// and, in impaired subjects, with effort; the shoulder tenses to hold a raised arm and to
    /// compensate for weak hand muscles.
    pub fn ipsilateral(&mut self) -> Ipsilateral {
        let imp = self.id.impairment;
        let coact = self.id.coactivation * (1.0 - self.skill);
        let flexion = (self.activation[1] + coact * self.activation[0]).min(1.5);
        let raised = self.condition.arm_raised();
        let mut n = || standard_normal(&mut self.rng);
        let pressure = [30.0 + 600.0 * flexion + 8.0 * n(), 25.0 + 420.0 * flexion + 8.0 * n()];
        let roll =
            if raised { -6.0 } else { 0.0 } + 6.0 * (1.0 + imp) * (self.activation[0] - self.activation[1]) + 0.5 * n();
        let effort = self.activation[0].max(self.activation[1]);
        let shoulder = 5.0 + if raised { 25.0 } else { 0.0 } + 30.0 * imp * effort + n();
        Ipsilateral {
            pressure: pressure.map(|p| p.clamp(0.0, 1000.0) as f32),
            imu_roll: roll as f32,
            shoulder_tension: shoulder.clamp(0.0, 100.0) as f32,
        }
    }

    /// Raw int8 sample under the envelope (200 Hz mode).
    fn raw(&mut self, envelope: [f32; N]) -> [f32; N] {
        envelope.map(|e| (standard_normal(&mut self.rng) * e as f64 * 0.1).clamp(-128.0, 127.0).round() as f32)
    }
}

impl SubjectLink for SimSubject {
    fn on_cue(&mut self, intent: Intent, at: Nanos) {
        self.previous = if self.last_t >= self.target.1 { (self.target.0, self.target.2) } else { self.previous };
        let imp = self.id.impairment;
        // Practice also makes the response to a cue quicker and steadier.
        let practised = 1.0 - 0.5 * self.skill;
        let jitter_s = (0.15 + 0.3 * imp) * practised;
        let jitter = self.rng.random_range(-jitter_s..jitter_s);
        let spread = (0.18 + 0.35 * imp) * (1.0 - 0.5 * self.skill);
        let mut effort = (1.0 + spread * standard_normal(&mut self.rng)).clamp(0.3, 1.6);
        // Now and then an impaired subject barely manages the movement at all.
        if intent != Intent::Relax && self.rng.random_bool((0.25 * imp * (1.0 - self.skill)).clamp(0.0, 1.0)) {
            effort = 0.3;
        }
        self.target = (intent, at + secs((self.id.delay_s * practised + jitter).max(0.05)), effort);
    }

    fn on_condition(&mut self, condition: Condition) {
        self.condition = condition;
    }

    fn on_tendon(&mut self, status: &OrthosisStatus, t: Nanos) {
        if let Some((p, t0)) = self.last_tendon
            && t > t0
        {
            self.tendon_speed = (status.motor_position - p) as f64 / as_secs(t - t0);
        }
        self.last_tendon = Some((status.motor_position, t));
    }

    fn on_feedback(&mut self, open: f32, close: f32, t: Nanos) {
        // The subject learns from what the bars show: the skill moves towards what the
        // impairment allows at a rate set by how well the bars follow the attempted intent (their
        // running correlation). Bars that answer nothing (frozen, shuffled) teach nothing.
        if let Some(last) = self.last_feedback {
            let dt = as_secs(t.saturating_sub(last)).min(1.0);
            let attempted = match self.target.0 {
                Intent::Open => 1.0,
                Intent::Close => -1.0,
                _ => 0.0,
            };
            self.contingency.push(attempted, (open - close) as f64, dt);
            let rho = self.contingency.correlation();
            self.skill = (self.skill + self.id.learning_rate * dt * rho * (self.id.skill_max - self.skill).max(0.0))
                .clamp(0.0, self.id.skill_max);
        }
        self.last_feedback = Some(t);
    }
}

/// Exponentially weighted moments of the attempted intent (open +1, close −1, relax 0) and the
/// bars' difference (open − close), over about [`Contingency::SECONDS`].
#[derive(Debug, Clone, Default)]
struct Contingency {
    started: bool,
    mean: (f64, f64),
    var: (f64, f64),
    cov: f64,
}

impl Contingency {
    const SECONDS: f64 = 30.0;

    fn push(&mut self, a: f64, b: f64, dt: f64) {
        if !self.started {
            *self = Contingency { started: true, mean: (a, b), ..Default::default() };
            return;
        }
        let w = (dt / Self::SECONDS).clamp(0.0, 1.0);
        let (da, db) = (a - self.mean.0, b - self.mean.1);
        self.mean.0 += w * da;
        self.mean.1 += w * db;
        self.var.0 = (1.0 - w) * (self.var.0 + w * da * da);
        self.var.1 = (1.0 - w) * (self.var.1 + w * db * db);
        self.cov = (1.0 - w) * (self.cov + w * da * db);
    }

    /// The running correlation, −1..1; 0 while either side has not varied.
    fn correlation(&self) -> f64 {
        let denom = (self.var.0 * self.var.1).sqrt();
        if denom > 1e-9 { (self.cov / denom).clamp(-1.0, 1.0) } else { 0.0 }
    }
}

pub struct SimArmband {
    subject: Arc<Mutex<SimSubject>>,
    mode: EmgMode,
    ipsilateral: bool,
    next: Option<Nanos>,
    period: Nanos,
    /// A link-loss drill: samples before this time are measured but never arrive.
    lost_until: Option<Nanos>,
}

impl SimArmband {
    pub fn new(subject: Arc<Mutex<SimSubject>>, mode: EmgMode) -> Self {
        let period = NANOS_PER_SEC / mode.rate_hz() as u64;
        SimArmband { subject, mode, ipsilateral: false, next: None, period, lost_until: None }
    }

    /// Also read the simulated ipsilateral sensors with every sample.
    pub fn with_ipsilateral(mut self, on: bool) -> Self {
        self.ipsilateral = on;
        self
    }
}

impl Armband for SimArmband {
    fn info(&self) -> ArmbandInfo {
        ArmbandInfo {
            name: "simulated armband".into(),
            mode: self.mode,
            rate_hz: self.mode.rate_hz(),
            ipsilateral: self.ipsilateral,
        }
    }

    fn start(&mut self, now: Nanos) -> Result<(), DeviceError> {
        self.next = Some(now);
        Ok(())
    }

    fn poll(&mut self, now: Nanos, out: &mut Vec<EmgSample>) -> Result<(), DeviceError> {
        let Some(mut t) = self.next else { return Ok(()) };
        let mut subject = self.subject.lock().expect("subject lock");
        // A sample due exactly at `now` is left for the next poll, after whatever the engine does
        // at `now` (a recording that starts at `now` then includes it).
        while t < now {
            let envelope = subject.sample(t);
            let emg = match self.mode {
                EmgMode::Scaled100hz | EmgMode::Rectified50hz => envelope,
                EmgMode::Raw200hz => subject.raw(envelope),
            };
            let ipsilateral = self.ipsilateral.then(|| subject.ipsilateral());
            // While the link is down the subject goes on (the same signal afterwards as without
            // the drill); the samples are lost on the way.
            if self.lost_until.is_none_or(|until| t >= until) {
                out.push(EmgSample { t, emg, ipsilateral, replayed: None });
            }
            t += self.period;
        }
        self.next = Some(t);
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        self.next = None;
        Ok(())
    }

    fn simulate_link_lost(&mut self, now: Nanos, seconds: f64) -> bool {
        self.lost_until = Some(now.saturating_add(secs(seconds)));
        true
    }
}

#[cfg(test)]
mod tests;
