//! Tactile robot trials: environments the explorers and discriminators act in.

pub mod explorers;
pub mod tandem2d;
