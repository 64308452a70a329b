//! Protocol definitions and the runner that steps through them.

mod runner;
mod schema;

pub use runner::{Command, Event, OperatorAction, Phase, RecordingId, RecordingOutcome, Runner, RunnerView};
pub use schema::{BreakStage, CollectStage, Condition, PromptPolicy, Protocol, Stage};
