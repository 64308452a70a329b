use super::*;
use crate::protocol::schema::{BreakStage, EvaluateStage, IterateStage, LiveStage, TrainStage};
use AvailableAction as A;

const S: Nanos = crate::clock::NANOS_PER_SEC;

fn collect(conditions: Vec<Condition>, recordings: u32, prompt: PromptPolicy, rest: f64) -> CollectStage {
    CollectStage {
        name: None,
        conditions,
        recordings_per_condition: recordings,
        rounds: 3,
        cue_seconds: 5.0,
        cue_order: vec![Intent::Relax, Intent::Open, Intent::Relax, Intent::Close],
        final_relax: true,
        motor_delay_seconds: 1.0,
        training_recordings: vec![1],
        prompt,
        rest_seconds: rest,
        control: Control::Operator,
        feedback: false,
        held_out: false,
    }
}

fn protocol(stages: Vec<Stage>) -> Protocol {
    Protocol {
        description: "test".into(),
        version: 1,
        conditions: Condition::THESIS.to_vec(),
        bars: Default::default(),
        stages,
    }
}

/// A runner over one collect stage.
fn collecting(conditions: &[Condition], recordings: u32, prompt: PromptPolicy, rest: f64) -> Runner {
    Runner::new(protocol(vec![Stage::Collect(collect(conditions.to_vec(), recordings, prompt, rest))]))
}

fn one_recording(condition: Condition) -> Runner {
    Runner::new(protocol(vec![Stage::Collect(collect(vec![condition], 1, PromptPolicy::Never, 0.0))]))
}

/// Steps the runner every 10 ms from `from` to `to`, collecting commands with their times.
fn run(r: &mut Runner, from: Nanos, to: Nanos) -> Vec<(Nanos, Command)> {
    let mut out = Vec::new();
    let mut t = from;
    while t <= to {
        out.extend(r.step(Event::Tick, t).into_iter().map(|c| (t, c)));
        t += S / 100;
    }
    out
}

fn cues(cmds: &[(Nanos, Command)]) -> Vec<(Nanos, Intent)> {
    cmds.iter()
        .filter_map(|(t, c)| if let Command::Cue { intent, .. } = c { Some((*t, *intent)) } else { None })
        .collect()
}

fn op(r: &mut Runner, a: OperatorAction, t: Nanos) -> Vec<Command> {
    r.step(Event::Operator(a), t)
}

#[test]
fn a_recording_is_thirteen_cues_of_five_seconds_in_the_lab_order() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    let mut all: Vec<(Nanos, Command)> = r.start(0).into_iter().map(|c| (0, c)).collect();
    all.extend(run(&mut r, 0, 70 * S));
    let c = cues(&all);
    use Intent::*;
    let expected = [Relax, Open, Relax, Close, Relax, Open, Relax, Close, Relax, Open, Relax, Close, Relax];
    assert_eq!(c.iter().map(|(_, i)| *i).collect::<Vec<_>>(), expected);
    for (k, (t, _)) in c.iter().enumerate() {
        assert_eq!(*t, k as u64 * 5 * S, "cue {k} starts on its 5 s boundary");
    }
    let end = all.iter().find(|(_, c)| matches!(c, Command::EndRecording { .. })).unwrap();
    assert_eq!(end.0, 65 * S);
    assert!(matches!(end.1, Command::EndRecording { outcome: RecordingOutcome::Completed, .. }));
    assert!(matches!(all.last().unwrap().1, Command::Finished { aborted: false }));
    assert!(r.is_finished());
}

#[test]
fn labels_follow_the_cue_in_force() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    r.start(0);
    r.step(Event::Tick, 4 * S + S / 2);
    assert_eq!(r.current_cue(), Some(Intent::Relax));
    r.step(Event::Tick, 5 * S);
    assert_eq!(r.current_cue(), Some(Intent::Open));
    r.step(Event::Tick, 15 * S + 1);
    assert_eq!(r.current_cue(), Some(Intent::Close));
}

