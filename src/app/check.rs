//! The device check before a session: the devices running, the motor tested, the band checked;
//! the session starts only when every device is alive.

use super::screen::{Ctx, Screen, ShutDown, Transition};
use super::{Action, App, Mode, views};
use crate::device::check::DeviceCheck;
use crate::engine::EngineAction;
use crate::vocab::MotorCommand;
use ratatui::Frame;
use ratatui::layout::Rect;

/// The check holds the devices until the session takes them over (or the operator goes back).
pub struct CheckScreen(Option<Box<DeviceCheck>>);

impl CheckScreen {
    pub fn new(check: DeviceCheck) -> CheckScreen {
        CheckScreen(Some(Box::new(check)))
    }
}

impl Screen for CheckScreen {
    fn mode(&self) -> Mode {
        Mode::Check
    }

    fn update(&mut self, action: Action, _: &Ctx) -> Transition {
        let Some(check) = &mut self.0 else { return Transition::back() };
        match action {
            Action::Quit => return Transition::Quit,
            Action::TestOpen => check.test(MotorCommand::Open),
            Action::TestClose => check.test(MotorCommand::Close),
            Action::CalibrateBand => check.calibrate(),
            Action::Engine(EngineAction::EmergencyStop) => check.test(MotorCommand::Stop),
            Action::Engine(EngineAction::ReleaseEmergencyStop) => check.release(),
            Action::StartSession if check.snapshot().problems.is_empty() => {
                return Transition::StartSession(self.0.take().and_then(|c| c.finish()).map(Box::new));
            }
            Action::Back => {
                if let Some(check) = self.0.take() {
                    check.finish();
                }
                return Transition::back();
            }
            _ => {}
        }
        Transition::Stay
    }

    fn tick(&mut self) {
        if let Some(check) = &mut self.0 {
            check.tick();
        }
    }

    fn draw(&self, frame: &mut Frame, area: Rect, app: &App) {
        if let Some(check) = &self.0 {
            orthotact_screens::device_check::draw(frame, area, &views::device_check(app, check));
        }
    }

    fn shut_down(&mut self, _: ShutDown) {
        if let Some(check) = self.0.take() {
            check.finish();
        }
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}
