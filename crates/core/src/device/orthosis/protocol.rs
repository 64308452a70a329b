//! The orthosis serial protocol, version 1 (`docs/orthosis-protocol.md`): checksummed ASCII lines.
//! Both ends use this module: the host driver (`serial`) and the device simulator (`firmware`).

use super::TendonState;

pub const VERSION: u32 = 1;
/// Longest line, `*CK\n` included.
pub const MAX_LINE: usize = 96;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    #[error("line longer than {MAX_LINE} bytes")]
    TooLong,
    #[error("no checksum")]
    NoChecksum,
    #[error("checksum mismatch")]
    Checksum,
    #[error("bad character")]
    BadCharacter,
    #[error("unknown or malformed message: {0}")]
    Malformed(String),
}

fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |x, b| x ^ b)
}

/// `BODY*CK\n`
pub fn frame(body: &str) -> String {
    debug_assert!(!body.contains('*') && body.bytes().all(|b| (0x20..0x7f).contains(&b)));
    format!("{body}*{:02X}\n", checksum(body))
}

/// The body of one received line (without its `\n`), checked.
pub fn unframe(line: &[u8]) -> Result<&str, LineError> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.len() + 1 > MAX_LINE {
        return Err(LineError::TooLong);
    }
    let text = std::str::from_utf8(line).map_err(|_| LineError::BadCharacter)?;
    let (body, ck) = text.rsplit_once('*').ok_or(LineError::NoChecksum)?;
    if !body.bytes().all(|b| (0x20..0x7f).contains(&b)) || body.contains('*') {
        return Err(LineError::BadCharacter);
    }
    let ck = u8::from_str_radix(ck, 16).map_err(|_| LineError::Checksum)?;
    if ck != checksum(body) || ck_len(text) != 2 {
        return Err(LineError::Checksum);
    }
    Ok(body)
}

fn ck_len(text: &str) -> usize {
    text.rsplit_once('*').map(|(_, c)| c.len()).unwrap_or(0)
}

/// Splits a byte stream into lines, dropping (and counting) damaged ones.
#[derive(Debug, Default)]
pub struct LineReader {
    buf: Vec<u8>,
    /// Over-long garbage is skipped up to the next newline.
    skipping: bool,
    pub good: u64,
    pub bad: u64,
}

impl LineReader {
    /// Forgets a half line (the link was lost mid-line); the counts stay.
    pub fn restart(&mut self) {
        self.buf.clear();
        self.skipping = false;
    }

