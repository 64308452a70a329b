//! The host side of the orthosis serial protocol over any byte port (a `serialport` TTY, a
//! pseudo-terminal in tests). Non-blocking: `poll` reads what has arrived and sends the heartbeat.

use super::protocol::{DeviceMessage, HostCommand, HostMessage, LineReader, VERSION, frame};
use super::{Orthosis, OrthosisStatus, TendonState};
use crate::clock::Nanos;
use crate::device::DeviceError;
use crate::vocab::MotorCommand;
use std::io::{ErrorKind, Read, Write};

/// How often a lost port is reopened.
const REOPEN_EVERY: Nanos = 1_000_000_000;

/// Opens the port again after an unplug (the same device path).
pub type Reopen<P> = Box<dyn FnMut() -> std::io::Result<P> + Send>;

/// The host sends at least one line this often (protocol v1: 100 ms).
const HEARTBEAT: Nanos = 100_000_000;

pub struct SerialOrthosis<P: Read + Write + Send> {
    /// `None` while the link is down.
    port: Option<P>,
    reopen: Option<Reopen<P>>,
    next_reopen: Nanos,
    name: String,
    reader: LineReader,
    seq: u16,
    status: OrthosisStatus,
    last_sent: Nanos,
    leds: Option<(u8, u8)>,
    firmware: Option<String>,
    /// Refusals and faults the device reported, oldest first (drained by `take_reports`).
    reports: Vec<String>,
    /// The fault code of the last status line (reported once when it changes).
    fault: u32,
    /// A `HELLO` after a reconnection is reported.
    reconnected: bool,
}

impl<P: Read + Write + Send> SerialOrthosis<P> {
    /// Opens the link: sends `HELLO`. The device's answer arrives with the next polls.
    pub fn connect(port: P, name: impl Into<String>, now: Nanos) -> Result<Self, DeviceError> {
        let mut o = SerialOrthosis {
            port: Some(port),
            reopen: None,
            next_reopen: 0,
            name: name.into(),
            reader: LineReader::default(),
            seq: 0,
            status: OrthosisStatus {
                tendon: TendonState::Stopped,
                motor_position: 0.0,
                motor_enabled: false,
                last_report: now,
            },
            last_sent: now,
            leds: None,
            firmware: None,
            reports: Vec::new(),
            fault: 0,
            reconnected: false,
        };
        o.send(HostCommand::Hello { version: VERSION }, now)?;
        Ok(o)
    }

    /// After an unplug, `reopen` is tried once a second until the port is back; the link then
    /// starts over with `HELLO` (the motor moves again only on a new command).
    pub fn with_reopen(mut self, reopen: Reopen<P>) -> Self {
        self.reopen = Some(reopen);
        self
    }

    pub fn firmware(&self) -> Option<&str> {
        self.firmware.as_deref()
    }

    /// Damaged lines dropped so far.
    pub fn bad_lines(&self) -> u64 {
        self.reader.bad
    }

    fn down(&self) -> DeviceError {
        let retry = if self.reopen.is_some() { " (reconnecting)" } else { "" };
        DeviceError::Disconnected { device: "orthosis", detail: format!("{}: link down{retry}", self.name) }
    }

    /// Drops a failed port so the next polls reconnect. The device on the other end may be
    /// another one by then: its version is checked again by the next `HELLO`.
    fn lose(&mut self, e: DeviceError, now: Nanos) -> DeviceError {
        self.port = None;
        self.firmware = None;
        self.next_reopen = now.saturating_add(REOPEN_EVERY);
        e
    }

    fn send(&mut self, command: HostCommand, now: Nanos) -> Result<(), DeviceError> {
        self.seq = self.seq.wrapping_add(1);
        let line = frame(&HostMessage { seq: self.seq, command }.body());
        let Some(port) = self.port.as_mut() else { return Err(self.down()) };
        if let Err(e) = port.write_all(line.as_bytes()).and_then(|_| port.flush()) {
            let e = io_error(&self.name, e);
            return Err(self.lose(e, now));
        }
        self.last_sent = now;
        Ok(())
    }

    fn reconnect(&mut self, now: Nanos) -> Result<(), DeviceError> {
        if now < self.next_reopen {
            return Err(self.down());
        }
        self.next_reopen = now + REOPEN_EVERY;
        let Some(reopen) = self.reopen.as_mut() else { return Err(self.down()) };
        match reopen() {
            Ok(port) => {
                self.port = Some(port);
                self.reader.restart();
                self.reconnected = true;
                self.reports.push("link back: reconnected, HELLO sent".into());
                self.send(HostCommand::Hello { version: VERSION }, now)
            }
            Err(_) => Err(self.down()),
        }
    }

