//! The dongle's byte stream back into frames: resynchronising after garbage, timing out half-received frames, never panicking.

use super::*;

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
pub(super) enum Header {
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
    pub(super) config: ParserConfig,
    pub(super) stats: ParserStats,
    /// Unparsed bytes; `buf[head..]` is still to be examined.
    pub(super) buf: Vec<u8>,
    pub(super) head: usize,
    /// `(index into buf, arrival time)` of each push's first byte, ascending: the arrival time of any
    /// buffered byte is that of the last mark at or before it.
    pub(super) arrivals: VecDeque<(usize, Nanos)>,
    pub(super) ready: VecDeque<Frame>,
    /// Inside a run of skipped bytes (so one garbage run counts as one resync).
    pub(super) resyncing: bool,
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

    pub(super) fn check_header(&self, bytes: &[u8]) -> Header {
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
    pub(super) fn scan(&mut self, expiring: Option<Nanos>) {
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

    pub(super) fn skip_byte(&mut self, counts_as_resync: bool) {
        if counts_as_resync && !self.resyncing {
            self.stats.resyncs += 1;
            self.resyncing = true;
        }
        self.head += 1;
        self.stats.bytes_dropped += 1;
    }

    pub(super) fn arrival(&self, index: usize) -> Nanos {
        let after = self.arrivals.partition_point(|&(at, _)| at <= index);
        after.checked_sub(1).and_then(|i| self.arrivals.get(i)).map_or(0, |&(_, t)| t)
    }

    pub(super) fn is_stale(&self, index: usize, now: Nanos) -> bool {
        now.saturating_sub(self.arrival(index)) > self.config.timeout_ns
    }

    /// Forgets consumed bytes. After a scan at most one incomplete frame is left, so this moves
    /// only a few bytes however large the push was.
    pub(super) fn compact(&mut self) {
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