    /// Feeds bytes; returns the bodies of the complete, valid lines among them.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<String> {
        let mut out = Vec::new();
        for &b in bytes {
            if b == b'\n' {
                if self.skipping {
                    self.skipping = false;
                    self.bad += 1;
                } else if !self.buf.is_empty() {
                    match unframe(&self.buf) {
                        Ok(body) => {
                            self.good += 1;
                            out.push(body.to_owned());
                        }
                        Err(_) => self.bad += 1,
                    }
                }
                self.buf.clear();
            } else if !self.skipping {
                self.buf.push(b);
                if self.buf.len() > MAX_LINE {
                    self.buf.clear();
                    self.skipping = true;
                }
            }
        }
        out
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HostCommand {
    Hello { version: u32 },
    Open,
    Close,
    Hold,
    Stop,
    Enable(bool),
    Led { open: u8, close: u8 },
    Status,
    Heartbeat,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostMessage {
    pub seq: u16,
    pub command: HostCommand,
}

impl HostMessage {
    pub fn body(&self) -> String {
        let s = self.seq;
        match &self.command {
            HostCommand::Hello { version } => format!("{s} HELLO {version}"),
            HostCommand::Open => format!("{s} OPEN"),
            HostCommand::Close => format!("{s} CLOSE"),
            HostCommand::Hold => format!("{s} HOLD"),
            HostCommand::Stop => format!("{s} STOP"),
            HostCommand::Enable(on) => format!("{s} ENABLE {}", u8::from(*on)),
            HostCommand::Led { open, close } => format!("{s} LED {open} {close}"),
            HostCommand::Status => format!("{s} STATUS"),
            HostCommand::Heartbeat => format!("{s} HB"),
        }
    }

    pub fn parse(body: &str) -> Result<Self, LineError> {
        let bad = || LineError::Malformed(body.to_owned());
        let mut f = body.split(' ');
        let seq = f.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        let verb = f.next().ok_or_else(bad)?;
        let args: Vec<&str> = f.collect();
        let num =
            |i: usize, max: u32| args.get(i).and_then(|a| a.parse::<u32>().ok()).filter(|v| *v <= max).ok_or_else(bad);
        let command = match (verb, args.len()) {
            ("HELLO", 1) => HostCommand::Hello { version: num(0, u32::MAX)? },
            ("OPEN", 0) => HostCommand::Open,
            ("CLOSE", 0) => HostCommand::Close,
            ("HOLD", 0) => HostCommand::Hold,
            ("STOP", 0) => HostCommand::Stop,
            ("ENABLE", 1) => HostCommand::Enable(num(0, 1)? == 1),
            ("LED", 2) => HostCommand::Led { open: num(0, 100)? as u8, close: num(1, 100)? as u8 },
            ("STATUS", 0) => HostCommand::Status,
            ("HB", 0) => HostCommand::Heartbeat,
            _ => return Err(bad()),
        };
        Ok(HostMessage { seq, command })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultCode {
    None = 0,
    HostWatchdog = 1,
    OverCurrent = 2,
    EndStop = 3,
}

impl FaultCode {
    fn from_u32(v: u32) -> Option<Self> {
        [FaultCode::None, FaultCode::HostWatchdog, FaultCode::OverCurrent, FaultCode::EndStop]
            .into_iter()
            .find(|f| *f as u32 == v)
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DeviceMessage {
    Hello { version: u32, firmware: String },
    Ack { seq: u16 },
    Nak { seq: u16, reason: String },
    Status { tendon: TendonState, position_permille: u16, enabled: bool, fault: FaultCode },
    Fault { code: FaultCode, text: String },
}

fn tendon_from(name: &str) -> Option<TendonState> {
    use TendonState::*;
    [Released, Opening, Open, Releasing, Holding, Stopped].into_iter().find(|t| t.name() == name)
}

impl DeviceMessage {
    pub fn body(&self) -> String {
        match self {
            DeviceMessage::Hello { version, firmware } => format!("HELLO {version} {firmware}"),
            DeviceMessage::Ack { seq } => format!("ACK {seq}"),
            DeviceMessage::Nak { seq, reason } => format!("NAK {seq} {reason}"),
            DeviceMessage::Status { tendon, position_permille, enabled, fault } => {
                format!("ST {} {position_permille} {} {}", tendon.name(), u8::from(*enabled), *fault as u32)
            }
            DeviceMessage::Fault { code, text } => format!("FAULT {} {text}", *code as u32),
        }
    }

    pub fn parse(body: &str) -> Result<Self, LineError> {
        let bad = || LineError::Malformed(body.to_owned());
        let f: Vec<&str> = body.split(' ').collect();
        let n = |i: usize| f.get(i).and_then(|v| v.parse::<u32>().ok()).ok_or_else(bad);
        Ok(match f.as_slice() {
            ["HELLO", _, fw] => DeviceMessage::Hello { version: n(1)?, firmware: (*fw).to_owned() },
            ["ACK", _] => DeviceMessage::Ack { seq: n(1)?.try_into().map_err(|_| bad())? },
            ["NAK", _, reason] => {
                DeviceMessage::Nak { seq: n(1)?.try_into().map_err(|_| bad())?, reason: (*reason).to_owned() }
            }
            // Fields added at the end by a newer firmware keep the version: they are ignored.
            ["ST", tendon, _, _, _, ..] => DeviceMessage::Status {
                tendon: tendon_from(tendon).ok_or_else(bad)?,
                position_permille: n(2)?.min(1000) as u16,
                enabled: match n(3)? {
                    0 => false,
                    1 => true,
                    _ => return Err(bad()),
                },
                fault: FaultCode::from_u32(n(4)?).ok_or_else(bad)?,
            },
            ["FAULT", _, rest @ ..] => {
                DeviceMessage::Fault { code: FaultCode::from_u32(n(1)?).ok_or_else(bad)?, text: rest.join(" ") }
            }
            _ => return Err(bad()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_carry_an_xor_checksum() {
        assert_eq!(frame("7 OPEN"), "7 OPEN*03\n");
        assert_eq!(unframe(b"7 OPEN*03"), Ok("7 OPEN"));
        assert_eq!(unframe(b"7 OPEN*03\r"), Ok("7 OPEN"), "CRLF tolerated");
        assert_eq!(unframe(b"7 OPEN*04"), Err(LineError::Checksum));
        assert_eq!(unframe(b"7 OPEN"), Err(LineError::NoChecksum));
        assert_eq!(unframe(b"7 OPEN*3"), Err(LineError::Checksum), "two hex digits");
        assert_eq!(unframe(b"7 OP\x01EN*03"), Err(LineError::BadCharacter));
        assert_eq!(unframe(&[b'A'; 200]), Err(LineError::TooLong));
    }

    #[test]
    fn every_message_round_trips() {
        let host = [
            HostCommand::Hello { version: 1 },
            HostCommand::Open,
            HostCommand::Close,
            HostCommand::Hold,
            HostCommand::Stop,
            HostCommand::Enable(true),
            HostCommand::Enable(false),
            HostCommand::Led { open: 100, close: 7 },
            HostCommand::Status,
            HostCommand::Heartbeat,
        ];
        for (i, command) in host.into_iter().enumerate() {
            let m = HostMessage { seq: 65530 + i as u16 % 6, command };
            let line = frame(&m.body());
            let mut r = LineReader::default();
            let bodies = r.push(line.as_bytes());
            assert_eq!(HostMessage::parse(&bodies[0]).unwrap(), m, "{line}");
        }
        let device = [
            DeviceMessage::Hello { version: 1, firmware: "sim-1.0".into() },
            DeviceMessage::Ack { seq: 9 },
            DeviceMessage::Nak { seq: 9, reason: "stopped".into() },
            DeviceMessage::Status {
                tendon: TendonState::Opening,
                position_permille: 512,
                enabled: true,
                fault: FaultCode::None,
            },
            DeviceMessage::Fault { code: FaultCode::HostWatchdog, text: "no host line for 500 ms".into() },
        ];
        for m in device {
            assert_eq!(DeviceMessage::parse(&m.body()).unwrap(), m);
        }
    }

    #[test]
    fn malformed_messages_are_errors_not_panics() {
        for body in ["", "x OPEN", "1", "1 OPEN now", "1 LED 101 0", "1 ENABLE 2", "70000 OPEN", "1 FLY"] {
            assert!(HostMessage::parse(body).is_err(), "{body:?}");
        }
        for body in ["", "ST", "ST flying 1 1 0", "ST open 1 7 0", "ACK", "ACK 99999", "FAULT 9 x"] {
            assert!(DeviceMessage::parse(body).is_err(), "{body:?}");
        }
        assert!(DeviceMessage::parse("ST open 1000 1 0 42 extra").is_ok(), "newer firmware's extra fields are ignored");
    }

    #[test]
    fn the_reader_skips_damaged_lines_and_counts_them() {
        let mut r = LineReader::default();
        let mut stream = Vec::new();
        stream.extend_from_slice(frame("1 OPEN").as_bytes());
        stream.extend_from_slice(b"garbage*00\n");
        stream.extend_from_slice(&[0xff; 300]); // over-long noise without a newline …
        stream.extend_from_slice(b"\n");
        stream.extend_from_slice(frame("2 HB").as_bytes());
        let mut got = Vec::new();
        for chunk in stream.chunks(7) {
            got.extend(r.push(chunk));
        }
        assert_eq!(got, vec!["1 OPEN", "2 HB"]);
        assert_eq!((r.good, r.bad), (2, 2));
    }
}
