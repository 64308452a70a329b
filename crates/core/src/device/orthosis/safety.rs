//! The safety layer between every source of motor commands (the protocol runner, the live
//! classifier, the operator) and any orthosis backend. Rules, each tested on the virtual clock:
//!
//! - the emergency stop cuts the motor at once and latches until the operator releases it;
//! - relax never moves the motor: it produces no command at all;
//! - commands are rate-limited to the decision rate (5 Hz); an opposing intent may countermand a
//!   motion in progress, a repeat of the same one is dropped;
//! - stale armband data, stale classifier decisions or a missed orthosis heartbeat hold the motor
//!   and raise an alarm, once per episode; fresh data clears the alarm but never restarts motion;
//! - at the session's end the tendon is released to its rest position, never while the stop is
//!   latched or the device is not answering.

use super::{Orthosis, OrthosisStatus, TendonState};
use crate::clock::{Nanos, secs};
use crate::device::DeviceError;
use crate::vocab::{Hazard, Intent, MotorCommand, Verdict};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Longest silence of the armband stream before the motor is held.
    pub armband_timeout: Nanos,
    /// Longest gap between classifier decisions, while the classifier drives the orthosis.
    pub decision_timeout: Nanos,
    /// Longest silence of the orthosis (status/heartbeat) before the motor is held.
    pub heartbeat_timeout: Nanos,
    /// Shortest interval between two motor commands (5 Hz decisions → 200 ms).
    pub min_command_interval: Nanos,
}

impl SafetyConfig {
    pub fn new(heartbeat_timeout_ms: u64, decision_rate_hz: f64) -> Self {
        SafetyConfig {
            armband_timeout: secs(0.5),
            decision_timeout: secs(0.5).max(secs(2.5 / decision_rate_hz)),
            heartbeat_timeout: heartbeat_timeout_ms.saturating_mul(1_000_000),
            min_command_interval: secs(1.0 / decision_rate_hz),
        }
    }
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig::new(500, 5.0)
    }
}

/// A change of the alarm state, reported once when it happens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct AlarmChange {
    pub hazard: Hazard,
    pub raised: bool,
}

pub struct SafetyGuard {
    orthosis: Box<dyn Orthosis>,
    cfg: SafetyConfig,
    estop: bool,
    active: Vec<Hazard>,
    last_armband: Option<Nanos>,
    /// The guard's first tick: from then on armband samples are expected, so a band that never
    /// sends one is as stale as one that stopped.
    armband_since: Option<Nanos>,
    /// Set while the classifier drives the orthosis; its decisions must then keep coming.
    closed_loop_since: Option<Nanos>,
    last_decision: Option<Nanos>,
    last_command: Option<(MotorCommand, Nanos)>,
    status: Option<OrthosisStatus>,
    /// When Stop was last (re)sent while the emergency stop is latched.
    last_stop: Nanos,
    reports: Vec<String>,
    /// Set once the session is over and the tendon sent to rest: the armband and the classifier
    /// are no longer watched (their silence is expected), so no alarm of theirs holds the hand
    /// half-way released.
    resting: bool,
}

impl SafetyGuard {
    pub fn new(orthosis: Box<dyn Orthosis>, cfg: SafetyConfig) -> Self {
        SafetyGuard {
            orthosis,
            cfg,
            estop: false,
            active: Vec::new(),
            last_armband: None,
            armband_since: None,
            closed_loop_since: None,
            last_decision: None,
            last_command: None,
            status: None,
            last_stop: 0,
            reports: Vec::new(),
            resting: false,
        }
    }

    /// The backend's name, e.g. "simulated orthosis" or the serial port.
    pub fn name(&self) -> String {
        self.orthosis.name()
    }

    /// Fault drill: see [`Orthosis::simulate_unplug`].
    pub fn simulate_unplug(&mut self, now: Nanos, seconds: f64) -> bool {
        self.orthosis.simulate_unplug(now, seconds)
    }

    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    pub fn emergency_stopped(&self) -> bool {
        self.estop
    }

