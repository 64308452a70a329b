//! The Myo armband through a BLED112 dongle (BGAPI v1 over a serial port), as in
//! `../shared/notes/myo-bgapi.md`: start-up sequence, one attribute write at a time, EMG
//! notifications timestamped on arrival, loss estimated from the rate, automatic reconnection.

use super::bgapi::{
    self, ATT_TYPE_READ, ClassifierMode, Command, DISCOVER_GENERIC, Event, FLAG_CONNECTED, ImuMode, Inbound, Parser,
    Response, Vibration, handle,
};
use super::{Armband, ArmbandInfo, EmgSample};
use crate::clock::{NANOS_PER_SEC, Nanos};
use crate::config::profile::EmgMode;
use crate::device::DeviceError;
use crate::vocab::BdAddr;
use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};

/// Samples per second the Myo streams in its 200 Hz modes.
const RATE_200: u64 = 200;
/// How often a pulled-out dongle's port is reopened.
const REOPEN_EVERY: Nanos = NANOS_PER_SEC;

/// Opens the dongle's port again after it was pulled out (the same device path).
pub type Reopen<P> = Box<dyn FnMut() -> std::io::Result<P> + Send>;

/// Give up waiting for one response after this long and start over.
const RESPONSE_TIMEOUT: Nanos = 2 * NANOS_PER_SEC;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MyoState {
    Idle,
    Scanning,
    Connecting,
    SettingUp,
    Streaming,
}

/// What the head of the command queue waits for before the next command may go.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Wait {
    Response,
    /// The response, then event 4.1 for this handle (attribute writes).
    Completed(u16),
    /// The response, then the read result for this handle.
    ReadResult(u16),
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct MyoStats {
    pub samples: u64,
    /// Samples the rate says should have arrived but did not.
    pub lost: u64,
    pub reconnects: u64,
    pub parser: bgapi::ParserStats,
    /// Frames that parsed but did not decode as a known message.
    pub undecodable: u64,
}

pub struct MyoArmband<P: Read + Write + Send> {
    /// `None` while the dongle is pulled out.
    port: Option<P>,
    reopen: Option<Reopen<P>>,
    next_reopen: Nanos,
    name: String,
    parser: Parser,
    mode: EmgMode,
    /// Connect only to this armband (else the first Myo heard).
    want: Option<BdAddr>,
    state: MyoState,
    queue: VecDeque<(Command, Wait)>,
    /// The command sent and what it still waits for.
    inflight: Option<(Command, Wait, Nanos)>,
    connection: Option<u8>,
    address: Option<BdAddr>,
    firmware: Option<bgapi::Firmware>,
    battery: Option<u8>,
    streaming_since: Option<Nanos>,
    stats: MyoStats,
    /// A disconnection not yet reported through `poll`.
    lost_link: Option<String>,
}

impl<P: Read + Write + Send> MyoArmband<P> {
    pub fn new(port: P, name: impl Into<String>, mode: EmgMode, want: Option<BdAddr>) -> Self {
        MyoArmband {
            port: Some(port),
            reopen: None,
            next_reopen: 0,
            name: name.into(),
            parser: Parser::new(),
            mode,
            want,
            state: MyoState::Idle,
            queue: VecDeque::new(),
            inflight: None,
            connection: None,
            address: None,
            firmware: None,
            battery: None,
            streaming_since: None,
            stats: MyoStats::default(),
            lost_link: None,
        }
    }

    /// After the dongle is pulled out, `reopen` is tried once a second; the start-up then runs
    /// again and streaming resumes (the engine logs the gap).
    pub fn with_reopen(mut self, reopen: Reopen<P>) -> Self {
        self.reopen = Some(reopen);
        self
    }

    /// Drops a failed port so the next polls reopen it.
    fn lose(&mut self, e: std::io::Error, now: Nanos) -> DeviceError {
        self.port = None;
        self.next_reopen = now + REOPEN_EVERY;
        self.state = MyoState::Idle;
        self.io_error(e)
    }

