//! Tactile robot trials: environments the explorers and discriminators act in.

pub mod cotrain;
pub mod discriminator;
pub mod explorer;
pub mod fit;
pub mod geotact;
pub mod monitor;
pub mod ppo;
pub mod runs;
pub mod scene;
pub mod setup;
pub mod tandem;
pub mod tandem3d;
pub mod task;
pub mod trials;
