//! Build script: rpath to libtorch so the binary runs without LD_LIBRARY_PATH (the built-in
//! protocols and profiles are embedded by orthotact-core's).

fn main() {
    // torch-sys publishes its library folder only to packages that depend on it directly
    // (it declares `links = "tch"`), which is why orthotact lists torch-sys itself.
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        // `learn` loads the CUDA backend from here at run time (see learn::default_device).
        println!("cargo:rustc-env=ORTHOTACT_LIBTORCH_LIB={lib}");
    }
}
