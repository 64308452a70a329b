//! SIGTERM, SIGINT and SIGHUP as requests to stop: a session then ends the way an abort ends
//! it (the motor held, the open recording closed with every sample flushed, the session marked
//! aborted), the terminal is restored, and the process exits with 128 + the signal's number. A
//! second signal of the same kind while that happens gets the default action (ends the process
//! at once; recovery keeps everything up to the last flush).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

pub use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

/// The signals that stop a session.
pub const STOPPING: [i32; 3] = [SIGTERM, SIGINT, SIGHUP];

/// Which stopping signal arrived (the latest, if several did).
#[derive(Clone, Default)]
pub struct Interrupt {
    signal: Arc<AtomicUsize>,
}

impl Interrupt {
    /// Installs the handlers (signal-hook: they only store to atomics).
    pub fn install() -> std::io::Result<Interrupt> {
        let interrupt = Interrupt::default();
        let seen = Arc::new(AtomicBool::new(false));
        for sig in STOPPING {
            // Registered first, so the second signal finds the flag set and takes the default.
            signal_hook::flag::register_conditional_default(sig, seen.clone())?;
            signal_hook::flag::register(sig, seen.clone())?;
            signal_hook::flag::register_usize(sig, interrupt.signal.clone(), sig as usize)?;
        }
        Ok(interrupt)
    }

    /// The signal's number, once one arrived.
    pub fn received(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            n => Some(n as i32),
        }
    }

    /// For tests and for a console that learns of a hang-up another way.
    pub fn raise(&self, sig: i32) {
        let _ = self.signal.compare_exchange(0, sig as usize, Ordering::SeqCst, Ordering::SeqCst);
    }
}

/// Watches the terminal the console reads its keys from for a hang-up (its window closed, the
/// SSH link dropped). The console looks before it waits for a key: crossterm's reader spins
/// inside `event::poll` on a hung-up terminal and never returns, timeout or not
/// (crossterm-rs/crossterm#793), so a SIGHUP would never be seen and the session never ended.
#[derive(Debug, Clone, Copy)]
pub struct HangUp {
    fd: i32,
    /// Decided at start: a terminal that has hung up no longer answers as one.
    tty: bool,
}

impl HangUp {
    /// The terminal on stdin (crossterm reads stdin when it is a terminal); a stdin that is not
    /// one never counts as hung up.
    #[allow(unsafe_code)]
    pub fn stdin() -> HangUp {
        // SAFETY: isatty only inspects the descriptor.
        let tty = unsafe { libc::isatty(libc::STDIN_FILENO) } == 1;
        HangUp { fd: libc::STDIN_FILENO, tty }
    }

    /// Whether the other end has gone: POLLHUP, POLLERR or POLLNVAL on the descriptor.
    pub fn hung_up(&self) -> bool {
        self.wait_for_input(std::time::Duration::ZERO).is_none()
    }

    /// Waits up to `timeout` for the terminal to have input, here rather than in crossterm's
    /// poll, which a hang-up during its wait would trap for good. Returns how long crossterm's
    /// poll should still wait (zero once this has waited; all of it when stdin is not a
    /// terminal), or None when the terminal hung up.
    #[allow(unsafe_code)]
    pub fn wait_for_input(&self, timeout: std::time::Duration) -> Option<std::time::Duration> {
        if !self.tty {
            return Some(timeout);
        }
        let mut fd = libc::pollfd { fd: self.fd, events: libc::POLLIN, revents: 0 };
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: one valid pollfd for the duration of the call; the wait is bounded.
        let ready = unsafe { libc::poll(&mut fd, 1, ms) };
        let gone = ready > 0 && fd.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0;
        (!gone).then_some(std::time::Duration::ZERO)
    }

    /// Points stdout and stderr at /dev/null once the terminal has hung up: restoring it, and
    /// anything printed on the way out, would fail there, and a failed `eprintln!` panics (in
    /// ratatui's restore and its terminal's drop: a panic while unwinding aborts).
    #[allow(unsafe_code)]
    pub fn silence(&self) {
        if !self.tty {
            return;
        }
        let Ok(null) = std::fs::OpenOptions::new().write(true).open("/dev/null") else { return };
        for fd in [libc::STDOUT_FILENO, libc::STDERR_FILENO] {
            // SAFETY: dup2 onto the process's own standard descriptors; `null` stays open
            // until both are copies of it.
            unsafe { libc::dup2(std::os::fd::AsRawFd::as_raw_fd(&null), fd) };
        }
    }

    /// A signal, or else a hang-up reported as SIGHUP.
    pub fn or_signal(&self, interrupt: &Interrupt) -> Option<i32> {
        interrupt.received().or_else(|| self.hung_up().then_some(SIGHUP))
    }
}

pub fn name(sig: i32) -> &'static str {
    match sig {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

/// The exit status of a process stopped by `sig`, as shells report it.
pub fn exit_code(sig: i32) -> u8 {
    (128 + sig).clamp(0, 255) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_signal_is_kept_and_named() {
        let i = Interrupt::default();
        assert_eq!(i.received(), None);
        i.raise(SIGTERM);
        i.raise(SIGHUP);
        assert_eq!(i.received(), Some(SIGTERM));
        assert_eq!((name(SIGTERM), exit_code(SIGTERM), exit_code(SIGINT)), ("SIGTERM", 143, 130));
    }

    #[test]
    #[allow(unsafe_code)]
    fn a_closed_far_end_is_a_hang_up_reported_as_sighup_and_a_quiet_one_is_not() {
        let mut ends = [0; 2];
        // SAFETY: a valid two-int array for pipe(2).
        assert_eq!(unsafe { libc::pipe(ends.as_mut_ptr()) }, 0);
        let watch = HangUp { fd: ends[0], tty: true };
        let interrupt = Interrupt::default();
        assert!(!watch.hung_up(), "an open, quiet far end");
        assert_eq!(watch.or_signal(&interrupt), None);
        // SAFETY: one byte from a valid buffer into the write end.
        assert_eq!(unsafe { libc::write(ends[1], b"k".as_ptr().cast(), 1) }, 1);
        assert_eq!(watch.wait_for_input(std::time::Duration::from_secs(5)), Some(std::time::Duration::ZERO));
        // SAFETY: the write end is ours and closed once.
        unsafe { libc::close(ends[1]) };
        assert!(watch.hung_up());
        assert_eq!(watch.or_signal(&interrupt), Some(SIGHUP));
        interrupt.raise(SIGTERM);
        assert_eq!(watch.or_signal(&interrupt), Some(SIGTERM), "a signal that came is named first");
        assert_eq!(watch.wait_for_input(std::time::Duration::from_secs(5)), None, "at once, not after the wait");
        let not_a_tty = HangUp { fd: ends[0], tty: false };
        assert!(!not_a_tty.hung_up(), "a stdin that is not a terminal never hangs up");
        let wait = std::time::Duration::from_millis(50);
        assert_eq!(not_a_tty.wait_for_input(wait), Some(wait), "crossterm waits instead");
        // SAFETY: the read end is ours and closed once.
        unsafe { libc::close(ends[0]) };
    }
}
