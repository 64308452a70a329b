//! orthotact: a terminal operator console for robot-learning labs.
//!
//! The engine (everything but `app`) knows nothing of the terminal; `app` maps it to the
//! `orthotact-screens` view models. See `DESIGN.md` in the lab's shared folder for the layout.

pub mod app;
pub mod cli;
pub mod clock;
pub mod config;
pub mod device;
pub mod engine;
pub mod experiment;
pub mod files;
pub mod headless;
pub mod intent;
pub mod jobs;
pub mod learn;
pub mod model_spec;
pub mod protocol;
pub mod report;
pub mod session;
pub mod signal;
pub mod signals;
pub mod stats;
pub mod subjects;
pub mod tactile;
pub mod text;
pub mod vocab;
