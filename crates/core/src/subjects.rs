//! Enrolling a subject and editing the enrolment: a profile written 0600 into the user's config
//! folder (`profiles/subjects/<pseudonym>.toml`), validated as any profile file is, from the
//! console's form or `orthotact subjects add|edit`. No simulation knobs are asked for: a real
//! subject needs none, and the simulated armband derives them from the clinical fields.

use crate::config::profile::{Clinical, Side, SubjectProfile};
use crate::config::{Definition, Library, Origin};
use crate::session::fsutil;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// What the operator gives; `None` leaves a field as it is (unset, for a new subject).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Enrolment {
    pub id: String,
    pub description: Option<String>,
    pub fm_ue: Option<u32>,
    pub mas: Option<f64>,
    pub affected_side: Option<Side>,
    pub handedness: Option<Side>,
    pub active_finger_extension: Option<bool>,
}

/// Where a subject's enrolment lives in `config_dir`.
pub fn profile_path(config_dir: &Path, id: &str) -> PathBuf {
    config_dir.join("profiles").join("subjects").join(format!("{id}.toml"))
}

/// Enrols a new subject: refuses a pseudonym that is not one, or that the library already
/// knows (built in or enrolled), and any clinical value out of range.
pub fn enrol(config_dir: &Path, lib: &Library, e: &Enrolment) -> Result<PathBuf> {
    check_pseudonym(&e.id)?;
    if let Ok(known) = lib.subject(&e.id) {
        bail!(
            "subject `{}` is already enrolled ({}); change it with `orthotact subjects edit {0}`",
            e.id,
            known.origin
        );
    }
    let path = profile_path(config_dir, &e.id);
    if path.exists() {
        bail!("{} exists already; change it with `orthotact subjects edit {}`", path.display(), e.id);
    }
    let mut table = toml::Table::new();
    table.insert("id".into(), e.id.clone().into());
    table.insert("description".into(), e.description.clone().unwrap_or_else(|| "Enrolled subject".into()).into());
    apply(&mut table, e)?;
    write(&path, &table)
}

/// Changes the given fields of an enrolled subject, keeping the others (its simulation knobs
/// included). A built-in profile is the simulated cohort's and is not edited in place.
pub fn edit(config_dir: &Path, lib: &Library, e: &Enrolment) -> Result<PathBuf> {
    check_pseudonym(&e.id)?;
    let path = match lib.subject(&e.id) {
        Ok(entry) => match &entry.origin {
            Origin::User(p) => p.clone(),
            Origin::Builtin(rel) => bail!(
                "subject `{}` is built in ({rel}, the simulated cohort); enrol a new pseudonym, or copy the file \
                 into {} to override it",
                e.id,
                profile_path(config_dir, &e.id).display()
            ),
        },
        Err(err) => bail!("{err}; enrol it first with `orthotact subjects add {}`", e.id),
    };
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut table: toml::Table = toml::from_str(&text).with_context(|| format!("reading {}", path.display()))?;
    if let Some(d) = &e.description {
        table.insert("description".into(), d.clone().into());
    }
    apply(&mut table, e)?;
    write(&path, &table)
}

fn check_pseudonym(id: &str) -> Result<()> {
    if !crate::vocab::is_valid_pseudonym(id) {
        if crate::vocab::RESERVED_NAMES.iter().any(|r| r.eq_ignore_ascii_case(id)) {
            bail!("`{id}` is a folder name the store keeps for itself: choose another pseudonym, e.g. P07");
        }
        bail!(
            "`{}` is not a pseudonym: letters, digits, - or _ (at most 32), e.g. P07; never a name",
            crate::text::escape_control(id)
        );
    }
    Ok(())
}

/// Writes the given clinical fields into `table`'s `[clinical]`.
fn apply(table: &mut toml::Table, e: &Enrolment) -> Result<()> {
    let clinical = table.entry("clinical").or_insert_with(|| toml::Table::new().into());
    let Some(clinical) = clinical.as_table_mut() else { bail!("`clinical` is not a table") };
    let side = |s: Side| toml::Value::from(if s == Side::Left { "left" } else { "right" });
    if let Some(fm) = e.fm_ue {
        clinical.insert("fm_ue".into(), i64::from(fm).into());
    }
    if let Some(mas) = e.mas {
        clinical.insert("mas".into(), mas.into());
    }
    if let Some(s) = e.affected_side {
        clinical.insert("affected_side".into(), side(s));
    }
    if let Some(s) = e.handedness {
        clinical.insert("handedness".into(), side(s));
    }
    if let Some(x) = e.active_finger_extension {
        clinical.insert("active_finger_extension".into(), x.into());
    }
    Ok(())
}