    pub fn state(&self) -> MyoState {
        self.state
    }
    pub fn firmware(&self) -> Option<bgapi::Firmware> {
        self.firmware
    }
    pub fn battery(&self) -> Option<u8> {
        self.battery
    }
    pub fn address(&self) -> Option<BdAddr> {
        self.address
    }
    pub fn stats(&self) -> MyoStats {
        MyoStats { parser: self.parser.stats(), ..self.stats.clone() }
    }

    fn myo_mode(&self) -> bgapi::EmgMode {
        match self.mode {
            EmgMode::Rectified50hz => bgapi::EmgMode::Rectified50Hz,
            // The lab's 100 Hz 0–1000 stream is derived from the filtered 200 Hz one.
            EmgMode::Scaled100hz => bgapi::EmgMode::Filtered200Hz,
            EmgMode::Raw200hz => bgapi::EmgMode::Raw200Hz,
        }
    }

    fn begin(&mut self) {
        self.queue.clear();
        self.inflight = None;
        self.connection = None;
        self.streaming_since = None;
        self.state = MyoState::Scanning;
        // Clear whatever an earlier run left: a scan, stale links.
        self.queue.push_back((Command::GapEndProcedure, Wait::Response));
        for connection in 0..3 {
            self.queue.push_back((Command::ConnectionDisconnect { connection }, Wait::Response));
        }
        self.queue.push_back((Command::GapDiscover { mode: DISCOVER_GENERIC }, Wait::Response));
    }

    fn setup(&mut self, connection: u8) {
        self.connection = Some(connection);
        self.state = MyoState::SettingUp;
        let write =
            |handle: u16, data: Vec<u8>| (Command::AttWrite { connection, handle, data }, Wait::Completed(handle));
        self.queue.push_back((
            Command::AttReadByHandle { connection, handle: handle::FIRMWARE },
            Wait::ReadResult(handle::FIRMWARE),
        ));
        self.queue.push_back((
            Command::AttReadByHandle { connection, handle: handle::BATTERY },
            Wait::ReadResult(handle::BATTERY),
        ));
        for cccd in self.myo_mode().cccds() {
            self.queue.push_back(write(*cccd, bgapi::ENABLE_NOTIFICATIONS.to_vec()));
        }
        self.queue.push_back(write(
            handle::COMMAND,
            bgapi::set_mode(self.myo_mode(), ImuMode::Off, ClassifierMode::Off).to_vec(),
        ));
        self.queue.push_back(write(handle::COMMAND, bgapi::never_sleep().to_vec()));
    }

    fn send_next(&mut self, now: Nanos) -> Result<(), DeviceError> {
        if self.inflight.is_some() {
            return Ok(());
        }
        let Some((cmd, wait)) = self.queue.pop_front() else {
            if self.state == MyoState::SettingUp {
                self.state = MyoState::Streaming;
                self.streaming_since = Some(now);
            }
            return Ok(());
        };
        let Some(port) = self.port.as_mut() else { return Ok(()) };
        if let Err(e) = port.write_all(&cmd.to_frame().encode()).and_then(|_| port.flush()) {
            return Err(self.lose(e, now));
        }
        self.inflight = Some((cmd, wait, now));
        Ok(())
    }

    fn io_error(&self, e: std::io::Error) -> DeviceError {
        DeviceError::Disconnected { device: "armband", detail: format!("{}: {e}", self.name) }
    }

    fn handle(&mut self, msg: Inbound, now: Nanos, out: &mut Vec<EmgSample>) {
        match msg {
            Inbound::Response(r) => self.on_response(r),
            Inbound::Event(e) => self.on_event(e, now, out),
        }
    }

    fn on_response(&mut self, r: Response) {
        let Some((cmd, wait, _)) = &self.inflight else { return };
        if !r.answers(cmd) {
            return;
        }
        if let Response::GapConnectDirect { result, .. } = r
            && result != 0
        {
            self.begin(); // the dongle refused to connect: scan again
            return;
        }
        // Writes and reads end with their event; a plain command, or a refused one, ends here.
        if *wait == Wait::Response || r.result() != 0 {
            self.inflight = None;
        }
    }

