//! Neural model files: `<name>.safetensors` with the weights and `<name>.json` beside it with
//! what the weights need to be used again (architecture, configuration, provenance). Both 0600.

use anyhow::{Context, Result, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};
use tch::nn::VarStore;

/// Writes the weights; returns their file name (relative to `dir`) for the JSON header.
pub fn save_weights(vs: &VarStore, dir: &Path, name: &str) -> Result<String> {
    use std::os::unix::fs::PermissionsExt;
    let file = format!("{name}.safetensors");
    let weights = dir.join(&file);
    vs.save(&weights).with_context(|| format!("writing {}", weights.display()))?;
    std::fs::set_permissions(&weights, std::fs::Permissions::from_mode(0o600))
        .with_context(|| format!("making {} private", weights.display()))?;
    Ok(file)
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
