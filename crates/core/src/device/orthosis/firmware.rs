//! A simulated orthosis controller speaking protocol v1 from the device side: the tendon state
//! machine of `sim`, the host watchdog, acknowledgements and periodic status. Pure: bytes in,
//! bytes out, time passed in, so it runs on the virtual clock in tests and behind a
//! pseudo-terminal for the real serial driver.

use super::protocol::{DeviceMessage, FaultCode, HostCommand, HostMessage, LineReader, VERSION, frame};
use super::sim::SimOrthosis;
use super::{Orthosis, TendonState};
use crate::clock::Nanos;
use crate::vocab::MotorCommand;

pub const FIRMWARE: &str = "orthotact-sim-1.0";

pub struct Firmware {
    tendon: SimOrthosis,
    reader: LineReader,
    last_host: Option<Nanos>,
    last_status: Option<Nanos>,
    fault: FaultCode,
    pub status_period: Nanos,
    pub watchdog: Nanos,
    pub leds: (u8, u8),
}

impl Firmware {
    pub fn new(travel_seconds: f64) -> Self {
        Firmware {
            tendon: SimOrthosis::new(travel_seconds),
            reader: LineReader::default(),
            last_host: None,
            last_status: None,
            fault: FaultCode::None,
            status_period: 50_000_000,
            watchdog: 500_000_000,
            leds: (0, 0),
        }
    }

    /// Damaged lines dropped so far.
    pub fn bad_lines(&self) -> u64 {
        self.reader.bad
    }

    /// Handles bytes from the host; returns the bytes to send back.
    pub fn receive(&mut self, bytes: &[u8], now: Nanos) -> Vec<u8> {
        let mut out = String::new();
        for body in self.reader.push(bytes) {
            self.last_host = Some(now);
            if self.fault == FaultCode::HostWatchdog {
                self.fault = FaultCode::None; // the host is back; motion waits for a new command
            }
            let Ok(msg) = HostMessage::parse(&body) else {
                if let Some(seq) = body.split(' ').next().and_then(|s| s.parse::<u16>().ok()) {
                    out += &frame(&DeviceMessage::Nak { seq, reason: "unknown".into() }.body());
                }
                continue;
            };
            let seq = msg.seq;
            let reply = match msg.command {
                HostCommand::Hello { version } if version == VERSION => {
                    Some(DeviceMessage::Hello { version: VERSION, firmware: FIRMWARE.into() })
                }
                HostCommand::Hello { .. } => Some(DeviceMessage::Nak { seq, reason: "version".into() }),
                HostCommand::Heartbeat => None,
                HostCommand::Status => Some(self.status(now)),
                HostCommand::Led { open, close } => {
                    self.leds = (open, close);
                    let _ = self.tendon.set_feedback(open as f32 / 100.0, close as f32 / 100.0, now);
                    Some(DeviceMessage::Ack { seq })
                }
                HostCommand::Enable(on) => {
                    let _ = self.tendon.set_motor_enabled(on, now);
                    Some(DeviceMessage::Ack { seq })
                }
                HostCommand::Stop => {
                    let _ = self.tendon.command(MotorCommand::Stop, now);
                    Some(DeviceMessage::Ack { seq })
                }
                cmd @ (HostCommand::Open | HostCommand::Close | HostCommand::Hold) => {
                    let status = self.tendon.poll(now).ok();
                    if status.is_some_and(|s| !s.motor_enabled) {
                        Some(DeviceMessage::Nak { seq, reason: "stopped".into() })
                    } else {
                        let motor = match cmd {
                            HostCommand::Open => MotorCommand::Open,
                            HostCommand::Close => MotorCommand::Close,
                            _ => MotorCommand::Hold,
                        };
                        let _ = self.tendon.command(motor, now);
                        Some(DeviceMessage::Ack { seq })
                    }
                }
            };
            if let Some(r) = reply {
                out += &frame(&r.body());
            }
        }
        out.into_bytes()
    }

    /// Periodic work at `now`: the host watchdog and the status line.
    pub fn tick(&mut self, now: Nanos) -> Vec<u8> {
        let mut out = String::new();
        if let Some(last) = self.last_host
            && now.saturating_sub(last) > self.watchdog
            && self.fault != FaultCode::HostWatchdog
        {
            let _ = self.tendon.command(MotorCommand::Hold, now);
            self.fault = FaultCode::HostWatchdog;
            out += &frame(
                &DeviceMessage::Fault { code: FaultCode::HostWatchdog, text: "no host line for 500 ms".into() }.body(),
            );
        }
        if self.last_status.is_none_or(|t| now >= t + self.status_period) {
            self.last_status = Some(now);
            out += &frame(&self.status(now).body());
        }
        out.into_bytes()
    }

    fn status(&mut self, now: Nanos) -> DeviceMessage {
        let s = self.tendon.poll(now).expect("the simulated tendon never fails");
        DeviceMessage::Status {
            tendon: s.tendon,
            position_permille: (s.motor_position * 1000.0).round() as u16,
            enabled: s.motor_enabled,
            fault: self.fault,
        }
    }

    pub fn tendon(&mut self, now: Nanos) -> TendonState {
        self.tendon.poll(now).map(|s| s.tendon).unwrap_or(TendonState::Stopped)
    }
}

impl crate::device::pty::SerialSim for Firmware {
    fn receive(&mut self, bytes: &[u8], now: Nanos) -> Vec<u8> {
        Firmware::receive(self, bytes, now)
    }
    fn tick(&mut self, now: Nanos) -> Vec<u8> {
        Firmware::tick(self, now)
    }
}

/// Runs the simulated controller on the device end of a serial port (a pseudo-terminal) until
/// `stop` is set, on `clock`. The port's read timeout paces the loop.
pub fn serve<P: std::io::Read + std::io::Write>(
    mut port: P,
    mut firmware: Firmware,
    clock: crate::clock::SharedClock,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> std::io::Result<()> {
    use std::io::ErrorKind;
    let mut buf = [0u8; 256];
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let n = match port.read(&mut buf) {
            Ok(n) => n,
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted) => 0,
            Err(e) => return Err(e),
        };
        let now = clock.now();
        let mut out = firmware.receive(&buf[..n], now);
        out.extend(firmware.tick(now));
        if !out.is_empty() {
            port.write_all(&out)?;
            port.flush()?;
        }
    }
    Ok(())
}
