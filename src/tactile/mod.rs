//! Tactile robot trials: environments the explorers and discriminators act in.

pub mod tandem2d;
