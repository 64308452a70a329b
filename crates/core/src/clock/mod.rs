//! Time is injected: every engine part reads it from a [`Clock`]. The wall clock serves live
//! sessions; the virtual clock lets a 90-minute protocol run in seconds, deterministically.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Nanoseconds since the clock started (monotonic, session time).
pub type Nanos = u64;

pub const NANOS_PER_SEC: u64 = 1_000_000_000;

/// Seconds as clock ticks. Negative and NaN become 0, and what does not fit saturates (float to
/// integer casts saturate), so a duration can never wrap the clock; config validation keeps
/// real durations far from either end.
pub fn secs(s: f64) -> Nanos {
    (s * NANOS_PER_SEC as f64).round() as Nanos
}

pub fn as_secs(t: Nanos) -> f64 {
    t as f64 / NANOS_PER_SEC as f64
}

pub trait Clock: Send + Sync {
    /// Session time: nanoseconds since this clock started.
    fn now(&self) -> Nanos;
    /// Unix time in nanoseconds at `now()` (for `current_time` columns and metadata).
    fn unix_nanos(&self) -> i128;
    /// Waits until session time `t`. The wall clock sleeps; the virtual clock jumps.
    fn wait_until(&self, t: Nanos);
    /// True when time advances only when told to (headless `--speed max`, tests).
    fn is_virtual(&self) -> bool;
    /// How many times real time a wall clock runs (a rehearsal at 10× is 10); 1 otherwise.
    fn speed(&self) -> f64 {
        1.0
    }
}

/// A rehearsal's speed: a wall clock sped up or slowed down, `None` in real time or on the
/// virtual clock (which says so itself).
pub fn rehearsal_speed(clock: &dyn Clock) -> Option<f64> {
    (!clock.is_virtual() && clock.speed() != 1.0).then(|| clock.speed())
}

pub type SharedClock = Arc<dyn Clock>;

/// Real time, optionally sped up (`speed` × real time) for rehearsals and crash tests.
pub struct WallClock {
    start: Instant,
    start_unix: i128,
    speed: f64,
}

impl WallClock {
    pub fn new() -> Self {
        Self::with_speed(1.0)
    }

    pub fn with_speed(speed: f64) -> Self {
        assert!(speed > 0.0, "clock speed must be positive");
        Self { start: Instant::now(), start_unix: unix_now(), speed }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for WallClock {
    fn now(&self) -> Nanos {
        (self.start.elapsed().as_nanos() as f64 * self.speed) as Nanos
    }
    fn unix_nanos(&self) -> i128 {
        self.start_unix + self.now() as i128
    }
    fn wait_until(&self, t: Nanos) {
        let now = self.now();
        if t > now {
            std::thread::sleep(Duration::from_nanos(((t - now) as f64 / self.speed) as u64));
        }
    }
    fn speed(&self) -> f64 {
        self.speed
    }
    fn is_virtual(&self) -> bool {
        false
    }
}

/// Time that moves only when advanced. Its unix epoch is fixed at creation so that a run is
/// reproducible apart from the folder date.
pub struct VirtualClock {
    now: AtomicU64,
    start_unix: i128,
}

impl VirtualClock {
    pub fn new() -> Self {
        Self::starting_at(unix_now())
    }

    pub fn starting_at(start_unix_nanos: i128) -> Self {
        Self { now: AtomicU64::new(0), start_unix: start_unix_nanos }
    }

    pub fn advance(&self, d: Nanos) {
        self.now.fetch_add(d, Ordering::SeqCst);
    }

    pub fn set(&self, t: Nanos) {
        self.now.fetch_max(t, Ordering::SeqCst);
    }
}

impl Default for VirtualClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for VirtualClock {
    fn now(&self) -> Nanos {
        self.now.load(Ordering::SeqCst)
    }
    fn unix_nanos(&self) -> i128 {
        self.start_unix + self.now() as i128
    }
    fn wait_until(&self, t: Nanos) {
        self.set(t);
    }
    fn is_virtual(&self) -> bool {
        true
    }
}

pub fn unix_now() -> i128 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as i128).unwrap_or(0)
}

/// `HH:MM:SS` of a session time.
pub fn hms(t: Nanos) -> String {
    let s = t / NANOS_PER_SEC;
    format!("{:02}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

/// An RFC 3339 stamp as people read it: `2026-12-24 10:31:05 +01:00`, `… UTC` for `Z`, without
/// the fraction of a second; anything that is not such a stamp as it is.
pub fn readable_stamp(rfc3339: &str) -> String {
    let Some((date, time)) = rfc3339.split_once('T') else { return rfc3339.to_owned() };
    let clock: String = time.chars().take_while(|c| c.is_ascii_digit() || *c == ':').collect();
    let rest = &time[clock.len()..];
    let rest = rest.strip_prefix('.').map_or(rest, |r| r.trim_start_matches(|c: char| c.is_ascii_digit()));
    let zone = match rest {
        "Z" | "z" => " UTC".to_owned(),
        "" => String::new(),
        other => format!(" {other}"),
    };
    format!("{date} {clock}{zone}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn stamps_read_to_the_second_with_their_zone() {
        assert_eq!(readable_stamp("2026-12-24T10:31:05.123456789+01:00"), "2026-12-24 10:31:05 +01:00");
        assert_eq!(readable_stamp("2026-12-24T10:31:05Z"), "2026-12-24 10:31:05 UTC");
        assert_eq!(readable_stamp("2026-12-24T10:31:05.5Z"), "2026-12-24 10:31:05 UTC");
        assert_eq!(readable_stamp("not a stamp"), "not a stamp");
    }

    use super::*;

    #[test]
    fn virtual_clock_moves_only_when_told() {
        let c = VirtualClock::starting_at(1_000);
        assert_eq!(c.now(), 0);
        c.advance(secs(1.5));
        assert_eq!(c.now(), 1_500_000_000);
        c.wait_until(secs(1.0)); // never goes back
        assert_eq!(c.now(), secs(1.5));
        c.wait_until(secs(90.0 * 60.0));
        assert_eq!(c.now(), secs(5400.0));
        assert_eq!(c.unix_nanos(), 1_000 + secs(5400.0) as i128);
        assert!(c.is_virtual());
    }

    #[test]
    fn hms_formats_session_time() {
        assert_eq!(hms(secs(3723.9)), "01:02:03");
    }
}
