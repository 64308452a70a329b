//! BGAPI v1 codec for the BLED112 dongle, and the Myo armband's attribute layout on top of it.
//!
//! Byte-level contract: `shared/notes/myo-bgapi.md`. Three layers, each usable on its own:
//!
//! * [`Frame`]: one BGAPI message (4-byte header + payload), encoded with [`Frame::encode`].
//! * [`Parser`]: turns the dongle's byte stream back into frames, resynchronising after garbage and
//!   timing out half-received frames, and never panicking whatever it is fed.
//! * Typed messages: [`Command`] (host → dongle), [`Response`] and [`Event`] (dongle → host), each
//!   with `to_frame` and `from_frame`, so the driver and the simulated dongle share one codec.
//!   [`Inbound`] sorts what the host receives into responses and events.
//!
//! The Myo part (handles, mode bytes, command-characteristic payloads, sample decoders) is at the end.
//! Nothing here does I/O or reads a clock: the caller passes arrival times in.

use crate::clock::Nanos;
use crate::vocab::BdAddr;
use std::collections::VecDeque;
use std::fmt;

// ---------------------------------------------------------------------------------------------
// Framing

/// Header bytes before every payload: type/length-high, length-low, class, id.
pub const HEADER_LEN: usize = 4;
/// The most payload the 11-bit length field can declare.
pub const MAX_PAYLOAD_LEN: usize = 0x7FF;
/// BGAPI v1 Bluetooth Smart classes run from 0 (system) to 9 (dfu). Rejecting higher class bytes
/// makes a random byte ~25× less likely to pass for a header while resynchronising.
pub const MAX_CLASS: u8 = 9;

/// Bit 7 of byte0. Commands and their responses share [`Kind::Command`]; which one a frame is
/// depends on who sent it (the dongle only ever sends responses).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    Command,
    Event,
}

impl Kind {
    fn type_bit(self) -> u8 {
        match self {
            Kind::Command => 0x00,
            Kind::Event => 0x80,
        }
    }

    fn from_byte0(b0: u8) -> Kind {
        if b0 & 0x80 != 0 { Kind::Event } else { Kind::Command }
    }
}

/// One BGAPI message. The technology bits (6..3 of byte0) are not kept: they are 0 for Bluetooth
/// Smart, which is all the BLED112 speaks, and are written as 0.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub kind: Kind,
    pub class: u8,
    pub id: u8,
    pub payload: Vec<u8>,
}

impl Frame {
    pub fn new(kind: Kind, class: u8, id: u8, payload: Vec<u8>) -> Frame {
        Frame { kind, class, id, payload }
    }

    /// Header and payload length on the wire.
    pub fn encoded_len(&self) -> usize {
        HEADER_LEN + self.payload.len()
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.encoded_len());
        self.encode_into(&mut out);
        out
    }

    /// Appends the frame's bytes to `out` (lets a writer reuse one buffer).
    ///
    /// # Panics
    /// If the payload is longer than [`MAX_PAYLOAD_LEN`], which the length field cannot express.
    /// The typed messages never get near it (their largest is 4 + 255 bytes).
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        let len = self.payload.len();
        assert!(len <= MAX_PAYLOAD_LEN, "BGAPI payload of {len} bytes exceeds {MAX_PAYLOAD_LEN}");
        out.push(self.kind.type_bit() | (len >> 8) as u8);
        out.push(len as u8);
        out.push(self.class);
        out.push(self.id);
        out.extend_from_slice(&self.payload);
    }
}

// ---------------------------------------------------------------------------------------------
// Streaming parser

/// How long a started frame may stay incomplete. The dongle delivers a frame in one or two USB
/// packets (1 ms apart), so a frame still incomplete after 50 ms has lost its tail, or its "header"
/// was garbage; waiting longer would only hold back the frames behind it.
pub const DEFAULT_TIMEOUT_NS: Nanos = 50_000_000;

/// Largest payload accepted as plausible. The biggest message this link carries is a scan response
/// (11 bytes + at most 31 bytes of advertising data = 42); attribute values are at most 22 bytes
/// (+ 5); commands we send are smaller still. 64 leaves margin while bounding how many good bytes a
/// false header can swallow. (The accepted first bytes already keep the length ≤ 255.)
pub const DEFAULT_MAX_PAYLOAD: usize = 64;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParserConfig {
    /// A frame whose first byte arrived more than this long ago and is still incomplete is dropped.
    pub timeout_ns: Nanos,
    /// Headers declaring a longer payload are treated as garbage (capped at [`MAX_PAYLOAD_LEN`]).
    pub max_payload: usize,
}

impl Default for ParserConfig {
    fn default() -> Self {
        ParserConfig { timeout_ns: DEFAULT_TIMEOUT_NS, max_payload: DEFAULT_MAX_PAYLOAD }
    }
}

/// Link-health counters. Every byte pushed ends up in exactly one place: in a frame
/// (`HEADER_LEN + payload` each), in `bytes_dropped`, or still in [`Parser::buffered`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ParserStats {
    /// Frames delivered.
    pub frames: u64,
    /// Bytes discarded, while resynchronising or by a timeout.
    pub bytes_dropped: u64,
    /// Times the parser lost framing and scanned for a header (one per run of skipped bytes).
    pub resyncs: u64,
    /// Half-received frames discarded because they went stale.
    pub timeouts: u64,
}

/// What the bytes at the read position look like.
enum Header {
    /// Plausible header declaring this payload length.
    Frame(usize),
    /// Could still become a plausible header; need more bytes to tell.
    Partial,
    /// Cannot start a frame.
    Garbage,
}

/// Resynchronising BGAPI stream parser. Feed it whatever the serial port returns with
/// [`push`](Parser::push); take frames with [`next_frame`](Parser::next_frame) or
/// [`frames`](Parser::frames). Frames are extracted as bytes arrive, so only one incomplete frame
/// (at most `HEADER_LEN + max_payload - 1` bytes) is ever held back.
#[derive(Debug, Clone)]
pub struct Parser {
    config: ParserConfig,
    stats: ParserStats,
    /// Unparsed bytes; `buf[head..]` is still to be examined.
    buf: Vec<u8>,
    head: usize,
    /// `(index into buf, arrival time)` of each push's first byte, ascending: the arrival time of any
    /// buffered byte is that of the last mark at or before it.
    arrivals: VecDeque<(usize, Nanos)>,
    ready: VecDeque<Frame>,
    /// Inside a run of skipped bytes (so one garbage run counts as one resync).
    resyncing: bool,
}

impl Default for Parser {
    fn default() -> Self {
        Parser::new()
    }
}

impl Parser {
    pub fn new() -> Parser {
        Parser::with_config(ParserConfig::default())
    }

    pub fn with_config(config: ParserConfig) -> Parser {
        let config = ParserConfig { max_payload: config.max_payload.min(MAX_PAYLOAD_LEN), ..config };
        Parser {
            config,
            stats: ParserStats::default(),
            buf: Vec::new(),
            head: 0,
            arrivals: VecDeque::new(),
            ready: VecDeque::new(),
            resyncing: false,
        }
    }

