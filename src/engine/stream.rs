//! The armband stream's health, checked on every tick: samples that are not numbers dropped, a
//! lost stream and its return, and the wait for the first sample that starts the protocol.

use super::{ARMBAND_START_TIMEOUT, Engine};
use crate::clock::{Nanos, as_secs, hms};
use crate::device::DeviceError;
use crate::device::armband::EmgSample;
use crate::session::SessionEvent;
use anyhow::Result;

impl Engine {
    /// Checks this tick's poll (`polled`, which filled `samples`) and keeps only finite samples.
    pub(super) fn check_stream(
        &mut self,
        now: Nanos,
        polled: Result<(), DeviceError>,
        samples: &mut Vec<EmgSample>,
    ) -> Result<()> {
        // A sample that is not all numbers is never written nor classified: counted, reported
        // once per episode, and the watchdogs see the gap it leaves.
        let before = samples.len();
        samples.retain(EmgSample::is_finite);
        let dropped = (before - samples.len()) as u64;
        if dropped > 0 && !self.in_bad_samples {
            self.fault(now, format!("armband: samples with NaN or infinite values dropped (from {})", hms(now)))?;
        }
        self.in_bad_samples = dropped > 0;
        self.bad_samples += dropped;
        if let Err(e) = polled {
            // Once per episode: a driver that fails every poll must not flood the log.
            if self.lost_since.is_none() {
                self.lost_since = Some(now);
                self.fault(now, format!("armband: {e}"))?;
            }
        }
        if let (Some(lost), Some(first)) = (self.lost_since, samples.first()) {
            // The recording goes on; the gap is in the log and in emg_timer_stamp.
            self.lost_since = None;
            let gap = as_secs(first.t.saturating_sub(lost));
            self.alarm(first.t, format!("{} armband streaming again after {gap:.1} s", hms(first.t)));
            self.log(first.t, SessionEvent::ArmbandResumed { gap_s: gap })?;
        }
        if let Some(since) = self.waiting_since {
            match samples.first() {
                Some(first) => {
                    let t = first.t.max(since);
                    self.waiting_since = None;
                    self.message = None;
                    let armband = self.rig.armband.info().name.to_string();
                    self.log(t, SessionEvent::ArmbandStreaming { armband, after_s: as_secs(t - since) })?;
                    let cmds = self.runner.start(t);
                    self.apply(cmds, t)?;
                }
                None if now.saturating_sub(since) > ARMBAND_START_TIMEOUT && !self.silent_alarm => {
                    self.silent_alarm = true;
                    let what = format!(
                        "no data from the {} after {:.0} s: check it is on and in range",
                        self.rig.armband.info().name,
                        as_secs(ARMBAND_START_TIMEOUT)
                    );
                    self.fault(now, what)?;
                }
                None => self.message = Some("waiting for the armband…".into()),
            }
        }
        Ok(())
    }
}