    fn on_event(&mut self, e: Event, now: Nanos, out: &mut Vec<EmgSample>) {
        match e {
            Event::GapScanResponse { sender, address_type, data, .. } if self.state == MyoState::Scanning => {
                if bgapi::is_myo(&data) && self.want.is_none_or(|w| w == sender) && self.queue.is_empty() {
                    self.address = Some(sender);
                    self.state = MyoState::Connecting;
                    self.queue.push_back((Command::GapEndProcedure, Wait::Response));
                    self.queue.push_back((Command::connect_myo(sender, address_type), Wait::Response));
                }
            }
            Event::ConnectionStatus { connection, flags, .. } if self.state == MyoState::Connecting => {
                if flags & FLAG_CONNECTED != 0 {
                    self.setup(connection);
                }
            }
            Event::ConnectionDisconnected { connection, reason } if Some(connection) == self.connection => {
                self.lost_link = Some(format!("{}: link lost (reason 0x{reason:04x})", self.name));
                self.stats.reconnects += 1;
                self.begin();
            }
            Event::AttProcedureCompleted { handle, .. } => {
                if matches!(self.inflight, Some((_, Wait::Completed(h), _)) if h == handle) {
                    self.inflight = None;
                }
            }
            Event::AttAttributeValue { handle, att_type, value, .. } => {
                if att_type == ATT_TYPE_READ
                    && matches!(self.inflight, Some((_, Wait::ReadResult(h), _)) if h == handle)
                {
                    self.inflight = None;
                    match handle {
                        handle::FIRMWARE => self.firmware = bgapi::decode_firmware(&value),
                        handle::BATTERY => self.battery = value.first().copied(),
                        _ => {}
                    }
                } else if self.state == MyoState::Streaming {
                    self.on_emg(handle, &value, now, out);
                }
            }
            _ => {}
        }
    }

    /// Samples carry their arrival time; the two of a notification are 5 ms apart.
    fn on_emg(&mut self, h: u16, value: &[u8], now: Nanos, out: &mut Vec<EmgSample>) {
        const HALF: Nanos = NANOS_PER_SEC / RATE_200;
        match self.mode {
            EmgMode::Rectified50hz if h == handle::EMG50 => {
                if let Some(v) = bgapi::decode_emg50(value) {
                    out.push(EmgSample::new(now, v.map(|x| x as f32)));
                    self.stats.samples += 4; // one 50 Hz value stands for four 200 Hz samples
                }
            }
            EmgMode::Raw200hz if bgapi::is_emg_handle(h) => {
                if let Some([a, b]) = bgapi::decode_emg(value) {
                    out.push(EmgSample::new(now.saturating_sub(HALF), a.map(|x| x as f32)));
                    out.push(EmgSample::new(now, b.map(|x| x as f32)));
                    self.stats.samples += 2;
                }
            }
            EmgMode::Scaled100hz if bgapi::is_emg_handle(h) => {
                if let Some([a, b]) = bgapi::decode_emg(value) {
                    self.stats.samples += 2;
                    // The same transform turns imported raw recordings into envelopes.
                    let scaled = crate::signal::envelope_pair(&a.map(|x| x as f32), &b.map(|x| x as f32));
                    out.push(EmgSample::new(now, scaled));
                }
            }
            _ => {}
        }
        if let Some(since) = self.streaming_since {
            let expected = (now - since) * RATE_200 / NANOS_PER_SEC;
            self.stats.lost = expected.saturating_sub(self.stats.samples + 2);
        }
    }
}

impl<P: Read + Write + Send> Armband for MyoArmband<P> {
    fn info(&self) -> ArmbandInfo {
        let address = self.address.map(|a| format!(" {a}")).unwrap_or_default();
        ArmbandInfo {
            name: format!("Myo{address} on {}", self.name),
            mode: self.mode,
            rate_hz: self.mode.rate_hz(),
            ipsilateral: false,
        }
    }

    fn start(&mut self, now: Nanos) -> Result<(), DeviceError> {
        self.begin();
        self.send_next(now)
    }

