//! Typed messages: commands (host to dongle), responses and events (dongle to host), each with `to_frame` and `from_frame`.

use super::*;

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
pub(super) const GAP_DISCOVER: (u8, u8) = (6, 2);
pub(super) const GAP_CONNECT_DIRECT: (u8, u8) = (6, 3);
pub(super) const GAP_END_PROCEDURE: (u8, u8) = (6, 4);
pub(super) const CONNECTION_DISCONNECT: (u8, u8) = (3, 0);
pub(super) const ATT_READ_BY_HANDLE: (u8, u8) = (4, 4);
pub(super) const ATT_WRITE: (u8, u8) = (4, 5);
pub(super) const EVT_GAP_SCAN_RESPONSE: (u8, u8) = (6, 0);
pub(super) const EVT_CONNECTION_STATUS: (u8, u8) = (3, 0);
pub(super) const EVT_CONNECTION_DISCONNECTED: (u8, u8) = (3, 4);
pub(super) const EVT_ATT_PROCEDURE_COMPLETED: (u8, u8) = (4, 1);
pub(super) const EVT_ATT_ATTRIBUTE_VALUE: (u8, u8) = (4, 5);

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

pub(super) fn unknown(frame: &Frame) -> DecodeError {
    DecodeError::Unknown { kind: frame.kind, class: frame.class, id: frame.id }
}

pub(super) fn put_array(p: &mut Vec<u8>, data: &[u8]) {
    let len = u8::try_from(data.len()).expect("BGAPI uint8array longer than 255 bytes");
    p.push(len);
    p.extend_from_slice(data);
}

/// Reads little-endian fields off a payload, naming the message in its errors.
pub(super) struct Reader<'a> {
    pub(super) message: &'static str,
    pub(super) payload_len: usize,
    pub(super) rest: &'a [u8],
}

impl<'a> Reader<'a> {
    pub(super) fn new(message: &'static str, payload: &'a [u8]) -> Reader<'a> {
        Reader { message, payload_len: payload.len(), rest: payload }
    }

    pub(super) fn take<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let (field, rest) = self
            .rest
            .split_first_chunk::<N>()
            .ok_or(DecodeError::Short { message: self.message, len: self.payload_len })?;
        self.rest = rest;
        Ok(*field)
    }

    pub(super) fn u8(&mut self) -> Result<u8, DecodeError> {
        self.take::<1>().map(|[b]| b)
    }

    pub(super) fn u16(&mut self) -> Result<u16, DecodeError> {
        self.take().map(u16::from_le_bytes)
    }

    pub(super) fn addr(&mut self) -> Result<BdAddr, DecodeError> {
        self.take().map(BdAddr)
    }

    /// A `uint8array` that ends the payload.
    pub(super) fn array(&mut self) -> Result<Vec<u8>, DecodeError> {
        let declared = usize::from(self.u8()?);
        if declared != self.rest.len() {
            return Err(DecodeError::ArrayLength { message: self.message, declared, available: self.rest.len() });
        }
        let data = self.rest.to_vec();
        self.rest = &[];
        Ok(data)
    }

    pub(super) fn finish<T>(self, message: T) -> Result<T, DecodeError> {
        if self.rest.is_empty() {
            Ok(message)
        } else {
            Err(DecodeError::Trailing { message: self.message, extra: self.rest.len() })
        }
    }
}
