//! orthotact: a terminal operator console for robot-learning labs.
//!
//! The engine (everything but `app`) knows nothing of the terminal; `app` maps it to the
//! `orthotact-screens` view models. See `DESIGN.md` in the lab's shared folder for the layout.

pub mod app;
pub mod cli;
pub mod engine;
pub mod experiment;
pub mod headless;
pub mod intent;
pub mod learn;
pub mod report;
pub mod tactile;

// The lower layers live in orthotact-core (Cargo keeps them from importing anything above);
// re-exported so that every module names them as `crate::session`, `crate::config`, ….
pub use orthotact_core::{
    clock, config, device, files, jobs, model_spec, protocol, session, signal, signals, stats, subjects, text,
    toml_path, vocab, worker,
};
