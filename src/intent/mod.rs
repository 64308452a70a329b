//! Intents and the classifiers that infer them, behind one [`model::IntentModel`] trait.

pub mod input;
pub mod lda;
pub mod live;
pub mod metrics;
pub mod model;
pub mod semiemg;
pub mod stats;
pub mod tsne;

use serde::{Deserialize, Serialize};

/// The lab's label convention, kept in every file format: `0 relax, 1 open, 2 close`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Intent {
    Relax,
    Open,
    Close,
}

impl Intent {
    pub const ALL: [Intent; 3] = [Intent::Relax, Intent::Open, Intent::Close];

    pub fn label(self) -> u8 {
        self as u8
    }

    pub fn from_label(label: u8) -> Option<Intent> {
        Intent::ALL.get(label as usize).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Intent::Relax => "relax",
            Intent::Open => "open",
            Intent::Close => "close",
        }
    }
}

impl std::fmt::Display for Intent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_follow_the_lab_convention() {
        assert_eq!(Intent::Relax.label(), 0);
        assert_eq!(Intent::Open.label(), 1);
        assert_eq!(Intent::Close.label(), 2);
        assert_eq!(Intent::from_label(2), Some(Intent::Close));
        assert_eq!(Intent::from_label(3), None);
    }
}
