//! How to build a classifier: the model kinds and their settings, the input a model sees, LDA's
//! shrinkage, SemiEMG's ensemble. Plain data, chosen by a protocol's train stage, a model file or
//! `evaluate --model-config`, and read by protocols and profiles below the models that
//! [`crate::intent`] builds from it.

use crate::signal::features::Feature;
use crate::signal::sliding::FeatureSet;
use crate::vocab::CHANNELS;
use serde::{Deserialize, Serialize};

/// How to build a model: the choice the operator (or a protocol's train stage) makes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ModelConfig {
    Lda {
        #[serde(default)]
        shrinkage: Shrinkage,
        #[serde(default)]
        input: InputSpec,
    },
    Semiemg(SemiEmgConfig),
    /// A random forest (ChatEMG's comparison), by default on 256-sample windows pooled by 8.
    Forest {
        #[serde(default = "default_trees")]
        trees: u16,
        #[serde(default)]
        seed: u64,
        #[serde(default = "default_window")]
        input: InputSpec,
    },
    /// The transformer classifier (one 4-head attention block, a 3-layer MLP) on windows.
    Transformer {
        #[serde(default = "default_width")]
        width: i64,
        #[serde(default = "default_epochs")]
        epochs: usize,
        #[serde(default)]
        seed: u64,
        #[serde(default = "default_window")]
        input: InputSpec,
    },
    /// The per-timestep sequence model ([`crate::intent::reactemg`]): it reads single time steps
    /// and keeps its own 3 s window. By default (`adapt = "lora"`) pretrained on the store's
    /// recordings of other subjects and adapted on the session's; from scratch on the session
    /// alone with `adapt = "scratch"` (or when the store holds no other subject).
    Reactemg {
        #[serde(default = "default_react_epochs")]
        epochs: usize,
        #[serde(default)]
        seed: u64,
        #[serde(default = "default_react_adapt")]
        adapt: Adapt,
    },
}

fn default_react_epochs() -> usize {
    30
}

fn default_react_adapt() -> Adapt {
    Adapt::Lora
}

fn default_trees() -> u16 {
    50
}

fn default_width() -> i64 {
    32
}

fn default_epochs() -> usize {
    10
}

/// ChatEMG's 2.56 s windows at 100 Hz, pooled by 8 in time for the CPU.
fn default_window() -> InputSpec {
    InputSpec::Window { samples: 256, pool: 8 }
}

/// How ReactEMG's pretrained model meets the training part (an evaluation fold's, a session's
/// training recordings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Adapt {
    /// Every weight fine-tuned.
    Full,
    /// LoRA adapters on every linear layer; the pretrained weights frozen.
    Lora,
    /// The intent head only.
    Head,
    /// Zero-shot: the pretrained model as it is.
    None,
    /// No pretraining: the fold's training part alone.
    #[default]
    Scratch,
}

impl Adapt {
    pub fn name(self) -> &'static str {
        match self {
            Adapt::Full => "full",
            Adapt::Lora => "lora",
            Adapt::Head => "head",
            Adapt::None => "none",
            Adapt::Scratch => "scratch",
        }
    }

    pub fn pretrains(self) -> bool {
        self != Adapt::Scratch
    }
}

/// The models `evaluate --model` names, with the settings the thesis uses. Built as typed
/// values: a new classifier's preset is a variant here, and [`ModelPreset::of`] makes the
/// compiler ask for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelPreset {
    Lda,
    /// LDA with Ledoit–Wolf shrinkage (scikit-learn's `shrinkage="auto"`).
    ShrinkageLda,
    /// LibEMG's classic pipeline: Hudgins's features of 2 s windows at 100 Hz (1 s raw).
    HudginsLda,
    Semiemg,
    Forest,
    Transformer,
    /// Model-agnostic meta-learning: adapted per test recording by its own scorer, not a
    /// configuration of this enum's models.
    Metaemg,
    Reactemg,
}

