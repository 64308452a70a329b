//! Snapshot tests: each screen drawn from a fixed view model on a `TestBackend`.
//!
//! Snapshots only see symbols, so colours that carry meaning (the cue's intent) are asserted by
//! hand below.

use orthotact_screens::{
    CollectPhase, CollectProgress, CollectView, CueDisplay, Detail, FormField, FormView, HomeFocus, HomeView,
    IntentKind, KeyHint, ListItem, OrthosisView, RecordingRow, SessionDetailView, SessionItem, big_text, collect, home,
    session_detail,
};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::style::Color;

fn render(width: u16, height: u16, draw: impl Fn(&mut ratatui::Frame)) -> Terminal<TestBackend> {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal.draw(|frame| draw(frame)).unwrap();
    terminal
}

fn render_home(width: u16, height: u16, view: &HomeView) -> Terminal<TestBackend> {
    render(width, height, |frame| home::draw(frame, frame.area(), view))
}

fn render_collect(width: u16, height: u16, view: &CollectView) -> Terminal<TestBackend> {
    render(width, height, |frame| collect::draw(frame, frame.area(), view))
}

fn item(name: &str, description: &str) -> ListItem {
    ListItem { name: name.into(), description: description.into() }
}

fn session(id: &str, protocol: &str, status: &str, started: &str, recordings: usize) -> SessionItem {
    SessionItem { id: id.into(), protocol: protocol.into(), status: status.into(), started: started.into(), recordings }
}

fn home_view() -> HomeView {
    HomeView {
        subjects: vec!["S1".into(), "S2".into(), "S3-pilot".into()],
        protocols: vec![
            item("four-conditions", "arm on/off table × motor on/off, 3 recordings each"),
            item("quick-check", "one recording of open/close/relax"),
        ],
        devices: vec![item("myo-armband", "8-channel EMG, 200 Hz"), item("simulated", "synthetic EMG and orthosis")],
        recent_sessions: vec![
            session("S1/2026-12-13_2", "four-conditions", "interrupted", "2026-12-13 10:41", 5),
            session("S1/2026-12-13_1", "quick-check", "completed", "2026-12-13 09:58", 1),
            session("S2/2026-12-12_1", "four-conditions", "aborted", "2026-12-12 15:20", 7),
        ],
        selected_subject: 0,
        selected_protocol: 0,
        selected_device: 1,
        selected_session: 0,
        focus: HomeFocus::Protocol,
        data_dir: "/home/lab/orthotact-data".into(),
        operator: "ot".into(),
        recovery_prompt: None,
        message: Some("protocol four-conditions loaded".into()),
        detail: Some(Detail {
            title: "four-conditions".into(),
            text: "arm on/off table × motor on/off, 3 recordings each; the thesis's calibration \
                   protocol, with a break between conditions\nabout 42 min planned, 12 recordings"
                .into(),
        }),
        form: None,
        session_filter: None,
        help: vec![
            KeyHint::new("tab", "panel"),
            KeyHint::new("↑↓", "select"),
            KeyHint::new("enter", "start"),
            KeyHint::new("q", "quit"),
        ],
    }
}

fn with_recovery(mut view: HomeView) -> HomeView {
    view.recovery_prompt = Some(
        "Session S1/2026-12-13_2 was interrupted after 5 of 12 recordings. \
         Recover it (y) or mark it interrupted and continue (n)?"
            .into(),
    );
    view.help = vec![KeyHint::new("y", "recover"), KeyHint::new("n", "leave it")];
    view
}

/// Deterministic EMG-like traces: a different slow ramp per channel.
fn emg() -> Vec<Vec<u64>> {
    (0..8u64).map(|ch| (0..120u64).map(|t| (t * (ch + 3) * 37 + ch * 101) % 1000).collect()).collect()
}

fn collect_keys() -> Vec<KeyHint> {
    vec![
        KeyHint::new("p", "pause"),
        KeyHint::new("r", "redo"),
        KeyHint::new("s", "skip"),
        KeyHint::new("n", "note"),
        KeyHint::new("a", "abort"),
        KeyHint::new("SPACE", "E-STOP"),
    ]
}