    /// Hazards in force now.
    pub fn hazards(&self) -> &[Hazard] {
        &self.active
    }

    pub fn last_command(&self) -> Option<(MotorCommand, Nanos)> {
        self.last_command
    }

    /// Cuts the motor now. Latches until [`release`](Self::release).
    pub fn emergency_stop(&mut self, now: Nanos) -> Result<(), DeviceError> {
        self.estop = true;
        self.raise(Hazard::EmergencyStop);
        self.last_command = Some((MotorCommand::Stop, now));
        self.last_stop = now;
        self.orthosis.command(MotorCommand::Stop, now)
    }

    /// Re-enables the motor after an emergency stop (or when the device reports it disabled).
    /// The motor stays where it is.
    pub fn release(&mut self, now: Nanos) -> Result<bool, DeviceError> {
        if !self.estop && !self.active.contains(&Hazard::MotorDisabled) {
            return Ok(false);
        }
        self.orthosis.set_motor_enabled(true, now)?;
        self.estop = false;
        self.active.retain(|h| !matches!(h, Hazard::EmergencyStop | Hazard::MotorDisabled));
        Ok(true)
    }

    /// Refusals and faults the device reported, drained.
    pub fn take_reports(&mut self) -> Vec<String> {
        std::mem::take(&mut self.reports)
    }

    /// An armband sample arrived at `t`.
    pub fn armband_alive(&mut self, t: Nanos) {
        self.last_armband = Some(self.last_armband.map_or(t, |l| l.max(t)));
    }

    /// Starts or stops watching classifier decisions (while the classifier drives the orthosis).
    pub fn set_closed_loop(&mut self, on: bool, now: Nanos) {
        self.closed_loop_since = on.then_some(now);
        if !on {
            self.active.retain(|h| *h != Hazard::DecisionsStale);
        }
    }

    /// A motor command from the protocol (motor-on conditions, operator-timed).
    pub fn command(&mut self, cmd: MotorCommand, now: Nanos) -> Result<Verdict, DeviceError> {
        if cmd == MotorCommand::Stop {
            self.emergency_stop(now)?;
            return Ok(Verdict::Sent { command: cmd });
        }
        // A hold moves nothing: it is what every hazard asks for, so only the stop (the motor
        // already cut) keeps it back.
        if cmd == MotorCommand::Hold && !self.estop {
            return self.send(cmd, now);
        }
        if let Some(h) = self.blocking_hazard() {
            return Ok(Verdict::Blocked { hazard: h });
        }
        self.send(cmd, now)
    }

    /// Holds the tendon unless it is known to be still. A status report can be a command old
    /// (a serial device reports every 50 ms), so the last motion sent counts as moving whatever
    /// the status says; `None` when nothing needed holding.
    pub fn hold(&mut self, now: Nanos) -> Result<Option<Verdict>, DeviceError> {
        let sent_motion = matches!(self.last_command, Some((MotorCommand::Open | MotorCommand::Close, _)));
        let reported_moving = self.status.is_some_and(|s| s.tendon.is_moving());
        if !sent_motion && !reported_moving {
            return Ok(None);
        }
        self.command(MotorCommand::Hold, now).map(Some)
    }

