//! Signal processing. The thesis's preprocessing lives here so every model uses the same one.

pub mod features;
pub mod filter;
pub mod kind;
pub mod shift;
pub mod sliding;
pub mod window;

pub use kind::{SignalKind, envelope_pair};

/// The lab's 0–1000 EMG scale, clipped and mapped to [−1, 1] (thesis preprocessing for LDA and
/// MetaEMG).
pub fn clip_scale(value: f32) -> f32 {
    value.clamp(0.0, 1000.0) / 500.0 - 1.0
}

#[cfg(test)]
mod tests {
    #[test]
    fn clip_scale_maps_the_lab_scale_onto_minus_one_one() {
        assert_eq!(
            [super::clip_scale(-5.0), super::clip_scale(0.0), super::clip_scale(500.0), super::clip_scale(1200.0)],
            [-1.0, -1.0, 0.0, 1.0]
        );
    }
}