/// Validates the profile as the library will read it, then replaces the file atomically (0600,
/// its folders 0700).
fn write(path: &Path, table: &toml::Table) -> Result<PathBuf> {
    let text = format!(
        "# Enrolled with orthotact {}; a pseudonym only, never a name.\n{}",
        env!("CARGO_PKG_VERSION"),
        toml::to_string(table)?
    );
    SubjectProfile::parse(&path.display().to_string(), &text)?;
    if let Some(dir) = path.parent() {
        fsutil::create_private_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    fsutil::write_atomic(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    Ok(path.to_path_buf())
}

/// The clinical fields in one line, as the console's detail pane and `subjects list` show them.
pub fn clinical_summary(c: &Clinical) -> String {
    let side = |s: Side| if s == Side::Left { "left" } else { "right" };
    let mut facts = vec![match c.fm_ue {
        Some(fm) => format!("FM-UE {fm}/66"),
        None => "no FM-UE score (healthy or not assessed)".into(),
    }];
    facts.extend(c.mas.map(|m| format!("MAS {m}")));
    facts.extend(c.affected_side.map(|a| format!("orthosis on the {} hand", side(a))));
    facts.extend(c.handedness.map(|a| format!("{}-handed", side(a))));
    facts.extend(
        c.active_finger_extension
            .map(|e| if e { "active finger extension" } else { "no active finger extension" }.to_owned()),
    );
    facts.join(" · ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn new(id: &str) -> Enrolment {
        Enrolment { id: id.into(), fm_ue: Some(31), affected_side: Some(Side::Left), ..Default::default() }
    }

    #[test]
    fn an_enrolled_subject_is_a_private_profile_the_library_then_knows() {
        let dir = tempfile::tempdir().unwrap();
        let lib = Library::load(Some(dir.path())).unwrap();
        let path = enrol(dir.path(), &lib, &new("P07")).unwrap();
        assert_eq!(path, profile_path(dir.path(), "P07"));
        assert_eq!(fsutil::mode(&path).unwrap(), 0o600);
        assert_eq!(fsutil::mode(path.parent().unwrap()).unwrap(), 0o700);
        let lib = Library::load(Some(dir.path())).unwrap();
        let p = &lib.subject("P07").unwrap().value;
        assert_eq!((p.clinical.fm_ue, p.clinical.affected_side, p.clinical.mas), (Some(31), Some(Side::Left), None));
        assert_eq!(p.sim, Default::default(), "no simulation knobs are asked for");
        // Enrolled twice, or over a built-in subject: refused, pointing at `edit`.
        assert!(enrol(dir.path(), &lib, &new("P07")).unwrap_err().to_string().contains("subjects edit P07"));
        assert!(enrol(dir.path(), &lib, &new("S1")).unwrap_err().to_string().contains("already enrolled"));
    }

    #[test]
    fn names_and_out_of_range_scores_are_refused_and_nothing_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let lib = Library::load(None).unwrap();
        let err = enrol(dir.path(), &lib, &new("Jane Doe")).unwrap_err().to_string();
        assert!(err.contains("not a pseudonym"), "{err}");
        let err = enrol(dir.path(), &lib, &Enrolment { fm_ue: Some(70), ..new("P08") }).unwrap_err().to_string();
        assert!(err.contains("0–66"), "{err}");
        let err = enrol(dir.path(), &lib, &Enrolment { mas: Some(f64::NAN), ..new("P08") }).unwrap_err();
        assert!(format!("{err:#}").contains("mas"), "{err:#}");
        assert!(!profile_path(dir.path(), "P08").exists());
    }

    #[test]
    fn an_edit_changes_only_the_given_fields_and_keeps_the_simulation_knobs() {
        let dir = tempfile::tempdir().unwrap();
        let path = profile_path(dir.path(), "P09");
        fsutil::create_private_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, "id = \"P09\"\ndescription = \"pilot\"\n[clinical]\nfm_ue = 20\n[sim]\nnoise = 0.3\n")
            .unwrap();
        let lib = Library::load(Some(dir.path())).unwrap();
        let e = Enrolment { id: "P09".into(), mas: Some(2.0), ..Default::default() };
        edit(dir.path(), &lib, &e).unwrap();
        let lib = Library::load(Some(dir.path())).unwrap();
        let p = &lib.subject("P09").unwrap().value;
        assert_eq!((p.clinical.fm_ue, p.clinical.mas, p.sim.noise), (Some(20), Some(2.0), 0.3));
        assert_eq!(p.description, "pilot");
        assert_eq!(fsutil::mode(&path).unwrap(), 0o600);
        // Built-in and unknown subjects are not edited.
        let e = Enrolment { id: "S2".into(), ..Default::default() };
        assert!(edit(dir.path(), &lib, &e).unwrap_err().to_string().contains("built in"));
        let e = Enrolment { id: "P10".into(), ..Default::default() };
        assert!(edit(dir.path(), &lib, &e).unwrap_err().to_string().contains("subjects add P10"));
    }
}
