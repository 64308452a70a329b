//! Who runs the session: asked on the home screen before the first session, remembered in the
//! config folder (`operator`, 0600) for the next ones, changed with `o`. Initials or a staff
//! pseudonym: it goes into every session's `session.json`, and never a subject's name.

use crossterm::event::{KeyCode, KeyEvent};
use orthotact_screens::{FormField, FormView};
use std::path::{Path, PathBuf};

/// The file the operator is remembered in.
pub fn remembered_path(config_dir: &Path) -> PathBuf {
    config_dir.join("operator")
}

/// The operator remembered in `config_dir`, when there is a valid one.
pub fn remembered(config_dir: Option<&Path>) -> Option<String> {
    let text = crate::files::read_regular_text(&remembered_path(config_dir?), 256).ok()?;
    let name = text.trim();
    crate::vocab::is_valid_pseudonym(name).then(|| name.to_owned())
}

/// Remembers `name` for the next console.
pub fn remember(config_dir: &Path, name: &str) -> anyhow::Result<()> {
    crate::session::fsutil::create_private_dir_all(config_dir)?;
    crate::session::fsutil::write_atomic(&remembered_path(config_dir), format!("{name}\n").as_bytes())?;
    Ok(())
}

/// The one-field form that asks.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct OperatorForm {
    value: String,
    pub error: Option<String>,
    /// A session starts once it is answered (it was asked by the start key).
    pub then_start: bool,
}

/// What a key did to the form.
#[derive(Debug, PartialEq)]
pub enum Outcome {
    Typing,
    Cancel,
    Submit(String),
}

impl OperatorForm {
    pub fn new(current: Option<&str>, then_start: bool) -> OperatorForm {
        OperatorForm { value: current.unwrap_or_default().to_owned(), error: None, then_start }
    }

    pub fn key(&mut self, key: KeyEvent) -> Outcome {
        match key.code {
            KeyCode::Esc => return Outcome::Cancel,
            KeyCode::Enter => {
                let name = self.value.trim();
                if crate::vocab::is_valid_pseudonym(name) {
                    return Outcome::Submit(name.to_owned());
                }
                self.error = Some(format!(
                    "`{}`: initials or a staff pseudonym (letters, digits, - or _, at most 32), never a name",
                    crate::text::escape_control(name)
                ));
            }
            KeyCode::Backspace => {
                self.value.pop();
            }
            KeyCode::Char(c) if c != ' ' && self.value.chars().count() < 32 => self.value.push(c),
            _ => {}
        }
        Outcome::Typing
    }

    pub fn view(&self) -> FormView {
        FormView {
            title: "Who runs this session?".into(),
            fields: vec![FormField {
                label: "operator".into(),
                value: self.value.clone(),
                hint: "initials or a staff pseudonym; remembered for the next session".into(),
            }],
            focused: 0,
            error: self.error.clone(),
        }
    }
}
