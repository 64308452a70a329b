//! One BGAPI message: the 4-byte header and its payload.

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
    pub(super) fn type_bit(self) -> u8 {
        match self {
            Kind::Command => 0x00,
            Kind::Event => 0x80,
        }
    }

    pub(super) fn from_byte0(b0: u8) -> Kind {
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