#[test]
fn motor_on_commands_the_orthosis_one_second_after_open_and_close_never_on_relax() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_ON);
    r.start(0);
    let all = run(&mut r, 0, 66 * S);
    let motor: Vec<(Nanos, MotorCommand)> =
        all.iter().filter_map(|(t, c)| if let Command::Motor(m) = c { Some((*t, *m)) } else { None }).collect();
    assert_eq!(motor.len(), 6, "three opens and three closes: {motor:?}");
    for (t, m) in &motor {
        let cue_start = t - S;
        let intent = cues(&all).into_iter().find(|(ct, _)| *ct == cue_start).map(|(_, i)| i);
        match m {
            MotorCommand::Open => assert_eq!(intent, Some(Intent::Open)),
            MotorCommand::Close => assert_eq!(intent, Some(Intent::Close)),
            other => panic!("unexpected motor command {other:?}"),
        }
    }
}

#[test]
fn motor_off_conditions_never_move_the_orthosis() {
    let mut r = one_recording(Condition::ARM_OFF_TABLE_MOTOR_OFF);
    r.start(0);
    assert!(!run(&mut r, 0, 70 * S).iter().any(|(_, c)| matches!(c, Command::Motor(_))));
}

#[test]
fn a_pending_motor_command_is_dropped_when_the_recording_is_redone() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_ON);
    r.start(0);
    run(&mut r, 0, 5 * S + S / 2); // open cue at 5 s; motor due at 6 s
    let redo = op(&mut r, OperatorAction::Redo, 5 * S + S / 2);
    assert!(matches!(redo[0], Command::EndRecording { outcome: RecordingOutcome::Discarded, attempt: 1, .. }));
    assert!(matches!(redo[1], Command::StartRecording { attempt: 2, .. }));
    let after = run(&mut r, 5 * S + S / 2, 7 * S);
    assert!(
        !after.iter().any(|(_, c)| matches!(c, Command::Motor(_))),
        "the open of the discarded attempt never fires"
    );
}

#[test]
fn prompts_wait_for_the_operator() {
    let mut r = collecting(
        &[Condition::ARM_ON_TABLE_MOTOR_OFF, Condition::ARM_ON_TABLE_MOTOR_ON],
        1,
        PromptPolicy::Condition,
        0.0,
    );
    let start = r.start(0);
    assert!(matches!(start.last(), Some(Command::Prompt { .. })));
    assert!(run(&mut r, 0, 100 * S).is_empty(), "nothing happens until the operator continues");
    let go = op(&mut r, OperatorAction::Continue, 100 * S);
    assert!(matches!(go[0], Command::StartRecording { attempt: 1, training: true, .. }));
    let rest = run(&mut r, 100 * S, 166 * S);
    assert!(
        rest.iter()
            .any(|(t, c)| *t == 165 * S
                && matches!(c, Command::Prompt { question } if question.contains("Condition 2/2")))
    );
}

#[test]
fn recordings_of_one_condition_are_separated_by_the_rest() {
    let mut r = collecting(&[Condition::ARM_ON_TABLE_MOTOR_OFF], 2, PromptPolicy::Never, 5.0);
    r.start(0);
    let all = run(&mut r, 0, 140 * S);
    let starts: Vec<Nanos> =
        all.iter().filter(|(_, c)| matches!(c, Command::StartRecording { .. })).map(|(t, _)| *t).collect();
    assert_eq!(starts, vec![70 * S], "second recording starts after 65 s + 5 s rest (first started at 0)");
    let trainings: Vec<bool> = all
        .iter()
        .filter_map(|(_, c)| if let Command::StartRecording { training, .. } = c { Some(*training) } else { None })
        .collect();
    assert_eq!(trainings, vec![false], "recording 2 is held out");
    assert!(r.is_finished());
}

#[test]
fn pause_discards_the_attempt_and_resume_takes_the_recording_again() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    r.start(0);
    run(&mut r, 0, 12 * S);
    let paused = op(&mut r, OperatorAction::Pause, 12 * S);
    assert_eq!(
        paused,
        vec![
            Command::EndRecording { id: r.plan[0].id, attempt: 1, outcome: RecordingOutcome::Discarded },
            Command::Paused
        ]
    );
    assert_eq!(r.active_recording(), None, "no samples belong to a recording while paused");
    assert!(run(&mut r, 12 * S, 600 * S).is_empty(), "a pause holds indefinitely");
    // Resumed, the subject gets 3 s to settle before the recording starts again from its first
    // cue; nothing is recorded meanwhile.
    assert_eq!(op(&mut r, OperatorAction::Resume, 600 * S), vec![Command::Resumed]);
    assert!(matches!(r.phase, Phase::GetReady { until } if until == 603 * S), "{:?}", r.phase);
    assert_eq!(r.active_recording(), None);
    assert!(run(&mut r, 600 * S, 602 * S).is_empty());
    let started = run(&mut r, 602 * S, 604 * S);
    assert!(matches!(started[0], (t, Command::StartRecording { attempt: 2, .. }) if t == 603 * S), "{started:?}");
    assert!(matches!(started[1], (t, Command::Cue { index: 0, intent: Intent::Relax, .. }) if t == 603 * S));
    let rest = run(&mut r, 604 * S, 670 * S);
    assert!(rest.iter().any(|(t, c)| *t == 668 * S
        && matches!(c, Command::EndRecording { outcome: RecordingOutcome::Completed, attempt: 2, .. })));
}