    pub fn config(&self) -> ParserConfig {
        self.config
    }

    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Bytes held back as the start of a frame not yet complete.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.head
    }

    /// Adds bytes that arrived at `now_ns` and extracts every frame they complete. A stale half
    /// frame is expired first, so the new bytes are not glued onto it. `now_ns` should not go
    /// backwards (if it does, nothing times out until it has caught up).
    pub fn push(&mut self, bytes: &[u8], now_ns: Nanos) {
        self.expire(now_ns);
        if bytes.is_empty() {
            return;
        }
        self.arrivals.push_back((self.buf.len(), now_ns));
        self.buf.extend_from_slice(bytes);
        self.scan(None);
        self.compact();
    }

    /// Applies the timeout without new bytes; call it when a read returns nothing, so a frame
    /// swallowed by a false header is released even while the line is quiet. Returns whether a
    /// half frame was discarded.
    ///
    /// What goes: the stale frame's first byte (its header was false, or its tail was lost), then
    /// everything behind it that is not a complete frame and is as stale. A complete frame found
    /// behind a false header is still delivered.
    pub fn expire(&mut self, now_ns: Nanos) -> bool {
        if self.buffered() == 0 || !self.is_stale(self.head, now_ns) {
            return false;
        }
        self.stats.timeouts += 1;
        self.skip_byte(false);
        self.scan(Some(now_ns));
        // The timeout accounts for what it discarded; garbage after it is a fresh resync.
        self.resyncing = false;
        self.compact();
        true
    }

    pub fn next_frame(&mut self) -> Option<Frame> {
        self.ready.pop_front()
    }

    /// Every frame extracted so far, oldest first.
    pub fn frames(&mut self) -> std::collections::vec_deque::Drain<'_, Frame> {
        self.ready.drain(..)
    }

    fn check_header(&self, bytes: &[u8]) -> Header {
        let Some(&b0) = bytes.first() else { return Header::Partial };
        if !matches!(b0, 0x00 | 0x80 | 0x08 | 0x88) {
            return Header::Garbage;
        }
        let Some(&b1) = bytes.get(1) else { return Header::Partial };
        let len = (usize::from(b0 & 0x07) << 8) | usize::from(b1);
        if len > self.config.max_payload {
            return Header::Garbage;
        }
        match bytes.get(2) {
            None => Header::Partial,
            Some(&class) if class > MAX_CLASS => Header::Garbage,
            Some(_) => Header::Frame(len),
        }
    }

    /// Extracts frames from `buf[head..]` until only an incomplete frame is left. With `expiring`
    /// set (the time of a timeout), incomplete frames that are stale too are skipped instead.
    fn scan(&mut self, expiring: Option<Nanos>) {
        while self.head < self.buf.len() {
            let rest = &self.buf[self.head..];
            match self.check_header(rest) {
                Header::Frame(len) if rest.len() >= HEADER_LEN + len => {
                    let frame = Frame {
                        kind: Kind::from_byte0(rest[0]),
                        class: rest[2],
                        id: rest[3],
                        payload: rest[HEADER_LEN..HEADER_LEN + len].to_vec(),
                    };
                    self.ready.push_back(frame);
                    self.stats.frames += 1;
                    self.head += HEADER_LEN + len;
                    self.resyncing = false;
                }
                Header::Frame(_) | Header::Partial => match expiring {
                    Some(now) if self.is_stale(self.head, now) => self.skip_byte(false),
                    _ => break,
                },
                Header::Garbage => self.skip_byte(expiring.is_none()),
            }
        }
    }

    fn skip_byte(&mut self, counts_as_resync: bool) {
        if counts_as_resync && !self.resyncing {
            self.stats.resyncs += 1;
            self.resyncing = true;
        }
        self.head += 1;
        self.stats.bytes_dropped += 1;
    }

    fn arrival(&self, index: usize) -> Nanos {
        let after = self.arrivals.partition_point(|&(at, _)| at <= index);
        after.checked_sub(1).and_then(|i| self.arrivals.get(i)).map_or(0, |&(_, t)| t)
    }

    fn is_stale(&self, index: usize, now: Nanos) -> bool {
        now.saturating_sub(self.arrival(index)) > self.config.timeout_ns
    }

    /// Forgets consumed bytes. After a scan at most one incomplete frame is left, so this moves
    /// only a few bytes however large the push was.
    fn compact(&mut self) {
        if self.head == 0 {
            return;
        }
        while self.arrivals.len() > 1 && self.arrivals[1].0 <= self.head {
            self.arrivals.pop_front();
        }
        for mark in &mut self.arrivals {
            mark.0 = mark.0.saturating_sub(self.head);
        }
        self.buf.drain(..self.head);
        self.head = 0;
        if self.buf.is_empty() {
            self.arrivals.clear();
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Typed messages

/// Why a frame is not the message its class and id say.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Not a message this codec knows (the driver should ignore it: the dongle sends others, e.g.
    /// the system boot event).
    #[error("unknown {kind:?} {class}.{id}")]
    Unknown { kind: Kind, class: u8, id: u8 },
    #[error("{message}: payload of {len} bytes is too short")]
    Short { message: &'static str, len: usize },
    #[error("{message}: {extra} bytes after the last field")]
    Trailing { message: &'static str, extra: usize },
    /// In every message here the `uint8array` is the last field, so its length byte must match the
    /// rest of the payload exactly.
    #[error("{message}: uint8array declares {declared} bytes but {available} follow")]
    ArrayLength { message: &'static str, declared: usize, available: usize },
}

// (class, id) of each message. Responses share their command's.
const GAP_DISCOVER: (u8, u8) = (6, 2);
const GAP_CONNECT_DIRECT: (u8, u8) = (6, 3);
const GAP_END_PROCEDURE: (u8, u8) = (6, 4);
const CONNECTION_DISCONNECT: (u8, u8) = (3, 0);
const ATT_READ_BY_HANDLE: (u8, u8) = (4, 4);
const ATT_WRITE: (u8, u8) = (4, 5);
const EVT_GAP_SCAN_RESPONSE: (u8, u8) = (6, 0);
const EVT_CONNECTION_STATUS: (u8, u8) = (3, 0);
const EVT_CONNECTION_DISCONNECTED: (u8, u8) = (3, 4);
const EVT_ATT_PROCEDURE_COMPLETED: (u8, u8) = (4, 1);
const EVT_ATT_ATTRIBUTE_VALUE: (u8, u8) = (4, 5);

/// `GapDiscover` mode that finds every advertiser (the Myo advertises as general discoverable).
pub const DISCOVER_GENERIC: u8 = 1;

/// `AttAttributeValue::att_type`: the value answers a read by handle.
pub const ATT_TYPE_READ: u8 = 0;
/// `AttAttributeValue::att_type`: the value is a notification.
pub const ATT_TYPE_NOTIFY: u8 = 1;

/// `ConnectionStatus::flags` bit: the link is up.
pub const FLAG_CONNECTED: u8 = 0x01;
/// `ConnectionStatus::flags` bit: the link is encrypted.
pub const FLAG_ENCRYPTED: u8 = 0x02;
/// `ConnectionStatus::flags` bit: a new connection has just been made.
pub const FLAG_COMPLETED: u8 = 0x04;
/// `ConnectionStatus::flags` bit: connection parameters changed.
pub const FLAG_PARAMETERS_CHANGED: u8 = 0x08;

/// Host → dongle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// Stops scanning or connecting (answers 0x0181 "wrong state" when nothing runs: harmless).
    GapEndProcedure,
    GapDiscover {
        mode: u8,
    },
    /// Intervals in 1.25 ms units, supervision timeout in 10 ms units.
    GapConnectDirect {
        addr: BdAddr,
        addr_type: u8,
        interval_min: u16,
        interval_max: u16,
        timeout: u16,
        latency: u16,
    },
    ConnectionDisconnect {
        connection: u8,
    },
    /// The value comes back as [`Event::AttAttributeValue`] with [`ATT_TYPE_READ`].
    AttReadByHandle {
        connection: u8,
        handle: u16,
    },
    /// Completion comes back as [`Event::AttProcedureCompleted`]; at most 255 bytes of `data`.
    AttWrite {
        connection: u8,
        handle: u16,
        data: Vec<u8>,
    },
}

impl Command {
    /// The class and id this command and its response share.
    pub fn class_id(&self) -> (u8, u8) {
        match self {
            Command::GapEndProcedure => GAP_END_PROCEDURE,
            Command::GapDiscover { .. } => GAP_DISCOVER,
            Command::GapConnectDirect { .. } => GAP_CONNECT_DIRECT,
            Command::ConnectionDisconnect { .. } => CONNECTION_DISCONNECT,
            Command::AttReadByHandle { .. } => ATT_READ_BY_HANDLE,
            Command::AttWrite { .. } => ATT_WRITE,
        }
    }

    /// # Panics
    /// If an `AttWrite` carries more than 255 bytes (a `uint8array` cannot say so).
    pub fn to_frame(&self) -> Frame {
        let mut p = Vec::new();
        match self {
            Command::GapEndProcedure => {}
            Command::GapDiscover { mode } => p.push(*mode),
            Command::GapConnectDirect { addr, addr_type, interval_min, interval_max, timeout, latency } => {
                p.extend_from_slice(&addr.0);
                p.push(*addr_type);
                for v in [interval_min, interval_max, timeout, latency] {
                    p.extend_from_slice(&v.to_le_bytes());
                }
            }
            Command::ConnectionDisconnect { connection } => p.push(*connection),
            Command::AttReadByHandle { connection, handle } => {
                p.push(*connection);
                p.extend_from_slice(&handle.to_le_bytes());
            }
            Command::AttWrite { connection, handle, data } => {
                p.push(*connection);
                p.extend_from_slice(&handle.to_le_bytes());
                put_array(&mut p, data);
            }
        }
        let (class, id) = self.class_id();
        Frame::new(Kind::Command, class, id, p)
    }

    /// What the simulated dongle does with the bytes the driver wrote.
    pub fn from_frame(frame: &Frame) -> Result<Command, DecodeError> {
        let reader = |message| Reader::new(message, &frame.payload);
        if frame.kind != Kind::Command {
            return Err(unknown(frame));
        }
        match (frame.class, frame.id) {
            GAP_END_PROCEDURE => reader("gap end procedure").finish(Command::GapEndProcedure),
            GAP_DISCOVER => {
                let mut r = reader("gap discover");
                let cmd = Command::GapDiscover { mode: r.u8()? };
                r.finish(cmd)
            }
            GAP_CONNECT_DIRECT => {
                let mut r = reader("gap connect direct");
                let cmd = Command::GapConnectDirect {
                    addr: r.addr()?,
                    addr_type: r.u8()?,
                    interval_min: r.u16()?,
                    interval_max: r.u16()?,
                    timeout: r.u16()?,
                    latency: r.u16()?,
                };
                r.finish(cmd)
            }
            CONNECTION_DISCONNECT => {
                let mut r = reader("connection disconnect");
                let cmd = Command::ConnectionDisconnect { connection: r.u8()? };
                r.finish(cmd)
            }
            ATT_READ_BY_HANDLE => {
                let mut r = reader("attclient read by handle");
                let cmd = Command::AttReadByHandle { connection: r.u8()?, handle: r.u16()? };
                r.finish(cmd)
            }
            ATT_WRITE => {
                let mut r = reader("attclient attribute write");
                let cmd = Command::AttWrite { connection: r.u8()?, handle: r.u16()?, data: r.array()? };
                r.finish(cmd)
            }
            _ => Err(unknown(frame)),
        }
    }
}

/// Dongle → host, one per command, same class and id. `result` 0 is success; other values are
/// BGAPI error codes. Field order is the dongle's: the connection-scoped commands answer
/// `connection, result`, connect answers `result, connection`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Response {
    GapEndProcedure { result: u16 },
    GapDiscover { result: u16 },
    GapConnectDirect { result: u16, connection: u8 },
    ConnectionDisconnect { connection: u8, result: u16 },
    AttReadByHandle { connection: u8, result: u16 },
    AttWrite { connection: u8, result: u16 },
}

impl Response {
    pub fn class_id(&self) -> (u8, u8) {
        match self {
            Response::GapEndProcedure { .. } => GAP_END_PROCEDURE,
            Response::GapDiscover { .. } => GAP_DISCOVER,
            Response::GapConnectDirect { .. } => GAP_CONNECT_DIRECT,
            Response::ConnectionDisconnect { .. } => CONNECTION_DISCONNECT,
            Response::AttReadByHandle { .. } => ATT_READ_BY_HANDLE,
            Response::AttWrite { .. } => ATT_WRITE,
        }
    }

    /// Whether this is the answer to `command` (every command gets exactly one).
    pub fn answers(&self, command: &Command) -> bool {
        self.class_id() == command.class_id()
    }

    pub fn result(&self) -> u16 {
        match *self {
            Response::GapEndProcedure { result }
            | Response::GapDiscover { result }
            | Response::GapConnectDirect { result, .. }
            | Response::ConnectionDisconnect { result, .. }
            | Response::AttReadByHandle { result, .. }
            | Response::AttWrite { result, .. } => result,
        }
    }

    pub fn to_frame(&self) -> Frame {
        let mut p = Vec::new();
        match *self {
            Response::GapEndProcedure { result } | Response::GapDiscover { result } => {
                p.extend_from_slice(&result.to_le_bytes())
            }
            Response::GapConnectDirect { result, connection } => {
                p.extend_from_slice(&result.to_le_bytes());
                p.push(connection);
            }
            Response::ConnectionDisconnect { connection, result }
            | Response::AttReadByHandle { connection, result }
            | Response::AttWrite { connection, result } => {
                p.push(connection);
                p.extend_from_slice(&result.to_le_bytes());
            }
        }
        let (class, id) = self.class_id();
        Frame::new(Kind::Command, class, id, p)
    }

    pub fn from_frame(frame: &Frame) -> Result<Response, DecodeError> {
        let reader = |message| Reader::new(message, &frame.payload);
        if frame.kind != Kind::Command {
            return Err(unknown(frame));
        }
        match (frame.class, frame.id) {
            GAP_END_PROCEDURE => {
                let mut r = reader("gap end procedure response");
                let rsp = Response::GapEndProcedure { result: r.u16()? };
                r.finish(rsp)
            }
            GAP_DISCOVER => {
                let mut r = reader("gap discover response");
                let rsp = Response::GapDiscover { result: r.u16()? };
                r.finish(rsp)
            }
            GAP_CONNECT_DIRECT => {
                let mut r = reader("gap connect direct response");
                let rsp = Response::GapConnectDirect { result: r.u16()?, connection: r.u8()? };
                r.finish(rsp)
            }
            CONNECTION_DISCONNECT => {
                let mut r = reader("connection disconnect response");
                let rsp = Response::ConnectionDisconnect { connection: r.u8()?, result: r.u16()? };
                r.finish(rsp)
            }
            ATT_READ_BY_HANDLE => {
                let mut r = reader("attclient read by handle response");
                let rsp = Response::AttReadByHandle { connection: r.u8()?, result: r.u16()? };
                r.finish(rsp)
            }
            ATT_WRITE => {
                let mut r = reader("attclient attribute write response");
                let rsp = Response::AttWrite { connection: r.u8()?, result: r.u16()? };
                r.finish(rsp)
            }
            _ => Err(unknown(frame)),
        }
    }
}

/// Dongle → host, at any time (also between a command and its response).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// `data` is the advertising or scan-response payload; see [`is_myo`].
    GapScanResponse {
        rssi: i8,
        packet_type: u8,
        sender: BdAddr,
        address_type: u8,
        bond: u8,
        data: Vec<u8>,
    },
    /// `flags` are the `FLAG_*` bits; interval in 1.25 ms units, timeout in 10 ms units.
    ConnectionStatus {
        connection: u8,
        flags: u8,
        address: BdAddr,
        address_type: u8,
        interval: u16,
        timeout: u16,
        latency: u16,
        bonding: u8,
    },
    ConnectionDisconnected {
        connection: u8,
        reason: u16,
    },
    /// An attribute write (or other procedure) finished; the next write may go.
    AttProcedureCompleted {
        connection: u8,
        result: u16,
        handle: u16,
    },
    /// A read result ([`ATT_TYPE_READ`]) or a notification ([`ATT_TYPE_NOTIFY`]); at most 255 bytes.
    AttAttributeValue {
        connection: u8,
        handle: u16,
        att_type: u8,
        value: Vec<u8>,
    },
}

impl Event {
    pub fn class_id(&self) -> (u8, u8) {
        match self {
            Event::GapScanResponse { .. } => EVT_GAP_SCAN_RESPONSE,
            Event::ConnectionStatus { .. } => EVT_CONNECTION_STATUS,
            Event::ConnectionDisconnected { .. } => EVT_CONNECTION_DISCONNECTED,
            Event::AttProcedureCompleted { .. } => EVT_ATT_PROCEDURE_COMPLETED,
            Event::AttAttributeValue { .. } => EVT_ATT_ATTRIBUTE_VALUE,
        }
    }

    /// # Panics
    /// If `data` or `value` is longer than 255 bytes (a `uint8array` cannot say so).
    pub fn to_frame(&self) -> Frame {
        let mut p = Vec::new();
        match self {
            Event::GapScanResponse { rssi, packet_type, sender, address_type, bond, data } => {
                p.push(*rssi as u8);
                p.push(*packet_type);
                p.extend_from_slice(&sender.0);
                p.push(*address_type);
                p.push(*bond);
                put_array(&mut p, data);
            }
            Event::ConnectionStatus {
                connection,
                flags,
                address,
                address_type,
                interval,
                timeout,
                latency,
                bonding,
            } => {
                p.push(*connection);
                p.push(*flags);
                p.extend_from_slice(&address.0);
                p.push(*address_type);
                for v in [interval, timeout, latency] {
                    p.extend_from_slice(&v.to_le_bytes());
                }
                p.push(*bonding);
            }
            Event::ConnectionDisconnected { connection, reason } => {
                p.push(*connection);
                p.extend_from_slice(&reason.to_le_bytes());
            }
            Event::AttProcedureCompleted { connection, result, handle } => {
                p.push(*connection);
                p.extend_from_slice(&result.to_le_bytes());
                p.extend_from_slice(&handle.to_le_bytes());
            }
            Event::AttAttributeValue { connection, handle, att_type, value } => {
                p.push(*connection);
                p.extend_from_slice(&handle.to_le_bytes());
                p.push(*att_type);
                put_array(&mut p, value);
            }
        }
        let (class, id) = self.class_id();
        Frame::new(Kind::Event, class, id, p)
    }

    pub fn from_frame(frame: &Frame) -> Result<Event, DecodeError> {
        let reader = |message| Reader::new(message, &frame.payload);
        if frame.kind != Kind::Event {
            return Err(unknown(frame));
        }
        match (frame.class, frame.id) {
            EVT_GAP_SCAN_RESPONSE => {
                let mut r = reader("gap scan response");
                let evt = Event::GapScanResponse {
                    rssi: r.u8()? as i8,
                    packet_type: r.u8()?,
                    sender: r.addr()?,
                    address_type: r.u8()?,
                    bond: r.u8()?,
                    data: r.array()?,
                };
                r.finish(evt)
            }
            EVT_CONNECTION_STATUS => {
                let mut r = reader("connection status");
                let evt = Event::ConnectionStatus {
                    connection: r.u8()?,
                    flags: r.u8()?,
                    address: r.addr()?,
                    address_type: r.u8()?,
                    interval: r.u16()?,
                    timeout: r.u16()?,
                    latency: r.u16()?,
                    bonding: r.u8()?,
                };
                r.finish(evt)
            }
            EVT_CONNECTION_DISCONNECTED => {
                let mut r = reader("connection disconnected");
                let evt = Event::ConnectionDisconnected { connection: r.u8()?, reason: r.u16()? };
                r.finish(evt)
            }
            EVT_ATT_PROCEDURE_COMPLETED => {
                let mut r = reader("attclient procedure completed");
                let evt = Event::AttProcedureCompleted { connection: r.u8()?, result: r.u16()?, handle: r.u16()? };
                r.finish(evt)
            }
            EVT_ATT_ATTRIBUTE_VALUE => {
                let mut r = reader("attclient attribute value");
                let evt = Event::AttAttributeValue {
                    connection: r.u8()?,
                    handle: r.u16()?,
                    att_type: r.u8()?,
                    value: r.array()?,
                };
                r.finish(evt)
            }
            _ => Err(unknown(frame)),
        }
    }
}

/// What the host receives: the frame's kind says which.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Inbound {
    Response(Response),
    Event(Event),
}

