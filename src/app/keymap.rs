//! Keys become typed actions through a keymap that is data: built-in TOML, overridable key by key.

use super::Action;
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use std::collections::HashMap;

/// Which keys mean what depends on what the screen shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    Home,
    Recovery,
    Check,
    Collect,
    Confirm,
    Finished,
    /// The tactile trials monitor.
    Trials,
    /// A stored session opened from the home screen.
    Stored,
    /// The trials home: a new run's settings, the stored runs and their table.
    TrialsHome,
}

impl Mode {
    pub const ALL: [Mode; 9] = [
        Mode::Home,
        Mode::Recovery,
        Mode::Check,
        Mode::Collect,
        Mode::Confirm,
        Mode::Finished,
        Mode::Trials,
        Mode::Stored,
        Mode::TrialsHome,
    ];

    pub fn section(self) -> &'static str {
        match self {
            Mode::Home => "home",
            Mode::Recovery => "recovery",
            Mode::Check => "check",
            Mode::Collect => "collect",
            Mode::Confirm => "confirm",
            Mode::Finished => "finished",
            Mode::Trials => "trials",
            Mode::Stored => "session",
            Mode::TrialsHome => "trials-home",
        }
    }
}

#[derive(Debug, Clone)]
pub struct Keymap {
    sections: HashMap<String, Vec<(String, Action)>>,
}

impl Keymap {
    /// The built-in keymap with `user` (a keymap.toml text) applied on top.
    pub fn load(user: Option<(&str, &str)>) -> anyhow::Result<Keymap> {
        let mut map = Keymap { sections: HashMap::new() };
        map.merge("built-in keymap", crate::config::builtin_keymap())?;
        if let Some((file, text)) = user {
            map.merge(file, text)?;
            // However a user remaps keys, every screen keeps an emergency stop.
            let stop = Action::Engine(crate::engine::EngineAction::EmergencyStop);
            for mode in Mode::ALL {
                let hidden = map.key_for(mode, &stop).is_none_or(|k| {
                    parse_key(&k).is_some_and(|pk| map.action(mode, KeyEvent::new(pk.0, pk.1)) != Some(stop.clone()))
                });
                if hidden {
                    anyhow::bail!("{file}: the `{}` screen would have no key for emergency-stop", mode.section());
                }
            }
            // The screens the console is left from keep a way out.
            for mode in [Mode::Home, Mode::Trials] {
                let reachable = map.key_for(mode, &Action::Quit).is_some_and(|k| {
                    parse_key(&k).is_some_and(|pk| map.action(mode, KeyEvent::new(pk.0, pk.1)) == Some(Action::Quit))
                });
                if !reachable {
                    anyhow::bail!("{file}: the `{}` screen would have no key for quit", mode.section());
                }
            }
        }
        Ok(map)
    }

    /// The built-in keymap with `<config_dir>/keymap.toml` applied on top, if there is one.
    pub fn for_config_dir(config_dir: Option<&std::path::Path>) -> anyhow::Result<Keymap> {
        let user = config_dir.map(|d| d.join("keymap.toml")).filter(|p| p.exists());
        let text = user.as_ref().map(std::fs::read_to_string).transpose()?;
        let name = user.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
        Keymap::load(text.as_deref().map(|t| (name.as_str(), t)))
    }

    fn merge(&mut self, file: &str, text: &str) -> anyhow::Result<()> {
        use crate::config::{ConfigError, Doc};
        use crate::text::closest;
        use crate::toml_path;
        let table: HashMap<String, HashMap<String, String>> =
            toml::from_str(text).map_err(|e| ConfigError::from_toml(file, text, &e, &[]))?;
        let doc = Doc::parse(file, text);
        let mut table: Vec<(String, HashMap<String, String>)> = table.into_iter().collect();
        table.sort_by(|a, b| a.0.cmp(&b.0));
        let sections: Vec<&str> = std::iter::once("global").chain(Mode::ALL.map(Mode::section)).collect();
        for (section, keys) in table {
            // A fixed order (function keys last) so help bars show the same key every run.
            let mut keys: Vec<(String, String)> = keys.into_iter().collect();
            keys.sort_by_key(|(k, _)| (is_function_key(k), k.clone()));
            if !sections.contains(&section.as_str()) {
                let mut e = doc.error(&toml_path!(section.as_str()), format!("unknown keymap section `[{section}]`"));
                e.hint = closest(&section, sections.iter().copied()).map(|s| format!("did you mean `[{s}]`?"));
                return Err(e.into());
            }
            let entries = self.sections.entry(section.clone()).or_default();
            for (key, name) in keys {
                let at = toml_path!(section.as_str(), key.as_str());
                if parse_key(&key).is_none() {
                    let mut e = doc.error(&at, format!("`{key}` is not a key name"));
                    e.hint = Some(
                        "a letter, enter, space, tab, backtab, esc, arrows, pageup, pagedown, home, end, f1…f12, \
                         ctrl-<letter>"
                            .into(),
                    );
                    return Err(e.into());
                }
                let Some(action) = Action::from_name(&name) else {
                    let mut e = doc.error(&at, format!("`{name}` is not an action"));
                    e.hint = Some(match closest(&name, Action::names()) {
                        Some(best) => format!("did you mean `{best}`?"),
                        None => format!("valid: {}", Action::names().collect::<Vec<_>>().join(", ")),
                    });
                    return Err(e.into());
                };
                entries.retain(|(k, _)| *k != key);
                entries.push((key, action));
            }
        }
        Ok(())
    }