/// While getting ready nothing is open: a pause pauses again (and the next resume gets ready
/// again), a skip skips the recording with no attempt.
#[test]
fn getting_ready_can_be_paused_again_or_skipped() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    r.start(0);
    op(&mut r, OperatorAction::Pause, 5 * S);
    op(&mut r, OperatorAction::Resume, 10 * S);
    assert_eq!(
        r.available_actions(),
        vec![AvailableAction::Pause, AvailableAction::Skip, AvailableAction::Abort, AvailableAction::Note]
    );
    assert_eq!(op(&mut r, OperatorAction::Pause, 11 * S), vec![Command::Paused]);
    op(&mut r, OperatorAction::Resume, 20 * S);
    assert!(matches!(r.phase, Phase::GetReady { until } if until == 23 * S));
    let skipped = op(&mut r, OperatorAction::Skip, 21 * S);
    assert!(
        matches!(skipped[0], Command::EndRecording { attempt: 0, outcome: RecordingOutcome::Skipped, .. }),
        "{skipped:?}"
    );
    assert!(r.is_finished(), "its only recording skipped, the session ends");
}

#[test]
fn pausing_a_break_freezes_its_countdown() {
    let p = protocol(vec![Stage::Break(BreakStage { name: None, seconds: 60.0, message: Some("water".into()) })]);
    let mut r = Runner::new(p);
    assert!(matches!(r.start(0)[1], Command::BreakStarted { seconds: 60.0, .. }));
    run(&mut r, 0, 20 * S);
    op(&mut r, OperatorAction::Pause, 20 * S);
    assert_eq!(r.view(30 * S).remaining_s, 40.0);
    op(&mut r, OperatorAction::Resume, 100 * S);
    assert!(!r.is_finished());
    assert!(run(&mut r, 100 * S, 139 * S).is_empty());
    let end = run(&mut r, 139 * S, 141 * S);
    assert!(end.iter().any(|(t, c)| *t == 140 * S && matches!(c, Command::Finished { aborted: false })));
}

#[test]
fn continue_and_skip_end_a_break_early() {
    for action in [OperatorAction::Continue, OperatorAction::Skip] {
        let p = protocol(vec![Stage::Break(BreakStage { name: None, seconds: 60.0, message: None })]);
        let mut r = Runner::new(p);
        r.start(0);
        let out = op(&mut r, action, 3 * S);
        assert!(matches!(out[..], [Command::StageFinished { index: 0 }, Command::Finished { aborted: false }]));
    }
}

#[test]
fn skip_moves_to_the_next_recording_and_counts_it_done() {
    let mut r =
        collecting(&[Condition::ARM_ON_TABLE_MOTOR_OFF, Condition::ARM_ON_TABLE_MOTOR_ON], 1, PromptPolicy::Never, 0.0);
    r.start(0);
    let out = op(&mut r, OperatorAction::Skip, 7 * S);
    // The open cue at 5 s comes first: the action catches up with time before it applies.
    assert!(matches!(out[0], Command::Cue { intent: Intent::Open, .. }));
    assert!(matches!(out[1], Command::EndRecording { outcome: RecordingOutcome::Skipped, .. }));
    assert!(matches!(
        out[2],
        Command::StartRecording { id: RecordingId { condition: Condition::ARM_ON_TABLE_MOTOR_ON, .. }, .. }
    ));
    assert_eq!(r.view(7 * S).recordings_done, 1);
}

