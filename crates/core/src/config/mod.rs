//! Protocols and profiles: embedded defaults (compiled from `protocols/` and `profiles/`) and a
//! user folder whose files override the defaults by name.

pub mod doc;
mod error;
pub mod profile;

use crate::text::closest;
pub use doc::{Doc, Seg};
pub use error::{ConfigError, line_col};

use crate::protocol::{Protocol, Stage, StageAt};
use profile::{DeviceProfile, RobotProfile, SubjectProfile};
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/embedded.rs"));
}

/// Where a definition came from: built in, or a file in the user's folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    Builtin(String),
    User(PathBuf),
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::Builtin(p) => write!(f, "built-in {p}"),
            Origin::User(p) => write!(f, "{}", p.display()),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Entry<T> {
    pub name: String,
    pub origin: Origin,
    pub text: String,
    pub value: T,
}

/// Everything the engine can be configured with, loaded and validated once.
#[derive(Debug, Clone, Default)]
pub struct Library {
    pub protocols: Vec<Entry<Protocol>>,
    pub subjects: Vec<Entry<SubjectProfile>>,
    pub devices: Vec<Entry<DeviceProfile>>,
    pub robots: Vec<Entry<RobotProfile>>,
    /// User files that did not load, each with its error: set aside so one bad file does not
    /// block every command; a lookup of that name says why it is missing.
    pub set_aside: Vec<SetAside>,
}

/// A user file the library could not load.
#[derive(Debug, Clone)]
pub struct SetAside {
    /// `protocols`, `profiles/subjects`, …
    pub folder: &'static str,
    pub name: String,
    pub error: String,
}

/// A kind of definition the library holds: how to parse and check one file.
pub trait Definition: DeserializeOwned + Sized {
    /// Every field name of the schema, for "did you mean" hints.
    const FIELDS: &'static [&'static str];

    /// What serde cannot check (ranges, cross-field rules), as an error pointing into the file.
    fn check(&self, _doc: &Doc) -> Result<(), ConfigError> {
        Ok(())
    }

    /// Reads a file: TOML, every number finite, the schema, then [`check`](Self::check).
    fn parse(file: &str, text: &str) -> Result<Self, ConfigError> {
        let doc = Doc::parse(file, text);
        doc.check_finite()?;
        let value: Self = toml::from_str(text).map_err(|e| ConfigError::from_toml(file, text, &e, Self::FIELDS))?;
        value.check(&doc)?;
        Ok(value)
    }
}

/// A model table on its own (`evaluate --model-config`), as a train stage's `model`.
impl Definition for crate::model_spec::ModelConfig {
    const FIELDS: &'static [&'static str] = &[
        "kind",
        "shrinkage",
        "input",
        "window",
        "samples",
        "pool",
        "features",
        "set",
        "trees",
        "seed",
        "width",
        "epochs",
        "learners",
        "confident_entropy",
        "unconfident_entropy",
        "output_entropy",
        "update_every",
        "features_per_learner",
    ];
    fn check(&self, doc: &Doc) -> Result<(), ConfigError> {
        self.check().map_err(|(field, why)| doc.error(&[Seg::Key(field)], why))
    }
}