fn recording_view() -> CollectView {
    CollectView {
        subject: "S1".into(),
        protocol: "four-conditions".into(),
        stage: "stage 1/2 · collect · four conditions".into(),
        phase: CollectPhase::Recording,
        cue: Some(CueDisplay { label: "OPEN".into(), intent: IntentKind::Open }),
        countdown_s: 3.2,
        cue_fraction: 0.36,
        up_next: Some("relax".into()),
        progress: CollectProgress {
            condition_name: "arm-off-table/motor-on".into(),
            condition: (2, 4),
            recording: (1, 3),
            round: (2, 5),
            cue: (3, 12),
            session: (5, 24),
            left: Some("about 48 min".into()),
            next_break: Some("in 6 min".into()),
            ending_soon: false,
            file: Some("arm-off-table_motor-on_1.csv".into()),
        },
        emg: emg(),
        orthosis: OrthosisView {
            tendon: "opening".into(),
            position: 0.45,
            motor_enabled: true,
            emergency_stop: false,
            last_command: Some("open @ 00:01:06".into()),
        },
        clock: "00:01:08".into(),
        alarms: vec![],
        message: Some("recording 1 started".into()),
        note_input: None,
        notes: vec!["00:00:41 electrode 3 reseated".into()],
        help: collect_keys(),
    }
}

fn paused_view() -> CollectView {
    CollectView {
        phase: CollectPhase::Paused,
        message: Some("paused by operator".into()),
        help: vec![KeyHint::new("p", "resume"), KeyHint::new("a", "abort"), KeyHint::new("SPACE", "E-STOP")],
        ..recording_view()
    }
}

fn prompt_view() -> CollectView {
    CollectView {
        phase: CollectPhase::Prompt("Place the arm off the table and switch the motor on".into()),
        cue: None,
        up_next: None,
        countdown_s: 0.0,
        cue_fraction: 0.0,
        message: None,
        help: vec![KeyHint::new("enter", "continue"), KeyHint::new("a", "abort"), KeyHint::new("SPACE", "E-STOP")],
        ..recording_view()
    }
}

fn break_view() -> CollectView {
    CollectView {
        phase: CollectPhase::Break("rest the hand".into()),
        stage: "stage 2/3 · break".into(),
        cue: None,
        countdown_s: 42.0,
        cue_fraction: 0.3,
        up_next: Some("arm-on-table/motor-off · recording 1".into()),
        orthosis: OrthosisView { tendon: "released".into(), position: 0.0, ..recording_view().orthosis },
        message: None,
        help: vec![KeyHint::new("s", "skip break"), KeyHint::new("a", "abort")],
        ..recording_view()
    }
}

fn finished_view(aborted: bool) -> CollectView {
    let base = recording_view();
    // A finished session has nothing planned left.
    let progress = CollectProgress { left: None, next_break: None, ..base.progress.clone() };
    CollectView {
        progress,
        phase: CollectPhase::Finished {
            aborted,
            summary: "24 recordings in 4 conditions, 2 redone, 1 note. Saved to S1/2026-12-13_3.".into(),
        },
        cue: None,
        up_next: None,
        countdown_s: 0.0,
        cue_fraction: 1.0,
        clock: "00:41:15".into(),
        message: Some("session saved".into()),
        help: vec![KeyHint::new("enter", "home"), KeyHint::new("q", "quit")],
        ..base
    }
}

fn estop_view() -> CollectView {
    CollectView {
        cue: Some(CueDisplay { label: "CLOSE".into(), intent: IntentKind::Close }),
        countdown_s: 1.4,
        cue_fraction: 0.72,
        orthosis: OrthosisView {
            tendon: "stopped".into(),
            position: 0.8,
            motor_enabled: false,
            emergency_stop: true,
            last_command: Some("stop @ 00:01:07".into()),
        },
        alarms: vec!["emergency stop pressed at 00:01:07".into(), "motor current over limit (2.3 A)".into()],
        message: Some("motor disabled".into()),
        note_input: Some("subject said the strap is too tight".into()),
        ..recording_view()
    }
}

#[test]
fn home_100x30() {
    insta::assert_snapshot!(render_home(100, 30, &home_view()).backend());
}

#[test]
fn home_80x24() {
    insta::assert_snapshot!(render_home(80, 24, &home_view()).backend());
}

#[test]
fn home_with_recovery_popup_100x30() {
    insta::assert_snapshot!(render_home(100, 30, &with_recovery(home_view())).backend());
}

#[test]
fn home_with_recovery_popup_80x24() {
    insta::assert_snapshot!(render_home(80, 24, &with_recovery(home_view())).backend());
}

#[test]
fn home_with_the_enrolment_form_80x24() {
    let mut view = home_view();
    let field = |label: &str, value: &str, hint: &str| FormField {
        label: label.into(),
        value: value.into(),
        hint: hint.into(),
    };
    view.form = Some(FormView {
        title: "Enrol a subject".into(),
        fields: vec![
            field("pseudonym", "P07", "letters, digits, - _; never a name"),
            field("orthosis hand", "left", "left or right"),
            field("FM-UE", "7a", "0–66, optional"),
        ],
        focused: 2,
        error: Some("FM-UE `7a`: a whole number from 0 to 66".into()),
    });
    insta::assert_snapshot!(render_home(80, 24, &view).backend());
}