#[test]
fn skipping_at_a_condition_prompt_never_starts_the_next_recording_unconfirmed() {
    // four-conditions style: one prompt per condition, a rest between its recordings.
    let mut r = collecting(&[Condition::ARM_ON_TABLE_MOTOR_ON], 2, PromptPolicy::Condition, 5.0);
    r.start(0);
    let out = op(&mut r, OperatorAction::Skip, S);
    assert!(matches!(out[0], Command::EndRecording { outcome: RecordingOutcome::Skipped, .. }));
    assert!(
        matches!(&out[1], Command::Prompt { question } if question.contains("recording 2/2")),
        "recording 2 asks first: {out:?}"
    );
    assert!(run(&mut r, S, 60 * S).is_empty(), "and waits for the operator, motor still");
}

#[test]
fn skip_at_a_prompt_skips_the_announced_recording() {
    let mut r = collecting(
        &[Condition::ARM_ON_TABLE_MOTOR_OFF, Condition::ARM_ON_TABLE_MOTOR_ON],
        1,
        PromptPolicy::Recording,
        0.0,
    );
    r.start(0);
    let out = op(&mut r, OperatorAction::Skip, S);
    assert!(matches!(out[0], Command::EndRecording { attempt: 0, outcome: RecordingOutcome::Skipped, .. }));
    assert!(matches!(&out[1], Command::Prompt { question } if question.contains("Condition 2/2")));
}

#[test]
fn abort_ends_the_session_from_any_phase() {
    // Recording
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    r.start(0);
    let out = op(&mut r, OperatorAction::Abort, 3 * S);
    assert!(matches!(
        out[..],
        [Command::EndRecording { outcome: RecordingOutcome::Aborted, .. }, Command::Finished { aborted: true }]
    ));
    assert!(r.is_finished());
    assert!(op(&mut r, OperatorAction::Continue, 4 * S).is_empty(), "nothing restarts a finished session");
    // Paused mid-recording: the attempt was already closed by the pause.
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    r.start(0);
    op(&mut r, OperatorAction::Pause, 3 * S);
    let out = op(&mut r, OperatorAction::Abort, 4 * S);
    assert_eq!(out, vec![Command::Finished { aborted: true }]);
    // Prompt
    let mut r = collecting(&[Condition::ARM_ON_TABLE_MOTOR_OFF], 1, PromptPolicy::Condition, 0.0);
    r.start(0);
    assert_eq!(op(&mut r, OperatorAction::Abort, S), vec![Command::Finished { aborted: true }]);
}

#[test]
fn notes_are_accepted_in_every_phase() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    assert_eq!(op(&mut r, OperatorAction::Note("before".into()), 0), vec![Command::Note("before".into())]);
    r.start(0);
    let out = op(&mut r, OperatorAction::Note("tired".into()), 2 * S);
    assert_eq!(out, vec![Command::Note("tired".into())]);
    assert_eq!(r.active_recording().map(|id| id.k), Some(1), "a note does not disturb the recording");
    op(&mut r, OperatorAction::Abort, 3 * S);
    assert_eq!(op(&mut r, OperatorAction::Note("after".into()), 4 * S), vec![Command::Note("after".into())]);
}

#[test]
fn actions_without_meaning_in_a_phase_are_ignored() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    r.start(0);
    assert!(op(&mut r, OperatorAction::Resume, S).is_empty(), "resume while recording");
    assert!(op(&mut r, OperatorAction::Continue, S).is_empty(), "continue while recording");
    op(&mut r, OperatorAction::Pause, 2 * S);
    assert!(op(&mut r, OperatorAction::Redo, 3 * S).is_empty(), "redo while paused");
    assert!(op(&mut r, OperatorAction::Pause, 3 * S).is_empty(), "pause while paused");
}

#[test]
fn an_operator_action_first_catches_up_with_time() {
    let mut r = one_recording(Condition::ARM_ON_TABLE_MOTOR_OFF);
    r.start(0);
    // No tick since 0: the redo at 12 s must apply to the cue really on screen (the 3rd).
    let out = op(&mut r, OperatorAction::Redo, 12 * S);
    assert_eq!(
        cues(&out.iter().cloned().map(|c| (0, c)).collect::<Vec<_>>()).len(),
        3,
        "cues 2 and 3, then cue 1 of the new attempt"
    );
    assert!(out.iter().any(|c| matches!(c, Command::EndRecording { outcome: RecordingOutcome::Discarded, .. })));
}