impl Definition for Protocol {
    const FIELDS: &'static [&'static str] = &[
        "description",
        "version",
        "stages",
        "type",
        "name",
        "conditions",
        "recordings_per_condition",
        "rounds",
        "cue_seconds",
        "cue_order",
        "final_relax",
        "motor_delay_seconds",
        "training_recordings",
        "prompt",
        "rest_seconds",
        "seconds",
        "message",
    ];
    fn parse(file: &str, text: &str) -> Result<Self, ConfigError> {
        let doc = Doc::parse(file, text);
        doc.check_finite()?;
        let protocol: Protocol = toml::from_str(text).map_err(|e| match failing_stage(text) {
            // Errors inside a stage are reported at that stage, and say which one it is.
            Some((at, kind)) => {
                let region = doc.region(&stage_path(at));
                let mut err = ConfigError::from_toml_in(file, text, &e, Self::FIELDS, region);
                err.message = format!("{}: {}", stage_name(at, &kind), err.message);
                err
            }
            None => ConfigError::from_toml(file, text, &e, Self::FIELDS),
        })?;
        protocol.check(&doc)?;
        Ok(protocol)
    }

    fn check(&self, doc: &Doc) -> Result<(), ConfigError> {
        self.validate().map_err(|(at, field, message)| match at {
            Some(at) => {
                let kind = stage_at(self, at).map(|s| s.kind().name()).unwrap_or("?");
                let mut path = stage_path(at).to_vec();
                // A train stage's numbers are those of its model table.
                match (stage_at(self, at), field) {
                    (Some(Stage::Train(_)), "samples" | "pool") => {
                        path.extend([Seg::Key("model"), Seg::Key("input"), Seg::Key("window")])
                    }
                    (Some(Stage::Train(_)), f) if !matches!(f, "model" | "data" | "review" | "name") => {
                        path.push(Seg::Key("model"))
                    }
                    _ => {}
                }
                path.push(Seg::Key(field));
                // An unknown condition is pointed at in its list.
                if let (Some(Stage::Collect(c)), "conditions") = (stage_at(self, at), field)
                    && let Some(i) = c.conditions.iter().position(|c| !self.conditions.contains(c))
                {
                    path.push(Seg::Index(i));
                }
                let mut err = doc.error(&path, format!("{}: {message}", stage_name(at, kind)));
                err.field = Some(field.to_owned());
                err
            }
            None => doc.error(&[Seg::Key(field)], message),
        })
    }
}

fn stage_at(p: &Protocol, at: StageAt) -> Option<&Stage> {
    let top = p.stages.get(at.top)?;
    match (top, at.within) {
        (Stage::Iterate(it), Some(("first", i))) => it.first.get(i),
        (Stage::Iterate(it), Some((_, i))) => it.then.get(i),
        (s, _) => Some(s),
    }
}

/// `stages[top]` or `stages[top].first[i]`.
fn stage_path(at: StageAt) -> Vec<Seg<'static>> {
    let mut path = vec![Seg::Key("stages"), Seg::Index(at.top)];
    if let Some((block, i)) = at.within {
        path.extend([Seg::Key(block), Seg::Index(i)]);
    }
    path
}

/// "stage 2 (collect)", or "stage 1 (iterate), first 2 (collect)".
fn stage_name(at: StageAt, kind: &str) -> String {
    match at.within {
        None => format!("stage {} ({kind})", at.top + 1),
        Some((block, i)) => format!("stage {} (iterate), {block} {} ({kind})", at.top + 1, i + 1),
    }
}

/// The first stage that does not deserialise on its own, with its `type`: inside an iterate
/// block, the block's own failing stage.
fn failing_stage(text: &str) -> Option<(StageAt, String)> {
    let table: toml::Table = toml::from_str(text).ok()?;
    let stages = table.get("stages")?.as_array()?;
    let kind = |s: &toml::Value| s.get("type").and_then(|t| t.as_str()).unwrap_or("?").to_owned();
    let fails = |s: &toml::Value| s.clone().try_into::<Stage>().is_err();
    stages.iter().enumerate().find(|(_, s)| fails(s)).map(|(top, stage)| {
        let inner = ["first", "then"].into_iter().find_map(|block| {
            let list = stage.get(block)?.as_array()?;
            list.iter().position(fails).map(|i| (block, i, kind(&list[i])))
        });
        match inner {
            Some((block, i, k)) if kind(stage) == "iterate" => (StageAt { top, within: Some((block, i)) }, k),
            _ => (StageAt { top, within: None }, kind(stage)),
        }
    })
}