fn stored_view() -> SessionDetailView {
    let row = |file: &str, condition: &str, outcome: &str, seconds: &str, samples: &str| RecordingRow {
        file: file.into(),
        condition: condition.into(),
        outcome: outcome.into(),
        seconds: seconds.into(),
        samples: samples.into(),
    };
    SessionDetailView {
        title: "S1/2026-12-13_2 · completed".into(),
        facts: vec![
            "subject S1 · operator ot · visit 1".into(),
            "protocol four-conditions · devices sim".into(),
            "started 2026-12-13 10:41:00 UTC · ended 2026-12-13 11:20:00 UTC".into(),
            "7 recordings saved in recordings/; 1 discarded or aborted attempt kept in recordings/discarded/".into(),
        ],
        recordings: vec![
            row("arm-on-table_motor-off_1.csv", "arm-on-table/motor-off", "completed", "65 s", "6500 / 3250 / 3250"),
            row(
                "discarded/arm-on-table_motor-off_2_attempt1.csv",
                "arm-on-table/motor-off",
                "redone by the operator",
                "20 s",
                "2000 / 500 / 0",
            ),
            row("arm-on-table_motor-off_2.csv", "arm-on-table/motor-off", "completed", "65 s", "6500 / 3250 / 3250"),
        ],
        selected: 1,
        metrics: vec![
            "iteration 1: per-timestep 71.2 %, motor-command 80.4 % (lda)".into(),
            "it. 1     relax    open   close".into(),
            "relax      6168     488     344".into(),
            "open        809    2191       0".into(),
            "close      1101       0    1899".into(),
        ],
        notes: vec!["00:06:40 subject reports fatigue".into()],
        faults: vec!["00:12:02 armband silent for 0.6 s (motor held)".into()],
        traces: emg().into_iter().map(|ch| ch.into_iter().take(60).collect()).collect(),
        chooser: None,
        events: None,
        message: None,
        help: vec![KeyHint::new("e", "export"), KeyHint::new("r", "report again"), KeyHint::new("Esc", "back")],
    }
}

#[test]
fn stored_session_80x24() {
    let terminal = render(80, 24, |f| session_detail::draw(f, f.area(), &stored_view()));
    insta::assert_snapshot!(terminal.backend());
}

#[test]
fn stored_session_with_the_export_chooser_120x40() {
    let mut view = stored_view();
    view.chooser = Some((vec!["myhand: the lab's CSV layout".into(), "xdf: XDF 1.0, EMG and markers".into()], 1));
    let terminal = render(120, 40, |f| session_detail::draw(f, f.area(), &view));
    insta::assert_snapshot!(terminal.backend());
}

#[test]
fn stored_session_events_in_place_of_the_recordings_100x30() {
    let view = SessionDetailView {
        events: Some(orthotact_screens::EventsView {
            lines: vec![
                "00:00:00 session started: four-conditions".into(),
                "00:00:01 Myo streaming after 0.8 s".into(),
                "00:00:05 stage 1: arm on table, motor off".into(),
                "00:01:10 arm-on-table/motor-off 2 started".into(),
                "00:01:31 operator: redo".into(),
            ],
            counted: "96 cues · 1 motor commands".into(),
            offset: 1,
        }),
        ..stored_view()
    };
    let terminal = render(100, 30, |f| session_detail::draw(f, f.area(), &view));
    insta::assert_snapshot!(terminal.backend());
}

#[test]
fn home_empty_lists_100x30() {
    let view = HomeView { data_dir: "/tmp/fresh".into(), ..HomeView::default() };
    insta::assert_snapshot!(render_home(100, 30, &view).backend());
}

#[test]
fn collect_recording_open_100x30() {
    insta::assert_snapshot!(render_collect(100, 30, &recording_view()).backend());
}

#[test]
fn collect_recording_open_80x24() {
    insta::assert_snapshot!(render_collect(80, 24, &recording_view()).backend());
}

#[test]
fn collect_paused_100x30() {
    insta::assert_snapshot!(render_collect(100, 30, &paused_view()).backend());
}

#[test]
fn collect_prompt_100x30() {
    insta::assert_snapshot!(render_collect(100, 30, &prompt_view()).backend());
}

#[test]
fn collect_break_100x30() {
    insta::assert_snapshot!(render_collect(100, 30, &break_view()).backend());
}

