//! TANDEM3D (METHODS.md, the thesis's second tactile chapter): identifying one of ten YCB
//! objects by touch with a 6-DOF floating finger. `objects` builds the objects from their
//! V-HACD decompositions, `world` sweeps the finger against them (parry3d, with `gap`'s exact
//! distances), `episode` is one
//! trial's exploration and its contact cloud, `explorers` the heuristic baselines, `course` the trials monitor's view of them.

pub mod course;
pub mod episode;
pub mod explorers;
pub mod gap;
pub mod objects;
pub mod pointnet;
pub mod trials;
pub mod world;

pub use episode::{Episode3, MAX_ACTIONS};
pub use objects::Object3;
pub use world::{Action3, Contact, Noise3, Reading3, Scene, World3};