    /// Sends the tendon to its rest position (released: the hand relaxes) at the end of a
    /// session, on abort and on quit. Protocol v1 has one travel speed, the device's own, which
    /// is the safe one. Nothing is sent while the emergency stop is latched (nothing moves until
    /// the operator releases it) or while the device is faulty or silent (its position is not
    /// known); `NoChange` when it is at rest already.
    pub fn rest(&mut self, now: Nanos) -> Result<Verdict, DeviceError> {
        if self.estop {
            return Ok(Verdict::Blocked { hazard: Hazard::EmergencyStop });
        }
        let device = [Hazard::HeartbeatLost, Hazard::DeviceError, Hazard::MotorDisabled];
        if let Some(h) = self.active.iter().find(|h| device.contains(h)) {
            return Ok(Verdict::Blocked { hazard: *h });
        }
        self.resting = true;
        self.closed_loop_since = None;
        self.active.retain(|h| !matches!(h, Hazard::ArmbandStale | Hazard::DecisionsStale));
        let at_rest = self.status.is_some_and(|s| s.tendon == TendonState::Released && s.motor_position <= 0.0);
        if at_rest && !matches!(self.last_command, Some((MotorCommand::Open, _))) {
            return Ok(Verdict::NoChange);
        }
        self.send(MotorCommand::Close, now)
    }

    /// Whether the tendon was sent to rest (the session is over).
    pub fn resting(&self) -> bool {
        self.resting
    }

    /// Whether the tendon is where a session leaves it: released, or not to be moved (the
    /// stop latched, a silent device). Nothing more will change by itself once this holds.
    pub fn settled(&self) -> bool {
        let tendon = self.status.map(|s| s.tendon);
        !self.resting
            || self.estop
            || tendon == Some(TendonState::Released)
            // Held by a device alarm on the way: it stays there until someone acts.
            || (!self.active.is_empty() && !tendon.is_some_and(TendonState::is_moving))
    }

    /// What became of the hand at the session's end, for the finished screen and the report.
    pub fn end_state(&self) -> String {
        let open = self.status.map_or(0.0, |s| s.motor_position * 100.0);
        if self.estop {
            return format!("orthosis not moved ({open:.0} % open): the emergency stop is latched");
        }
        if !self.resting {
            return match self.active.first() {
                Some(h) => format!("orthosis not moved ({open:.0} % open): {}", h.describe()),
                None => format!("orthosis not sent to rest ({open:.0} % open)"),
            };
        }
        match self.status.map(|s| s.tendon) {
            Some(TendonState::Released) => "orthosis at rest (released)".into(),
            Some(t) if t.is_moving() => format!("orthosis returning to rest: {open:.0} % open"),
            _ => match self.active.first() {
                Some(h) => format!("orthosis stopped on its way to rest ({open:.0} % open): {}", h.describe()),
                None => format!("orthosis {open:.0} % open"),
            },
        }
    }

    /// A decision of the live classifier.
    pub fn decide(&mut self, intent: Intent, now: Nanos) -> Result<Verdict, DeviceError> {
        self.last_decision = Some(now);
        self.active.retain(|h| *h != Hazard::DecisionsStale);
        let cmd = match intent {
            // Relax changes nothing: the hand stays where it is.
            Intent::Relax => return Ok(Verdict::NoChange),
            Intent::Open => MotorCommand::Open,
            Intent::Close => MotorCommand::Close,
        };
        if let Some(h) = self.blocking_hazard() {
            return Ok(Verdict::Blocked { hazard: h });
        }
        if self.last_command.is_some_and(|(c, _)| c == cmd) {
            return Ok(Verdict::NoChange);
        }
        if self.last_command.is_some_and(|(_, t)| now < t + self.cfg.min_command_interval) {
            return Ok(Verdict::RateLimited);
        }
        self.send(cmd, now)
    }

    fn send(&mut self, cmd: MotorCommand, now: Nanos) -> Result<Verdict, DeviceError> {
        match self.orthosis.command(cmd, now) {
            Ok(()) => {
                self.last_command = Some((cmd, now));
                Ok(Verdict::Sent { command: cmd })
            }
            Err(e) => {
                self.raise(Hazard::DeviceError);
                Err(e)
            }
        }
    }

    fn blocking_hazard(&self) -> Option<Hazard> {
        if self.estop { Some(Hazard::EmergencyStop) } else { self.active.first().copied() }
    }

