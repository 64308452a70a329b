//! TANDEM3D (METHODS.md, the thesis's second tactile chapter): identifying one of ten YCB
//! objects by touch with a 6-DOF floating finger. `objects` builds the objects from their
//! V-HACD decompositions, `world` sweeps the finger against them (parry3d, with `gap`'s exact
//! distances), `episode` is one trial's exploration and its contact cloud, `explorers` the
//! heuristic baselines, `pointnet` the discriminator, `icp` edge-ICP's and PPO-ICP's, `policy` the
//! learnt explorer and `cotrain` its co-training, `course` the trials monitor's view of them.

pub mod cotrain;
pub mod course;
pub mod episode;
pub mod explorers;
pub mod gap;
pub mod icp;
pub mod objects;
pub mod pointnet;
pub mod policy;
pub mod setup;
pub mod trials;
pub mod world;

pub use episode::{Episode3, MAX_ACTIONS};

/// The world's version, stored with every run: an episode is its seed and moves only in the world
/// that made it. 3: the thesis's contact noise, false contacts only, anywhere on the finger
/// (2026-12-25); 2: the thesis's placement, corner start, workspace and return rule, closed-form
/// gaps (2026-12-21); 1 (stored as none): the first world.
pub const WORLD_VERSION: u32 = 3;
pub use objects::Object3;
pub use world::{Action3, Contact, Noise3, Reading3, Scene, World3};
