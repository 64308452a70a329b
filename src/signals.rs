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
}