#[test]
fn stages_run_in_order() {
    let p = protocol(vec![
        Stage::Break(BreakStage { name: Some("settle".into()), seconds: 10.0, message: None }),
        Stage::Collect(collect(vec![Condition::ARM_ON_TABLE_MOTOR_OFF], 1, PromptPolicy::Never, 0.0)),
    ]);
    let mut r = Runner::new(p);
    r.start(0);
    let all = run(&mut r, 0, 80 * S);
    let kinds: Vec<String> = all
        .iter()
        .filter_map(|(t, c)| match c {
            Command::StageStarted { kind, .. } => Some(format!("start {kind} @{}", t / S)),
            Command::StageFinished { index } => Some(format!("end {index} @{}", t / S)),
            Command::Finished { .. } => Some(format!("finished @{}", t / S)),
            _ => None,
        })
        .collect();
    assert_eq!(kinds, ["end 0 @10", "start collect @10", "end 1 @75", "finished @75"]);
}

#[test]
fn the_view_tells_where_the_session_is() {
    let mut r =
        collecting(&[Condition::ARM_ON_TABLE_MOTOR_OFF, Condition::ARM_ON_TABLE_MOTOR_ON], 2, PromptPolicy::Never, 0.0);
    r.start(0);
    run(&mut r, 0, 65 * S + 22 * S);
    let v = r.view(65 * S + 22 * S);
    assert_eq!((v.recording.map(|id| id.k), v.condition_index, v.condition_count), (Some(2), 0, 2));
    assert_eq!((v.cue_index, v.cue, v.next_cue), (4, Some(Intent::Relax), Some(Intent::Open)));
    assert_eq!((v.round, v.rounds), (2, 3));
    assert!((v.remaining_s - 3.0).abs() < 1e-9);
    assert_eq!((v.recordings_done, v.recordings_total), (1, 4));
    assert_eq!(r.available_actions(), vec![A::Pause, A::Redo, A::Skip, A::Abort, A::Note]);
}

fn train() -> Stage {
    Stage::Train(TrainStage { name: None, model: Default::default(), data: TrainData::Iteration, review: true })
}

fn practice(seconds: f64) -> Stage {
    Stage::Practice(LiveStage {
        name: None,
        seconds,
        cue_order: vec![Intent::Open, Intent::Relax],
        cue_seconds: 5.0,
        feedback: true,
        motor: true,
        instructions: None,
    })
}

/// Two iterations: operator-moved collection, then classifier control with feedback.
fn reciprocal() -> Protocol {
    let first = collect(vec![Condition::ARM_ON_TABLE_MOTOR_ON], 2, PromptPolicy::Never, 0.0);
    let mut then = collect(vec![Condition::ARM_ON_TABLE_MOTOR_ON], 2, PromptPolicy::Never, 0.0);
    then.control = Control::Classifier;
    then.feedback = true;
    protocol(vec![Stage::Iterate(IterateStage {
        name: None,
        iterations: 2,
        first: vec![Stage::Collect(first), train(), Stage::Evaluate(EvaluateStage { name: None }), practice(12.0)],
        then: vec![Stage::Collect(then), train()],
    })])
}

/// Runs until the runner waits for a job or the operator.
fn until_waiting(r: &mut Runner, from: Nanos) -> (Nanos, Vec<Command>) {
    let mut t = from;
    let mut out = Vec::new();
    loop {
        out.extend(r.step(Event::Tick, t));
        if matches!(r.phase(), Phase::Job { .. } | Phase::Review { .. } | Phase::Prompt { .. } | Phase::Finished { .. })
        {
            return (t, out);
        }
        t += S / 100;
    }
}

#[test]
fn iterate_unrolls_into_numbered_iterations_with_their_own_recordings() {
    let p = reciprocal();
    let flat = p.flatten();
    assert_eq!(flat.len(), 6);
    assert_eq!(flat.iter().map(|f| f.iteration).collect::<Vec<_>>(), [1, 1, 1, 1, 2, 2]);
    assert_eq!(p.recording_count(), 4);
    assert!(p.validate().is_ok());
    let mut r = Runner::new(p);
    let mut cmds = r.start(0);
    let (t, more) = until_waiting(&mut r, 0);
    cmds.extend(more);
    let starts: Vec<(RecordingId, bool, Control)> = cmds
        .iter()
        .filter_map(|c| match c {
            Command::StartRecording { id, motor_commanded, control, .. } => Some((*id, *motor_commanded, *control)),
            _ => None,
        })
        .collect();
    assert_eq!(starts.len(), 2);
    assert_eq!(starts[0].0.file_stem(), "it1_arm-on-table_motor-on_1");
    assert!(starts.iter().all(|(_, motor, control)| *motor && *control == Control::Operator));
    assert!(cmds.iter().any(|c| matches!(c, Command::Motor(MotorCommand::Open))));
    assert!(matches!(cmds.last(), Some(Command::Train { iteration: 1, .. })));
    assert_eq!(r.phase(), &Phase::Job { kind: JobKind::Train });
    // Nothing moves on while the job runs.
    assert!(r.step(Event::Tick, t + 60 * S).is_empty());
    assert!(op(&mut r, OperatorAction::Continue, t + 60 * S).is_empty());
    let _ = r;
}