#[test]
fn collect_finished_100x30() {
    insta::assert_snapshot!(render_collect(100, 30, &finished_view(false)).backend());
}

#[test]
fn collect_aborted_80x24() {
    insta::assert_snapshot!(render_collect(80, 24, &finished_view(true)).backend());
}

#[test]
fn collect_emergency_stop_and_alarms_100x30() {
    insta::assert_snapshot!(render_collect(100, 30, &estop_view()).backend());
}

#[test]
fn collect_emergency_stop_and_alarms_80x24() {
    insta::assert_snapshot!(render_collect(80, 24, &estop_view()).backend());
}

#[test]
fn collect_narrow_60x16() {
    insta::assert_snapshot!(render_collect(60, 16, &estop_view()).backend());
}

#[test]
fn collect_tiny_20x3() {
    insta::assert_snapshot!(render_collect(20, 3, &recording_view()).backend());
}

/// Foreground colour of the first block-letter cell, scanning rows top-down.
fn big_text_colour(buffer: &Buffer) -> Option<Color> {
    let fill = big_text::FILL.to_string();
    buffer.content.iter().find(|cell| cell.symbol() == fill).map(|cell| cell.fg)
}

#[test]
fn open_cue_is_green_and_close_cue_is_red() {
    let open = render_collect(100, 30, &recording_view());
    assert_eq!(big_text_colour(open.backend().buffer()), Some(Color::Green));

    let close =
        CollectView { cue: Some(CueDisplay { label: "CLOSE".into(), intent: IntentKind::Close }), ..recording_view() };
    let close = render_collect(100, 30, &close);
    assert_eq!(big_text_colour(close.backend().buffer()), Some(Color::Red));

    let paused = render_collect(100, 30, &paused_view());
    assert_eq!(big_text_colour(paused.backend().buffer()), Some(Color::Yellow));

    // The latched stop names itself in the banner, not as a pause.
    let stopped = render_collect(100, 30, &CollectView { phase: CollectPhase::EmergencyStop, ..paused_view() });
    assert_eq!(big_text_colour(stopped.backend().buffer()), Some(Color::Red));
    let buffer = stopped.backend().buffer();
    let text: String = (0..30).map(|y| (0..100).map(|x| buffer[(x, y)].symbol()).collect::<String>() + "\n").collect();
    assert!(text.contains("EMERGENCY STOP: the motor is cut") && !text.contains("PAUSED"), "{text}");
}

#[test]
fn a_long_session_near_its_planned_end_shows_its_time_left_as_a_warning() {
    let mut view = recording_view();
    view.progress.left = Some("about 4 min".into());
    view.progress.ending_soon = true;
    let terminal = render_collect(100, 30, &view);
    let buffer = terminal.backend().buffer();
    let (x, y) = (0..buffer.area.height)
        .find_map(|y| {
            row_text(buffer, y).find("about 4 min").map(|x| (row_text(buffer, y)[..x].chars().count() as u16, y))
        })
        .expect("the time left is shown");
    assert_eq!(buffer[(x, y)].fg, Color::Yellow);
    view.progress.ending_soon = false;
    let terminal = render_collect(100, 30, &view);
    assert_ne!(terminal.backend().buffer()[(x, y)].fg, Color::Yellow);
}

#[test]
fn emergency_stop_banner_is_red() {
    let terminal = render_collect(100, 30, &estop_view());
    let buffer = terminal.backend().buffer();
    let row = (0..buffer.area.height).find(|&y| row_text(buffer, y).contains("EMERGENCY STOP")).expect("banner drawn");
    let x = row_text(buffer, row).chars().position(|c| c == 'E').unwrap() as u16;
    assert_eq!(buffer[(x, row)].bg, Color::Red);
}

fn row_text(buffer: &Buffer, y: u16) -> String {
    (0..buffer.area.width).map(|x| buffer[(x, y)].symbol()).collect()
}

fn screen_text(terminal: &Terminal<TestBackend>) -> String {
    terminal.backend().to_string()
}

#[test]
fn small_terminal_keeps_cue_countdown_and_help() {
    // 60 columns is too narrow for the side panels but wide enough for the big letters.
    for (width, height) in [(80, 24), (60, 16), (40, 8)] {
        let text = screen_text(&render_collect(width, height, &estop_view()));
        assert!(text.contains("1.4 s"), "countdown at {width}x{height}:\n{text}");
        assert!(text.contains("p pause"), "help bar at {width}x{height}:\n{text}");
        let cue_shown = text.contains(big_text::lines("CLOSE")[0].trim_end()) || text.contains("CLOSE");
        assert!(cue_shown, "cue at {width}x{height}:\n{text}");
    }
    let text = screen_text(&render_collect(80, 24, &estop_view()));
    assert!(text.contains("EMERGENCY STOP"), "{text}");
    // Even three rows show the cue in plain letters above the help bar.
    let text = screen_text(&render_collect(20, 3, &estop_view()));
    assert!(text.contains("CLOSE") && text.contains("1.4 s") && text.contains("p pause"), "{text}");
}

