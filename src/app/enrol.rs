//! The home screen's enrolment form: fields typed into, checked on Enter; a wrong value keeps
//! the form open with what was typed and says which field and why.

use crate::config::profile::Side;
use crate::subjects::Enrolment;
use crossterm::event::{KeyCode, KeyEvent};
use orthotact_screens::{FormField, FormView};

/// The fields, in the order Tab visits them: (label, hint).
const FIELDS: [(&str, &str); 6] = [
    ("pseudonym", "letters, digits, - or _; never a name"),
    ("orthosis hand", "left or right, optional"),
    ("FM-UE", "0–66, optional"),
    ("MAS", "0–4 (1+ as 1.5), optional"),
    ("finger extension", "yes or no, optional"),
    ("description", "a line for the home screen, no names; optional"),
];

#[derive(Debug, Default, Clone, PartialEq)]
pub struct EnrolForm {
    values: [String; FIELDS.len()],
    focused: usize,
    pub error: Option<String>,
    /// Editing an enrolled subject: its pseudonym stays as it is.
    pub editing: bool,
}

/// What a key did to the form.
#[derive(Debug, PartialEq)]
pub enum Outcome {
    Typing,
    Cancel,
    Submit(Enrolment),
}

impl EnrolForm {
    /// The form of an enrolled subject, filled with what its profile says; every field but the
    /// pseudonym can change (an empty one leaves its value as it is).
    pub fn editing(subject: &crate::config::profile::SubjectProfile) -> EnrolForm {
        let c = &subject.clinical;
        let side = |s: Side| if s == Side::Left { "left" } else { "right" };
        let values = [
            subject.id.clone(),
            c.affected_side.map_or(String::new(), |s| side(s).into()),
            c.fm_ue.map_or(String::new(), |f| f.to_string()),
            c.mas.map_or(String::new(), |m| if m == 1.5 { "1+".into() } else { m.to_string() }),
            c.active_finger_extension.map_or(String::new(), |f| if f { "yes".into() } else { "no".into() }),
            subject.description.clone(),
        ];
        EnrolForm { values, focused: 1, error: None, editing: true }
    }

    pub fn key(&mut self, key: KeyEvent) -> Outcome {
        let n = FIELDS.len();
        match key.code {
            KeyCode::Esc => return Outcome::Cancel,
            KeyCode::Enter => match self.enrolment() {
                Ok(e) => return Outcome::Submit(e),
                Err(e) => self.error = Some(e),
            },
            KeyCode::Tab | KeyCode::Down => self.focused = (self.focused + 1) % n,
            KeyCode::BackTab | KeyCode::Up => self.focused = (self.focused + n - 1) % n,
            // An enrolled subject keeps its pseudonym: its sessions are filed under it.
            _ if self.editing && self.focused == 0 => {}
            KeyCode::Backspace => {
                self.values[self.focused].pop();
            }
            // A pseudonym has no spaces; the description may.
            KeyCode::Char(' ') if self.focused == 0 => {}
            KeyCode::Char(c) if self.values[self.focused].chars().count() < 120 => self.values[self.focused].push(c),
            _ => {}
        }
        Outcome::Typing
    }

    /// The typed values as an enrolment, or what is wrong with the first wrong field.
    fn enrolment(&self) -> Result<Enrolment, String> {
        let v = |i: usize| self.values[i].trim();
        let optional = |i: usize| (!v(i).is_empty()).then(|| v(i));
        if v(0).is_empty() {
            return Err("pseudonym: type one (e.g. P07)".into());
        }
        let affected_side = match optional(1) {
            None => None,
            Some("left" | "l") => Some(Side::Left),
            Some("right" | "r") => Some(Side::Right),
            Some(other) => return Err(format!("orthosis hand `{other}`: left or right")),
        };
        let fm_ue = match optional(2) {
            None => None,
            Some(t) => match t.parse::<u32>() {
                Ok(x) if x <= 66 => Some(x),
                _ => return Err(format!("FM-UE `{t}`: a whole number from 0 to 66")),
            },
        };
        let mas = match optional(3) {
            None => None,
            Some("1+") => Some(1.5),
            Some(t) => match t.parse::<f64>() {
                Ok(x) if (0.0..=4.0).contains(&x) => Some(x),
                _ => return Err(format!("MAS `{t}`: a number from 0 to 4 (1+ as 1.5)")),
            },
        };
        let active_finger_extension = match optional(4) {
            None => None,
            Some("yes" | "y") => Some(true),
            Some("no" | "n") => Some(false),
            Some(other) => return Err(format!("finger extension `{other}`: yes or no")),
        };
        Ok(Enrolment {
            id: v(0).to_owned(),
            description: optional(5).map(str::to_owned),
            fm_ue,
            mas,
            affected_side,
            handedness: None,
            active_finger_extension,
        })
    }