impl ModelPreset {
    /// The preset's configuration; none for MetaEMG.
    pub fn config(self) -> Option<ModelConfig> {
        let window = default_window();
        Some(match self {
            ModelPreset::Lda => ModelConfig::Lda { shrinkage: Shrinkage::None, input: InputSpec::Emg },
            ModelPreset::ShrinkageLda => ModelConfig::Lda { shrinkage: Shrinkage::Auto, input: InputSpec::Emg },
            ModelPreset::HudginsLda => ModelConfig::Lda {
                shrinkage: Shrinkage::None,
                input: InputSpec::Features { samples: 200, set: FeatureSet::HUDGINS },
            },
            ModelPreset::Semiemg => ModelConfig::Semiemg(SemiEmgConfig::default()),
            ModelPreset::Forest => ModelConfig::Forest { trees: default_trees(), seed: 0, input: window },
            ModelPreset::Transformer => {
                ModelConfig::Transformer { width: default_width(), epochs: default_epochs(), seed: 0, input: window }
            }
            ModelPreset::Metaemg => return None,
            ModelPreset::Reactemg => {
                ModelConfig::Reactemg { epochs: default_react_epochs(), seed: 0, adapt: default_react_adapt() }
            }
        })
    }

    /// The preset a configuration's kind belongs to (its settings may differ).
    pub fn of(config: &ModelConfig) -> ModelPreset {
        match config {
            ModelConfig::Lda { input: InputSpec::Features { .. }, .. } => ModelPreset::HudginsLda,
            ModelConfig::Lda { shrinkage: Shrinkage::None, .. } => ModelPreset::Lda,
            ModelConfig::Lda { .. } => ModelPreset::ShrinkageLda,
            ModelConfig::Semiemg(_) => ModelPreset::Semiemg,
            ModelConfig::Forest { .. } => ModelPreset::Forest,
            ModelConfig::Transformer { .. } => ModelPreset::Transformer,
            ModelConfig::Reactemg { .. } => ModelPreset::Reactemg,
        }
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig::Lda { shrinkage: Shrinkage::None, input: InputSpec::Emg }
    }
}

impl ModelConfig {
    pub fn input(&self) -> InputSpec {
        match self {
            ModelConfig::Lda { input, .. } | ModelConfig::Forest { input, .. } => *input,
            ModelConfig::Transformer { input, .. } => *input,
            ModelConfig::Semiemg(c) => c.input,
            ModelConfig::Reactemg { .. } => InputSpec::Emg,
        }
    }

    /// The ranges of a model's settings, for protocol validation: `(field, why)`.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let unit = |field: &'static str, v: f64| -> Result<(), (&'static str, String)> {
            if (0.0..=1.0).contains(&v) { Ok(()) } else { Err((field, format!("{v} is outside 0–1"))) }
        };
        match self {
            ModelConfig::Lda { shrinkage: Shrinkage::Fixed(a), .. } => unit("shrinkage", *a)?,
            ModelConfig::Lda { .. } => {}
            ModelConfig::Semiemg(c) => {
                if c.learners.is_some_and(|n| !(1..=50).contains(&n)) {
                    return Err(("learners", "use 1..=50 learners".into()));
                }
                unit("confident_entropy", c.confident_entropy)?;
                unit("unconfident_entropy", c.unconfident_entropy)?;
                unit("output_entropy", c.output_entropy)?;
                unit("shrinkage", c.shrinkage)?;
                if !(1..=1_000_000).contains(&c.update_every) {
                    return Err(("update_every", format!("{} is outside 1..=1000000", c.update_every)));
                }
                if let Some((lo, hi)) = c.features_per_learner
                    && (lo == 0 || lo > hi || hi > c.input.width())
                {
                    let width = c.input.width();
                    return Err(("features_per_learner", format!("[{lo}, {hi}]: use 1 ≤ low ≤ high ≤ {width}")));
                }
            }
            ModelConfig::Forest { trees, .. } => {
                if !(1..=1000).contains(trees) {
                    return Err(("trees", format!("{trees} is outside 1..=1000")));
                }
            }
            ModelConfig::Transformer { width, epochs, .. } => {
                if !(1..=1024).contains(width) {
                    return Err(("width", format!("{width} is outside 1..=1024")));
                }
                if !(1..=1000).contains(epochs) {
                    return Err(("epochs", format!("{epochs} is outside 1..=1000")));
                }
            }
            ModelConfig::Reactemg { epochs, .. } => {
                if !(1..=1000).contains(epochs) {
                    return Err(("epochs", format!("{epochs} is outside 1..=1000")));
                }
            }
        }
        let input = self.input();
        input.check().map_err(|m| ("input", m))?;
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InputSpec {
    /// The 8 EMG channels of one time step, clipped to [0, 1000] and scaled to [−1, 1] (thesis).
    #[default]
    Emg,
    /// EMG plus the ipsilateral suite (SemiEMG): finger pressure ×2, IMU roll, its derivative
    /// (per second), shoulder tension.
    Multimodal,
    /// The last `samples` EMG time steps (scaled as `Emg`), averaged over blocks of `pool` in
    /// time and flattened time-major: the window classifiers' input (ChatEMG: 256 samples).
    /// Until the first window fills, the oldest sample stands in for the missing ones.
    Window { samples: u16, pool: u16 },
    /// Window features of the last `samples` EMG time steps (LibEMG's definitions, running sums
    /// so each step costs O(1)), on the recording's own values: no clipping, so raw signed EMG
    /// works as it is (MAV, RMS, WL… rectify). Until the window fills, the features of the
    /// samples so far. E.g. `{ features = { samples = 200, set = ["MAV", "ZC", "SSC", "WL"] } }`.
    Features { samples: u16, set: FeatureSet },
}