#[test]
fn training_waits_for_review_then_retrain_back_or_continue() {
    let mut r = Runner::new(reciprocal());
    r.start(0);
    let (t, _) = until_waiting(&mut r, 0);
    assert!(r.step(Event::JobDone { ok: true }, t).is_empty());
    assert_eq!(r.phase(), &Phase::Review { ok: true });
    assert_eq!(r.available_actions(), vec![A::Continue, A::Redo, A::Back, A::RecordOneAgain, A::Abort, A::Note]);
    // Redo retrains.
    let again = op(&mut r, OperatorAction::Redo, t);
    assert!(matches!(again.as_slice(), [Command::Train { iteration: 1, .. }]));
    r.step(Event::JobDone { ok: true }, t);
    // Back records the iteration again, as new recordings.
    let back = op(&mut r, OperatorAction::Back, t);
    assert!(back.iter().any(|c| matches!(c, Command::StageStarted { index: 0, kind: StageKind::Collect, .. })));
    assert_eq!(r.view(t).recordings_total, 6);
    let (t, _) = until_waiting(&mut r, t);
    r.step(Event::JobDone { ok: true }, t);
    // Continue goes on to the evaluation, which continues by itself.
    let cmds = op(&mut r, OperatorAction::Continue, t);
    assert!(matches!(cmds.last(), Some(Command::Evaluate { iteration: 1 })));
    let cmds = r.step(Event::JobDone { ok: true }, t);
    assert!(
        cmds.iter()
            .any(|c| matches!(c, Command::LiveStarted { kind: StageKind::Practice, feedback: true, motor: true, .. }))
    );
    assert!(matches!(r.phase(), Phase::Live { .. }));
}

#[test]
fn one_recording_is_recorded_again_alone_then_training_runs_again() {
    let mut r = Runner::new(reciprocal());
    r.start(0);
    let (t, _) = until_waiting(&mut r, 0);
    r.step(Event::JobDone { ok: true }, t);
    assert!(r.available_actions().contains(&A::RecordOneAgain));
    let second = RecordingId { stage: 0, condition: Condition::ARM_ON_TABLE_MOTOR_ON, k: 2, iteration: 1 };
    // Recordings this iteration did not plan are refused without a word: another condition, k 3.
    for (condition, k) in [(Condition::ARM_OFF_TABLE_MOTOR_ON, 2), (Condition::ARM_ON_TABLE_MOTOR_ON, 3)] {
        assert!(op(&mut r, OperatorAction::RecordOneAgain { condition, k }, t).is_empty(), "{condition} {k}");
        assert_eq!(r.phase(), &Phase::Review { ok: true });
    }
    let again = OperatorAction::RecordOneAgain { condition: second.condition, k: 2 };
    let cmds = op(&mut r, again, t);
    assert_eq!(cmds[0], Command::Replacing { id: second }, "the engine hears first which one is replaced");
    assert!(cmds.iter().any(|c| matches!(c, Command::StageStarted { index: 0, kind: StageKind::Collect, .. })));
    // Asked for even under `prompt = never`: the arm and motor need setting up again.
    assert!(matches!(r.phase(), Phase::Prompt { question } if question.contains("again")), "{:?}", r.phase());
    assert_eq!(r.view(t).recordings_total, 5, "four planned and the one again");
    let cmds = op(&mut r, OperatorAction::Continue, t);
    assert!(cmds.iter().any(|c| matches!(c, Command::StartRecording { id, training: false, .. } if *id == second)));
    // Only that one: when it ends, training runs again and waits for the review.
    let (t, cmds) = until_waiting(&mut r, t);
    let started = cmds.iter().filter(|c| matches!(c, Command::StartRecording { .. })).count();
    assert_eq!(started, 0, "no other recording: {cmds:?}");
    assert!(
        cmds.iter().any(
            |c| matches!(c, Command::EndRecording { id, outcome: RecordingOutcome::Completed, .. } if *id == second)
        )
    );
    assert!(matches!(cmds.last(), Some(Command::Train { iteration: 1, .. })), "{cmds:?}");
    r.step(Event::JobDone { ok: true }, t);
    assert_eq!(r.phase(), &Phase::Review { ok: true });
}

