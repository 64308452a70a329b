//! End to end: the real console under a pseudo-terminal, driven by keys, read back through a
//! terminal emulator (vt100). Starts a session with the default selections, waits for the first
//! cue, aborts, goes home and quits.

use portable_pty::{CommandBuilder, PtySize, native_pty_system};
use std::io::{Read, Write};
use std::num::NonZeroU16;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

const ROWS: u16 = 30;
const COLS: u16 = 100;
/// Longest wait for any one screen.
const STEP_TIMEOUT: Duration = Duration::from_secs(20);

/// The child's terminal as an emulator sees it.
struct Screen {
    parser: vt100::Parser,
    rx: Receiver<Vec<u8>>,
    /// The child closed its side of the terminal (it exited).
    closed: bool,
    /// Every key sent so far, for failure messages.
    keys: Vec<String>,
}

impl Screen {
    fn contents(&self) -> String {
        self.parser.screen().contents()
    }

    /// Feeds what arrived until `deadline`; false on timeout. Never sleeps: blocks on the
    /// channel, so it wakes as soon as the child writes.
    fn pump(&mut self, deadline: Instant) -> bool {
        let left = deadline.saturating_duration_since(Instant::now());
        match self.rx.recv_timeout(left) {
            Ok(bytes) => {
                self.parser.process(&bytes);
                // Take whatever else is already queued before looking at the screen again.
                while let Ok(more) = self.rx.try_recv() {
                    self.parser.process(&more);
                }
                true
            }
            Err(RecvTimeoutError::Timeout) => false,
            Err(RecvTimeoutError::Disconnected) => {
                self.closed = true;
                false
            }
        }
    }

    /// Waits until `done(contents)` holds; panics with the screen on timeout or exit.
    fn wait_for(&mut self, what: &str, done: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + STEP_TIMEOUT;
        loop {
            let text = self.contents();
            if done(&text) {
                return text;
            }
            if self.closed {
                self.fail(&format!("the console exited while waiting for {what}"));
            }
            if !self.pump(deadline) && !self.closed {
                self.fail(&format!("timed out after {STEP_TIMEOUT:?} waiting for {what}"));
            }
        }
    }

    fn fail(&self, why: &str) -> ! {
        panic!(
            "{why}\nkeys sent so far: {:?}\n--- screen ({COLS}x{ROWS}) ---\n{}\n--- end of screen ---",
            self.keys,
            self.contents()
        );
    }
}

/// The `N` of the progress panel's `cue  N/M` line, if the panel is on screen.
fn cue_number(screen: &str) -> Option<usize> {
    screen.lines().find_map(|line| {
        let rest = line.split("cue ").nth(1)?;
        let (n, m) = rest.split_whitespace().next()?.split_once('/')?;
        let m: usize = m.trim_end_matches(|c: char| !c.is_ascii_digit()).parse().ok()?;
        (m > 0).then_some(())?;
        n.parse().ok()
    })
}

fn files_below(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(read) = std::fs::read_dir(dir) else {
        return;
    };
    for e in read.flatten() {
        let p = e.path();
        if p.is_dir() {
            files_below(&p, out);
        } else {
            out.push(p);
        }
    }
}

/// The console running under a pty, with its data and config folders.
struct Console {
    _tmp: tempfile::TempDir,
    data: PathBuf,
    screen: Screen,
    writer: Box<dyn Write + Send>,
    child: Box<dyn portable_pty::Child + Send + Sync>,
}

