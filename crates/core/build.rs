//! Build script: embeds `protocols/`, `profiles/` and the keymaps of the repository as the
//! built-in defaults.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    // The definitions live at the repository's root, beside the workspace's manifest.
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("../..");
    let root = root.canonicalize().unwrap_or(root);
    let mut out = String::new();
    embed(&mut out, "PROTOCOLS", &root, &root.join("protocols"));
    embed(&mut out, "SUBJECTS", &root, &root.join("profiles/subjects"));
    embed(&mut out, "DEVICES", &root, &root.join("profiles/devices"));
    embed(&mut out, "ROBOTS", &root, &root.join("profiles/robots"));
    embed(&mut out, "KEYMAPS", &root, &root.join("src/app"));
    let dest = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("embedded.rs");
    std::fs::write(dest, out).unwrap();
}

/// Writes `pub static NAME: &[(&str, &str, &str)]` = (name, path relative to the crate, text).
fn embed(out: &mut String, name: &str, root: &Path, dir: &Path) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(dir).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    files.sort();
    writeln!(out, "pub static {name}: &[(&str, &str, &str)] = &[").unwrap();
    for path in files {
        println!("cargo:rerun-if-changed={}", path.display());
        let stem = path.file_stem().unwrap().to_string_lossy();
        let rel = path.strip_prefix(root).unwrap();
        writeln!(
            out,
            "    ({stem:?}, {:?}, include_str!({:?})),",
            rel.display().to_string(),
            path.display().to_string()
        )
        .unwrap();
    }
    writeln!(out, "];").unwrap();
}