    fn poll(&mut self, now: Nanos, out: &mut Vec<EmgSample>) -> Result<(), DeviceError> {
        if self.port.is_none() {
            if self.reopen.is_none() || now < self.next_reopen {
                return Err(DeviceError::Disconnected {
                    device: "armband",
                    detail: format!("{}: dongle unplugged", self.name),
                });
            }
            self.next_reopen = now + REOPEN_EVERY;
            let reopened = self.reopen.as_mut().map(|r| r());
            match reopened {
                Some(Ok(port)) => {
                    self.port = Some(port);
                    self.parser = Parser::new();
                    self.stats.reconnects += 1;
                    self.begin();
                }
                _ => {
                    return Err(DeviceError::Disconnected {
                        device: "armband",
                        detail: format!("{}: dongle unplugged (retrying)", self.name),
                    });
                }
            }
        }
        let mut buf = [0u8; 4096];
        while let Some(port) = self.port.as_mut() {
            match port.read(&mut buf) {
                Ok(0) => {
                    let e = std::io::Error::new(ErrorKind::UnexpectedEof, "dongle unplugged");
                    return Err(self.lose(e, now));
                }
                Ok(n) => {
                    self.parser.push(&buf[..n], now);
                    if n < buf.len() {
                        break;
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {
                    self.parser.expire(now); // a half frame must not wait forever on a quiet line
                    break;
                }
                Err(e) => return Err(self.lose(e, now)),
            }
        }
        let frames: Vec<_> = self.parser.frames().collect();
        for frame in frames {
            match Inbound::from_frame(&frame) {
                Ok(msg) => self.handle(msg, now, out),
                Err(_) => self.stats.undecodable += 1,
            }
            self.send_next(now)?;
        }
        if let Some((_, _, sent)) = &self.inflight
            && now.saturating_sub(*sent) > RESPONSE_TIMEOUT
        {
            self.begin(); // the dongle stopped answering: start over
        }
        self.send_next(now)?;
        match self.lost_link.take() {
            Some(detail) => Err(DeviceError::Disconnected { device: "armband", detail }),
            None => Ok(()),
        }
    }

    fn stop(&mut self) -> Result<(), DeviceError> {
        if let Some(connection) = self.connection.take() {
            let frame = Command::ConnectionDisconnect { connection }.to_frame().encode();
            if let Some(port) = self.port.as_mut() {
                let _ = port.write_all(&frame);
            }
        }
        self.state = MyoState::Idle;
        Ok(())
    }

    fn health(&self) -> super::ArmbandHealth {
        super::ArmbandHealth {
            battery_percent: self.battery,
            firmware: self.firmware.map(|f| f.to_string()),
            lost_samples: self.stats.lost,
            state: Some(format!("{:?}", self.state).to_lowercase()),
        }
    }

    fn haptic_cue(&mut self) -> Result<(), DeviceError> {
        if let (MyoState::Streaming, Some(connection)) = (self.state, self.connection) {
            let data = bgapi::vibrate(Vibration::Short).to_vec();
            self.queue.push_back((
                Command::AttWrite { connection, handle: handle::COMMAND, data },
                Wait::Completed(handle::COMMAND),
            ));
        }
        Ok(())
    }
}

/// The BLED112's USB id.
pub const DONGLE_USB: (u16, u16) = (0x2458, 0x0001);

/// The serial port of the first BLED112 plugged in.
pub fn find_dongle() -> anyhow::Result<std::path::PathBuf> {
    if !std::path::Path::new("/sys/class/tty").exists() {
        anyhow::bail!("cannot list serial ports here: set `port` in the device profile");
    }
    let ports = serialport::available_ports().map_err(|e| anyhow::anyhow!("listing serial ports: {e}"))?;
    ports
        .into_iter()
        .find(|p| matches!(&p.port_type, serialport::SerialPortType::UsbPort(u) if (u.vid, u.pid) == DONGLE_USB))
        .map(|p| std::path::PathBuf::from(p.port_name))
        .ok_or_else(|| {
            anyhow::anyhow!(
                "no BLED112 dongle (USB 2458:0001) is plugged in: plug it in, or set `port` in the device profile"
            )
        })
}

#[cfg(test)]
mod tests;