impl Inbound {
    pub fn from_frame(frame: &Frame) -> Result<Inbound, DecodeError> {
        match frame.kind {
            Kind::Command => Response::from_frame(frame).map(Inbound::Response),
            Kind::Event => Event::from_frame(frame).map(Inbound::Event),
        }
    }
}

fn unknown(frame: &Frame) -> DecodeError {
    DecodeError::Unknown { kind: frame.kind, class: frame.class, id: frame.id }
}

fn put_array(p: &mut Vec<u8>, data: &[u8]) {
    let len = u8::try_from(data.len()).expect("BGAPI uint8array longer than 255 bytes");
    p.push(len);
    p.extend_from_slice(data);
}

/// Reads little-endian fields off a payload, naming the message in its errors.
struct Reader<'a> {
    message: &'static str,
    payload_len: usize,
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    fn new(message: &'static str, payload: &'a [u8]) -> Reader<'a> {
        Reader { message, payload_len: payload.len(), rest: payload }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let (field, rest) = self
            .rest
            .split_first_chunk::<N>()
            .ok_or(DecodeError::Short { message: self.message, len: self.payload_len })?;
        self.rest = rest;
        Ok(*field)
    }

    fn u8(&mut self) -> Result<u8, DecodeError> {
        self.take::<1>().map(|[b]| b)
    }

    fn u16(&mut self) -> Result<u16, DecodeError> {
        self.take().map(u16::from_le_bytes)
    }

    fn addr(&mut self) -> Result<BdAddr, DecodeError> {
        self.take().map(BdAddr)
    }

    /// A `uint8array` that ends the payload.
    fn array(&mut self) -> Result<Vec<u8>, DecodeError> {
        let declared = usize::from(self.u8()?);
        if declared != self.rest.len() {
            return Err(DecodeError::ArrayLength { message: self.message, declared, available: self.rest.len() });
        }
        let data = self.rest.to_vec();
        self.rest = &[];
        Ok(data)
    }

    fn finish<T>(self, message: T) -> Result<T, DecodeError> {
        if self.rest.is_empty() {
            Ok(message)
        } else {
            Err(DecodeError::Trailing { message: self.message, extra: self.rest.len() })
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Myo armband

/// The Myo control service UUID (d5060001-a904-deb9-4748-2c7f4a124842), little-endian.
pub const MYO_SERVICE_UUID: [u8; 16] =
    [0x42, 0x48, 0x12, 0x4A, 0x7F, 0x2C, 0x48, 0x47, 0xB9, 0xDE, 0x04, 0xA9, 0x01, 0x00, 0x06, 0xD5];

/// How a Myo's advertising data ends: AD type 0x06 (incomplete list of 128-bit service UUIDs)
/// followed by [`MYO_SERVICE_UUID`].
pub const MYO_SCAN_SUFFIX: [u8; 17] =
    [0x06, 0x42, 0x48, 0x12, 0x4A, 0x7F, 0x2C, 0x48, 0x47, 0xB9, 0xDE, 0x04, 0xA9, 0x01, 0x00, 0x06, 0xD5];

/// Whether a scan response's data comes from a Myo.
pub fn is_myo(scan_data: &[u8]) -> bool {
    scan_data.ends_with(&MYO_SCAN_SUFFIX)
}

/// Connection parameters for a Myo: 7.5 ms interval (the armband needs it for 200 Hz EMG),
/// 640 ms supervision timeout, no slave latency.
pub const MYO_INTERVAL: u16 = 6;
pub const MYO_SUPERVISION_TIMEOUT: u16 = 64;
pub const MYO_LATENCY: u16 = 0;

impl Command {
    /// Connects to a Myo found by a scan, with the parameters it needs.
    pub fn connect_myo(addr: BdAddr, addr_type: u8) -> Command {
        Command::GapConnectDirect {
            addr,
            addr_type,
            interval_min: MYO_INTERVAL,
            interval_max: MYO_INTERVAL,
            timeout: MYO_SUPERVISION_TIMEOUT,
            latency: MYO_LATENCY,
        }
    }
}

/// Attribute handles. Each `*_CCCD` is the handle to write [`ENABLE_NOTIFICATIONS`] to.
pub mod handle {
    pub const DEVICE_NAME: u16 = 0x03;
    pub const BATTERY: u16 = 0x11;
    pub const BATTERY_CCCD: u16 = 0x12;
    /// 4 × u16: major, minor, patch, hardware revision (see [`super::decode_firmware`]).
    pub const FIRMWARE: u16 = 0x17;
    /// The command characteristic: `[cmd, payload_len, payload…]`.
    pub const COMMAND: u16 = 0x19;
    /// 10 × i16 at 50 Hz: quaternion /16384, accelerometer /2048 g, gyroscope /16 °/s.
    pub const IMU: u16 = 0x1C;
    pub const IMU_CCCD: u16 = 0x1D;
    /// 8 × u16 + 1 byte at 50 Hz (see [`super::decode_emg50`]).
    pub const EMG50: u16 = 0x27;
    pub const EMG50_CCCD: u16 = 0x28;
    /// The four EMG characteristics, notified round-robin, two samples each (see [`super::decode_emg`]).
    pub const EMG: [u16; 4] = [0x2B, 0x2E, 0x31, 0x34];
    pub const EMG_CCCD: [u16; 4] = [0x2C, 0x2F, 0x32, 0x35];
}

/// Written to a CCCD to enable notifications.
pub const ENABLE_NOTIFICATIONS: [u8; 2] = [0x01, 0x00];

/// Whether a notification on `h` carries 200 Hz EMG.
pub fn is_emg_handle(h: u16) -> bool {
    handle::EMG.contains(&h)
}

/// The Myo's EMG stream setting, as its set-mode command byte. (Not the session profile's
/// `config::profile::EmgMode`, which says what the session records.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum EmgMode {
    Off = 0x00,
    /// Filtered and rectified, 50 Hz, on [`handle::EMG50`].
    Rectified50Hz = 0x01,
    /// Filtered, 200 Hz, on [`handle::EMG`].
    Filtered200Hz = 0x02,
    /// Unfiltered, 200 Hz, on [`handle::EMG`].
    Raw200Hz = 0x03,
}

impl EmgMode {
    /// The CCCDs to enable before setting this mode.
    pub fn cccds(self) -> &'static [u16] {
        match self {
            EmgMode::Off => &[],
            EmgMode::Rectified50Hz => &[handle::EMG50_CCCD],
            EmgMode::Filtered200Hz | EmgMode::Raw200Hz => &handle::EMG_CCCD,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ImuMode {
    Off = 0,
    /// Orientation, accelerometer and gyroscope on [`handle::IMU`].
    Data = 1,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ClassifierMode {
    Off = 0,
    On = 1,
}

/// Vibration lengths of the Myo's motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Vibration {
    None = 0,
    Short = 1,
    Medium = 2,
    Long = 3,
}

/// Command-characteristic payload: set the streams.
pub fn set_mode(emg: EmgMode, imu: ImuMode, classifier: ClassifierMode) -> [u8; 5] {
    [0x01, 3, emg as u8, imu as u8, classifier as u8]
}

/// Command-characteristic payload: buzz the motor (the haptic cue).
pub fn vibrate(v: Vibration) -> [u8; 3] {
    [0x03, 1, v as u8]
}

/// Command-characteristic payload: stay awake (without it the link drops after about 30 s).
pub fn never_sleep() -> [u8; 3] {
    [0x09, 1, 0x01]
}

/// Two consecutive 8-channel samples from a 200 Hz EMG notification, oldest first.
pub fn decode_emg(value: &[u8]) -> Option<[[i8; 8]; 2]> {
    let bytes: &[u8; 16] = value.try_into().ok()?;
    Some(std::array::from_fn(|s| std::array::from_fn(|c| bytes[s * 8 + c] as i8)))
}

/// The 8 channels of a 50 Hz rectified notification (its 17th byte is not EMG and is ignored).
pub fn decode_emg50(value: &[u8]) -> Option<[u16; 8]> {
    let bytes: &[u8; 17] = value.try_into().ok()?;
    Some(std::array::from_fn(|c| u16::from_le_bytes([bytes[2 * c], bytes[2 * c + 1]])))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Firmware {
    pub major: u16,
    pub minor: u16,
    pub patch: u16,
    pub hardware: u16,
}

impl fmt::Display for Firmware {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}.{} (hardware rev {})", self.major, self.minor, self.patch, self.hardware)
    }
}

/// The firmware characteristic's value (read from [`handle::FIRMWARE`]).
pub fn decode_firmware(value: &[u8]) -> Option<Firmware> {
    let b: &[u8; 8] = value.try_into().ok()?;
    let word = |i: usize| u16::from_le_bytes([b[2 * i], b[2 * i + 1]]);
    Some(Firmware { major: word(0), minor: word(1), patch: word(2), hardware: word(3) })
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    const CC: u8 = 0xCC;
    const MS: Nanos = 1_000_000;

    /// "00 09 04 05" → bytes, so the worked frames read as in the notes.
    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace().map(|b| u8::from_str_radix(b, 16).unwrap()).collect()
    }

    fn parse_all(bytes: &[u8]) -> (Vec<Frame>, ParserStats) {
        let mut p = Parser::new();
        p.push(bytes, 0);
        (p.frames().collect(), p.stats())
    }

    /// Encodes, checks the bytes, parses them back as a single frame.
    fn round_trip(frame: &Frame, wire: &[u8]) {
        assert_eq!(frame.encode(), wire);
        let (frames, stats) = parse_all(wire);
        assert_eq!(frames, std::slice::from_ref(frame));
        assert_eq!(stats, ParserStats { frames: 1, ..ParserStats::default() });
    }

    #[test]
    fn raw_mode_command_write_matches_the_worked_frame() {
        let cmd = Command::AttWrite {
            connection: CC,
            handle: handle::COMMAND,
            data: set_mode(EmgMode::Raw200Hz, ImuMode::Data, ClassifierMode::Off).to_vec(),
        };
        let wire = hex("00 09 04 05 CC 19 00 05 01 03 03 01 00");
        round_trip(&cmd.to_frame(), &wire);
        assert_eq!(Command::from_frame(&cmd.to_frame()), Ok(cmd));
    }

    #[test]
    fn subscribe_emg0_and_its_response_and_completion_match_the_worked_frames() {
        let cmd =
            Command::AttWrite { connection: CC, handle: handle::EMG_CCCD[0], data: ENABLE_NOTIFICATIONS.to_vec() };
        round_trip(&cmd.to_frame(), &hex("00 06 04 05 CC 2C 00 02 01 00"));

        let rsp = Response::AttWrite { connection: CC, result: 0 };
        let done = Event::AttProcedureCompleted { connection: CC, result: 0, handle: 0x2C };
        let wire = hex("00 03 04 05 CC 00 00 80 05 04 01 CC 00 00 2C 00");
        assert_eq!([rsp.to_frame().encode(), done.to_frame().encode()].concat(), wire);
        let (frames, _) = parse_all(&wire);
        let inbound: Vec<_> = frames.iter().map(|f| Inbound::from_frame(f).unwrap()).collect();
        assert_eq!(inbound, [Inbound::Response(rsp), Inbound::Event(done)]);
        assert!(rsp.answers(&cmd));
        assert_eq!(rsp.result(), 0);
    }

    #[test]
    fn emg_notification_decodes_to_two_known_samples() {
        let data = hex("01 FF 7F 80 00 10 F0 05 FE 02 81 7E 40 C0 00 FF");
        let wire = [hex("80 15 04 05 CC 2B 00 01 10"), data.clone()].concat();
        let evt = Event::AttAttributeValue { connection: CC, handle: 0x2B, att_type: ATT_TYPE_NOTIFY, value: data };
        round_trip(&evt.to_frame(), &wire);
        let Event::AttAttributeValue { handle, value, .. } = Event::from_frame(&evt.to_frame()).unwrap() else {
            panic!("not an attribute value")
        };
        assert!(is_emg_handle(handle));
        assert_eq!(decode_emg(&value), Some([[1, -1, 127, -128, 0, 16, -16, 5], [-2, 2, -127, 126, 64, -64, 0, -1]]));
        assert_eq!(decode_emg(&value[..15]), None);
    }

    #[test]
    fn emg50_notification_decodes_eight_channels() {
        let data = hex("01 00 FF 00 00 01 34 12 FF FF 00 00 10 00 00 80 07");
        let wire = [hex("80 16 04 05 CC 27 00 01 11"), data.clone()].concat();
        let evt = Event::AttAttributeValue { connection: CC, handle: handle::EMG50, att_type: 1, value: data.clone() };
        round_trip(&evt.to_frame(), &wire);
        assert_eq!(decode_emg50(&data), Some([1, 255, 256, 0x1234, 0xFFFF, 0, 16, 0x8000]));
        assert_eq!(decode_emg50(&data[..16]), None);
        assert!(!is_emg_handle(handle::EMG50));
    }

    #[test]
    fn imu_notification_frames() {
        let data: Vec<u8> = (0..20).collect();
        let wire = [hex("80 19 04 05 CC 1C 00 01 14"), data.clone()].concat();
        let evt = Event::AttAttributeValue { connection: CC, handle: handle::IMU, att_type: 1, value: data };
        round_trip(&evt.to_frame(), &wire);
    }

    #[test]
    fn firmware_read_result_decodes() {
        let data = hex("01 00 05 00 B2 07 02 00");
        let wire = [hex("80 0D 04 05 CC 17 00 00 08"), data.clone()].concat();
        let evt =
            Event::AttAttributeValue { connection: CC, handle: handle::FIRMWARE, att_type: ATT_TYPE_READ, value: data };
        round_trip(&evt.to_frame(), &wire);
        let fw = decode_firmware(&hex("01 00 05 00 B2 07 02 00")).unwrap();
        assert_eq!(fw, Firmware { major: 1, minor: 5, patch: 1970, hardware: 2 });
        assert_eq!(fw.to_string(), "1.5.1970 (hardware rev 2)");
        assert_eq!(decode_firmware(&[0; 7]), None);
    }

    #[test]
    fn myo_command_payloads() {
        assert_eq!(set_mode(EmgMode::Rectified50Hz, ImuMode::Off, ClassifierMode::On), [1, 3, 1, 0, 1]);
        assert_eq!(set_mode(EmgMode::Filtered200Hz, ImuMode::Off, ClassifierMode::Off), [1, 3, 2, 0, 0]);
        assert_eq!(vibrate(Vibration::Medium), [3, 1, 2]);
        assert_eq!(never_sleep(), [9, 1, 1]);
        assert_eq!(EmgMode::Raw200Hz.cccds(), [0x2C, 0x2F, 0x32, 0x35]);
        assert_eq!(EmgMode::Rectified50Hz.cccds(), [0x28]);
        assert!([0x2B, 0x2E, 0x31, 0x34].into_iter().all(is_emg_handle));
        assert!(![0x2C, 0x27, 0x1C, 0x19].into_iter().any(is_emg_handle));
    }

    #[test]
    fn myo_is_recognised_by_the_end_of_its_scan_data() {
        let myo = [hex("02 01 06 11"), MYO_SCAN_SUFFIX.to_vec()].concat();
        assert!(is_myo(&myo));
        assert!(is_myo(&MYO_SCAN_SUFFIX));
        assert!(!is_myo(&myo[..myo.len() - 1]));
        assert!(!is_myo(&[]));
        assert_eq!(MYO_SCAN_SUFFIX[1..], MYO_SERVICE_UUID);
        let scan = Event::GapScanResponse {
            rssi: -60,
            packet_type: 0,
            sender: BdAddr([0x11, 0x22, 0x33, 0x44, 0x55, 0x66]),
            address_type: 0,
            bond: 0xFF,
            data: myo,
        };
        let back = Event::from_frame(&scan.to_frame()).unwrap();
        assert_eq!(back, scan);
        let Event::GapScanResponse { sender, data, rssi, .. } = back else { unreachable!() };
        assert!(is_myo(&data));
        assert_eq!(rssi, -60);
        assert_eq!(sender.to_string(), "66:55:44:33:22:11");
    }

    #[test]
    fn every_message_round_trips() {
        let addr = BdAddr([1, 2, 3, 4, 5, 6]);
        let commands = [
            Command::GapEndProcedure,
            Command::GapDiscover { mode: DISCOVER_GENERIC },
            Command::connect_myo(addr, 0),
            Command::ConnectionDisconnect { connection: 2 },
            Command::AttReadByHandle { connection: CC, handle: handle::FIRMWARE },
            Command::AttWrite { connection: CC, handle: handle::COMMAND, data: never_sleep().to_vec() },
            Command::AttWrite { connection: 0, handle: 0xFFFF, data: vec![] },
        ];
        for c in &commands {
            let f = c.to_frame();
            assert_eq!(f.kind, Kind::Command);
            assert_eq!(Command::from_frame(&f).as_ref(), Ok(c));
        }
        assert_eq!(commands[2].to_frame().encode(), hex("00 0F 06 03 01 02 03 04 05 06 00 06 00 06 00 40 00 00 00"));
        assert_eq!(commands[0].to_frame().encode(), hex("00 00 06 04"));
        assert_eq!(commands[1].to_frame().encode(), hex("00 01 06 02 01"));

        let responses = [
            Response::GapEndProcedure { result: 0x0181 },
            Response::GapDiscover { result: 0 },
            Response::GapConnectDirect { result: 0, connection: CC },
            Response::ConnectionDisconnect { connection: 1, result: 0x0186 },
            Response::AttReadByHandle { connection: CC, result: 0 },
            Response::AttWrite { connection: CC, result: 0 },
        ];
        for (r, c) in responses.iter().zip(&commands) {
            assert!(r.answers(c));
            assert_eq!(Response::from_frame(&r.to_frame()), Ok(*r));
            assert_eq!(Inbound::from_frame(&r.to_frame()), Ok(Inbound::Response(*r)));
        }
        assert_eq!(responses[2].to_frame().encode(), hex("00 03 06 03 00 00 CC"));
        assert_eq!(responses[0].result(), 0x0181);

        let events = [
            Event::ConnectionStatus {
                connection: CC,
                flags: FLAG_CONNECTED | FLAG_COMPLETED,
                address: addr,
                address_type: 0,
                interval: 6,
                timeout: 64,
                latency: 0,
                bonding: 0xFF,
            },
            Event::ConnectionDisconnected { connection: CC, reason: 0x0208 },
            Event::AttProcedureCompleted { connection: CC, result: 0, handle: 0x19 },
            Event::AttAttributeValue { connection: CC, handle: 0x11, att_type: ATT_TYPE_READ, value: vec![87] },
        ];
        for e in &events {
            assert_eq!(Event::from_frame(&e.to_frame()).as_ref(), Ok(e));
            assert_eq!(Inbound::from_frame(&e.to_frame()), Ok(Inbound::Event(e.clone())));
        }
        assert_eq!(events[0].to_frame().encode(), hex("80 10 03 00 CC 05 01 02 03 04 05 06 00 06 00 40 00 00 00 FF"));
        assert_eq!(events[1].to_frame().encode(), hex("80 03 03 04 CC 08 02"));
    }

    #[test]
    fn decoding_errors_are_typed() {
        let f = |kind, class, id, p: &str| Frame::new(kind, class, id, hex(p));
        use DecodeError::*;
        assert_eq!(
            Event::from_frame(&f(Kind::Event, 4, 5, "CC 2B")),
            Err(Short { message: "attclient attribute value", len: 2 })
        );
        assert_eq!(
            Event::from_frame(&f(Kind::Event, 4, 5, "CC 2B 00 01 03 01 02")),
            Err(ArrayLength { message: "attclient attribute value", declared: 3, available: 2 })
        );
        assert_eq!(
            Event::from_frame(&f(Kind::Event, 4, 5, "CC 2B 00 01 01 01 02")),
            Err(ArrayLength { message: "attclient attribute value", declared: 1, available: 2 })
        );
        assert_eq!(
            Response::from_frame(&f(Kind::Command, 6, 4, "00 00 00")),
            Err(Trailing { message: "gap end procedure response", extra: 1 })
        );
        assert_eq!(Inbound::from_frame(&f(Kind::Event, 0, 0, "")), Err(Unknown { kind: Kind::Event, class: 0, id: 0 }));
        // Kind matters: a response frame is not an event, an event is not a command.
        assert!(matches!(Event::from_frame(&f(Kind::Command, 4, 1, "CC 00 00 2C 00")), Err(Unknown { .. })));
        assert!(matches!(Command::from_frame(&f(Kind::Event, 4, 5, "CC 19 00 00")), Err(Unknown { .. })));
        assert!(Short { message: "x", len: 1 }.to_string().contains("too short"));
    }

    #[test]
    fn decoding_arbitrary_payloads_never_panics() {
        let mut rng = XorShift(0x5eed_0001);
        for _ in 0..20_000 {
            let kind = if rng.below(2) == 0 { Kind::Command } else { Kind::Event };
            let len = rng.below(40);
            let payload = (0..len).map(|_| rng.byte()).collect();
            let frame = Frame::new(kind, rng.below(8) as u8, rng.below(7) as u8, payload);
            // Whatever decodes must encode back to the same frame.
            if let Ok(c) = Command::from_frame(&frame) {
                assert_eq!(c.to_frame(), frame);
            }
            match Inbound::from_frame(&frame) {
                Ok(Inbound::Response(r)) => assert_eq!(r.to_frame(), frame),
                Ok(Inbound::Event(e)) => assert_eq!(e.to_frame(), frame),
                Err(_) => {}
            }
        }
    }

    #[test]
    fn frame_split_into_single_byte_pushes_is_reassembled() {
        let frames: Vec<Frame> = (0..3)
            .map(|i| {
                let evt = Event::AttAttributeValue {
                    connection: CC,
                    handle: handle::EMG[i],
                    att_type: 1,
                    value: vec![i as u8; 16],
                };
                evt.to_frame()
            })
            .collect();
        let wire: Vec<u8> = frames.iter().flat_map(Frame::encode).collect();
        let mut p = Parser::new();
        let mut got = Vec::new();
        for (i, b) in wire.iter().enumerate() {
            p.push(&[*b], i as Nanos * 100_000); // 0.1 ms apart: 2.5 ms per frame, well inside the timeout
            got.extend(p.next_frame());
        }
        assert_eq!(got, frames);
        assert_eq!(p.stats(), ParserStats { frames: 3, ..ParserStats::default() });
        assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn half_frame_times_out_and_the_next_frame_survives() {
        let frame = Event::AttProcedureCompleted { connection: CC, result: 0, handle: 0x2C }.to_frame();
        let wire = frame.encode();
        let mut p = Parser::new();
        p.push(&wire[..5], 0);
        assert_eq!(p.buffered(), 5);
        // Exactly at the timeout the frame may still complete…
        assert!(!p.expire(DEFAULT_TIMEOUT_NS));
        // …past it, the half frame goes before the new bytes are looked at.
        p.push(&wire, DEFAULT_TIMEOUT_NS + 1);
        assert_eq!(p.frames().collect::<Vec<_>>(), [frame]);
        assert_eq!(p.stats(), ParserStats { frames: 1, bytes_dropped: 5, resyncs: 0, timeouts: 1 });
        assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn timeout_runs_from_the_first_byte_of_the_frame() {
        let wire = Response::AttWrite { connection: CC, result: 0 }.to_frame().encode();
        let mut p = Parser::new();
        p.push(&wire[..2], 0);
        p.push(&wire[2..4], 40 * MS); // still within 50 ms of the first byte
        p.push(&wire[4..6], 51 * MS); // stale: the half frame goes, so `CC 00` is looked at afresh
        assert_eq!(p.next_frame(), None);
        // 4 bytes to the timeout, then `CC` skipped as garbage; `00` may start the next frame.
        assert_eq!(p.stats(), ParserStats { frames: 0, bytes_dropped: 5, resyncs: 1, timeouts: 1 });
        assert_eq!(p.buffered(), 1);
    }

    #[test]
    fn frame_swallowed_by_a_false_header_is_released_by_the_timeout() {
        // `00 40 04 05` looks like a header declaring 64 bytes; the real response behind it would
        // wait forever on a quiet line without the timeout.
        let rsp = Response::AttReadByHandle { connection: CC, result: 0 }.to_frame();
        let mut p = Parser::new();
        p.push(&[hex("00 40 04 05"), rsp.encode()].concat(), 0);
        assert_eq!(p.next_frame(), None);
        assert!(p.expire(60 * MS));
        assert_eq!(p.next_frame(), Some(rsp));
        assert_eq!(p.stats(), ParserStats { frames: 1, bytes_dropped: 4, resyncs: 0, timeouts: 1 });
        assert_eq!(p.buffered(), 0);
    }

    #[test]
    fn garbage_before_a_frame_is_skipped_and_counted() {
        let frame = Response::GapDiscover { result: 0 }.to_frame();
        // 0x00 0xFF: valid first byte but implausible length; 0x80 0x01 0x20: class 0x20 too high.
        let garbage = hex("FF 13 00 FF 80 01 20 7E");
        let (frames, stats) = parse_all(&[garbage.clone(), frame.encode(), garbage, frame.encode()].concat());
        assert_eq!(frames, [frame.clone(), frame]);
        assert_eq!(stats, ParserStats { frames: 2, bytes_dropped: 16, resyncs: 2, timeouts: 0 });
    }

    #[test]
    fn payload_cap_is_configurable() {
        // (0xFF filler, so the skipped payload holds no header of its own)
        let big = Frame::new(Kind::Event, 4, 5, vec![0xFF; 100]);
        let (frames, stats) = parse_all(&big.encode());
        assert!(frames.is_empty());
        assert_eq!(stats.bytes_dropped, 104);
        let mut p = Parser::with_config(ParserConfig { max_payload: 255, ..ParserConfig::default() });
        p.push(&big.encode(), 0);
        assert_eq!(p.next_frame(), Some(big));
    }

    /// xorshift64*: deterministic and good enough to shuffle test streams.
    struct XorShift(u64);

    impl XorShift {
        fn next_u64(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next_u64() % n as u64) as usize
        }
        fn byte(&mut self) -> u8 {
            (self.next_u64() >> 56) as u8
        }
    }

    fn random_frame(rng: &mut XorShift) -> Frame {
        if rng.below(2) == 0 {
            let value = (0..16).map(|_| rng.byte()).collect();
            Event::AttAttributeValue { connection: CC, handle: handle::EMG[rng.below(4)], att_type: 1, value }
                .to_frame()
        } else {
            let kind = if rng.below(2) == 0 { Kind::Command } else { Kind::Event };
            let len = rng.below(DEFAULT_MAX_PAYLOAD + 1);
            let payload = (0..len).map(|_| rng.byte()).collect();
            Frame::new(kind, rng.below(MAX_CLASS as usize + 1) as u8, rng.byte(), payload)
        }
    }

    const FIRST_BYTES: [u8; 4] = [0x00, 0x80, 0x08, 0x88];

    /// A stream of ~1 MB: valid frames, and between some of them a run of garbage.
    struct Stream {
        bytes: Vec<u8>,
        frames: Vec<Frame>,
        garbage_bytes: u64,
        garbage_runs: u64,
    }

    fn stream(rng: &mut XorShift, garbage_byte: impl Fn(&mut XorShift, usize) -> u8) -> Stream {
        let mut s = Stream { bytes: Vec::new(), frames: Vec::new(), garbage_bytes: 0, garbage_runs: 0 };
        while s.bytes.len() < 1 << 20 {
            if rng.below(3) == 0 {
                let n = 1 + rng.below(200);
                s.bytes.extend((0..n).map(|i| garbage_byte(rng, i)));
                s.garbage_bytes += n as u64;
                s.garbage_runs += 1;
            }
            let f = random_frame(rng);
            f.encode_into(&mut s.bytes);
            s.frames.push(f);
        }
        s
    }

    /// Feeds `bytes` in random chunks (empty ones too), the clock creeping forward, with an
    /// occasional pause longer than the timeout when `pauses` is set.
    fn feed(rng: &mut XorShift, bytes: &[u8], pauses: bool) -> (Vec<Frame>, Parser) {
        let mut p = Parser::new();
        let (mut at, mut now, mut got) = (0, 0, Vec::new());
        while at < bytes.len() {
            let n = rng.below(300).min(bytes.len() - at);
            now += rng.below(1_000) as Nanos;
            if pauses && rng.below(200) == 0 {
                now += 2 * DEFAULT_TIMEOUT_NS;
            }
            p.push(&bytes[at..at + n], now);
            at += n;
            if rng.below(4) == 0 {
                got.extend(p.frames());
            }
        }
        got.extend(p.frames());
        (got, p)
    }

    fn bytes_accounted(frames: &[Frame], p: &Parser) -> u64 {
        let in_frames: usize = frames.iter().map(Frame::encoded_len).sum();
        in_frames as u64 + p.stats().bytes_dropped + p.buffered() as u64
    }

    #[test]
    fn fuzz_every_frame_is_recovered_in_order_when_garbage_holds_no_header_byte() {
        let mut rng = XorShift(0x0A7E_55ED);
        let s = stream(&mut rng, |rng, _| {
            loop {
                let b = rng.byte();
                if !FIRST_BYTES.contains(&b) {
                    break b;
                }
            }
        });
        let (got, p) = feed(&mut rng, &s.bytes, false);
        assert!(got == s.frames, "recovered {} of {} frames", got.len(), s.frames.len());
        let stats = p.stats();
        assert_eq!(stats.frames, s.frames.len() as u64);
        assert_eq!(stats.bytes_dropped, s.garbage_bytes);
        assert_eq!(stats.resyncs, s.garbage_runs);
        assert_eq!(stats.timeouts, 0);
        assert_eq!(p.buffered(), 0);
        assert_eq!(bytes_accounted(&got, &p), s.bytes.len() as u64);
    }

    #[test]
    fn fuzz_random_garbage_and_pauses_never_panic_and_stats_add_up() {
        let mut rng = XorShift(0xDEAD_BEEF_0BAD_F00D);
        // Garbage may hold header bytes anywhere but at its start; a false header inside it can
        // swallow the frame behind it, so valid frames come back as a subsequence, most of them.
        let s = stream(&mut rng, |rng, i| {
            loop {
                let b = rng.byte();
                if i > 0 || !FIRST_BYTES.contains(&b) {
                    break b;
                }
            }
        });
        let (got, p) = feed(&mut rng, &s.bytes, true);
        assert_eq!(bytes_accounted(&got, &p), s.bytes.len() as u64);
        assert_eq!(p.stats().frames, got.len() as u64);
        assert!(p.stats().timeouts > 0 && p.stats().resyncs > 0);

        // Match in order: a frame not found among the next few expected ones is a false frame.
        let (mut next, mut recovered) = (0, 0);
        for f in &got {
            if let Some(skip) = s.frames[next..].iter().take(64).position(|e| e == f) {
                next += skip + 1;
                recovered += 1;
            }
        }
        let share = recovered as f64 / s.frames.len() as f64;
        assert!(share > 0.97, "recovered only {recovered} of {} frames", s.frames.len());

        // Pure noise too: nothing to recover, nothing may panic, every byte is accounted for.
        let noise: Vec<u8> = (0..1 << 20).map(|_| rng.byte()).collect();
        let (got, p) = feed(&mut rng, &noise, true);
        assert_eq!(bytes_accounted(&got, &p), noise.len() as u64);
        assert!(p.buffered() < HEADER_LEN + DEFAULT_MAX_PAYLOAD);
    }
}