/// The longest window an input may ask for (20 s at 100 Hz).
pub const MAX_WINDOW_SAMPLES: u16 = 2000;

impl InputSpec {
    pub fn width(self) -> usize {
        let (steps, channels) = self.shape();
        steps * channels
    }

    /// A row as a `[time steps, channels]` window (one step for the per-sample inputs).
    pub fn shape(self) -> (usize, usize) {
        match self {
            InputSpec::Emg => (1, CHANNELS),
            InputSpec::Multimodal => (1, CHANNELS + 5),
            InputSpec::Window { samples, pool } => (samples as usize / pool.max(1) as usize, CHANNELS),
            InputSpec::Features { set, .. } => (1, set.features().len() * CHANNELS),
        }
    }

    /// Why a spec cannot be used (a window shorter than its pooling, say).
    pub fn check(self) -> Result<(), String> {
        match self {
            InputSpec::Window { samples, pool } if pool == 0 || samples < pool => {
                Err(format!("a window of {samples} samples cannot be pooled by {pool}"))
            }
            InputSpec::Window { samples, .. } | InputSpec::Features { samples, .. } if samples > MAX_WINDOW_SAMPLES => {
                Err(format!("a window of {samples} samples: at most {MAX_WINDOW_SAMPLES}"))
            }
            InputSpec::Features { samples, .. } if samples < 3 => {
                Err(format!("a feature window of {samples} samples: slope sign changes need at least 3"))
            }
            // log10 of a flat window's zero length is −∞, which no model can train on.
            InputSpec::Features { set, .. } if set.contains(Feature::Mfl) => {
                Err("MFL is −∞ on a flat window (a resting raw channel): use WL".into())
            }
            _ => Ok(()),
        }
    }

    /// Feature names, in row order (for reports and weight tables).
    pub fn names(self) -> Vec<String> {
        if let InputSpec::Features { set, .. } = self {
            return set
                .names()
                .into_iter()
                .flat_map(|f| (0..CHANNELS).map(move |c| format!("{f}(e{})", c + 1)))
                .collect();
        }
        if let InputSpec::Window { .. } = self {
            let steps = self.shape().0;
            return (0..steps).flat_map(|t| (0..CHANNELS).map(move |c| format!("e{}@{t}", c + 1))).collect();
        }
        let mut names: Vec<String> = (0..CHANNELS).map(|i| format!("e{}", i + 1)).collect();
        if self == InputSpec::Multimodal {
            names.extend(["pressure0", "pressure1", "imu_roll", "imu_roll_rate", "shoulder_tension"].map(String::from));
        }
        names
    }

    /// How a model file and the console describe it: "32 × 8 windows (256 samples pooled by 8)".
    pub fn describe(self) -> String {
        match self {
            InputSpec::Window { samples, pool } => {
                let (t, c) = self.shape();
                format!("{t} × {c} windows ({samples} samples pooled by {pool})")
            }
            other => format!("{} {other:?} features", other.width()),
        }
    }

