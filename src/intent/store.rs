//! Neural model files: `<name>.safetensors` with the weights and `<name>.json` beside it with
//! what the weights need to be used again (architecture, configuration, provenance). Both 0600.

use anyhow::{Context, Result, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use tch::nn::VarStore;

/// Writes the weights atomically (beside them first, made private and durable, then renamed
/// over the old ones): a crash mid-write leaves the previous weights whole, so the JSON that
/// vouches for them is never left pointing at a torn file. Returns their file name (relative to
/// `dir`) for the JSON header.
pub fn save_weights(vs: &VarStore, dir: &Path, name: &str) -> Result<String> {
    use std::os::unix::fs::PermissionsExt;
    let file = format!("{name}.safetensors");
    let weights = dir.join(&file);
    // libtorch picks the format by the extension: the temporary file keeps it.
    let tmp = dir.join(format!(".{name}.tmp.safetensors"));
    vs.save(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o600))
        .with_context(|| format!("making {} private", tmp.display()))?;
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .and_then(|_| std::fs::rename(&tmp, &weights))
        .and_then(|_| crate::session::fsutil::sync_dir(dir))
        .with_context(|| format!("writing {}", weights.display()))?;
    Ok(file)
}

/// Loads weights saved by [`save_weights`] into `vs`, refusing a file of another shape or one
/// holding a NaN or an infinity (a model that says nothing but would be used as if it did).
pub fn load_weights(vs: &mut VarStore, weights: &Path) -> Result<()> {
    vs.load(weights).with_context(|| format!("reading {}", weights.display()))?;
    let finite = tch::no_grad(|| vs.variables().values().all(|t| t.isfinite().all().int64_value(&[]) == 1));
    if !finite {
        bail!("{}: weights that are not finite (NaN or ∞): refused", weights.display());
    }
    Ok(())
}

/// Writes the JSON header atomically; returns its path.
pub fn save_header<T: Serialize>(header: &T, dir: &Path, name: &str) -> Result<PathBuf> {
    let json = dir.join(format!("{name}.json"));
    crate::session::fsutil::write_atomic(&json, &serde_json::to_vec_pretty(header)?)
        .with_context(|| format!("writing {}", json.display()))?;
    Ok(json)
}

/// Reads a header and checks its `format` (as named by `format_of`).
pub fn load_header<T: DeserializeOwned>(json: &Path, format: &str, format_of: impl Fn(&T) -> &str) -> Result<T> {
    let text = std::fs::read_to_string(json).with_context(|| format!("reading {}", json.display()))?;
    let header: T = serde_json::from_str(&text).with_context(|| format!("{}: not a {format} file", json.display()))?;
    if format_of(&header) != format {
        bail!("{}: format `{}` is not {format}", json.display(), format_of(&header));
    }
    Ok(header)
}

/// Where a header's weights file lies.
pub fn weights_path(json: &Path, file: &str) -> PathBuf {
    json.parent().unwrap_or(Path::new(".")).join(file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_replaced_whole_private_and_leave_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let vs = VarStore::new(tch::Device::Cpu);
        let mut w = vs.root().var("w", &[3], tch::nn::Init::Const(1.5));
        let file = save_weights(&vs, dir.path(), "policy").unwrap();
        tch::no_grad(|| w.copy_(&tch::Tensor::from_slice(&[2.0f32, 3.0, 4.0])));
        assert_eq!(save_weights(&vs, dir.path(), "policy").unwrap(), file);
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["policy.safetensors"], "only the weights, no temporary file");
        assert_eq!(crate::session::fsutil::mode(&dir.path().join(&file)).unwrap() & 0o777, 0o600);
        let mut back = VarStore::new(tch::Device::Cpu);
        let v = back.root().var("w", &[3], tch::nn::Init::Const(0.0));
        back.load(dir.path().join(&file)).unwrap();
        assert_eq!(Vec::<f32>::try_from(&v).unwrap(), [2.0, 3.0, 4.0], "the second save's values");
    }

    /// Issue 35, item 12: a weights file full of NaN (or holding one ∞) is refused by name.
    #[test]
    fn weights_that_are_not_finite_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        for bad in [f32::NAN, f32::INFINITY] {
            let vs = VarStore::new(tch::Device::Cpu);
            let _w = vs.root().var("w", &[3], tch::nn::Init::Const(f64::from(bad)));
            let file = save_weights(&vs, dir.path(), "cnn").unwrap();
            let mut back = VarStore::new(tch::Device::Cpu);
            let _v = back.root().var("w", &[3], tch::nn::Init::Const(0.0));
            let err = load_weights(&mut back, &dir.path().join(&file)).unwrap_err();
            assert!(format!("{err:#}").contains("cnn.safetensors: weights that are not finite"), "{err:#}");
        }
        let vs = VarStore::new(tch::Device::Cpu);
        let _w = vs.root().var("w", &[3], tch::nn::Init::Const(0.5));
        let file = save_weights(&vs, dir.path(), "good").unwrap();
        let mut back = VarStore::new(tch::Device::Cpu);
        let _v = back.root().var("w", &[3], tch::nn::Init::Const(0.0));
        load_weights(&mut back, &dir.path().join(file)).unwrap();
    }
}