    pub fn action(&self, mode: Mode, key: KeyEvent) -> Option<Action> {
        for section in [mode.section(), "global"] {
            if let Some(entries) = self.sections.get(section)
                && let Some((_, a)) = entries.iter().find(|(k, _)| parse_key(k).is_some_and(|pk| matches(pk, key)))
            {
                return Some(a.clone());
            }
        }
        None
    }

    /// Every key of `mode`'s screen (its own, then the global ones it does not shadow), the keys
    /// of one action together, for the `?` overlay.
    pub fn bindings(&self, mode: Mode) -> Vec<orthotact_screens::KeyHint> {
        let mut by_action: Vec<(Action, Vec<String>)> = Vec::new();
        let mut seen: Vec<&str> = Vec::new();
        for section in [mode.section(), "global"] {
            for (key, action) in self.sections.get(section).into_iter().flatten() {
                if seen.contains(&key.as_str()) {
                    continue;
                }
                seen.push(key);
                match by_action.iter_mut().find(|(a, _)| a == action) {
                    Some((_, keys)) => keys.push(key_label(key)),
                    None => by_action.push((action.clone(), vec![key_label(key)])),
                }
            }
        }
        by_action
            .into_iter()
            .map(|(action, keys)| {
                let what = action.name().map_or_else(|| format!("{action:?}"), |n| n.replace('-', " "));
                orthotact_screens::KeyHint::new(keys.join(" "), what)
            })
            .collect()
    }

    /// The key bound to `action` in `mode` (or globally), for the help bar.
    pub fn key_for(&self, mode: Mode, action: &Action) -> Option<String> {
        [mode.section(), "global"]
            .iter()
            .filter_map(|s| self.sections.get(*s))
            .find_map(|entries| entries.iter().find(|(_, a)| a == action).map(|(k, _)| k.clone()))
    }

    /// The key a yes/no question names for `action`: a letter where one is bound (`y`, `n`),
    /// else the help bar's key.
    pub fn answer_key(&self, mode: Mode, action: &Action) -> Option<String> {
        let letter = self
            .sections
            .get(mode.section())
            .and_then(|entries| entries.iter().find(|(k, a)| a == action && k.chars().count() == 1))
            .map(|(k, _)| k.clone());
        letter.or_else(|| self.hint(mode, action, "").map(|h| h.key))
    }

    /// The help bar's hint for `action`: the key an operator would look for first (named keys
    /// such as arrows and Enter before letters, function keys last), as it is printed on the key.
    pub fn hint(&self, mode: Mode, action: &Action, label: &str) -> Option<orthotact_screens::KeyHint> {
        let mut keys: Vec<&str> =
            [mode.section(), "global"].iter().filter_map(|s| self.sections.get(*s)).find_map(|entries| {
                let keys: Vec<&str> = entries.iter().filter(|(_, a)| a == action).map(|(k, _)| k.as_str()).collect();
                (!keys.is_empty()).then_some(keys)
            })?;
        keys.sort_by_key(|k| (is_function_key(k), k.chars().count() == 1, NAMED.iter().position(|n| n == k)));
        Some(orthotact_screens::KeyHint::new(key_label(keys[0]), label))
    }
}

/// Named keys in the order a help bar prefers them.
const NAMED: [&str; 14] = [
    "enter",
    "esc",
    "space",
    "tab",
    "backtab",
    "up",
    "down",
    "pageup",
    "pagedown",
    "home",
    "end",
    "left",
    "right",
    "backspace",
];

