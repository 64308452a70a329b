//! A simulated BLED112 dongle with a Myo in range, speaking the dongle's side of BGAPI v1: it
//! answers every command, scans, connects, serves firmware and battery reads, completes attribute
//! writes one at a time, and streams EMG notifications at 200 Hz from a sample source (the
//! simulated subject). Pure: bytes in, bytes out, time passed in; `serve` runs it on a pseudo-terminal.

use super::bgapi::{
    self, ATT_TYPE_NOTIFY, ATT_TYPE_READ, Command, Event, FLAG_COMPLETED, FLAG_CONNECTED, Frame, Kind, Parser,
    Response, handle,
};
use crate::clock::{NANOS_PER_SEC, Nanos};
use crate::vocab::BdAddr;

/// The address of the simulated armband.
pub const SIM_MYO: BdAddr = BdAddr([0x11, 0x22, 0x33, 0x44, 0x55, 0x66]);
/// Another BLE device in range, which the driver must ignore.
pub const SIM_OTHER: BdAddr = BdAddr([0xaa, 0xbb, 0xcc, 0xdd, 0xee, 0xff]);

/// 200 Hz raw EMG, one call per sample.
pub type SampleSource = Box<dyn FnMut(Nanos) -> [i8; 8] + Send>;

pub struct SimDongle {
    parser: Parser,
    source: SampleSource,
    scanning: bool,
    last_scan: Nanos,
    connect_pending: Option<Nanos>,
    connected: bool,
    subscribed: [bool; 4],
    mode: u8,
    next_sample: Option<Nanos>,
    emg_index: usize,
    /// Every command received, in order (for tests of the start-up sequence).
    pub log: Vec<Command>,
    /// Attribute writes that arrived while an earlier one was not completed yet.
    pub overlapping_writes: u32,
    write_open: bool,
    out: Vec<u8>,
}

impl SimDongle {
    pub fn new(source: SampleSource) -> Self {
        SimDongle {
            parser: Parser::new(),
            source,
            scanning: false,
            last_scan: 0,
            connect_pending: None,
            connected: false,
            subscribed: [false; 4],
            mode: 0,
            next_sample: None,
            emg_index: 0,
            log: Vec::new(),
            overlapping_writes: 0,
            write_open: false,
            out: Vec::new(),
        }
    }

    pub fn streaming(&self) -> bool {
        self.connected && self.subscribed.iter().all(|s| *s) && matches!(self.mode, 0x02 | 0x03)
    }

    fn send(&mut self, frame: Frame) {
        frame.encode_into(&mut self.out);
    }

    fn event(&mut self, e: Event) {
        let f = e.to_frame();
        self.send(f);
    }

    /// The armband walks out of range (or the battery dies): the link drops.
    pub fn drop_link(&mut self) {
        if self.connected {
            self.connected = false;
            self.subscribed = [false; 4];
            self.mode = 0;
            self.next_sample = None;
            self.event(Event::ConnectionDisconnected { connection: 0, reason: 0x0208 });
        }
    }

    /// Handles bytes from the host; returns the bytes to send back.
    pub fn receive(&mut self, bytes: &[u8], now: Nanos) -> Vec<u8> {
        self.parser.push(bytes, now);
        let frames: Vec<Frame> = self.parser.frames().collect();
        for frame in frames {
            if frame.kind != Kind::Command {
                continue;
            }
            let Ok(cmd) = Command::from_frame(&frame) else { continue };
            self.log.push(cmd.clone());
            self.command(cmd, now);
        }
        std::mem::take(&mut self.out)
    }

