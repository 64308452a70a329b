//! Discriminators: from what the finger has learnt (a partial grid) to probabilities over the
//! objects, and whether they are sure enough to end the episode (METHODS.md: 0.98).

use crate::tactile::tandem::world::Grid;
use anyhow::Result;

/// The probability at which a discriminator's answer ends an episode.
pub const CONFIDENCE: f32 = 0.98;

#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    /// One per object, summing to 1.
    pub probabilities: Vec<f32>,
    pub best: usize,
    pub confident: bool,
}

impl Judgement {
    /// The argmax, confident at [`CONFIDENCE`].
    pub fn from_probabilities(probabilities: Vec<f32>) -> Judgement {
        let (best, p) = probabilities
            .iter()
            .copied()
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |acc, (k, p)| if p > acc.1 { (k, p) } else { acc });
        Judgement { probabilities, best, confident: p >= CONFIDENCE }
    }

    /// An explorer's own answer (all-in-one names object `k` of `objects`): sure of it alone.
    pub fn declared(k: usize, objects: usize) -> Judgement {
        let mut probabilities = vec![0.0; objects];
        if let Some(p) = probabilities.get_mut(k) {
            *p = 1.0;
        }
        Judgement { probabilities, best: k, confident: true }
    }

    /// Shannon entropy of the probabilities (nats).
    pub fn entropy(&self) -> f64 {
        self.probabilities.iter().filter(|p| **p > 0.0).map(|p| -(*p as f64) * (*p as f64).ln()).sum()
    }
}

/// Judges what a finger has learnt: TANDEM's partial grids, or TANDEM3D's contact clouds
/// (`Discriminator<[Contact]>`).
pub trait Discriminator<S: ?Sized = Grid> {
    fn name(&self) -> String;
    /// One judgement per grid (or cloud); callers batch those of parallel episodes.
    fn judge(&mut self, grids: &[&S]) -> Result<Vec<Judgement>>;
}

/// The `best` of a judgement that names no object.
pub const NO_ANSWER: usize = usize::MAX;

/// No discriminator: for an explorer that names the object itself (all-in-one). Uniform, never
/// sure, and no answer, so an episode that reaches the limit without naming one counts as wrong.
pub struct Undecided {
    pub objects: usize,
}

impl<S: ?Sized> Discriminator<S> for Undecided {
    fn name(&self) -> String {
        "none".into()
    }

    fn judge(&mut self, grids: &[&S]) -> Result<Vec<Judgement>> {
        let p = vec![1.0 / self.objects.max(1) as f32; self.objects];
        Ok(grids.iter().map(|_| Judgement { probabilities: p.clone(), best: NO_ANSWER, confident: false }).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_judgement_is_confident_only_at_the_threshold() {
        let j = Judgement::from_probabilities(vec![0.01, 0.98, 0.01]);
        assert_eq!((j.best, j.confident), (1, true));
        let j = Judgement::from_probabilities(vec![0.5, 0.3, 0.2]);
        assert_eq!((j.best, j.confident), (0, false));
        let uniform = Judgement::from_probabilities(vec![0.25; 4]);
        assert!((uniform.entropy() - 4f64.ln()).abs() < 1e-6);
        assert_eq!(Judgement::from_probabilities(vec![1.0, 0.0]).entropy(), 0.0);
    }
}
