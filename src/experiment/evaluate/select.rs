//! Which stored recordings, and which of their rows, a fold uses: `--train` and `--test`.

use crate::protocol::Condition;
use crate::session::catalogue::Stored;
use crate::session::conditions::wildcard;
use serde::Serialize;

/// Which rows of a recording a fold uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Part {
    #[default]
    All,
    /// The first relax → open → relax → close round.
    FirstRound,
    /// Everything after it.
    Rest,
}

impl Part {
    pub fn name(self) -> &'static str {
        match self {
            Part::All => "all",
            Part::FirstRound => "first round",
            Part::Rest => "after the first round",
        }
    }
}

/// What one key accepts: one value or a list `a|b|c`, negated by a leading `!` (any value but
/// these).
#[derive(Debug, Clone, PartialEq)]
pub struct Choice<T> {
    pub negated: bool,
    pub any_of: Vec<T>,
}

impl<T> Choice<T> {
    /// Exactly one value, not negated.
    pub fn one(value: T) -> Self {
        Choice { negated: false, any_of: vec![value] }
    }

    /// Whether a recording whose value `is` passes.
    pub fn admits(&self, is: impl Fn(&T) -> bool) -> bool {
        self.any_of.iter().any(is) != self.negated
    }

    fn parse(key: &str, v: &str, one: impl Fn(&str) -> Result<T, String>) -> Result<Self, String> {
        let (negated, list) = match v.strip_prefix('!') {
            Some(rest) => (true, rest),
            None => (false, v),
        };
        let any_of = list
            .split('|')
            .map(str::trim)
            .map(|x| if x.is_empty() { Err(format!("{key}: an empty value in `{v}`")) } else { one(x) })
            .collect::<Result<Vec<T>, String>>()?;
        Ok(Choice { negated, any_of })
    }
}

/// A selection of stored recordings: `subject=p4,condition=!resting/motor-off,round=first`.
/// Keys: `subject`, `session` (id or its date part), `day`, `condition`, `recording` (a pattern
/// on the name, `*` and `?`), `round` (`all`, `first`, `rest`). Every key given must match; a
/// value may be a list `a|b|c` (any of them) and may start with `!` (none of them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selector {
    pub subject: Option<Choice<String>>,
    pub session: Option<Choice<String>>,
    pub day: Option<Choice<u32>>,
    pub condition: Option<Choice<Condition>>,
    pub recording: Option<Choice<String>>,
    pub round: Part,
}

/// The keys a selection takes, for `--help` and the "did you mean" hint.
pub const KEYS: [&str; 6] = ["subject", "session", "day", "condition", "recording", "round"];

impl std::str::FromStr for Selector {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut sel = Selector::default();
        let text = |x: &str| Ok(x.to_owned());
        for pair in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = pair.split_once('=').ok_or_else(|| format!("`{pair}`: write key=value"))?;
            let (k, v) = (k.trim(), v.trim());
            match k {
                "subject" => sel.subject = Some(Choice::parse(k, v, text)?),
                "session" => sel.session = Some(Choice::parse(k, v, text)?),
                "day" => {
                    sel.day = Some(Choice::parse(k, v, |x| x.parse().map_err(|_| format!("day `{x}`: a number")))?)
                }
                "condition" => sel.condition = Some(Choice::parse(k, v, Condition::new)?),
                "recording" => sel.recording = Some(Choice::parse(k, v, text)?),
                "round" => {
                    sel.round = match v {
                        "all" => Part::All,
                        "first" => Part::FirstRound,
                        "rest" => Part::Rest,
                        _ => return Err(format!("round `{v}`: all, first or rest (one of them)")),
                    }
                }
                other => {
                    let hint = crate::text::closest(other, KEYS).map(|k| format!(" (did you mean `{k}`?)"));
                    return Err(format!("unknown key `{other}`{}", hint.unwrap_or_default()));
                }
            }
        }
        Ok(sel)
    }
}

impl Selector {
    pub fn matches(&self, r: &Stored) -> bool {
        let session_ok = |s: &String| {
            r.session == *s
                || r.session.split_once('/').is_some_and(|(_, date)| date == s || date.starts_with(s.as_str()))
        };
        self.subject.as_ref().is_none_or(|c| c.admits(|s| r.subject == *s))
            && self.session.as_ref().is_none_or(|c| c.admits(session_ok))
            && self.day.as_ref().is_none_or(|c| c.admits(|d| r.day == *d))
            && self.condition.as_ref().is_none_or(|c| c.admits(|k| r.condition == *k))
            && self.recording.as_ref().is_none_or(|c| c.admits(|p| wildcard(p, &r.name()) || wildcard(p, &r.file)))
    }

    pub fn select(&self, cat: &[Stored]) -> Vec<(usize, Part)> {
        (0..cat.len()).filter(|&i| self.matches(&cat[i])).map(|i| (i, self.round)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_and_negations_parse() {
        let s: Selector = "subject=p4|p7, condition=!resting/motor-off, recording=*R_0*|*R_1*".parse().unwrap();
        assert_eq!(s.subject, Some(Choice { negated: false, any_of: vec!["p4".into(), "p7".into()] }));
        let c = s.condition.unwrap();
        assert!(c.negated);
        assert_eq!(c.any_of, vec![Condition::new("resting/motor-off").unwrap()]);
        assert_eq!(s.recording.unwrap().any_of.len(), 2);
        let d: Selector = "day=!1|3".parse().unwrap();
        let d = d.day.unwrap();
        assert!(d.admits(|x| *x == 2) && !d.admits(|x| *x == 1) && !d.admits(|x| *x == 3));
    }

    #[test]
    fn bad_values_are_named() {
        let e = "subject=p4||p7".parse::<Selector>().unwrap_err();
        assert!(e.contains("empty value"), "{e}");
        let e = "day=1|x".parse::<Selector>().unwrap_err();
        assert!(e.contains("day `x`"), "{e}");
        let e = "subjekt=p4".parse::<Selector>().unwrap_err();
        assert!(e.contains("did you mean `subject`"), "{e}");
        let e = "round=first|rest".parse::<Selector>().unwrap_err();
        assert!(e.contains("one of them"), "{e}");
    }
}