#[test]
fn no_panic_on_tiny_or_odd_areas() {
    let odd = CollectView {
        countdown_s: f64::NAN,
        cue_fraction: f64::INFINITY,
        orthosis: OrthosisView { position: -3.0, emergency_stop: true, ..OrthosisView::default() },
        emg: vec![vec![5000; 3]; 12],
        alarms: vec!["a".into(); 9],
        note_input: Some(String::new()),
        ..recording_view()
    };
    let collect_views = [
        recording_view(),
        paused_view(),
        prompt_view(),
        break_view(),
        finished_view(true),
        estop_view(),
        odd,
        CollectView::default(),
    ];
    let home_views = [home_view(), with_recovery(home_view()), HomeView::default()];
    let sizes = [(0, 0), (1, 1), (0, 5), (5, 0), (10, 3), (3, 10), (20, 5), (40, 10), (69, 12), (70, 12), (200, 60)];
    for (width, height) in sizes {
        for view in &collect_views {
            render_collect(width, height, view);
        }
        for view in &home_views {
            render_home(width, height, view);
        }
    }
}

#[test]
fn draws_inside_a_sub_area_only() {
    let area = ratatui::layout::Rect::new(5, 3, 60, 18);
    let terminal = render(80, 24, |frame| collect::draw(frame, area, &recording_view()));
    let buffer = terminal.backend().buffer();
    for y in 0..24 {
        for x in 0..80 {
            if !area.contains((x, y).into()) {
                assert_eq!(buffer[(x, y)].symbol(), " ", "drew outside the area at ({x}, {y})");
            }
        }
    }
}

mod device_check {
    use orthotact_screens::{DeviceCheckView, KeyHint, OrthosisView, device_check};
    use ratatui::{Terminal, backend::TestBackend};

    fn view(problems: Vec<String>) -> DeviceCheckView {
        DeviceCheckView {
            title: "myo-sim · S1 · four-conditions".into(),
            armband: "Myo 66:55:44:33:22:11 on simulated BLED112".into(),
            expected_rate: 100,
            measured_rate: 99.0,
            levels: vec![52.0, 60.0, 140.0, 95.0, 48.0, 31.0, 0.0, 77.0],
            full_scale: 200.0,
            battery_percent: Some(87),
            firmware: Some("1.5.1970 (hw 2)".into()),
            state: Some("streaming".into()),
            lost_samples: 2,
            orthosis_name: "simulated orthosis".into(),
            orthosis: OrthosisView { tendon: "open".into(), position: 1.0, motor_enabled: true, ..Default::default() },
            last_test: Some("open: sent".into()),
            problems,
            calibration: None,
            band: None,
            help: vec![
                KeyHint::new("SPACE", "E-STOP"),
                KeyHint::new("enter", "start session"),
                KeyHint::new("o", "test open"),
                KeyHint::new("c", "test close"),
                KeyHint::new("esc", "back"),
            ],
        }
    }

    fn render(w: u16, h: u16, v: &DeviceCheckView) -> Terminal<TestBackend> {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| device_check::draw(f, f.area(), v)).unwrap();
        t
    }

    #[test]
    fn ready_100x24() {
        insta::assert_snapshot!(render(100, 24, &view(vec![])).backend());
        for (w, h) in super::LARGE_AND_SMALL {
            insta::assert_snapshot!(format!("ready_{w}x{h}"), render(w, h, &view(vec![])).backend());
        }
    }

    #[test]
    fn a_silent_stream_is_shown_in_red_and_blocks_the_start() {
        let t = render(
            100,
            24,
            &view(vec!["no data from the simulated armband yet: check it is on, charged and in range".into()]),
        );
        insta::assert_snapshot!(t.backend());
        let buf = t.backend().buffer();
        let row =
            (0..24).find(|y| (0..100).map(|x| buf[(x, *y)].symbol()).collect::<String>().contains("no data")).unwrap();
        assert_eq!(buf[(1, row)].fg, ratatui::style::Color::Red);
    }

    #[test]
    fn the_band_check_cues_the_subject_then_says_how_the_band_sits() {
        let mut v = view(vec![]);
        v.calibration = Some("band check: OPEN your hand · 2 s".into());
        insta::assert_snapshot!(render(100, 24, &v).backend());
        v.calibration = None;
        v.band =
            Some("band turned about 1 electrode clockwise (against S1/2026-12-20_1, pattern correlation 0.93)".into());
        let t = render(100, 24, &v);
        let text: String = (0..24)
            .map(|y| (0..100).map(|x| t.backend().buffer()[(x, y)].symbol()).collect::<String>())
            .collect::<Vec<_>>()
            .join("\n");
        assert!(text.contains("band: band turned about 1 electrode clockwise"), "{text}");
    }

    #[test]
    fn tiny_terminals_do_not_panic() {
        for (w, h) in [(0, 0), (5, 2), (20, 5), (40, 10)] {
            render(w, h, &view(vec!["x".into()]));
        }
    }
}

