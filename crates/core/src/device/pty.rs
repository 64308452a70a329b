//! Simulated serial devices behind a kernel pseudo-terminal, pumped by the engine on its own
//! clock, so the real drivers run against them byte for byte (`myo-sim`, `sim-serial`).
//!
//! Bytes through a pty arrive asynchronously, which would make virtual-time runs depend on the
//! kernel's timing. Both ends therefore count what they wrote, and each side waits (on the file
//! descriptor, briefly) until what its peer wrote has arrived before reading.

#![allow(unsafe_code)] // FIONREAD and poll on the pty, each with its SAFETY comment

use crate::clock::Nanos;
use std::io::{ErrorKind, Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Longest wait for bytes known to be in flight.
const SETTLE_MS: i32 = 200;

#[derive(Default)]
struct Counters {
    host_wrote: AtomicU64,
    dongle_wrote: AtomicU64,
}

/// A simulated serial device: bytes from the host in, bytes to the host out, time passed in.
pub trait SerialSim: Send {
    fn receive(&mut self, bytes: &[u8], now: Nanos) -> Vec<u8>;
    /// Periodic work up to `now` (status lines, notifications).
    fn tick(&mut self, now: Nanos) -> Vec<u8>;
}

/// The driver's end of the pty.
pub struct HostPort {
    port: serialport::TTYPort,
    counters: Arc<Counters>,
    read: u64,
    /// Set when the simulated cable is pulled: this end is dead from then on.
    cut: Arc<AtomicBool>,
}

/// The simulated device on the other end, stepped by [`pump`](Self::pump).
pub struct Pump<D: SerialSim> {
    port: serialport::TTYPort,
    pub device: D,
    counters: Arc<Counters>,
    read: u64,
    cut: Arc<AtomicBool>,
    /// An unplug drill: the cable is back at this time, on a new port handed to the driver's
    /// reopen through `replugged`.
    unplugged_until: Option<Nanos>,
    replugged: Option<std::sync::mpsc::Sender<HostPort>>,
}

/// A new pty: the driver's end, and the device's end with what both ends share.
fn cable() -> std::io::Result<(HostPort, serialport::TTYPort, Arc<Counters>, Arc<AtomicBool>)> {
    let (host, dev_end) = serialport::TTYPort::pair().map_err(std::io::Error::other)?;
    let counters = Arc::new(Counters::default());
    let cut = Arc::new(AtomicBool::new(false));
    Ok((HostPort { port: host, counters: counters.clone(), read: 0, cut: cut.clone() }, dev_end, counters, cut))
}

pub fn pair<D: SerialSim>(device: D) -> std::io::Result<(HostPort, Pump<D>)> {
    let (host, port, counters, cut) = cable()?;
    Ok((host, Pump { port, device, counters, read: 0, cut, unplugged_until: None, replugged: None }))
}

/// As [`pair`], with a way to unplug and replug the cable: the driver's reopen function (tried
/// once a second by the serial drivers) gets the new port once the cable is back.
pub fn pluggable_pair<D: SerialSim>(
    device: D,
) -> std::io::Result<(HostPort, Pump<D>, impl FnMut() -> std::io::Result<HostPort> + Send + 'static)> {
    let (host, mut pump) = pair(device)?;
    let (tx, rx) = std::sync::mpsc::channel();
    pump.replugged = Some(tx);
    let reopen = move || rx.try_recv().map_err(|_| std::io::Error::new(ErrorKind::NotFound, "the cable is unplugged"));
    Ok((host, pump, reopen))
}

/// Waits until `fd` has at least `n` bytes to read, or the settle time passed.
fn settle(fd: RawFd, n: u64) {
    if n == 0 {
        return;
    }
    let deadline = std::time::Instant::now() + std::time::Duration::from_millis(SETTLE_MS as u64);
    loop {
        let mut pending: libc::c_int = 0;
        // SAFETY: FIONREAD writes one c_int for a valid descriptor we own.
        if unsafe { libc::ioctl(fd, libc::FIONREAD, &mut pending) } != 0 || pending as u64 >= n {
            return;
        }
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            return;
        }
        let mut pfd = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
        // SAFETY: one valid pollfd. Waiting on the descriptor, not sleeping: returns on arrival.
        unsafe { libc::poll(&mut pfd, 1, (left.as_millis() as i32).clamp(1, 5)) };
    }
}

fn read_nonblocking(port: &mut serialport::TTYPort, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut pending: libc::c_int = 0;
    // SAFETY: as above.
    unsafe { libc::ioctl(port.as_raw_fd(), libc::FIONREAD, &mut pending) };
    if pending <= 0 {
        return Err(ErrorKind::WouldBlock.into());
    }
    let n = buf.len().min(pending as usize);
    port.read(&mut buf[..n])
}

fn unplugged() -> std::io::Error {
    std::io::Error::new(ErrorKind::BrokenPipe, "the cable is unplugged")
}

impl Read for HostPort {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.cut.load(Ordering::SeqCst) {
            return Err(unplugged());
        }
        let expected = self.counters.dongle_wrote.load(Ordering::SeqCst).saturating_sub(self.read);
        settle(self.port.as_raw_fd(), expected.min(buf.len() as u64));
        let n = read_nonblocking(&mut self.port, buf)?;
        self.read += n as u64;
        Ok(n)
    }
}

impl Write for HostPort {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.cut.load(Ordering::SeqCst) {
            return Err(unplugged());
        }
        let n = self.port.write(buf)?;
        self.counters.host_wrote.fetch_add(n as u64, Ordering::SeqCst);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.port.flush()
    }
}

impl<D: SerialSim> Pump<D> {
    /// Fault drill: pulls the cable for `seconds` (a pair made by [`pluggable_pair`] only). The
    /// device runs on meanwhile and hears nothing from the host.
    pub fn unplug(&mut self, now: Nanos, seconds: f64) -> bool {
        if self.replugged.is_none() {
            return false;
        }
        self.cut.store(true, Ordering::SeqCst);
        self.unplugged_until = Some(now.saturating_add(crate::clock::secs(seconds)));
        true
    }

    /// Plugs the cable back in: a new pty, whose host end goes to the driver's reopen.
    fn replug(&mut self) -> std::io::Result<()> {
        let (host, port, counters, cut) = cable()?;
        (self.port, self.counters, self.cut, self.read, self.unplugged_until) = (port, counters, cut, 0, None);
        if let Some(tx) = &self.replugged {
            let _ = tx.send(host);
        }
        Ok(())
    }

    /// Reads what the driver sent, runs the device up to `now`, and sends its answers.
    pub fn pump(&mut self, now: Nanos) -> std::io::Result<()> {
        if let Some(until) = self.unplugged_until {
            if now < until {
                let _ = self.device.tick(now); // its answers go nowhere
                return Ok(());
            }
            self.replug()?;
        }
        let mut incoming = Vec::new();
        let mut buf = [0u8; 1024];
        loop {
            let expected = self.counters.host_wrote.load(Ordering::SeqCst).saturating_sub(self.read);
            if expected == 0 {
                break;
            }
            settle(self.port.as_raw_fd(), expected.min(buf.len() as u64));
            match read_nonblocking(&mut self.port, &mut buf) {
                Ok(n) => {
                    self.read += n as u64;
                    incoming.extend_from_slice(&buf[..n]);
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) => return Err(e),
            }
        }
        let mut out = self.device.receive(&incoming, now);
        out.extend(self.device.tick(now));
        if !out.is_empty() {
            self.port.write_all(&out)?;
            self.counters.dongle_wrote.fetch_add(out.len() as u64, Ordering::SeqCst);
        }
        Ok(())
    }
}
