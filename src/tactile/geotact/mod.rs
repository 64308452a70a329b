//! GEOTACT (METHODS.md, the thesis's third tactile chapter): retrieving an object buried in
//! granular media by touch. `bed` is the granular bed and its settings, `world` the rapier3d
//! physics of the bin, grains, object and the gripper's two round fingers, `calibrate` the force
//! filter's threshold and the bed's speed, `episode` one retrieval and its observation,
//! `heuristics` A2G and A2G-push, `objects` the thesis's seven objects, `policy` the learnt policy and its curriculum, `trials` the
//! methods as the trials machinery runs them, `course` the monitor's view of them.

pub mod bed;
pub mod calibrate;
pub mod course;
pub mod episode;
pub mod heuristics;
pub mod objects;
pub mod policy;
pub mod setup;
pub mod trials;
pub mod world;

pub use bed::BedConfig;
pub use world::{Gripper, Touch, World};

/// The bed a run uses unless told: the one this machine runs faster than real time.
pub const DEFAULT_BED: &str = "cpu";

/// The beds a run can be in ([`BedConfig::by_name`]), the default first.
pub const BEDS: [&str; 3] = ["cpu", "paper", "tabletop"];

/// The world's version, stored with every run: an episode is its seed and moves only in the world
/// that made it. 2: the thesis's objects, trials read with the training's noise, A2G-push's five
/// pushes on one finger, the threshold the next whole newton (2026-12-25); 1: the first.
pub const WORLD_VERSION: u32 = 2;
