//! The Myo armband's attribute layout on top of BGAPI: handles, mode bytes, command payloads, sample decoders.

use super::*;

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