impl Library {
    /// The built-in defaults, then `user_dir` (if any) overriding by name.
    pub fn load(user_dir: Option<&Path>) -> Result<Library, ConfigError> {
        let mut lib = Library::default();
        let aside = &mut lib.set_aside;
        let dir = |sub: &str| user_dir.map(|d| d.join(sub));
        load_kind(&mut lib.protocols, embedded::PROTOCOLS, dir("protocols"), "protocols", aside)?;
        load_kind(&mut lib.subjects, embedded::SUBJECTS, dir("profiles/subjects"), "profiles/subjects", aside)?;
        load_kind(&mut lib.devices, embedded::DEVICES, dir("profiles/devices"), "profiles/devices", aside)?;
        load_kind(&mut lib.robots, embedded::ROBOTS, dir("profiles/robots"), "profiles/robots", aside)?;
        Ok(lib)
    }

    pub fn protocol(&self, name: &str) -> Result<&Entry<Protocol>, LookupError> {
        self.find(&self.protocols, "protocols", "protocol", name)
    }
    pub fn subject(&self, name: &str) -> Result<&Entry<SubjectProfile>, LookupError> {
        self.find(&self.subjects, "profiles/subjects", "subject", name)
    }
    pub fn device(&self, name: &str) -> Result<&Entry<DeviceProfile>, LookupError> {
        self.find(&self.devices, "profiles/devices", "device profile", name)
    }

    /// One line per user file set aside, for stderr.
    pub fn warnings(&self) -> Vec<String> {
        self.set_aside.iter().map(|s| format!("warning: `{}` left out of this command: {}", s.name, s.error)).collect()
    }

    fn find<'a, T>(
        &self,
        entries: &'a [Entry<T>],
        folder: &str,
        kind: &'static str,
        name: &str,
    ) -> Result<&'a Entry<T>, LookupError> {
        find(entries, kind, name).map_err(|mut e| {
            e.set_aside = self.set_aside.iter().find(|s| s.folder == folder && s.name == name).map(|s| s.error.clone());
            e
        })
    }
}

/// The built-in keymap text (`src/app/keymap.toml`).
pub fn builtin_keymap() -> &'static str {
    embedded::KEYMAPS.iter().find(|(n, _, _)| *n == "keymap").map(|(_, _, t)| *t).unwrap_or("")
}

/// A protocol, profile or map is a few kilobytes; this bounds what a wrong path can cost.
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;

/// Parses one file of the given kind, as `protocols validate FILE` does.
pub fn parse_file<T: Definition>(path: &Path) -> Result<T, anyhow::Error> {
    let text = crate::files::read_regular_text(path, MAX_CONFIG_BYTES)?;
    Ok(T::parse(&path.display().to_string(), &text)?)
}

/// The built-in definitions (an error there is a bug: they are checked by the tests), then the
/// user folder's files; a user file that does not read or parse is set aside, named.
fn load_kind<T: Definition>(
    out: &mut Vec<Entry<T>>,
    builtin: &[(&str, &str, &str)],
    user_dir: Option<PathBuf>,
    folder: &'static str,
    set_aside: &mut Vec<SetAside>,
) -> Result<(), ConfigError> {
    for (name, rel, text) in builtin {
        let value = T::parse(rel, text)?;
        out.push(Entry {
            name: (*name).to_owned(),
            origin: Origin::Builtin((*rel).to_owned()),
            text: (*text).to_owned(),
            value,
        });
    }
    let Some(dir) = user_dir else { return Ok(()) };
    let Ok(read) = std::fs::read_dir(&dir) else {
        return Ok(());
    };
    let mut paths: Vec<PathBuf> = read.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    paths.sort();
    for path in paths {
        let name = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
        let file = path.display().to_string();
        let parsed = crate::files::read_regular_text(&path, MAX_CONFIG_BYTES)
            .map_err(|e| format!("{file}: cannot read: {e:#}"))
            .and_then(|text| T::parse(&file, &text).map(|v| (text, v)).map_err(|e| e.to_string()));
        let (text, value) = match parsed {
            Ok(ok) => ok,
            Err(error) => {
                // An override that does not load must not fall back to the built-in silently.
                out.retain(|e| e.name != name);
                set_aside.push(SetAside { folder, name, error });
                continue;
            }
        };
        let entry = Entry { name: name.clone(), origin: Origin::User(path), text, value };
        match out.iter_mut().find(|e| e.name == name) {
            Some(existing) => *existing = entry,
            None => out.push(entry),
        }
    }
    Ok(())
}