fn practice_view() -> orthotact_screens::PracticeView {
    orthotact_screens::PracticeView {
        subject: "S4".into(),
        protocol: "reciprocal".into(),
        stage: "stage 4/8 · practice · practice with the bars · iteration 1/2".into(),
        title: "practice with feedback".into(),
        clock: "00:14:05".into(),
        cue: Some(CueDisplay { label: "OPEN".into(), intent: IntentKind::Open }),
        cue_remaining_s: 3.2,
        stage_remaining_s: Some(75.0),
        probs: [0.15, 0.7, 0.15],
        feedback: true,
        motor: true,
        history: [IntentKind::Relax; 6]
            .into_iter()
            .chain([IntentKind::Open; 5])
            .chain([IntentKind::Relax, IntentKind::Close, IntentKind::Close])
            .collect(),
        model: "LDA on 8 features, 26,000 samples".into(),
        latency: "p50 4 µs · p99 9 µs".into(),
        instructions: Some("Make the bar of the cue as tall as you can.".into()),
        orthosis: OrthosisView {
            tendon: "opening".into(),
            position: 0.4,
            motor_enabled: true,
            emergency_stop: false,
            last_command: Some("open @ 00:14:03".into()),
        },
        paused: false,
        alarms: vec![],
        message: None,
        help: vec![KeyHint::new("SPACE", "E-STOP"), KeyHint::new("enter", "continue"), KeyHint::new("p", "pause")],
    }
}

#[test]
fn practice_screen_shows_the_bars_the_lamp_and_the_decisions() {
    let view = practice_view();
    let t = render(100, 30, |frame| orthotact_screens::practice::draw(frame, frame.area(), &view));
    insta::assert_snapshot!(t.backend());
    let buf = t.backend().buffer();
    // The open bar is green and the close bar red, whatever the snapshot sees.
    let colours: Vec<Color> = (0..buf.area.height)
        .flat_map(|y| (0..buf.area.width).map(move |x| (x, y)))
        .filter(|(x, y)| buf[(*x, *y)].symbol() == "█")
        .map(|(x, y)| buf[(x, y)].fg)
        .collect();
    assert!(colours.contains(&Color::Green) && colours.contains(&Color::Red));
    let text = format!("{:?}", t.backend());
    assert!(text.contains("70 %") && text.contains("OPEN") && text.contains("CLOSE") && text.contains("p99 9 µs"));
}

#[test]
fn practice_screen_says_when_the_subject_sees_no_bars() {
    let mut view = practice_view();
    view.feedback = false;
    view.orthosis.emergency_stop = true;
    let t = render(100, 30, |frame| orthotact_screens::practice::draw(frame, frame.area(), &view));
    let text = format!("{:?}", t.backend());
    assert!(text.contains("Feedback is off"));
    assert!(text.contains("E-STOP"));
}

#[test]
fn training_screen_shows_progress_then_the_review() {
    let mut view = orthotact_screens::TrainingView {
        subject: "S4".into(),
        protocol: "reciprocal".into(),
        stage: "stage 2/8 · train · classifier training · iteration 1/2".into(),
        clock: "00:09:10".into(),
        job: Some(("training".into(), 0.3, "fitting 26,000 samples".into())),
        help: vec![KeyHint::new("SPACE", "E-STOP")],
        ..Default::default()
    };
    let t = render(90, 24, |frame| orthotact_screens::training::draw(frame, frame.area(), &view));
    let text = format!("{:?}", t.backend());
    assert!(text.contains("30 %") && text.contains("fitting 26,000 samples"));
    view.job = None;
    view.review = Some(review_of(vec![vec![12172, 867, 961], vec![1484, 4516, 0], vec![1056, 0, 4944]]));
    view.help =
        vec![KeyHint::new("enter", "continue"), KeyHint::new("r", "retrain"), KeyHint::new("b", "record again")];
    let t = render(90, 24, |frame| orthotact_screens::training::draw(frame, frame.area(), &view));
    insta::assert_snapshot!(t.backend());
    for (w, h) in LARGE_AND_SMALL {
        let t = render(w, h, |frame| orthotact_screens::training::draw(frame, frame.area(), &view));
        insta::assert_snapshot!(format!("training_review_{w}x{h}"), t.backend());
    }
}