    /// The EMG features' positions in a row (the multimodal rows start with them too).
    pub fn emg_features(self) -> std::ops::Range<usize> {
        match self {
            InputSpec::Window { .. } | InputSpec::Features { .. } => 0..self.width(),
            _ => 0..CHANNELS,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Shrinkage {
    #[default]
    None,
    /// `(1 − α) Σ + α · tr(Σ)/p · I`
    Fixed(f64),
    /// Ledoit–Wolf on standardised features (scikit-learn's `shrinkage="auto"`).
    Auto,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SemiEmgConfig {
    #[serde(default = "multimodal")]
    pub input: InputSpec,
    /// η; drawn from 5..=10 when absent.
    #[serde(default)]
    pub learners: Option<usize>,
    #[serde(default = "confident")]
    pub confident_entropy: f64,
    #[serde(default = "unconfident")]
    pub unconfident_entropy: f64,
    #[serde(default = "output")]
    pub output_entropy: f64,
    /// Pooled buffered samples that trigger an update.
    #[serde(default = "update_every")]
    pub update_every: usize,
    /// Learn from unlabelled live data (DSSM); off = the frozen ensemble (SM).
    #[serde(default = "yes")]
    pub adapt: bool,
    /// Fixed shrinkage keeps the incremental update exact and a small subset well conditioned.
    #[serde(default = "shrink")]
    pub shrinkage: f64,
    #[serde(default)]
    pub seed: u64,
    /// Features per learner, drawn uniformly from this range (inclusive); by default half the
    /// input to all but one feature. (Smaller subsets, 2 to half, made more learners unsure and
    /// DSSM adapt more, but on the simulated cohort its wrong pseudo-labels then sank whole
    /// seeds: docs/results.md.)
    #[serde(default)]
    pub features_per_learner: Option<(usize, usize)>,
}

fn multimodal() -> InputSpec {
    InputSpec::Multimodal
}
fn confident() -> f64 {
    0.2
}
fn unconfident() -> f64 {
    0.8
}
fn output() -> f64 {
    0.6
}
fn update_every() -> usize {
    200
}
fn yes() -> bool {
    true
}
fn shrink() -> f64 {
    0.01
}

impl Default for SemiEmgConfig {
    fn default() -> Self {
        SemiEmgConfig {
            input: multimodal(),
            learners: None,
            confident_entropy: confident(),
            unconfident_entropy: unconfident(),
            output_entropy: output(),
            update_every: update_every(),
            adapt: true,
            shrinkage: shrink(),
            seed: 0,
            features_per_learner: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn every_preset_is_the_model_files_defaults_of_its_kind() {
        // The same models as a model file names them, serde's defaults filling the rest.
        let file = |json: serde_json::Value| -> ModelConfig { serde_json::from_value(json).unwrap() };
        let expected = [
            (ModelPreset::Lda, serde_json::json!({"kind": "lda"})),
            (ModelPreset::ShrinkageLda, serde_json::json!({"kind": "lda", "shrinkage": "auto"})),
            (
                ModelPreset::HudginsLda,
                serde_json::json!({"kind": "lda", "input": {"features": {"samples": 200, "set": ["MAV", "ZC", "SSC", "WL"]}}}),
            ),
            (ModelPreset::Semiemg, serde_json::json!({"kind": "semiemg"})),
            (ModelPreset::Forest, serde_json::json!({"kind": "forest"})),
            (ModelPreset::Transformer, serde_json::json!({"kind": "transformer"})),
            (ModelPreset::Reactemg, serde_json::json!({"kind": "reactemg"})),
        ];
        for (preset, json) in expected {
            let config = preset.config().expect("a configuration");
            assert_eq!(config, file(json), "{preset:?}");
            assert_eq!(ModelPreset::of(&config), preset);
        }
        assert_eq!(ModelPreset::Metaemg.config(), None);
        // Every preset has its name on the command line.
        let names: Vec<String> = ModelPreset::value_variants()
            .iter()
            .map(|p| p.to_possible_value().unwrap().get_name().to_owned())
            .collect();
        assert_eq!(names.len(), 8);
        assert!(names.contains(&"shrinkage-lda".to_owned()) && names.contains(&"hudgins-lda".to_owned()));
    }
}