    fn command(&mut self, cmd: Command, now: Nanos) {
        let response = match &cmd {
            Command::GapEndProcedure => {
                let was = self.scanning || self.connect_pending.is_some();
                self.scanning = false;
                Response::GapEndProcedure { result: if was { 0 } else { 0x0181 } }
            }
            Command::GapDiscover { .. } => {
                self.scanning = true;
                self.last_scan = now;
                Response::GapDiscover { result: 0 }
            }
            Command::GapConnectDirect { addr, .. } => {
                if *addr == SIM_MYO {
                    self.connect_pending = Some(now);
                }
                Response::GapConnectDirect { result: 0, connection: 0 }
            }
            Command::ConnectionDisconnect { connection } => {
                let result = if *connection == 0 && self.connected { 0 } else { 0x0186 };
                if result == 0 {
                    self.drop_link();
                }
                Response::ConnectionDisconnect { connection: *connection, result }
            }
            Command::AttReadByHandle { connection, .. } => {
                Response::AttReadByHandle { connection: *connection, result: 0 }
            }
            Command::AttWrite { connection, .. } => {
                if self.write_open {
                    self.overlapping_writes += 1;
                }
                self.write_open = true;
                Response::AttWrite { connection: *connection, result: 0 }
            }
        };
        self.send(response.to_frame());
        // What follows the response.
        match cmd {
            Command::AttReadByHandle { connection, handle } => {
                let value = match handle {
                    handle::FIRMWARE => vec![1, 0, 5, 0, 0xb2, 0x07, 2, 0], // 1.5.1970, hardware 2
                    handle::BATTERY => vec![87],
                    _ => vec![],
                };
                self.event(Event::AttAttributeValue { connection, handle, att_type: ATT_TYPE_READ, value });
            }
            Command::AttWrite { connection, handle, data } => {
                if let Some(i) = handle::EMG_CCCD.iter().position(|h| *h == handle) {
                    self.subscribed[i] = data == bgapi::ENABLE_NOTIFICATIONS;
                }
                if handle == handle::COMMAND && data.first() == Some(&0x01) && data.len() == 5 {
                    self.mode = data[2];
                }
                self.write_open = false;
                self.event(Event::AttProcedureCompleted { connection, result: 0, handle });
            }
            _ => {}
        }
    }

    /// Periodic work at `now`: scan responses, the connection, EMG notifications.
    pub fn tick(&mut self, now: Nanos) -> Vec<u8> {
        if self.scanning && now >= self.last_scan + NANOS_PER_SEC / 10 {
            self.last_scan = now;
            let other = Event::GapScanResponse {
                rssi: -70,
                packet_type: 4,
                sender: SIM_OTHER,
                address_type: 0,
                bond: 0xff,
                data: vec![2, 1, 6],
            };
            self.event(other);
            let mut data = vec![2, 1, 6];
            data.extend_from_slice(&bgapi::MYO_SCAN_SUFFIX);
            self.event(Event::GapScanResponse {
                rssi: -50,
                packet_type: 4,
                sender: SIM_MYO,
                address_type: 0,
                bond: 0xff,
                data,
            });
        }
        if let Some(t) = self.connect_pending
            && now >= t + NANOS_PER_SEC / 50
        {
            self.connect_pending = None;
            self.connected = true;
            self.event(Event::ConnectionStatus {
                connection: 0,
                flags: FLAG_CONNECTED | FLAG_COMPLETED,
                address: SIM_MYO,
                address_type: 0,
                interval: bgapi::MYO_INTERVAL,
                timeout: bgapi::MYO_SUPERVISION_TIMEOUT,
                latency: 0,
                bonding: 0xff,
            });
        }
        if self.streaming() {
            let period = NANOS_PER_SEC / 200;
            let mut t = *self.next_sample.get_or_insert(now);
            // Two samples per notification, handles in turn, as the armband sends them.
            while t + period <= now {
                let (a, b) = ((self.source)(t), (self.source)(t + period));
                let value: Vec<u8> = a.iter().chain(b.iter()).map(|v| *v as u8).collect();
                let h = handle::EMG[self.emg_index % 4];
                self.emg_index += 1;
                self.event(Event::AttAttributeValue { connection: 0, handle: h, att_type: ATT_TYPE_NOTIFY, value });
                t += 2 * period;
            }
            self.next_sample = Some(t);
        }
        std::mem::take(&mut self.out)
    }
}

impl crate::device::pty::SerialSim for SimDongle {
    fn receive(&mut self, bytes: &[u8], now: Nanos) -> Vec<u8> {
        SimDongle::receive(self, bytes, now)
    }
    fn tick(&mut self, now: Nanos) -> Vec<u8> {
        SimDongle::tick(self, now)
    }
}
