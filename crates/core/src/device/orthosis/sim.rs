//! Simulated tendon orthosis: a state machine over the motor position.

use super::{Orthosis, OrthosisStatus, TendonState};
use crate::clock::{Nanos, as_secs};
use crate::device::DeviceError;
use crate::vocab::MotorCommand;

pub struct SimOrthosis {
    /// Position change per second.
    speed: f64,
    position: f64,
    tendon: TendonState,
    enabled: bool,
    last: Nanos,
    feedback: (f32, f32),
    /// An unplug drill: `(since, until)`; unreachable meanwhile.
    unplugged: Option<(Nanos, Nanos)>,
}

/// The device's own watchdog: without the host for this long it holds the motor (as the
/// controller's firmware does, `firmware.rs`).
const DEVICE_WATCHDOG: Nanos = 500_000_000;

impl SimOrthosis {
    pub fn new(travel_seconds: f64) -> Self {
        SimOrthosis {
            speed: 1.0 / travel_seconds,
            position: 0.0,
            tendon: TendonState::Released,
            enabled: true,
            last: 0,
            feedback: (0.0, 0.0),
            unplugged: None,
        }
    }

    /// `Err` while an unplug drill lasts; the device holds a moving motor after its watchdog.
    fn reachable(&mut self, now: Nanos) -> Result<(), DeviceError> {
        let Some((since, until)) = self.unplugged else { return Ok(()) };
        let hold_at = since.saturating_add(DEVICE_WATCHDOG);
        if now >= hold_at && self.tendon.is_moving() {
            self.integrate(hold_at);
            self.tendon = TendonState::Holding;
        }
        if now >= until {
            self.unplugged = None;
            return Ok(());
        }
        Err(DeviceError::Disconnected { device: "orthosis", detail: "simulated orthosis unplugged (drill)".into() })
    }

    pub fn feedback(&self) -> (f32, f32) {
        self.feedback
    }

    fn integrate(&mut self, now: Nanos) {
        let dt = as_secs(now.saturating_sub(self.last));
        self.last = self.last.max(now);
        match self.tendon {
            TendonState::Opening => {
                self.position = (self.position + self.speed * dt).min(1.0);
                if self.position >= 1.0 {
                    self.tendon = TendonState::Open;
                }
            }
            TendonState::Releasing => {
                self.position = (self.position - self.speed * dt).max(0.0);
                if self.position <= 0.0 {
                    self.tendon = TendonState::Released;
                }
            }
            _ => {}
        }
    }
}

impl Orthosis for SimOrthosis {
    fn name(&self) -> String {
        "simulated orthosis".into()
    }

    fn command(&mut self, cmd: MotorCommand, now: Nanos) -> Result<(), DeviceError> {
        self.reachable(now)?;
        self.integrate(now);
        if cmd == MotorCommand::Stop {
            self.enabled = false;
            self.tendon = TendonState::Stopped;
            return Ok(());
        }
        if !self.enabled {
            return Ok(()); // a stopped motor ignores motion commands until enabled again
        }
        self.tendon = match cmd {
            MotorCommand::Open if self.position < 1.0 => TendonState::Opening,
            MotorCommand::Open => TendonState::Open,
            MotorCommand::Close if self.position > 0.0 => TendonState::Releasing,
            MotorCommand::Close => TendonState::Released,
            MotorCommand::Hold | MotorCommand::Stop => TendonState::Holding,
        };
        Ok(())
    }

    fn set_motor_enabled(&mut self, enabled: bool, now: Nanos) -> Result<(), DeviceError> {
        self.reachable(now)?;
        self.integrate(now);
        self.enabled = enabled;
        self.tendon = if enabled { TendonState::Holding } else { TendonState::Stopped };
        Ok(())
    }

    fn set_feedback(&mut self, open: f32, close: f32, now: Nanos) -> Result<(), DeviceError> {
        self.reachable(now)?;
        self.feedback = (open.clamp(0.0, 1.0), close.clamp(0.0, 1.0));
        Ok(())
    }

    fn poll(&mut self, now: Nanos) -> Result<OrthosisStatus, DeviceError> {
        self.reachable(now)?;
        self.integrate(now);
        Ok(OrthosisStatus {
            tendon: self.tendon,
            motor_position: self.position as f32,
            motor_enabled: self.enabled,
            last_report: now,
        })
    }

    fn simulate_unplug(&mut self, now: Nanos, seconds: f64) -> bool {
        self.unplugged = Some((now, now.saturating_add(crate::clock::secs(seconds))));
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::secs;

    #[test]
    fn opens_over_the_travel_time_and_releases() {
        let mut o = SimOrthosis::new(1.5);
        o.command(MotorCommand::Open, 0).unwrap();
        assert_eq!(o.poll(secs(0.75)).unwrap().tendon, TendonState::Opening);
        assert!((o.poll(secs(0.75)).unwrap().motor_position - 0.5).abs() < 1e-6);
        assert_eq!(o.poll(secs(2.0)).unwrap().tendon, TendonState::Open);
        o.command(MotorCommand::Close, secs(2.0)).unwrap();
        assert_eq!(o.poll(secs(4.0)).unwrap().tendon, TendonState::Released);
    }

    #[test]
    fn stop_cuts_the_motor_until_enabled() {
        let mut o = SimOrthosis::new(1.0);
        o.command(MotorCommand::Open, 0).unwrap();
        o.command(MotorCommand::Stop, secs(0.5)).unwrap();
        o.command(MotorCommand::Open, secs(0.6)).unwrap();
        let s = o.poll(secs(2.0)).unwrap();
        assert_eq!((s.tendon, s.motor_enabled), (TendonState::Stopped, false));
        assert!((s.motor_position - 0.5).abs() < 1e-6, "does not move after stop");
        o.set_motor_enabled(true, secs(2.0)).unwrap();
        o.command(MotorCommand::Open, secs(2.0)).unwrap();
        assert_eq!(o.poll(secs(3.0)).unwrap().tendon, TendonState::Open);
    }
}