impl Console {
    /// Starts the binary with `args` after the global folders (none: as `make run` starts it).
    fn start(args: &[&str]) -> Console {
        let tmp = tempfile::tempdir().unwrap();
        let data = tmp.path().join("data");
        let config = tmp.path().join("config");
        let home = tmp.path().join("home");
        std::fs::create_dir_all(&config).unwrap();
        std::fs::create_dir_all(&home).unwrap();
        // The operator a console remembers (the question itself is the app's tests').
        std::fs::write(config.join("operator"), "ot\n").unwrap();
        let pty = native_pty_system();
        let pair =
            pty.openpty(PtySize { rows: ROWS, cols: COLS, pixel_width: 0, pixel_height: 0 }).expect("open a pty");
        let mut cmd = CommandBuilder::new(env!("CARGO_BIN_EXE_orthotact"));
        cmd.arg("--data-dir");
        cmd.arg(&data);
        cmd.arg("--config-dir");
        cmd.arg(&config);
        for a in args {
            cmd.arg(a);
        }
        cmd.cwd(tmp.path());
        cmd.env("TERM", "xterm-256color");
        cmd.env("HOME", &home);
        for var in ["ORTHOTACT_DATA", "ORTHOTACT_CONFIG", "ORTHOTACT_LOG", "XDG_CONFIG_HOME", "XDG_DATA_HOME"] {
            cmd.env_remove(var);
        }
        let child = pair.slave.spawn_command(cmd).expect("spawn the console");
        // Only the child holds the slave now, so the reader sees EOF when it exits.
        drop(pair.slave);
        let mut reader = pair.master.try_clone_reader().unwrap();
        let writer = pair.master.take_writer().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut buf = [0u8; 16 * 1024];
            loop {
                match reader.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => {
                        if tx.send(buf[..n].to_vec()).is_err() {
                            break;
                        }
                    }
                }
            }
        });
        let screen = Screen {
            parser: vt100::Parser::new(NonZeroU16::new(ROWS).unwrap(), NonZeroU16::new(COLS).unwrap(), 0),
            rx,
            closed: false,
            keys: Vec::new(),
        };
        Console { _tmp: tmp, data, screen, writer, child }
    }

    fn press(&mut self, key: &str) {
        self.screen.keys.push(key.escape_debug().to_string());
        self.writer.write_all(key.as_bytes()).unwrap();
        self.writer.flush().unwrap();
    }

    fn wait_for(&mut self, what: &str, done: impl Fn(&str) -> bool) -> String {
        self.screen.wait_for(what, done)
    }

    /// Waits for the child to close the terminal and exit successfully; the folder lives as
    /// long as the returned guard.
    fn wait_exit(mut self) -> (tempfile::TempDir, PathBuf) {
        let deadline = Instant::now() + STEP_TIMEOUT;
        while !self.screen.closed {
            if !self.screen.pump(deadline) && !self.screen.closed {
                let _ = self.child.kill();
                self.screen.fail("the console did not exit after `q`");
            }
        }
        let status = self.child.wait().expect("wait for the console");
        assert!(status.success(), "the console exited with {status:?}\n{}", self.screen.contents());
        (self._tmp, self.data)
    }
}