/// A key name as printed on the keyboard: `↑`, `Enter`, `SPACE`, `Ctrl-C`, `F1`.
pub fn key_label(name: &str) -> String {
    // Chords are printed as on the key caps: Ctrl-C.
    if let Some(rest) = name.strip_prefix("ctrl-") {
        return format!("Ctrl-{}", key_label(rest).to_uppercase());
    }
    if let Some(rest) = name.strip_prefix("alt-") {
        return format!("Alt-{}", key_label(rest).to_uppercase());
    }
    match name {
        "up" => "↑".into(),
        "down" => "↓".into(),
        "pageup" => "PgUp".into(),
        "pagedown" => "PgDn".into(),
        "left" => "←".into(),
        "right" => "→".into(),
        "space" => "SPACE".into(),
        "backtab" => "Shift-Tab".into(),
        f if is_function_key(f) => f.to_uppercase(),
        // Letters as typed: `q`, not `Q`, which reads as Shift-q.
        c if c.chars().count() == 1 => c.into(),
        other => {
            let mut chars = other.chars();
            chars.next().map(|c| c.to_uppercase().chain(chars).collect()).unwrap_or_default()
        }
    }
}

fn is_function_key(name: &str) -> bool {
    name.len() > 1 && name.starts_with('f') && name[1..].chars().all(|c| c.is_ascii_digit())
}

fn matches((code, mods): (KeyCode, KeyModifiers), key: KeyEvent) -> bool {
    let relevant = key.modifiers & (KeyModifiers::CONTROL | KeyModifiers::ALT);
    code == key.code && mods == relevant || matches!((code, key.code), (KeyCode::BackTab, KeyCode::BackTab))
}