    pub fn view(&self) -> FormView {
        FormView {
            title: if self.editing { format!("Edit subject {}", self.values[0]) } else { "Enrol a subject".into() },
            fields: FIELDS
                .iter()
                .zip(&self.values)
                .map(|((label, hint), value)| FormField {
                    label: (*label).into(),
                    value: value.clone(),
                    hint: (*hint).into(),
                })
                .collect(),
            focused: self.focused,
            error: self.error.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossterm::event::KeyModifiers;

    fn typed(form: &mut EnrolForm, text: &str) {
        for c in text.chars() {
            form.key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
        }
    }

    fn press(form: &mut EnrolForm, code: KeyCode) -> Outcome {
        form.key(KeyEvent::new(code, KeyModifiers::NONE))
    }

    #[test]
    fn the_form_reads_what_was_typed_and_keeps_it_when_a_field_is_wrong() {
        let mut f = EnrolForm::default();
        assert_eq!(press(&mut f, KeyCode::Enter), Outcome::Typing);
        assert!(f.error.as_deref().unwrap().starts_with("pseudonym"));
        typed(&mut f, "P 07");
        press(&mut f, KeyCode::Tab);
        typed(&mut f, "left");
        press(&mut f, KeyCode::Tab);
        typed(&mut f, "70");
        assert_eq!(press(&mut f, KeyCode::Enter), Outcome::Typing);
        assert!(f.error.as_deref().unwrap().contains("0 to 66"), "{:?}", f.error);
        assert_eq!(f.view().fields[0].value, "P07", "a space is no part of a pseudonym");
        press(&mut f, KeyCode::Backspace);
        press(&mut f, KeyCode::BackTab);
        press(&mut f, KeyCode::BackTab);
        press(&mut f, KeyCode::BackTab);
        assert_eq!(f.view().focused, 5, "Tab and Shift-Tab wrap round");
        typed(&mut f, "second cohort");
        let Outcome::Submit(e) = press(&mut f, KeyCode::Enter) else { panic!("{:?}", f.error) };
        assert_eq!(e.id, "P07");
        assert_eq!((e.fm_ue, e.affected_side, e.mas), (Some(7), Some(Side::Left), None));
        assert_eq!(e.description.as_deref(), Some("second cohort"));
        assert_eq!(press(&mut f, KeyCode::Esc), Outcome::Cancel);
    }

    #[test]
    fn an_enrolled_subject_edits_from_its_profile_and_keeps_its_pseudonym() {
        let lib = crate::config::Library::load(None).unwrap();
        let s4 = &lib.subjects.iter().find(|s| s.name == "S4").unwrap().value;
        let mut f = EnrolForm::editing(s4);
        assert_eq!(f.view().title, "Edit subject S4");
        assert_eq!(f.view().focused, 1, "the pseudonym is not for editing");
        assert_eq!(f.view().fields[2].value, s4.clinical.fm_ue.map_or(String::new(), |v| v.to_string()));
        press(&mut f, KeyCode::BackTab);
        typed(&mut f, "X");
        press(&mut f, KeyCode::Backspace);
        assert_eq!(f.view().fields[0].value, "S4", "typing there changes nothing");
        press(&mut f, KeyCode::Tab);
        press(&mut f, KeyCode::Tab);
        for _ in 0..3 {
            press(&mut f, KeyCode::Backspace);
        }
        typed(&mut f, "40");
        let Outcome::Submit(e) = press(&mut f, KeyCode::Enter) else { panic!("{:?}", f.error) };
        assert_eq!((e.id.as_str(), e.fm_ue), ("S4", Some(40)));
        assert_eq!(e.description.as_deref(), Some(s4.description.as_str()).filter(|d| !d.is_empty()));
    }
}