/// A training review whose figures are its confusion matrix's (rows are the cued intent), as the
/// app's review is built from one (`intent::metrics::Confusion`), so the fixture cannot show
/// per-class figures its own matrix contradicts.
fn review_of(confusion: Vec<Vec<u64>>) -> orthotact_screens::ReviewView {
    let total: u64 = confusion.iter().flatten().sum();
    let right: u64 = (0..confusion.len()).map(|k| confusion[k][k]).sum();
    let per_class = confusion
        .iter()
        .enumerate()
        .map(|(k, row)| {
            let shown: u64 = row.iter().sum();
            (shown > 0).then(|| row[k] as f64 / shown as f64)
        })
        .collect();
    orthotact_screens::ReviewView {
        iteration: 1,
        model: "LDA on 8 features, 26,000 samples".into(),
        train_samples: total,
        test_samples: total,
        train_accuracy: 0.825,
        test_accuracy: Some(right as f64 / total as f64),
        labels: vec!["relax".into(), "open".into(), "close".into()],
        confusion,
        per_class,
        recordings: ["arm-on-table_motor-off_1", "arm-on-table_motor-off_2"]
            .into_iter()
            .enumerate()
            .map(|(k, name)| {
                // Thirteen 5-s cues, relax between open and close, the intents louder.
                let labels: Vec<u8> = (0..64).map(|b| [0u8, 1, 0, 2][(b * 13 / 64) % 4]).collect();
                let envelope = labels.iter().map(|&l| if l == 0 { 8.0 } else { 40.0 + 10.0 * f32::from(l) }).collect();
                orthotact_screens::ReviewedRecordingView {
                    name: name.into(),
                    training: k == 0,
                    seconds: 65.0,
                    accuracy: [0.912, 0.804][k],
                    envelope,
                    labels,
                }
            })
            .collect(),
        selected: 1,
    }
}

/// Every screen is checked at the smallest terminal the lab uses and at a large one.
const LARGE_AND_SMALL: [(u16, u16); 2] = [(80, 24), (160, 50)];

#[test]
fn home_collect_and_practice_at_80x24_and_160x50() {
    for (w, h) in LARGE_AND_SMALL {
        insta::assert_snapshot!(format!("home_{w}x{h}"), render_home(w, h, &home_view()).backend());
        insta::assert_snapshot!(format!("collect_{w}x{h}"), render_collect(w, h, &recording_view()).backend());
        let view = practice_view();
        let t = render(w, h, |frame| orthotact_screens::practice::draw(frame, frame.area(), &view));
        insta::assert_snapshot!(format!("practice_{w}x{h}"), t.backend());
        let t = render(w, h, |f| orthotact_screens::trials_home::draw(f, f.area(), &trials_home_view()));
        insta::assert_snapshot!(format!("trials_home_{w}x{h}"), t.backend());
        let t = render(w, h, |f| session_detail::draw(f, f.area(), &stored_view()));
        insta::assert_snapshot!(format!("stored_session_{w}x{h}"), t.backend());
    }
}

