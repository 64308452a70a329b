//! Build script: (1) rpath to libtorch so the binary runs without LD_LIBRARY_PATH,
//! (2) embeds `protocols/` and `profiles/` as the built-in defaults.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    // torch-sys publishes its library folder only to packages that depend on it directly
    // (it declares `links = "tch"`), which is why orthotact lists torch-sys itself.
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        // `learn` loads the CUDA backend from here at run time (see learn::default_device).
        println!("cargo:rustc-env=ORTHOTACT_LIBTORCH_LIB={lib}");
    }
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let mut out = String::new();
    embed(&mut out, "PROTOCOLS", &root.join("protocols"));
    embed(&mut out, "SUBJECTS", &root.join("profiles/subjects"));
    embed(&mut out, "DEVICES", &root.join("profiles/devices"));
    embed(&mut out, "ROBOTS", &root.join("profiles/robots"));
    embed(&mut out, "KEYMAPS", &root.join("src/app"));
    let dest = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("embedded.rs");
    std::fs::write(dest, out).unwrap();
}

/// Writes `pub static NAME: &[(&str, &str, &str)]` = (name, path relative to the crate, text).
fn embed(out: &mut String, name: &str, dir: &Path) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(dir).map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    files.sort();
    writeln!(out, "pub static {name}: &[(&str, &str, &str)] = &[").unwrap();
    for path in files {
        println!("cargo:rerun-if-changed={}", path.display());
        let stem = path.file_stem().unwrap().to_string_lossy();
        let rel = path.strip_prefix(std::env::var("CARGO_MANIFEST_DIR").unwrap()).unwrap();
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
