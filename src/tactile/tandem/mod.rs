//! TANDEM (METHODS.md, the thesis's first tactile chapter): identifying a 2D polygon by touch on
//! a 60 × 60 occupancy grid. `world` is the grid, the polygons and one episode's exploration,
//! `explorers` the heuristic baselines, `grids` the discriminator's training grids, `cnn` the discriminator, `icp` edge-ICP's, `cotrain` the
//! learnt explorer and its co-training, `trials` the methods as the trials machinery runs them,
//! `course` the monitor's view of them, `setup` how a run of them opens, `robot` what moves the
//! finger (simulated, or a real arm's bridge) and `recorded` the real robot's logs.

pub mod cnn;
pub mod cotrain;
pub mod course;
pub mod explorers;
pub mod grids;
pub mod icp;
pub mod recorded;
pub mod robot;
pub mod setup;
pub mod trials;
pub mod world;