    fn read_available(&mut self, now: Nanos) -> Result<(), DeviceError> {
        if self.port.is_none() {
            self.reconnect(now)?;
        }
        let mut buf = [0u8; 512];
        loop {
            let Some(port) = self.port.as_mut() else { return Err(self.down()) };
            match port.read(&mut buf) {
                Ok(0) => {
                    let e = DeviceError::Disconnected {
                        device: "orthosis",
                        detail: format!("{}: end of stream", self.name),
                    };
                    return Err(self.lose(e, now));
                }
                Ok(n) => {
                    for body in self.reader.push(&buf[..n]) {
                        self.handle(&body, now)?;
                    }
                    if n < buf.len() {
                        return Ok(());
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {
                    return Ok(());
                }
                Err(e) => {
                    let e = io_error(&self.name, e);
                    return Err(self.lose(e, now));
                }
            }
        }
    }

    fn handle(&mut self, body: &str, now: Nanos) -> Result<(), DeviceError> {
        match DeviceMessage::parse(body) {
            Ok(DeviceMessage::Status { tendon, position_permille, enabled, fault }) => {
                self.status = OrthosisStatus {
                    tendon,
                    motor_position: position_permille as f32 / 1000.0,
                    motor_enabled: enabled,
                    last_report: now,
                };
                if fault as u32 != self.fault {
                    self.fault = fault as u32;
                    if self.fault != 0 {
                        self.reports.push(format!("device fault {}", self.fault));
                    }
                }
            }
            Ok(DeviceMessage::Hello { version, firmware }) => {
                if version != VERSION {
                    return Err(DeviceError::Io {
                        device: "orthosis",
                        detail: format!("device speaks protocol {version}, orthotact {VERSION}"),
                    });
                }
                if std::mem::take(&mut self.reconnected) {
                    self.reports.push(format!("HELLO: {firmware}, protocol {version}"));
                }
                self.firmware = Some(firmware);
            }
            Ok(DeviceMessage::Nak { seq, reason }) if reason == "version" => {
                return Err(DeviceError::Io {
                    device: "orthosis",
                    detail: format!("device refused protocol {VERSION} (command {seq})"),
                });
            }
            Ok(DeviceMessage::Nak { seq, reason }) => self.reports.push(format!("command {seq} refused: {reason}")),
            Ok(DeviceMessage::Fault { code, text }) => {
                self.reports.push(format!("device fault {}: {text}", code as u32))
            }
            Ok(DeviceMessage::Ack { .. }) => {}
            // A well-framed line we do not understand is counted like a damaged one.
            Err(_) => self.reader.bad += 1,
        }
        Ok(())
    }
}

fn io_error(name: &str, e: std::io::Error) -> DeviceError {
    match e.kind() {
        ErrorKind::BrokenPipe | ErrorKind::NotConnected | ErrorKind::UnexpectedEof => {
            DeviceError::Disconnected { device: "orthosis", detail: format!("{name}: {e}") }
        }
        _ => DeviceError::Io { device: "orthosis", detail: format!("{name}: {e}") },
    }
}

impl<P: Read + Write + Send> Orthosis for SerialOrthosis<P> {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn command(&mut self, cmd: MotorCommand, now: Nanos) -> Result<(), DeviceError> {
        // Nothing is moved on a device whose protocol version has not been confirmed (at start,
        // and again after every reconnection); holding and stopping always go out.
        if matches!(cmd, MotorCommand::Open | MotorCommand::Close) && self.port.is_some() && self.firmware.is_none() {
            return Err(DeviceError::Io {
                device: "orthosis",
                detail: format!("{}: no HELLO from the controller yet: not moving", self.name),
            });
        }
        let c = match cmd {
            MotorCommand::Open => HostCommand::Open,
            MotorCommand::Close => HostCommand::Close,
            MotorCommand::Hold => HostCommand::Hold,
            MotorCommand::Stop => HostCommand::Stop,
        };
        self.send(c, now)
    }

    fn set_motor_enabled(&mut self, enabled: bool, now: Nanos) -> Result<(), DeviceError> {
        self.send(HostCommand::Enable(enabled), now)
    }

    fn set_feedback(&mut self, open: f32, close: f32, now: Nanos) -> Result<(), DeviceError> {
        let pct = |v: f32| (v.clamp(0.0, 1.0) * 100.0).round() as u8;
        let leds = (pct(open), pct(close));
        if self.leds != Some(leds) {
            self.leds = Some(leds);
            self.send(HostCommand::Led { open: leds.0, close: leds.1 }, now)?;
        }
        Ok(())
    }

    fn take_reports(&mut self) -> Vec<String> {
        std::mem::take(&mut self.reports)
    }

    /// The status is as fresh as the last `ST` line: `last_report` tells the safety layer when
    /// that was.
    fn poll(&mut self, now: Nanos) -> Result<OrthosisStatus, DeviceError> {
        self.read_available(now)?;
        if now.saturating_sub(self.last_sent) >= HEARTBEAT {
            self.send(HostCommand::Heartbeat, now)?;
        }
        Ok(self.status)
    }
}

#[cfg(test)]
mod tests;