pub fn parse_key(name: &str) -> Option<(KeyCode, KeyModifiers)> {
    let (mods, base) = match name.strip_prefix("ctrl-") {
        Some(rest) => (KeyModifiers::CONTROL, rest),
        None => match name.strip_prefix("alt-") {
            Some(rest) => (KeyModifiers::ALT, rest),
            None => (KeyModifiers::NONE, name),
        },
    };
    let code = match base {
        "enter" => KeyCode::Enter,
        "space" => KeyCode::Char(' '),
        "tab" => KeyCode::Tab,
        "backtab" => KeyCode::BackTab,
        "esc" => KeyCode::Esc,
        "up" => KeyCode::Up,
        "down" => KeyCode::Down,
        "pageup" => KeyCode::PageUp,
        "pagedown" => KeyCode::PageDown,
        "home" => KeyCode::Home,
        "end" => KeyCode::End,
        "left" => KeyCode::Left,
        "right" => KeyCode::Right,
        "backspace" => KeyCode::Backspace,
        f if f.starts_with('f') && f.len() > 1 => KeyCode::F(f[1..].parse().ok()?),
        c if c.chars().count() == 1 => KeyCode::Char(c.chars().next()?),
        _ => return None,
    };
    Some((code, mods))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::EngineAction;
    use crate::protocol::OperatorAction;

    fn key(c: KeyCode) -> KeyEvent {
        KeyEvent::new(c, KeyModifiers::NONE)
    }

    #[test]
    fn emergency_stop_is_one_key_in_the_collection_screen() {
        let km = Keymap::load(None).unwrap();
        assert_eq!(
            km.action(Mode::Collect, key(KeyCode::Char(' '))),
            Some(Action::Engine(EngineAction::EmergencyStop))
        );
        assert_eq!(km.action(Mode::Collect, key(KeyCode::Char('p'))), Some(Action::TogglePause));
        assert_eq!(
            km.action(Mode::Collect, key(KeyCode::Char('r'))),
            Some(Action::Engine(EngineAction::Protocol(OperatorAction::Redo)))
        );
        assert_eq!(km.action(Mode::Home, KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)), Some(Action::Quit));
        for mode in [Mode::Collect, Mode::Confirm, Mode::Finished] {
            assert_eq!(
                km.action(mode, key(KeyCode::Char(' '))),
                Some(Action::Engine(EngineAction::EmergencyStop)),
                "{mode:?}"
            );
        }
    }

    #[test]
    fn a_user_keymap_overrides_key_by_key() {
        let km = Keymap::load(Some(("mine.toml", "[collect]\nx = \"emergency-stop\"\np = \"note\"\n"))).unwrap();
        assert_eq!(
            km.action(Mode::Collect, key(KeyCode::Char('x'))),
            Some(Action::Engine(EngineAction::EmergencyStop))
        );
        assert_eq!(km.action(Mode::Collect, key(KeyCode::Char('p'))), Some(Action::OpenNote));
        // untouched keys keep their defaults
        assert_eq!(
            km.action(Mode::Collect, key(KeyCode::Char(' '))),
            Some(Action::Engine(EngineAction::EmergencyStop))
        );
        let err = Keymap::load(Some(("mine.toml", "[collect]\nx = \"explode\"\n"))).unwrap_err();
        assert!(err.to_string().contains("`explode` is not an action"), "{err}");
    }

    #[test]
    fn a_user_keymap_cannot_take_the_emergency_stop_away() {
        let text = "[global]\nspace = \"quit\"\nf1 = \"quit\"\n";
        let err = Keymap::load(Some(("mine.toml", text))).unwrap_err();
        assert!(err.to_string().contains("no key for emergency-stop"), "{err}");
        // Moving it to another key is fine.
        let km = Keymap::load(Some(("mine.toml", "[global]\nspace = \"quit\"\n"))).unwrap();
        assert_eq!(
            km.action(Mode::Collect, KeyEvent::new(KeyCode::F(1), KeyModifiers::NONE)),
            Some(Action::Engine(EngineAction::EmergencyStop))
        );
        assert_eq!(km.key_for(Mode::Collect, &Action::Engine(EngineAction::EmergencyStop)).as_deref(), Some("f1"));
    }

    #[test]
    fn keymap_mistakes_name_their_line() {
        let err = Keymap::load(Some(("mine.toml", "[collect]\np = \"pause\"\nx = \"explode\"\n"))).unwrap_err();
        let err = err.downcast::<crate::config::ConfigError>().expect("a located error");
        assert_eq!((err.file.as_str(), err.line, err.field.as_deref()), ("mine.toml", 3, Some("x")), "{err}");
        let err = Keymap::load(Some(("mine.toml", "[collect]\n\nbanana-key = \"pause\"\n"))).unwrap_err();
        assert!(err.to_string().starts_with("mine.toml:3:1: "), "{err}");
        let err = Keymap::load(Some(("mine.toml", "[colect]\np = \"pause\"\n"))).unwrap_err();
        assert!(err.to_string().contains("did you mean `[collect]`?"), "{err}");
    }

    #[test]
    fn a_user_keymap_cannot_take_every_way_out_away() {
        let text = "[global]\nctrl-c = \"refresh\"\n[home]\nq = \"refresh\"\n";
        let err = Keymap::load(Some(("mine.toml", text))).unwrap_err();
        assert!(err.to_string().contains("`home` screen would have no key for quit"), "{err}");
        // Another key for it is fine.
        let km = Keymap::load(Some((
            "mine.toml",
            "[global]\nctrl-c = \"refresh\"\n[home]\nx = \"quit\"\n[trials]\nx = \"quit\"\n",
        )))
        .unwrap();
        assert_eq!(km.action(Mode::Home, key(KeyCode::Char('x'))), Some(Action::Quit));
    }

    #[test]
    fn help_bars_name_the_same_key_every_run() {
        let km = Keymap::load(None).unwrap();
        assert_eq!(km.key_for(Mode::Collect, &Action::Engine(EngineAction::EmergencyStop)).as_deref(), Some("space"));
    }

    #[test]
    fn help_bars_print_keys_as_the_keyboard_does_and_prefer_named_keys() {
        let km = Keymap::load(None).unwrap();
        let shown = |mode, action: Action| km.hint(mode, &action, "x").unwrap().key;
        // Home binds both `k` and the arrow to up: the arrow is shown.
        assert_eq!(shown(Mode::Home, Action::Up), "↑");
        assert_eq!(shown(Mode::Home, Action::Down), "↓");
        assert_eq!(shown(Mode::Home, Action::NextPanel), "Tab");
        assert_eq!(shown(Mode::Home, Action::StartSession), "Enter");
        assert_eq!(shown(Mode::Home, Action::Quit), "q");
        assert_eq!(shown(Mode::Collect, Action::Engine(EngineAction::EmergencyStop)), "SPACE");
        assert_eq!(km.hint(Mode::Recovery, &Action::StartSession, "x"), None);
        for (name, label) in
            [("ctrl-c", "Ctrl-C"), ("f12", "F12"), ("backtab", "Shift-Tab"), ("esc", "Esc"), ("a", "a")]
        {
            assert_eq!(key_label(name), label);
        }
    }
}