#[test]
fn console_starts_a_session_shows_a_cue_aborts_and_quits() {
    // No subcommand, as `make run` starts it: the console with its defaults (real time).
    // The first cue shows as soon as the recording starts, so real time costs the test nothing.
    let mut console = Console::start(&[]);

    // Home: the default selections are S1, four-conditions, sim.
    console
        .wait_for("the home screen", |s| s.contains("Subjects") && s.contains("four-conditions") && s.contains("sim"));
    console.press("\r");
    // The device check comes first: the session starts once every stream is alive.
    console.wait_for("the device check with live streams", |s| {
        s.contains("Device check") && s.contains("every stream is alive")
    });
    console.press("\r");

    // The first condition's prompt.
    console.wait_for("the prompt of the first condition", |s| s.contains("Condition 1/4"));
    console.press("\r");

    // The first cue: RELAX is drawn in block letters; the progress panel and "up next" are text.
    let shown = console.wait_for("the first cue", |s| cue_number(s).is_some_and(|n| n >= 1) && s.contains("up next:"));
    // The default selections: subject S1, four-conditions, whose first condition is this one.
    assert!(shown.contains("S1") && shown.contains("four-conditions"), "{shown}");
    assert!(shown.contains("arm-on-table/motor-off"), "{shown}");

    // Redo asks first (one key), and `n` goes on with the recording.
    console.press("r");
    console.wait_for("the redo question", |s| s.contains("REDO THIS RECORDING?") && s.contains("y redo"));
    console.press("n");
    console.wait_for("the recording going on", |s| !s.contains("REDO THIS RECORDING?") && s.contains("up next:"));
    // Pause says what it does before it does it; resumed, the subject gets ready for 3 s.
    console.press("p");
    console.wait_for("the pause question", |s| s.contains("PAUSE?") && s.contains("set aside"));
    console.press("y");
    console.wait_for("the paused session", |s| s.contains("┌ Paused") && s.contains("resume"));
    console.press("p");
    console.wait_for("the get-ready countdown", |s| s.contains("┌ Get ready"));
    console
        .wait_for("the recording again, from its first cue", |s| !s.contains("┌ Get ready") && s.contains("up next:"));
    // The marker key marks the moment, and says so.
    console.press("m");
    console.wait_for("the marker's acknowledgement", |s| s.contains("marked 00:"));

    // The emergency stop: the banner names it, the help bar offers its release and not a
    // resume; released, the subject gets ready again.
    console.press(" ");
    let stopped = console.wait_for("the emergency stop", |s| s.contains("EMERGENCY STOP") && s.contains("release"));
    assert!(!stopped.contains("p resume"), "a resume is refused while stopped: the bar must not offer it\n{stopped}");
    // Released, the session stays paused until the operator resumes it: nothing starts by itself.
    console.press("e");
    console.wait_for("the paused session after the release", |s| s.contains("┌ Paused") && s.contains("resume"));
    console.press("p");
    console.wait_for("the get-ready countdown after the release", |s| s.contains("┌ Get ready"));
    console.wait_for("the recording again", |s| !s.contains("┌ Get ready") && s.contains("up next:"));

    // The abort question: one instruction, the recording going on while it is asked.
    console.press("a");
    let asked = console.wait_for("the abort confirmation", |s| s.contains("ABORT THE SESSION?"));
    assert!(asked.contains("y abort") && asked.contains("n go on"), "{asked}");
    assert_eq!(asked.matches("go on").count(), 1, "one instruction, not a second in the help bar: {asked}");
    assert!(asked.contains("┌ Cue"), "the cue stays on screen while the recording goes on: {asked}");
    console.press("y");
    console.wait_for("the finished summary", |s| {
        s.contains("ABORTED") || s.contains("saved in recordings/") || s.contains("no recording saved")
    });

    console.press("q");
    console.wait_for("the home screen after the session", |s| s.contains("Subjects") && s.contains("aborted"));
    // The stored session lists every fault with its time: the stop and its release (issue 34
    // item 3), in the browser opened from the recent sessions (three panels to the right).
    for _ in 0..3 {
        console.press("\t");
    }
    console.wait_for("the recent sessions chosen", |s| s.contains("open session"));
    console.press("\r");
    let browsed = console.wait_for("the stored session's faults", |s| {
        s.contains("Notes and faults") && s.contains("EMERGENCY STOP") && s.contains("emergency stop released")
    });
    assert!(browsed.contains("aborted"), "{browsed}");
    console.press("\x1b");
    console.wait_for("the home screen again", |s| s.contains("Subjects") && s.contains("aborted"));
    console.press("q");

    let (_tmp, data) = console.wait_exit();

    // The session is on disk with what was recorded before the abort.
    let subject = data.join("S1");
    let sessions: Vec<PathBuf> = std::fs::read_dir(&subject)
        .unwrap_or_else(|e| panic!("no {}: {e}", subject.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("session.json").is_file())
        .collect();
    assert_eq!(sessions.len(), 1, "{sessions:?}");
    let session = &sessions[0];
    let recordings = session.join("recordings");
    assert!(recordings.is_dir(), "{} missing", recordings.display());
    let mut files = Vec::new();
    files_below(&recordings, &mut files);
    assert!(
        files.iter().any(|f| f.extension().is_some_and(|e| e == "csv")),
        "no recording file under {}: {files:?}",
        recordings.display()
    );
    assert!(
        !files.iter().any(|f| f.to_string_lossy().ends_with(".partial")),
        "a .partial file was left behind: {files:?}"
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap()).unwrap();
    assert_eq!(meta["status"], "aborted", "{meta}");
    let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
    assert!(events.contains("\"event\":\"marker\""), "the marker is in the log");
    assert!(events.contains("\"outcome\":\"discarded\""), "the paused attempt is kept, set aside");
    // The record keeps the stop and its release (the browser and summary.md list them with their
    // times; this session aborted before any result, so it has no report).
    assert!(
        events.contains("\"event\":\"emergency-stop\"") && events.contains("\"event\":\"emergency-stop-released\"")
    );
}

#[test]
fn an_experimenter_runs_trials_from_the_console_and_sees_them_stored() {
    let mut console = Console::start(&[]);
    console.wait_for("the home screen", |s| s.contains("Subjects") && s.contains("t trials"));
    console.press("t");
    console.wait_for("the trials home", |s| s.contains("New run") && s.contains("none yet"));
    // edge-icp (two to the right of the default method), one episode (down past the noise and
    // the bed, two to the left of 100).
    for key in ["\x1b[C", "\x1b[C", "\x1b[B", "\x1b[B", "\x1b[B", "\x1b[D", "\x1b[D"] {
        console.press(key);
    }
    console.wait_for("edge-icp, one episode", |s| s.contains("edge-icp") && s.contains("‹ 1 ›"));
    console.press("\r");
    let shown = console.wait_for("the run's end", |s| s.contains("run complete: 1 episode,"));
    assert!(shown.contains("completed") && shown.contains("1/1"), "the stored run listed: {shown}");
    console.press("\x1b");
    console.wait_for("the home screen again", |s| s.contains("Subjects"));
    console.press("q");
    let (_tmp, data) = console.wait_exit();
    let runs: Vec<PathBuf> = std::fs::read_dir(data.join("trials"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("run.json").exists())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs[0].join("run.json")).unwrap()).unwrap();
    assert_eq!((meta["method"].as_str(), meta["status"].as_str()), (Some("edge-icp"), Some("completed")), "{meta}");
    assert_eq!(std::fs::read_to_string(runs[0].join("episodes.jsonl")).unwrap().lines().count(), 1);
}