#[test]
fn a_failed_training_cannot_be_continued_past() {
    let mut r = Runner::new(reciprocal());
    r.start(0);
    let (t, _) = until_waiting(&mut r, 0);
    r.step(Event::JobDone { ok: false }, t);
    assert_eq!(r.phase(), &Phase::Review { ok: false });
    assert!(op(&mut r, OperatorAction::Continue, t).is_empty());
    assert!(op(&mut r, OperatorAction::Skip, t).is_empty());
    assert_eq!(r.phase(), &Phase::Review { ok: false });
    assert!(!r.available_actions().contains(&A::Continue));
}

#[test]
fn practice_cycles_its_cues_then_hands_over_to_classifier_controlled_collection() {
    let mut r = Runner::new(reciprocal());
    r.start(0);
    let (t, _) = until_waiting(&mut r, 0);
    r.step(Event::JobDone { ok: true }, t);
    op(&mut r, OperatorAction::Continue, t);
    let start = r.step(Event::JobDone { ok: true }, t);
    assert!(start.iter().any(|c| matches!(c, Command::LiveCue { intent: Intent::Open, index: 0 })));
    let cmds = run(&mut r, t + S / 100, t + 13 * S);
    let live_cues: Vec<Intent> = cmds
        .iter()
        .filter_map(|(_, c)| if let Command::LiveCue { intent, .. } = c { Some(*intent) } else { None })
        .collect();
    assert_eq!(live_cues, [Intent::Relax, Intent::Open], "cues at 5 s and 10 s of a 12 s practice");
    let ended = cmds.iter().position(|(_, c)| *c == Command::LiveEnded).expect("practice ends");
    assert_eq!(cmds[ended].0, t + 12 * S);
    let started = cmds
        .iter()
        .find_map(|(_, c)| match c {
            Command::StartRecording { id, motor_commanded, control, feedback, .. } => {
                Some((*id, *motor_commanded, *control, *feedback))
            }
            _ => None,
        })
        .expect("iteration 2 starts recording");
    assert_eq!(started.0.iteration, 2);
    assert_eq!(started.0.file_stem(), "it2_arm-on-table_motor-on_1");
    assert!(!started.1, "the protocol does not move the motor under classifier control");
    assert_eq!((started.2, started.3), (Control::Classifier, true));
    assert!(!cmds.iter().any(|(t2, c)| *t2 > cmds[ended].0 && matches!(c, Command::Motor(_))));
}

#[test]
fn pausing_practice_stops_its_clock() {
    let mut r = Runner::new(reciprocal());
    r.start(0);
    let (t, _) = until_waiting(&mut r, 0);
    r.step(Event::JobDone { ok: true }, t);
    op(&mut r, OperatorAction::Continue, t);
    r.step(Event::JobDone { ok: true }, t);
    run(&mut r, t, t + 4 * S);
    op(&mut r, OperatorAction::Pause, t + 4 * S);
    assert_eq!(r.view(t + 100 * S).live_remaining_s, Some(8.0));
    op(&mut r, OperatorAction::Resume, t + 100 * S);
    let cmds = run(&mut r, t + 100 * S, t + 109 * S);
    let ended = cmds.iter().find(|(_, c)| *c == Command::LiveEnded).map(|(t, _)| *t);
    assert_eq!(ended, Some(t + 108 * S));
}