    fn raise(&mut self, h: Hazard) -> bool {
        if self.active.contains(&h) {
            return false;
        }
        self.active.push(h);
        true
    }

    pub fn set_feedback(&mut self, open: f32, close: f32, now: Nanos) -> Result<(), DeviceError> {
        self.orthosis.set_feedback(open, close, now)
    }

    /// Reads the orthosis and checks every watchdog. Returns the alarms raised or cleared now.
    pub fn tick(&mut self, now: Nanos) -> (Option<OrthosisStatus>, Vec<AlarmChange>) {
        let mut changes = Vec::new();
        let before: Vec<Hazard> = self.active.clone();
        match self.orthosis.poll(now) {
            Ok(s) => {
                self.status = Some(s);
                self.active.retain(|h| *h != Hazard::DeviceError);
            }
            Err(_) => {
                self.raise(Hazard::DeviceError);
            }
        }
        self.reports.extend(self.orthosis.take_reports());
        // A stop that did not take (a lost line, a busy device) is sent again until it shows.
        if self.estop && self.status.is_some_and(|s| s.motor_enabled) && now >= self.last_stop + 100_000_000 {
            self.last_stop = now;
            let _ = self.orthosis.command(MotorCommand::Stop, now);
        }
        let disabled = !self.estop && self.status.is_some_and(|s| !s.motor_enabled);
        self.watch(Hazard::MotorDisabled, disabled);
        let heard = self.status.map(|s| s.last_report).unwrap_or(0);
        self.watch(Hazard::HeartbeatLost, now.saturating_sub(heard) > self.cfg.heartbeat_timeout);
        let since = *self.armband_since.get_or_insert(now);
        let band = self.last_armband.unwrap_or(since);
        self.watch(Hazard::ArmbandStale, !self.resting && now.saturating_sub(band) > self.cfg.armband_timeout);
        if let Some(since) = self.closed_loop_since {
            let last = self.last_decision.unwrap_or(since).max(since);
            self.watch(Hazard::DecisionsStale, now.saturating_sub(last) > self.cfg.decision_timeout);
        }
        let newly: Vec<Hazard> = self.active.iter().filter(|h| !before.contains(h)).copied().collect();
        if newly.iter().any(|h| !matches!(h, Hazard::EmergencyStop | Hazard::MotorDisabled)) {
            // Hold wherever the tendon is; a stale link must never leave the motor moving.
            match self.orthosis.command(MotorCommand::Hold, now) {
                Ok(()) => self.last_command = Some((MotorCommand::Hold, now)),
                // The hold did not reach the device: the last motion still counts as moving
                // (so the next hold is tried), and the failure is an alarm of its own.
                Err(e) => {
                    self.raise(Hazard::DeviceError);
                    self.reports.push(format!("the hold after an alarm failed: {e}"));
                }
            }
            if let Ok(s) = self.orthosis.poll(now) {
                self.status = Some(s);
            }
        }
        let newly: Vec<Hazard> = self.active.iter().filter(|h| !before.contains(h)).copied().collect();
        changes.extend(newly.into_iter().map(|hazard| AlarmChange { hazard, raised: true }));
        changes.extend(
            before.into_iter().filter(|h| !self.active.contains(h)).map(|hazard| AlarmChange { hazard, raised: false }),
        );
        (self.status, changes)
    }

    fn watch(&mut self, h: Hazard, stale: bool) {
        if stale {
            self.raise(h);
        } else {
            self.active.retain(|x| *x != h);
        }
    }

    pub fn status(&self) -> Option<OrthosisStatus> {
        self.status
    }

    /// Reads the backend directly (for per-sample motor positions in recordings).
    pub fn poll(&mut self, now: Nanos) -> Result<OrthosisStatus, DeviceError> {
        let s = self.orthosis.poll(now)?;
        self.status = Some(s);
        Ok(s)
    }
}

#[cfg(test)]
mod tests;
