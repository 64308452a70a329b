//! One screen of the console above the home: the device check, a session, a stored session,
//! the tactile trials. The app holds them as a stack over its home screen; each maps its own
//! actions (`update` → a [`Transition`]), does its background work between frames (`tick`),
//! draws itself with its help bar from the keymap (`draw`) and lets go of what it holds when
//! the console stops (`shut_down`). A new screen is a type implementing [`Screen`] and the
//! home's action that opens it (pushed on the stack; its `Back` pops it).

use super::{Action, App, Keymap, Mode};
use crossterm::event::KeyEvent;
use ratatui::Frame;
use ratatui::layout::Rect;

/// What the console does after a screen took an action.
pub enum Transition {
    Stay,
    /// The screen closes: back to the one below, with a message for the home and whether the
    /// stored sessions changed.
    Back {
        message: Option<String>,
        refresh: bool,
    },
    /// The device check passed: it closes and the session starts with its band check.
    StartSession(Option<Box<crate::signal::shift::BandCheck>>),
    /// The operator quits the console (each screen is shut down first).
    Quit,
}

impl Transition {
    /// Back to the screen below, saying nothing.
    pub fn back() -> Transition {
        Transition::Back { message: None, refresh: false }
    }
}

/// Why a screen is shut down.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShutDown<'a> {
    /// The operator quit: a session aborts with everything saved.
    Quit,
    /// A stopping signal (SIGTERM, SIGINT, SIGHUP) arrived: a session ends as an abort ends it.
    Signal(&'a str),
}

/// What every screen of the console does.
pub trait Screen {
    /// The keymap section its keys are read from.
    fn mode(&self) -> Mode;
    /// Whether the screen reads keys as text (a note being typed): letters are not actions.
    fn typing(&self) -> bool {
        false
    }
    /// A key taken as text while [`typing`](Self::typing); the actions it still means.
    fn text_key(&mut self, _key: KeyEvent) -> Vec<Action> {
        Vec::new()
    }
    /// A key the keymap gives no action here (a digit typed into a number field); the actions
    /// it means.
    fn unmapped_key(&mut self, _key: KeyEvent) -> Vec<Action> {
        Vec::new()
    }
    /// One action of the operator's.
    fn update(&mut self, action: Action, ctx: &Ctx) -> Transition;
    /// Background work between frames.
    fn tick(&mut self) {}
    /// The screen, with its help bar from `app`'s keymap.
    fn draw(&self, frame: &mut Frame, area: Rect, app: &App);
    /// The console stops: let go of devices and jobs, end a session as `why` says.
    fn shut_down(&mut self, _why: ShutDown) {}
    /// For the tests, which look inside the screen on top.
    fn as_any(&self) -> &dyn std::any::Any;
    fn as_any_mut(&mut self) -> &mut dyn std::any::Any;
}

/// What a screen may read of the console while it updates.
pub struct Ctx<'a> {
    pub data_dir: &'a std::path::Path,
    pub keymap: &'a Keymap,
}