#[test]
fn classifier_control_needs_a_trained_classifier_first() {
    let mut c = collect(vec![Condition::ARM_ON_TABLE_MOTOR_ON], 1, PromptPolicy::Never, 0.0);
    c.control = Control::Classifier;
    let err = protocol(vec![Stage::Collect(c)]).validate().unwrap_err();
    assert_eq!((err.0.map(|a| a.top), err.1), (Some(0), "control"));
    let err = protocol(vec![practice(10.0)]).validate().unwrap_err();
    assert_eq!(err.1, "type");
    let mut c = collect(vec![Condition::ARM_ON_TABLE_MOTOR_ON], 1, PromptPolicy::Never, 0.0);
    c.feedback = true;
    assert_eq!(protocol(vec![Stage::Collect(c)]).validate().unwrap_err().1, "feedback");
}

#[test]
fn generation_runs_as_a_job_and_skipping_it_cancels_it() {
    use crate::protocol::schema::GenerateStage;
    let generate = Stage::Generate(GenerateStage { name: None, models: "chatemg".into(), per_intent: 10, prompt: 150 });
    let mut r = Runner::new(protocol(vec![
        Stage::Collect(collect(vec![Condition::ARM_ON_TABLE_MOTOR_OFF], 1, PromptPolicy::Never, 0.0)),
        generate.clone(),
        generate,
        train(),
    ]));
    r.start(0);
    let (t, cmds) = until_waiting(&mut r, 0);
    assert!(matches!(cmds.last(), Some(Command::Generate { per_intent: 10, .. })));
    assert_eq!(r.phase(), &Phase::Job { kind: JobKind::Generate });
    assert!(r.available_actions().contains(&A::Skip));
    let skipped = op(&mut r, OperatorAction::Skip, t);
    assert_eq!(skipped.first(), Some(&Command::CancelJob));
    assert!(matches!(skipped.last(), Some(Command::Generate { .. })), "the next stage starts: {skipped:?}");
    // A finished (or failed) generation moves on by itself.
    let next = r.step(Event::JobDone { ok: false }, t);
    assert!(matches!(next.last(), Some(Command::Train { .. })));
}

#[test]
fn durations_beyond_the_clock_saturate_instead_of_panicking() {
    // Validation refuses these; a runner built in code must still not wrap or panic.
    for rest in [f64::INFINITY, 1e11, f64::NAN] {
        let mut r = collecting(&[Condition::ARM_ON_TABLE_MOTOR_OFF], 2, PromptPolicy::Never, rest);
        r.start(0);
        run(&mut r, 0, 66 * S);
        let _ = r.view(66 * S);
        assert!(!r.is_finished() || rest.is_nan(), "rest {rest}: the second recording waits");
    }
    let mut r = Runner::new(protocol(vec![Stage::Break(BreakStage { name: None, seconds: 1e300, message: None })]));
    r.start(0);
    r.step(Event::Tick, Nanos::MAX / 2);
    op(&mut r, OperatorAction::Pause, Nanos::MAX / 2);
    op(&mut r, OperatorAction::Resume, Nanos::MAX - 1);
    assert_eq!(r.phase(), &Phase::Break { until: Nanos::MAX }, "the pause is added, saturating");
}

#[test]
fn the_view_says_the_planned_time_left_and_when_the_next_break_starts() {
    let one = || Stage::Collect(collect(vec![Condition::ARM_ON_TABLE_MOTOR_OFF], 1, PromptPolicy::Never, 0.0));
    let rest = Stage::Break(BreakStage { name: Some("rest".into()), seconds: 10.0, message: None });
    let mut r = Runner::new(protocol(vec![one(), rest, one()]));
    assert!((r.view(0).planned_left_s - 140.0).abs() < 0.1, "before the start, all of it");
    r.start(0);
    // 20 s into the first 65-s recording: 45 s of it, the break, the second recording.
    run(&mut r, 0, 20 * S);
    let v = r.view(20 * S);
    assert!((v.planned_left_s - 120.0).abs() < 0.1, "{}", v.planned_left_s);
    assert!(v.next_break_in_s.is_some_and(|b| (b - 45.0).abs() < 0.1), "{:?}", v.next_break_in_s);
    // 5 s into the break: its other 5 s and the second recording; no break is left.
    run(&mut r, 20 * S + S / 100, 70 * S);
    let v = r.view(70 * S);
    assert!((v.planned_left_s - 70.0).abs() < 0.1, "{}", v.planned_left_s);
    assert_eq!(v.next_break_in_s, None);
    // Aborted: nothing is planned any more.
    op(&mut r, OperatorAction::Abort, 71 * S);
    assert_eq!((r.view(71 * S).planned_left_s, r.view(71 * S).next_break_in_s), (0.0, None));
}
