//! Protocol definitions and the runner that steps through them.

mod runner;
mod schema;

pub use runner::{
    AvailableAction, Command, Event, JobKind, OperatorAction, Phase, RecordingId, RecordingOutcome, Runner, RunnerView,
};
pub use schema::{
    Bars, BreakStage, CollectStage, Condition, Control, EvaluateStage, FlatStage, IterateStage, LiveStage,
    PromptPolicy, Protocol, Stage, StageAt, StageKind, TrainData, TrainStage, VERSION, limits,
};