/// The `k` of the first-use progress's `collecting grids: episode k/M`, if it is on screen.
fn grids_episode(screen: &str) -> Option<usize> {
    let rest = &screen[screen.find("collecting grids: episode ")? + "collecting grids: episode ".len()..];
    rest.split('/').next()?.trim().parse().ok()
}

/// Lines of TANDEM's first-use grid cache (its header, then an episode a line).
fn cache_lines(data: &Path) -> usize {
    std::fs::read_to_string(data.join("trials/models/cnn-small.grids.jsonl")).map_or(0, |t| t.lines().count())
}

#[test]
fn a_first_tandem_run_says_its_quick_network_and_a_cancel_keeps_the_grids_collected() {
    let mut console = Console::start(&[]);
    console.wait_for("the home screen", |s| s.contains("Subjects") && s.contains("t trials"));
    console.press("t");
    console.wait_for("the trials home", |s| s.contains("New run") && s.contains("none yet"));
    // The default method (the edge-follower) is judged by the CNN, which a fresh store lacks.
    console.press("\r");
    let first = console.wait_for("the first use's collection", |s| grids_episode(s).is_some_and(|k| k >= 2));
    assert!(first.contains("no discriminator yet") && first.contains("CNN"), "said before it starts: {first}");
    console.press("c");
    console.wait_for("the collection stopped", |s| s.contains("stopped while collecting grids"));
    let kept = cache_lines(&console.data);
    assert!(kept >= 3, "the header and the episodes collected are kept: {kept} lines");
    // Started again, the collection goes on from the kept episodes instead of from the start.
    console.press("\r");
    let again = console.wait_for("the collection going on", |s| grids_episode(s).is_some());
    let k = grids_episode(&again).unwrap();
    assert!(k + 1 >= kept, "went on from episode {k} with {kept} cache lines: {again}");
    console.press("c");
    console.wait_for("stopped again", |s| s.contains("stopped while collecting grids") && grids_episode(s).is_none());
    assert!(cache_lines(&console.data) >= kept, "nothing collected is lost");
    console.press("\x1b");
    console.wait_for("the home screen again", |s| s.contains("Subjects"));
    console.press("q");
    console.wait_exit();
}

