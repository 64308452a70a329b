//! Tactile robot trials: environments the explorers and discriminators act in.

pub mod cnn;
pub mod cotrain;
pub mod discriminator;
pub mod explorers;
pub mod fit;
pub mod geotact;
pub mod icp;
pub mod monitor;
pub mod ppo;
pub mod recorded;
pub mod robot;
pub mod runs;
pub mod scene;
pub mod setup;
pub mod tandem;
pub mod tandem2d;
pub mod tandem3d;
pub mod task;
pub mod trials;