fn trials_home_view() -> orthotact_screens::trials_home::TrialsHomeView {
    use orthotact_screens::trials_home::*;
    let setting =
        |label: &str, value: &str, unused: bool| SettingRow { label: label.into(), value: value.into(), unused };
    TrialsHomeView {
        title: "Trials · tactile identification".into(),
        settings: vec![
            setting("task", "tandem", false),
            setting("method", "edge-follower", false),
            setting("noise", "0.5 %", false),
            setting("episodes", "100", false),
            setting("seed", "10", false),
            setting("discriminator", "cnn-small", false),
            setting("policy", "—", true),
        ],
        selected_setting: 1,
        about: "edge-follower: the paper's contour follower (hugs the edge it touched); judged by a CNN trained on \
                noise-free grids."
            .into(),
        runs: vec![
            StoredRun {
                id: "2026-12-21_2".into(),
                status: "running".into(),
                method: "edge-follower".into(),
                discriminator: "cnn-small".into(),
                noise: "0.5 %".into(),
                episodes: "37/100".into(),
            },
            StoredRun {
                id: "2026-12-21_1".into(),
                status: "completed".into(),
                method: "edge-icp".into(),
                discriminator: "icp".into(),
                noise: "0.5 %".into(),
                episodes: "200/200".into(),
            },
        ],
        selected_run: 0,
        results: vec![ResultRow {
            method: "edge-icp".into(),
            discriminator: "icp".into(),
            noise: "0.5 %".into(),
            episodes: "200".into(),
            actions: ("342".into(), "410".into()),
            success: "0.86".into(),
            interval: "0.81–0.90".into(),
            paper: ("401".into(), "0.81".into()),
        }],
        focus: TrialsFocus::Settings,
        job: Some(JobLine {
            title: "run".into(),
            fraction: 0.37,
            what: "37/100 episodes · success 0.97 · 4.1 episodes/s".into(),
            left: Some("about 15 s left".into()),
        }),
        data_dir: "/data/trials".into(),
        message: Some("run started: its episodes are stored as they end".into()),
        help: vec![
            KeyHint::new("c", "stop the run"),
            KeyHint::new("Enter", "run"),
            KeyHint::new("w", "watch live"),
            KeyHint::new("→", "change"),
            KeyHint::new("Esc", "back"),
        ],
    }
}

#[test]
fn trials_home_with_a_run_going_80x24() {
    let terminal = render(80, 24, |f| orthotact_screens::trials_home::draw(f, f.area(), &trials_home_view()));
    insta::assert_snapshot!(terminal.backend());
}

#[test]
fn trials_home_on_the_stored_runs_120x40() {
    let view = orthotact_screens::trials_home::TrialsHomeView {
        focus: orthotact_screens::trials_home::TrialsFocus::Runs,
        selected_run: 1,
        job: None,
        ..trials_home_view()
    };
    let terminal = render(120, 40, |f| orthotact_screens::trials_home::draw(f, f.area(), &view));
    insta::assert_snapshot!(terminal.backend());
}

/// TANDEM's monitor: a 60 × 60 grid with a contact ring and the finger, whole at 80 × 24 (scaled
/// down, contacts kept) and at 160 × 48 (one cell a column).
fn trials_grid_view() -> orthotact_screens::trials::TrialsView {
    use orthotact_screens::trials::{GridCell, Scene, TrialsView};
    let side = 60;
    let grid = (0..side * side)
        .map(|k| {
            let (i, j) = ((k % side) as f64 - 30.0, (k / side) as f64 - 30.0);
            let r = (i * i + j * j).sqrt();
            if k == 5 * side + 5 {
                GridCell::Finger
            } else if (r - 12.0).abs() < 0.5 {
                GridCell::Contact
            } else if r > 12.0 && r < 20.0 {
                GridCell::Free
            } else {
                GridCell::Unexplored
            }
        })
        .collect();
    TrialsView {
        method: "edge-follower".into(),
        noise: "0.5 %".into(),
        title: "episode 3 of 10".into(),
        scene: Scene::Grid { grid, side, explored: 900 },
        actions: 120,
        max_actions: 2000,
        probabilities: vec![("0".into(), 0.6), ("1".into(), 0.4)],
        truth: Some(0),
        threshold: 0.98,
        finished: Vec::new(),
        selected: None,
        success: None,
        mean_actions: None,
        paused: false,
        speed: 1,
        stopped: false,
        message: None,
        help: vec![KeyHint::new("space", "STOP robot"), KeyHint::new("q", "quit, run kept")],
    }
}

#[test]
fn the_tandem_grid_scales_to_the_room_and_keeps_its_contacts() {
    for (w, h, scaled) in [(80u16, 24u16, true), (160, 48, false)] {
        let t = render(w, h, |frame| orthotact_screens::trials::draw(frame, frame.area(), &trials_grid_view()));
        let text = format!("{:?}", t.backend());
        assert_eq!(text.contains("grid · 1:"), scaled, "{text}");
        // The grid's box closes on screen: the whole grid is drawn, not cut.
        let buffer = t.backend().buffer();
        let bottom = (0..h).rev().find(|y| buffer[(0, *y)].symbol() == "└").expect("the grid's box closes");
        assert!(bottom < h - 1, "above the help bar");
        let yellow = buffer
            .content()
            .iter()
            .filter(|c| c.fg == ratatui::style::Color::Yellow || c.bg == ratatui::style::Color::Yellow)
            .count();
        assert!(yellow > 10, "the contact ring survives the scaling: {yellow} cells");
        insta::assert_snapshot!(format!("trials_grid_{w}x{h}"), t.backend());
    }
}