#[test]
fn a_therapist_gets_from_home_to_a_classifier_driving_the_orthosis_with_live_bars() {
    // Two short recordings at 20× speed, then training, the review and practice.
    let mut console = Console::start(&["console", "--protocol", "quick-practice", "--speed", "20x"]);
    console.wait_for("the home screen", |s| s.contains("Subjects") && s.contains("quick-practice"));
    console.press("\r");
    console.wait_for("the device check", |s| s.contains("every stream is alive"));
    console.press("\r");
    console.wait_for("the prompt", |s| s.contains("Condition 1/1"));
    console.press("\r");
    // Frames arrive in pieces: wait for everything the review shows rather than assert on a
    // half-drawn one.
    console.wait_for("the training review", |s| {
        s.contains("per class")
            && s.contains("LDA on 8 features")
            && s.contains("held-out samples")
            && s.contains("retrain")
            && s.contains("record again")
            && s.contains(" recordings ")
    });
    // The held-out recording, chosen, is recorded again alone (issue 34 item 13): asked for,
    // taken, trained on again, and the review says the new take replaced the old.
    console.press("\x1b[B");
    console.press("x");
    console.wait_for("the prompt for the one again", |s| s.contains("again: set up the arm and motor"));
    console.press("\r");
    console.wait_for("the review after the new take", |s| {
        s.contains("per class") && s.contains("retrain") && s.contains(" recordings ") && !s.contains("up next:")
    });
    console.press("\r");
    let practice = console.wait_for("the practice screen with decisions", |s| {
        s.contains("practice with feedback")
            && s.contains("OPEN")
            && s.contains("CLOSE")
            && s.contains("motor classifier")
            && s.contains("p99")
            && s.contains("decisions (5 Hz)")
    });
    assert!(practice.contains("relax"), "{practice}");
    // The classifier moves the hand: an open or close decision reaches the orthosis.
    console.wait_for("the classifier moving the orthosis", |s| s.contains("last  open") || s.contains("last  close"));
    // The emergency stop is one key away on this screen too.
    console.press(" ");
    console.wait_for("the emergency stop", |s| s.contains("E-STOP") && s.contains("EMERGENCY STOP"));
    console.press("a");
    console.wait_for("the abort confirmation", |s| s.contains("ABORT THE SESSION?"));
    console.press("y");
    console.wait_for("the finished summary", |s| {
        s.contains("ABORTED") || s.contains("saved in recordings/") || s.contains("no recording saved")
    });
    console.press("q");
    console.wait_for("the home screen after the session", |s| s.contains("Subjects"));
    console.press("q");
    let (_tmp, data) = console.wait_exit();
    let session = std::fs::read_dir(data.join("S1")).unwrap().flatten().next().unwrap().path();
    assert!(session.join("models/iteration-0.json").is_file(), "the model is saved");
    let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
    assert!(events.contains(r#""event":"decision""#) && events.contains(r#""event":"emergency-stop""#));
    assert!(events.contains(r#""event":"recording-replaced""#), "the new take replaced the held-out one");
}

#[test]
fn sigterm_mid_session_saves_it_restores_the_terminal_and_exits_non_zero() {
    let mut console = Console::start(&[]);
    console.wait_for("the home screen", |s| s.contains("Subjects"));
    console.press("\r");
    console.wait_for("the device check", |s| s.contains("every stream is alive"));
    console.press("\r");
    console.wait_for("the first prompt", |s| s.contains("Condition 1/4"));
    console.press("\r");
    console.wait_for("the first cue", |s| cue_number(s).is_some_and(|n| n >= 1));
    assert!(console.screen.parser.screen().alternate_screen(), "the console draws on the alternate screen");
    let pid = console.child.process_id().expect("the console's pid").to_string();
    assert!(std::process::Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let deadline = Instant::now() + STEP_TIMEOUT;
    while !console.screen.closed {
        if !console.screen.pump(deadline) && !console.screen.closed {
            console.screen.fail("the console did not exit after SIGTERM");
        }
    }
    let status = console.child.wait().unwrap();
    assert_eq!(status.exit_code(), 143, "128 + SIGTERM");
    assert!(!console.screen.parser.screen().alternate_screen(), "the terminal is restored");
    assert!(!console.screen.parser.screen().hide_cursor(), "the cursor is shown again");
    let subject = console.data.join("S1");
    let session = std::fs::read_dir(&subject).unwrap().flatten().map(|e| e.path()).next().unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap()).unwrap();
    assert_eq!(meta["status"], "aborted", "the session was closed, not left to recover");
    let mut files = Vec::new();
    files_below(&session.join("recordings"), &mut files);
    assert!(!files.iter().any(|f| f.to_string_lossy().ends_with(".partial")), "{files:?}");
    assert!(files.iter().any(|f| f.extension().is_some_and(|e| e == "csv")), "the recording is kept: {files:?}");
    let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
    assert!(events.contains("\"event\":\"terminated\",\"signal\":\"SIGTERM\""), "{events}");
}

/// The terminal hanging up mid-session (the window closed, the SSH link dropped) ends the session
/// as SIGHUP does, and the console exits. crossterm alone spins at full speed on a hung-up
/// terminal and never returns from its poll, so the session would never end.
#[test]
#[allow(unsafe_code)]
fn a_terminal_that_hangs_up_mid_session_ends_it_as_sighup_and_the_console_exits() {
    use std::os::fd::{FromRawFd, OwnedFd};
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    let tmp = tempfile::tempdir().unwrap();
    let (data, config, home) = (tmp.path().join("data"), tmp.path().join("config"), tmp.path().join("home"));
    std::fs::create_dir_all(&config).unwrap();
    std::fs::create_dir_all(&home).unwrap();
    let (mut master, mut slave) = (-1, -1);
    let size = libc::winsize { ws_row: ROWS, ws_col: COLS, ws_xpixel: 0, ws_ypixel: 0 };
    // SAFETY: valid out pointers; no name buffer, the default terminal settings.
    let opened = unsafe { libc::openpty(&mut master, &mut slave, std::ptr::null_mut(), std::ptr::null(), &size) };
    assert_eq!(opened, 0, "open a pty");
    for fd in [master, slave] {
        // SAFETY: both descriptors are ours; the child must not inherit the master, or its
        // terminal would never hang up.
        assert_eq!(unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) }, 0);
    }
    // SAFETY: `slave` is ours; each dup is a fresh descriptor handed to one of the child's streams.
    let stream = || unsafe { OwnedFd::from_raw_fd(libc::dup(slave)) };
    std::fs::write(config.join("operator"), "ot\n").unwrap();
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_orthotact"));
    cmd.arg("--data-dir").arg(&data).arg("--config-dir").arg(&config).current_dir(tmp.path());
    cmd.env("TERM", "xterm-256color").env("HOME", &home);
    for var in ["ORTHOTACT_DATA", "ORTHOTACT_CONFIG", "ORTHOTACT_LOG", "XDG_CONFIG_HOME", "XDG_DATA_HOME"] {
        cmd.env_remove(var);
    }
    cmd.stdin(stream()).stdout(stream()).stderr(stream());
    // SAFETY: between fork and exec only async-signal-safe calls: a new session whose
    // controlling terminal is the pty, as a terminal emulator starts a shell.
    unsafe {
        cmd.pre_exec(|| {
            if libc::setsid() < 0 || libc::ioctl(0, libc::TIOCSCTTY, 0) < 0 {
                return Err(std::io::Error::last_os_error());
            }
            // No descriptor of the other tests' terminals (opened in their threads while this
            // one forked) stays open in this console.
            for fd in 3..1024 {
                libc::close(fd);
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn().expect("spawn the console");
    // A failing assertion must not leave the console running.
    struct KillOnDrop(i32);
    impl Drop for KillOnDrop {
        fn drop(&mut self) {
            // SAFETY: a signal to our own child, not yet reaped while this guard is armed.
            unsafe { libc::kill(self.0, libc::SIGKILL) };
        }
    }
    let guard = KillOnDrop(child.id() as i32);
    // SAFETY: the parent's copy of the slave is closed once; the child holds its own.
    unsafe { libc::close(slave) };
    let mut parser = vt100::Parser::new(NonZeroU16::new(ROWS).unwrap(), NonZeroU16::new(COLS).unwrap(), 0);
    let mut wait_for = |what: &str, keys: &[u8], done: &dyn Fn(&str) -> bool| {
        if !keys.is_empty() {
            // SAFETY: `master` is open and `keys` a valid buffer of its length.
            assert_eq!(unsafe { libc::write(master, keys.as_ptr().cast(), keys.len()) }, keys.len() as isize);
        }
        let deadline = Instant::now() + STEP_TIMEOUT;
        let mut buf = [0u8; 16 * 1024];
        while !done(&parser.screen().contents()) {
            let left = deadline.saturating_duration_since(Instant::now()).as_millis() as i32;
            assert!(left > 0, "timed out waiting for {what}:\n{}", parser.screen().contents());
            let mut fd = libc::pollfd { fd: master, events: libc::POLLIN, revents: 0 };
            // SAFETY: one valid pollfd; the wait is bounded by the deadline.
            if unsafe { libc::poll(&mut fd, 1, left) } > 0 {
                // SAFETY: `buf` is valid for its length.
                let n = unsafe { libc::read(master, buf.as_mut_ptr().cast(), buf.len()) };
                assert!(n > 0, "the console closed its terminal while waiting for {what}");
                parser.process(&buf[..n as usize]);
            }
        }
    };
    wait_for("the home screen", b"", &|s| s.contains("Subjects"));
    wait_for("the device check", b"\r", &|s| s.contains("every stream is alive"));
    wait_for("the first prompt", b"\r", &|s| s.contains("Condition 1/4"));
    wait_for("the first cue", b"\r", &|s| cue_number(s).is_some_and(|n| n >= 1));
    // The terminal goes away.
    // SAFETY: the master is closed once; nothing reads it after.
    unsafe { libc::close(master) };
    let (tx, rx) = mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let _ = tx.send(child.try_wait().transpose().unwrap_or_else(|| child.wait()));
    });
    let status = rx.recv_timeout(STEP_TIMEOUT).expect("the console exits after its terminal hung up").unwrap();
    waiter.join().unwrap();
    // Reaped: the pid is no longer ours to signal.
    std::mem::forget(guard);
    assert_eq!(
        (status.code(), status.signal()),
        (Some(128 + libc::SIGHUP), None),
        "it ends as SIGHUP asks, not killed by it"
    );
    let subject = data.join("S1");
    let session = std::fs::read_dir(&subject).unwrap().flatten().map(|e| e.path()).next().unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap()).unwrap();
    assert_eq!(meta["status"], "aborted", "the session was closed, not left to recover");
    let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
    assert!(events.contains("\"event\":\"terminated\",\"signal\":\"SIGHUP\""), "{events}");
    let mut files = Vec::new();
    files_below(&session.join("recordings"), &mut files);
    assert!(files.iter().any(|f| f.extension().is_some_and(|e| e == "csv")), "the recording is kept: {files:?}");
}
