//! What the operator (or a script) asks of a running session, the emergency stop first, and
//! the reflexes every fault shares: hold the tendon, raise the alarm, log it.

use super::{Engine, EngineAction, MAX_ALARMS};
use crate::clock::{Nanos, hms};
use crate::protocol::{Event, OperatorAction, Phase};
use crate::session::{DecisionMotor, SessionEvent};
use crate::vocab::{MotorCommand, Verdict};
use anyhow::Result;

/// The stop's alarm, once released, says so: it stays in the list as history, not as a fault
/// still in force.
pub fn released_in(alarms: &mut [String], now: Nanos) {
    for a in alarms.iter_mut().filter(|a| a.starts_with("EMERGENCY STOP at ")) {
        *a = format!("emergency stop at {}, released at {}", &a["EMERGENCY STOP at ".len()..], hms(now));
    }
}

impl Engine {
    pub fn handle(&mut self, action: EngineAction) -> Result<()> {
        let now = self.clock.now();
        match action {
            EngineAction::EmergencyStop => {
                // The motor first, then the bookkeeping: nothing may delay the stop.
                let stopped = self.rig.orthosis.emergency_stop(now);
                self.alarm(now, format!("EMERGENCY STOP at {}", hms(now)));
                if let Err(e) = &stopped {
                    // The guard stays latched and keeps resending; the OT must know it did not land.
                    self.alarm(now, format!("the stop did not reach the orthosis ({e}): use its hardware stop"));
                }
                self.log(now, SessionEvent::EmergencyStop { ok: stopped.is_ok() })?;
                self.last_motor = Some((MotorCommand::Stop, now));
                if matches!(
                    self.runner.phase(),
                    Phase::Recording { .. }
                        | Phase::GetReady { .. }
                        | Phase::Rest { .. }
                        | Phase::Break { .. }
                        | Phase::Live { .. }
                ) {
                    let cmds = self.runner.step(Event::Operator(OperatorAction::Pause), now);
                    self.apply(cmds, now)?;
                }
            }
            EngineAction::ReleaseEmergencyStop => match self.rig.orthosis.release(now) {
                Ok(true) => {
                    self.message = Some("motor enabled again; resume when ready".into());
                    released_in(&mut self.alarms, now);
                    self.log(now, SessionEvent::EmergencyStopReleased {})?;
                }
                Ok(false) => {}
                Err(e) => self.message = Some(format!("cannot enable the motor: {e}")),
            },
            EngineAction::Marker { label } => {
                self.message = Some(match &label {
                    Some(l) => format!("marked {}: {l}", hms(now)),
                    None => format!("marked {}", hms(now)),
                });
                self.log(now, SessionEvent::Marker { label })?;
            }
            EngineAction::SimulateArmbandLinkLost | EngineAction::SimulateOrthosisUnplug => {
                let (fault, done) = match action {
                    EngineAction::SimulateArmbandLinkLost => {
                        ("armband-link-lost", self.rig.simulate_armband_link_lost(now))
                    }
                    _ => ("orthosis-unplugged", self.rig.simulate_orthosis_unplug(now)),
                };
                if done {
                    self.log(now, SessionEvent::Drill { fault: fault.into() })?;
                } else {
                    // Never a silent no-op: the refusal is an alarm, in the log and the report.
                    let what = format!("drill {fault} refused: fault drills need simulated devices");
                    self.alarm(now, format!("{} {what}", hms(now)));
                    self.message = Some(what);
                    self.log(now, SessionEvent::DrillRefused { fault: fault.into() })?;
                }
            }
            EngineAction::Terminate { signal } => {
                // The motor first: nothing may move while the session closes.
                self.hold_tendon(now);
                self.alarm(now, format!("{} {signal}: the session ends, everything saved", hms(now)));
                self.log(now, SessionEvent::Terminated { signal })?;
                let cmds = self.runner.step(Event::Operator(OperatorAction::Abort), now);
                self.apply(cmds, now)?;
            }
            EngineAction::Protocol(OperatorAction::Resume | OperatorAction::Continue)
                if self.rig.orthosis.emergency_stopped() =>
            {
                self.message = Some("the emergency stop is engaged: release it (e) before going on".into());
            }
            EngineAction::Protocol(OperatorAction::Continue)
                if matches!(self.runner.phase(), Phase::Review { ok: false }) =>
            {
                self.message = Some("training failed: retrain (r) or go back and record again (b)".into());
            }
            EngineAction::Protocol(OperatorAction::Continue) if self.waiting_since.is_some() => {
                self.message =
                    Some("the armband is not streaming yet: the session starts with its first sample".into());
            }
            EngineAction::Protocol(op) => {
                self.log(now, SessionEvent::Operator { action: op.clone() })?;
                let cmds = self.runner.step(Event::Operator(op), now);
                self.apply(cmds, now)?;
            }
        }
        if let Ok(status) = self.rig.orthosis.poll(now) {
            self.orthosis = status;
        }
        Ok(())
    }

    /// The orthosis's status as it reports it now (the cached one is from the last sample's poll).
    pub(super) fn refresh_orthosis(&mut self, t: Nanos) {
        if let Ok(status) = self.rig.orthosis.poll(t) {
            self.orthosis = status;
        }
    }

    /// Holds the tendon unless the safety guard knows it still (its rule: the last motion sent
    /// counts as moving, whatever the last status report said).
    pub(super) fn hold_tendon(&mut self, t: Nanos) {
        let _ = self.rig.orthosis.hold(t);
        self.refresh_orthosis(t);
    }

    /// The session is over: the tendon goes to its rest position (released), and the log says
    /// whether it went or what kept it (the stop latched, a silent device).
    pub(super) fn rest_tendon(&mut self, t: Nanos) -> Result<()> {
        let (motor, why) = match self.rig.orthosis.rest(t) {
            Ok(Verdict::Sent { command }) => {
                self.last_motor = Some((command, t));
                self.motor_commands += 1;
                (DecisionMotor::Sent, None)
            }
            Ok(Verdict::Blocked { hazard }) => (DecisionMotor::Blocked, Some(hazard.name().to_owned())),
            Ok(verdict) => (DecisionMotor::from(&verdict), None),
            Err(e) => {
                self.alarm(t, format!("{} the orthosis could not be sent to rest: {e}", hms(t)));
                (DecisionMotor::Failed, Some(e.to_string()))
            }
        };
        self.refresh_orthosis(t);
        self.log(t, SessionEvent::OrthosisToRest { motor, why })
    }

    /// Newest first, at most [`MAX_ALARMS`] kept for the screen (all are in events.jsonl).
    pub(super) fn alarm(&mut self, _t: Nanos, text: String) {
        self.alarms.insert(0, text);
        self.alarms.truncate(MAX_ALARMS);
    }

    pub(super) fn fault(&mut self, t: Nanos, what: String) -> Result<()> {
        tracing::warn!(%what, "fault");
        // Missing data must never leave the motor moving (the watchdog would hold it too, later).
        let held = self.rig.orthosis.command(MotorCommand::Hold, t);
        self.alarm(t, what.clone());
        let motor = match held {
            Ok(Verdict::Sent { .. }) => "held".to_owned(),
            Ok(verdict) => DecisionMotor::from(&verdict).name().to_owned(),
            Err(e) => format!("hold failed: {e}"),
        };
        self.log(t, SessionEvent::Fault { what, motor: Some(motor) })
    }
}