#[derive(Debug, thiserror::Error)]
#[error("{}", self.message())]
pub struct LookupError {
    pub kind: &'static str,
    pub name: String,
    pub suggestion: Option<String>,
    pub available: Vec<String>,
    /// Why the user's file of that name was set aside.
    pub set_aside: Option<String>,
}

impl LookupError {
    fn message(&self) -> String {
        if let Some(why) = &self.set_aside {
            return format!("the {} `{}` did not load: {why}", self.kind, self.name);
        }
        let hint = self.suggestion.as_ref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default();
        format!("no {} named `{}`{hint}; available: {}", self.kind, self.name, self.available.join(", "))
    }
}

fn find<'a, T>(entries: &'a [Entry<T>], kind: &'static str, name: &str) -> Result<&'a Entry<T>, LookupError> {
    entries.iter().find(|e| e.name == name).ok_or_else(|| LookupError {
        kind,
        name: name.to_owned(),
        suggestion: closest(name, entries.iter().map(|e| e.name.as_str())).map(str::to_owned),
        available: entries.iter().map(|e| e.name.clone()).collect(),
        set_aside: None,
    })
}

/// The default user folder for overrides: `$ORTHOTACT_CONFIG`, else `$XDG_CONFIG_HOME/orthotact`.
pub fn default_user_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("ORTHOTACT_CONFIG") {
        return Some(PathBuf::from(dir));
    }
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("orthotact"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_library_loads_and_has_the_shipped_protocols() {
        let lib = Library::load(None).expect("built-in definitions are valid");
        for name in ["four-conditions", "abbreviated", "complete"] {
            assert!(lib.protocol(name).is_ok(), "missing protocol {name}");
        }
        assert!(lib.subject("S1").is_ok());
        assert!(lib.device("sim").is_ok());
    }

    #[test]
    fn a_typo_in_a_stage_field_names_file_line_and_field() {
        let text = "description = \"x\"\n\n[[stages]]\ntype = \"collect\"\nconditions = [\"arm-on-table/motor-off\"]\ncue_secnds = 5\n";
        let err = Protocol::parse("mine.toml", text).unwrap_err();
        assert_eq!((err.file.as_str(), err.line, err.field.as_deref()), ("mine.toml", 6, Some("cue_secnds")));
        assert_eq!(err.hint.as_deref(), Some("did you mean `cue_seconds`?"));
        assert!(err.to_string().starts_with("mine.toml:6:1: stage 1 (collect): unknown field `cue_secnds`"), "{err}");
    }

    #[test]
    fn an_unknown_condition_lists_the_valid_ones() {
        let text = "description = \"x\"\n[[stages]]\ntype = \"collect\"\nconditions = [\"arm-on-tabel/motor-off\"]\n";
        let err = Protocol::parse("p.toml", text).unwrap_err();
        assert_eq!((err.line, err.column, err.field.as_deref()), (4, 15, Some("conditions")), "{err}");
        assert!(err.message.contains("arm-on-table/motor-off"), "{err}");
    }

    #[test]
    fn a_wrong_type_inside_a_stage_points_at_the_value() {
        let text = "description = \"x\"\n[[stages]]\ntype = \"collect\"\nconditions = [\"arm-on-table/motor-off\"]\nrounds = \"three\"\n";
        let err = Protocol::parse("p.toml", text).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (5, Some("rounds")), "{err}");
        let text = "description = \"x\"\n[[stages]]\ntype = \"break\"\nseconds = true\n";
        let err = Protocol::parse("p.toml", text).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (4, Some("seconds")), "{err}");
    }

    #[test]
    fn an_error_in_a_later_stage_points_into_that_stage() {
        let head = "description = \"x\"\n[[stages]]\ntype = \"collect\"\nconditions = [\"arm-on-table/motor-off\"]\nrounds = 2\n";
        // A missing field: the header of the stage that lacks it.
        let err =
            Protocol::parse("p.toml", &format!("{head}[[stages]]\ntype = \"collect\"\nrounds = 3\n")).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (6, Some("conditions")), "{err}");
        assert!(err.message.starts_with("stage 2 (collect): missing field"), "{err}");
        // A bad value that also appears, valid, in an earlier stage.
        let text = format!(
            "{head}[[stages]]\ntype = \"collect\"\nconditions = [\"arm-on-table/motor-off\"]\nrounds = \"2\"\n"
        );
        let err = Protocol::parse("p.toml", &text).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (9, Some("rounds")), "{err}");
    }

    #[test]
    fn a_semantic_error_points_at_its_field() {
        let text = "description = \"x\"\n[[stages]]\ntype = \"break\"\nseconds = 1\n[[stages]]\ntype = \"collect\"\nconditions = [\"arm-on-table/motor-off\"]\nrecordings_per_condition = 2\ntraining_recordings = [3]\n";
        let err = Protocol::parse("p.toml", text).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (9, Some("training_recordings")), "{err}");
        assert!(err.message.contains("stage 2 (collect)"), "{err}");
    }

    #[test]
    fn a_replay_armband_without_a_file_is_refused() {
        let text = "description = \"x\"\n[armband]\nkind = \"replay\"\n[orthosis]\nkind = \"sim\"\n";
        let err = DeviceProfile::parse("d.toml", text).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (3, Some("kind")), "{err}");
        assert!(err.message.contains("needs `file"), "{err}");
    }

    #[test]
    fn device_profile_numbers_are_finite_and_in_range_at_their_line() {
        let text = |orthosis: &str| {
            format!("description = \"x\"\n[armband]\nkind = \"sim\"\n[orthosis]\nkind = \"sim\"\n{orthosis}\n")
        };
        for (line, field) in [
            ("travel_seconds = nan", "travel_seconds"),
            ("travel_seconds = 1e12", "travel_seconds"),
            ("heartbeat_timeout_ms = 18446744073709551615", "heartbeat_timeout_ms"),
            ("heartbeat_timeout_ms = 0", "heartbeat_timeout_ms"),
            ("baud = 0", "baud"),
        ] {
            let err = DeviceProfile::parse("d.toml", &text(line)).unwrap_err();
            assert_eq!((err.line, err.field.as_deref()), (6, Some(field)), "{line}: {err}");
        }
        assert!(DeviceProfile::parse("d.toml", &text("travel_seconds = 2.0")).is_ok());
    }

    #[test]
    fn a_serial_orthosis_without_a_port_points_at_the_orthosis() {
        let text = "description = \"x\"\n[armband]\nkind = \"sim\"\n[orthosis]\nkind = \"serial\"\n";
        let err = DeviceProfile::parse("d.toml", text).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (5, Some("kind")), "{err}");
        assert!(err.message.contains("needs `port"), "{err}");
    }

    #[test]
    fn subject_profile_numbers_are_in_range_at_their_line() {
        let base =
            std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../profiles/subjects/S1.toml"))
                .unwrap();
        for (field, bad) in [("rest_level", "inf"), ("peak_level", "1e9"), ("noise", "-1.0"), ("ramp_s", "0.0")] {
            let text = format!("{base}\n[sim]\n{field} = {bad}\n");
            let text =
                if base.contains("[sim]") { base.replace("[sim]", &format!("[sim]\n{field} = {bad}")) } else { text };
            let err = SubjectProfile::parse("s.toml", &text).unwrap_err();
            let line = text.lines().position(|l| l.starts_with(field)).unwrap() + 1;
            assert_eq!((err.line, err.field.as_deref()), (line, Some(field)), "{field} = {bad}: {err}");
        }
    }

    #[test]
    fn a_contact_drift_out_of_range_names_its_field() {
        let text = |spread: f64, tau: f64| {
            format!(
                "description = \"x\"\n[armband]\nkind = \"sim\"\n[armband.contact_drift]\nspread = {spread}\ntau_s = {tau}\n[orthosis]\nkind = \"sim\"\n"
            )
        };
        let ok = DeviceProfile::parse("d.toml", &text(0.22, 120.0)).unwrap();
        assert_eq!(ok.armband.contact_drift.map(|d| (d.spread, d.tau_s)), Some((0.22, 120.0)));
        let err = DeviceProfile::parse("d.toml", &text(2.0, 120.0)).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (5, Some("spread")), "{err}");
        let err = DeviceProfile::parse("d.toml", &text(0.2, 0.0)).unwrap_err();
        assert_eq!((err.line, err.field.as_deref()), (6, Some("tau_s")), "{err}");
    }

    #[test]
    fn the_documented_contact_drift_configuration_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/contact-drift");
        let lib = Library::load(Some(&dir)).unwrap();
        let d = lib.device("sim-multimodal").unwrap();
        assert!(matches!(d.origin, Origin::User(_)));
        assert_eq!(d.value.armband.contact_drift.map(|c| (c.spread, c.tau_s)), Some((0.22, 120.0)));
        assert!(d.value.armband.ipsilateral, "still the multimodal band");
    }

    #[test]
    fn user_files_override_builtins_by_name() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("protocols")).unwrap();
        std::fs::write(
            dir.path().join("protocols/abbreviated.toml"),
            "description = \"mine\"\n[[stages]]\ntype = \"break\"\nseconds = 3\n",
        )
        .unwrap();
        let lib = Library::load(Some(dir.path())).unwrap();
        let p = lib.protocol("abbreviated").unwrap();
        assert_eq!(p.value.description, "mine");
        assert!(matches!(p.origin, Origin::User(_)));
        let missing = lib.protocol("abreviated").unwrap_err();
        assert_eq!(missing.suggestion.as_deref(), Some("abbreviated"));
    }

    #[test]
    fn a_bad_user_file_is_set_aside_named_and_the_others_still_load() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("protocols")).unwrap();
        std::fs::write(dir.path().join("protocols/broken.toml"), "description = \"x\"\n[[stages]]\ntype = \"nap\"\n")
            .unwrap();
        std::fs::write(dir.path().join("protocols/four-conditions.toml"), "description = 3\n").unwrap();
        std::fs::write(
            dir.path().join("protocols/mine.toml"),
            "description = \"m\"\n[[stages]]\ntype = \"break\"\nseconds = 3\n",
        )
        .unwrap();
        let lib = Library::load(Some(dir.path())).unwrap();
        assert!(lib.protocol("mine").is_ok(), "the good file loads");
        assert!(lib.protocol("abbreviated").is_ok(), "the built-ins load");
        let warnings = lib.warnings();
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(warnings[0].contains("broken.toml:3:") && warnings[0].contains("`nap`"), "{}", warnings[0]);
        let err = lib.protocol("broken").unwrap_err().to_string();
        assert!(err.contains("did not load") && err.contains("broken.toml"), "{err}");
        // A broken override is not replaced by the built-in of that name behind the user's back.
        let err = lib.protocol("four-conditions").unwrap_err().to_string();
        assert!(err.contains("four-conditions.toml"), "{err}");
    }
}
