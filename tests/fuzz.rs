//! Property tests of every parser that takes outside bytes (the BGAPI stream, the orthosis line
//! protocol, the robot bridge protocol, recording CSVs, protocol/profile/script/keymap TOML,
//! session.json, events.jsonl, OBJ meshes): on any input they never panic, hold bounded memory,
//! and an error names its place. And the protocol runner under any sequence of operator actions.
//!
//! `PROPTEST_CASES=1000000 cargo test --release --test fuzz bgapi` runs a target long (the figures
//! in the closing notes); the default case counts keep `make test` quick.

use orthotact::config::Definition;
use orthotact::config::profile::{DeviceProfile, RobotProfile, SubjectProfile};
use orthotact::device::armband::bgapi::{self, Frame, Inbound, Kind, Parser};
use orthotact::device::orthosis::protocol::{DeviceMessage, HostMessage, LineReader, MAX_LINE, frame};
use orthotact::protocol::Protocol;
use orthotact::session::Recording;
use proptest::prelude::*;
use std::io::{Read, Write};

/// `PROPTEST_CASES` when set (a long run), else the slower targets' own default.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

// ---------------------------------------------------------------------------------------------
// BGAPI
// ---------------------------------------------------------------------------------------------

fn a_frame() -> impl Strategy<Value = Frame> {
    (
        any::<bool>(),
        0..=bgapi::MAX_CLASS,
        any::<u8>(),
        proptest::collection::vec(any::<u8>(), 0..=bgapi::DEFAULT_MAX_PAYLOAD),
    )
        .prop_map(|(event, class, id, payload)| {
            Frame::new(if event { Kind::Event } else { Kind::Command }, class, id, payload)
        })
}

/// Valid frames with garbage between them, cut into chunks.
fn a_stream() -> impl Strategy<Value = Vec<Vec<u8>>> {
    let piece = prop_oneof![a_frame().prop_map(|f| f.encode()), proptest::collection::vec(any::<u8>(), 0..80),];
    proptest::collection::vec(piece, 0..12).prop_flat_map(|pieces| {
        let bytes: Vec<u8> = pieces.concat();
        let n = bytes.len();
        proptest::collection::vec(0..=n, 0..8).prop_map(move |mut cuts| {
            cuts.sort_unstable();
            let mut chunks = Vec::new();
            let mut at = 0;
            for c in cuts.into_iter().chain([n]) {
                chunks.push(bytes[at..c.max(at)].to_vec());
                at = c.max(at);
            }
            chunks
        })
    })
}

proptest! {
    #[test]
    fn bgapi_parser_never_panics_holds_little_and_accounts_for_every_byte(chunks in a_stream(), gaps in proptest::collection::vec(0u64..100_000_000, 12)) {
        let mut p = Parser::new();
        let (mut pushed, mut t, mut frame_bytes) = (0u64, 0u64, 0u64);
        for (i, chunk) in chunks.iter().enumerate() {
            t += gaps[i % gaps.len()];
            p.push(chunk, t);
            pushed += chunk.len() as u64;
            prop_assert!(p.buffered() < bgapi::HEADER_LEN + bgapi::DEFAULT_MAX_PAYLOAD, "held back {}", p.buffered());
            for f in p.frames() {
                frame_bytes += f.encoded_len() as u64;
                let _ = Inbound::from_frame(&f); // any frame decodes or is refused, never panics
            }
        }
        let stats = p.stats();
        prop_assert_eq!(frame_bytes + stats.bytes_dropped + p.buffered() as u64, pushed);
    }

    #[test]
    fn bgapi_frames_round_trip(f in a_frame()) {
        let mut p = Parser::new();
        p.push(&f.encode(), 0);
        prop_assert_eq!(p.next_frame(), Some(f));
    }

    #[test]
    fn the_simulated_dongle_takes_any_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut d = orthotact::device::armband::dongle::SimDongle::new(Box::new(|_| [0; 8]));
        let _ = d.receive(&bytes, 0);
        let _ = d.tick(10_000_000);
    }
}

// ---------------------------------------------------------------------------------------------
// The orthosis line protocol
// ---------------------------------------------------------------------------------------------

fn a_line_stream() -> impl Strategy<Value = Vec<u8>> {
    let good = prop_oneof![
        Just(frame("ST open 1000 1 0")),
        Just(frame("HELLO 1 sim-1.0")),
        Just(frame("7 OPEN")),
        Just(frame("ACK 3")),
        "[ -~]{0,120}".prop_map(|body: String| frame(&body.replace('*', "")))
    ]
    .prop_map(String::into_bytes);
    let noise = proptest::collection::vec(any::<u8>(), 0..200);
    proptest::collection::vec(prop_oneof![good, noise], 0..10).prop_map(|v| v.concat())
}

proptest! {
    #[test]
    fn orthosis_lines_never_panic_and_only_checked_lines_come_out(bytes in a_line_stream(), cut in 0usize..400) {
        let mut r = LineReader::default();
        let cut = cut.min(bytes.len());
        let mut bodies = r.push(&bytes[..cut]);
        bodies.extend(r.push(&bytes[cut..]));
        for body in &bodies {
            prop_assert!(body.len() < MAX_LINE);
            let line = frame(body);
            prop_assert_eq!(orthotact::device::orthosis::protocol::unframe(line.trim_end().as_bytes()), Ok(body.as_str()));
            let _ = HostMessage::parse(body);
            let _ = DeviceMessage::parse(body);
        }
    }

    #[test]
    fn orthosis_messages_parse_any_text(text in "\\PC{0,100}") {
        let _ = HostMessage::parse(&text);
        let _ = DeviceMessage::parse(&text);
    }

    #[test]
    fn the_simulated_controller_takes_any_bytes(bytes in a_line_stream()) {
        let mut fw = orthotact::device::orthosis::firmware::Firmware::new(1.0);
        let _ = fw.receive(&bytes, 0);
        let _ = fw.tick(1_000_000_000);
    }
}

// ---------------------------------------------------------------------------------------------
// The robot bridge protocol
// ---------------------------------------------------------------------------------------------

/// A stream whose reads return `input` and whose writes go nowhere.
struct Scripted(std::io::Cursor<Vec<u8>>);

impl Read for Scripted {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.read(buf)
    }
}

impl Write for Scripted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn a_bridge_stream() -> impl Strategy<Value = Vec<u8>> {
    let line = prop_oneof![
        Just("HELLO bridge 1\n".to_owned()),
        Just("START 12 0\n".to_owned()),
        Just("FREE 12 1\n".to_owned()),
        Just("CONTACT 3 4\n".to_owned()),
        Just("WALL 99999999999999999999 1\n".to_owned()),
        Just("TRIAL 0 1 NaN\n".to_owned()),
        Just("TRIAL 0 1 0.005\n".to_owned()),
        Just("MOVE U\n".to_owned()),
        Just("BYE\n".to_owned()),
        "\\PC{0,40}\n",
    ]
    .prop_map(String::into_bytes);
    let noise = proptest::collection::vec(any::<u8>(), 0..300);
    proptest::collection::vec(prop_oneof![line, noise], 0..8).prop_map(|v| v.concat())
}

proptest! {
    #[test]
    fn the_robot_client_and_the_bridge_simulator_take_any_bytes(bytes in a_bridge_stream()) {
        use orthotact::tactile::tandem::world::Robot;
        if let Ok(mut robot) = orthotact::tactile::tandem::robot::LineRobot::connect(Scripted(std::io::Cursor::new(bytes.clone())), 0, 1, 0.0) {
            for _ in 0..4 {
                if robot.step(orthotact::tactile::tandem::world::Action::Up).is_err() {
                    break;
                }
            }
            let _ = robot.close();
        }
        let shapes = orthotact::tactile::tandem::world::Shape::paper_set();
        let _ = orthotact::tactile::tandem::robot::serve(Scripted(std::io::Cursor::new(bytes)), &shapes);
    }

    #[test]
    fn a_bridge_that_never_sends_a_newline_is_refused_in_bounded_memory(n in 2000usize..100_000) {
        let endless = vec![b'x'; n];
        let err = orthotact::tactile::tandem::robot::LineRobot::connect(Scripted(std::io::Cursor::new(endless)), 0, 1, 0.0).err();
        let text = format!("{:#}", err.unwrap());
        prop_assert!(text.contains("longer than 1024 bytes"), "{}", text);
    }
}

// ---------------------------------------------------------------------------------------------
// Recording CSVs
// ---------------------------------------------------------------------------------------------

const GOOD_CSV: &str = "gt,time_elapsed,current_time,current_task,motor_position,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7\n\
    0,0.00,20221214195620219,relax,0.0,21,27,25,51,39,24,23,26\n\
    1,0.01,20221214195620229,open,0.5,22,27,25,51,39,24,23,26\n\
    2,0.02,20221214195620239,close,1.0,22,27,25,51,39,24,23,26\n";

/// `valid` with a few bytes replaced, inserted or cut, then `tail` bytes of garbage appended.
fn damaged(valid: &'static [u8], tail: usize) -> impl Strategy<Value = Vec<u8>> {
    let edits = proptest::collection::vec((0usize..400, any::<u8>(), 0u8..3), 0..6);
    (edits, proptest::collection::vec(any::<u8>(), 0..=tail)).prop_map(move |(edits, tail)| {
        let mut b = valid.to_vec();
        for (at, byte, how) in edits {
            let at = at % (b.len() + 1);
            match how {
                0 if at < b.len() => b[at] = byte,
                1 => b.insert(at, byte),
                _ => b.truncate(at.max(1)),
            }
        }
        b.extend(tail);
        b
    })
}

/// The lab's 2025 raw layout: signed int8 EMG, device stamps, a force (`futek`, kept as an extra
/// column) and an empty motor position.
const NEWER_CSV: &str = "gt,time_elapsed,current_time,current_task,motor_position,futek,emg0,emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg_timer_stamp\n\
    0,1.500000,20250904101500000,None,,0.250,-12,27,-128,127,3,-4,5,0,1757000100000000000\n\
    1,1.500450,20250904101500000,None,,0.311,22,-27,25,51,-39,24,23,26,1757000100000450000\n\
    1,1.510025,20250904101500010,None,0.5,0.402,2,7,-5,1,9,-24,3,6,1757000100010025000\n\
    2,1.510475,20250904101500010,None,,-0.120,22,27,25,51,39,24,23,26,1757000100010475000\n";

/// A valid file (the old layout or the 2025 one) with a few bytes replaced, inserted or cut.
fn a_damaged_csv() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![damaged(GOOD_CSV.as_bytes(), 64), damaged(NEWER_CSV.as_bytes(), 64)]
}

proptest! {
    #[test]
    fn recordings_read_any_bytes_and_keep_only_checked_rows(bytes in prop_oneof![a_damaged_csv(), proptest::collection::vec(any::<u8>(), 0..600)]) {
        match Recording::from_reader(bytes.as_slice(), Default::default()) {
            Ok(rec) => {
                prop_assert!(!rec.samples.is_empty());
                prop_assert!(rec.samples.windows(2).all(|w| w[1].t >= w[0].t));
                prop_assert!(rec.samples.iter().all(|s| s.t.is_finite() && s.emg.iter().all(|v| v.is_finite()) && (s.gt as usize) < orthotact::session::MAX_CLASSES));
                prop_assert!(rec.bad_rows.iter().all(|(line, why)| *line >= 2 && !why.is_empty()));
                prop_assert!(rec.rate_hz.is_finite() && rec.rate_hz > 0.0);
                // The extra columns read back cell by cell: finite or empty.
                for row in 0..rec.samples.len() {
                    for c in 0..rec.extra_columns.len() {
                        prop_assert!(rec.extra.get(row, c).is_none_or(f64::is_finite));
                    }
                }
                prop_assert!(rec.samples.iter().all(|s| s.motor_position.is_none_or(f32::is_finite)));
            }
            Err(e) => {
                let text = format!("{e:#}");
                prop_assert!(!text.is_empty());
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Protocol, profile, script and keymap TOML
// ---------------------------------------------------------------------------------------------

fn shipped(path: &str) -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

/// A shipped file with a number replaced by a hostile one, a line dropped or doubled.
fn a_mutated(text: String) -> impl Strategy<Value = String> {
    let numbers = prop_oneof![
        Just("nan".to_owned()),
        Just("inf".to_owned()),
        Just("-inf".to_owned()),
        Just("1e400".to_owned()),
        Just("4294967295".to_owned()),
        Just("18446744073709551615".to_owned()),
        Just("-1".to_owned()),
        Just("0".to_owned()),
        Just("1e11".to_owned()),
        any::<i64>().prop_map(|n| n.to_string()),
        any::<f64>().prop_map(|x| format!("{x:?}")),
    ];
    let lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let n = lines.len().max(1);
    (0..n, numbers, 0u8..4).prop_map(move |(at, number, how)| {
        let mut lines = lines.clone();
        match how {
            0 | 1 => {
                if let Some((key, _)) = lines[at].split_once(" = ") {
                    lines[at] = format!("{key} = {number}");
                }
            }
            2 => {
                lines.remove(at);
            }
            _ => {
                let l = lines[at].clone();
                lines.insert(at, l);
            }
        }
        lines.join("\n") + "\n"
    })
}

/// An error names a line of the file (or the line after its end, for a missing field).
fn located(err: &orthotact::config::ConfigError, text: &str) -> bool {
    err.file == "f.toml" && err.line >= 1 && err.line <= text.lines().count() + 1
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(128)))]

    #[test]
    fn protocols_read_any_text_and_errors_name_a_line(text in prop_oneof![
        a_mutated(shipped("protocols/reciprocal.toml")),
        a_mutated(shipped("protocols/four-conditions.toml")),
        "\\PC{0,300}",
    ]) {
        if let Err(e) = Protocol::parse("f.toml", &text) {
            prop_assert!(located(&e, &text), "{}", e);
        } else {
            let p = Protocol::parse("f.toml", &text).unwrap();
            prop_assert!(p.planned_seconds() <= orthotact::protocol::limits::PLANNED_SECONDS);
        }
    }

    #[test]
    fn profiles_scripts_and_keymaps_read_any_text(text in prop_oneof![
        a_mutated(shipped("profiles/devices/sim.toml")),
        a_mutated(shipped("profiles/subjects/S4.toml")),
        a_mutated(shipped("src/app/keymap.toml")),
        "\\PC{0,200}",
    ]) {
        for e in [
            DeviceProfile::parse("f.toml", &text).err(),
            SubjectProfile::parse("f.toml", &text).err(),
            RobotProfile::parse("f.toml", &text).err(),
            orthotact::headless::Script::parse("f.toml", &text).err(),
        ].into_iter().flatten() {
            prop_assert!(located(&e, &text), "{}", e);
        }
        let _ = orthotact::app::Keymap::load(Some(("f.toml", &text)));
    }
}

// ---------------------------------------------------------------------------------------------
// session.json, events.jsonl and OBJ meshes
// ---------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(64)))]

    #[test]
    fn any_session_json_lists_and_recovers_without_panicking(bytes in prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..400),
        "\\{\"format\": 1, \"id\": \"S1/2026-01-01_1\", \"status\": \"(running|completed|x)\", \"recordings\": \\[\\{\"file\": 3\\}\\]\\}".prop_map(String::into_bytes),
    ], events in proptest::collection::vec("\\PC{0,60}", 0..5)) {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("S1/2026-01-01_1");
        std::fs::create_dir_all(dir.join("recordings")).unwrap();
        std::fs::write(dir.join("session.json"), &bytes).unwrap();
        std::fs::write(dir.join("events.jsonl"), events.join("\n")).unwrap();
        std::fs::write(dir.join("recordings/arm-on-table_motor-off_1.csv.partial"), GOOD_CSV).unwrap();
        let store = orthotact::session::SessionStore::open(root.path()).unwrap();
        let list = store.list().unwrap();
        prop_assert_eq!(list.len(), 1, "a session is never hidden");
        let _ = orthotact::session::recover(&dir);
        let out = root.path().join("out");
        let _ = orthotact::session::export::export_session(&dir, &orthotact::session::export::ExportOptions {
            format: orthotact::session::export::ExportFormat::Jsonl, out, anonymize: true, force: false,
        });
    }

    #[test]
    fn obj_meshes_read_any_text_with_finite_coordinates(text in prop_oneof![
        "(v (-?[0-9]{1,2}(\\.[0-9]{1,3})?|nan|inf|1e9) (-?[0-9]\\.[0-9]|nan) 0\n|f [0-9] [0-9] [0-9]\n|# x\n){0,12}",
        "\\PC{0,200}",
    ]) {
        if let Ok(shape) = orthotact::tactile::tandem::world::Shape::parse_obj("x", &text, "x.obj") {
            prop_assert!(shape.triangles.iter().flatten().flatten().all(|c| c.is_finite()));
        }
    }

    #[test]
    fn convex_decompositions_read_any_text_into_solid_finite_parts_or_a_located_error(text in prop_oneof![
        "(o part\n|v (-?0\\.[0-9]{1,3}|nan|inf|1e9|-?[0-9]{2}) (-?0\\.[0-9]{1,2}|nan) (0\\.[0-9]|-0\\.1)\n|f (-?[0-9]{1,2}(/[0-9]?/[0-9])?) [0-9] [0-9]( [0-9])?\n|# x\n){0,24}",
        "\\PC{0,200}",
    ]) {
        use orthotact::tactile::tandem3d::objects::{CollisionOrigin, Object3};
        match Object3::parse("x", &text, "x.obj", CollisionOrigin::default()) {
            Ok(object) => {
                prop_assert!(!object.hulls.is_empty());
                prop_assert!(object.size.is_finite() && object.size.min_element() > 0.0, "{:?}", object.size);
            }
            Err(e) => prop_assert!(format!("{e:#}").contains("x.obj"), "{e:#}"),
        }
    }

    #[test]
    fn urdfs_read_any_text_into_checked_numbers_or_a_located_error(text in prop_oneof![
        "<robot><collision>\\n?<origin (rpy|xyz)=\"(-?[0-9.]{1,4}|nan|inf|1e99)( [-0-9.e]{1,4}){0,3}\"/>\\n?<mesh scale=\"[-0-9. ]{0,12}\"/></collision></robot>",
        "\\PC{0,200}",
    ]) {
        match orthotact::tactile::tandem3d::objects::parse_urdf(&text, "m.urdf") {
            Ok(o) => prop_assert!(o.xyz.iter().chain(&o.rpy).chain(&o.scale).all(|x| x.is_finite())
                && o.scale.iter().all(|s| *s > 0.0)),
            Err(e) => prop_assert!(format!("{e:#}").contains("m.urdf"), "{e:#}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(256)))]
    /// Condition names come from protocol files, file names and the command line: any text is
    /// refused with a reason or accepted, and an accepted name reads back from its file stem.
    #[test]
    fn condition_names_are_checked_and_read_back_from_their_slug(name in "[a-z0-9/_ -]{0,60}|\\PC{0,60}") {
        use orthotact::protocol::Condition;
        match Condition::new(&name) {
            Ok(c) => {
                prop_assert_eq!(c.name(), name.as_str());
                prop_assert_eq!(Condition::from_slug(&c.slug()), Some(c));
            }
            Err(why) => prop_assert!(why.contains("condition"), "{}", why),
        }
    }

    /// `import --tz` and `evaluate --train/--test` read what the operator types, and a condition
    /// map is a file: any text is an answer or an error that says what to write, never a panic.
    #[test]
    fn tz_offsets_selections_and_condition_maps_read_any_text(text in "[-+:0-9a-zA-Z=,/_ ]{0,30}|\\PC{0,60}") {
        use orthotact::config::Definition;
        if let Err(e) = orthotact::session::import::parse_utc_offset(&text) {
            prop_assert!(e.to_string().contains("--tz"), "{}", e);
        }
        let _ = text.parse::<orthotact::experiment::evaluate::Selector>();
        let map = format!("[[map]]\npattern = {text:?}\ncondition = {text:?}\n");
        if let Err(e) = orthotact::session::conditions::ConditionMap::parse("m.toml", &map) {
            prop_assert!(e.to_string().starts_with("m.toml:"), "{}", e);
        }
    }

    /// File-name patterns are outside text too: matching never panics, and a name matches itself.
    #[test]
    fn condition_map_patterns_match_without_panicking(pattern in "[a-z*?_.]{0,40}", name in "[a-z_.]{0,40}") {
        use orthotact::session::conditions::wildcard;
        let _ = wildcard(&pattern, &name);
        prop_assert!(wildcard(&name, &name));
        prop_assert!(wildcard("*", &name));
    }
}

// ---------------------------------------------------------------------------------------------
// LibEMG's offline layout (import --format libemg)
// ---------------------------------------------------------------------------------------------

/// A valid LibEMG file (headerless rows of 8 numbers) with bytes replaced, inserted or cut.
fn a_damaged_libemg_file() -> impl Strategy<Value = Vec<u8>> {
    damaged(b"12,3.5,0,-4,100,7,8,9\n1,2,3,4,5,6,7,8\n0.25,1e2,3,4,5,6,7,8\n", 0)
}

proptest! {
    #[test]
    fn libemg_files_read_any_bytes_into_checked_rows_or_a_located_error(bytes in prop_oneof![a_damaged_libemg_file(), proptest::collection::vec(any::<u8>(), 0..300)]) {
        let path = std::path::Path::new("C_0_R_0_emg.csv");
        match orthotact::session::import::parse_libemg_rows(path, &bytes, Default::default()) {
            Ok(rows) => prop_assert!(rows.iter().flatten().all(|v| v.is_finite() && v.abs() <= 1e5)),
            Err(e) => prop_assert!(format!("{e:#}").starts_with("C_0_R_0_emg.csv"), "{e:#}"),
        }
    }

    #[test]
    fn libemg_details_read_any_text_into_checked_values_or_a_located_error(text in prop_oneof![
        "\\PC{0,200}",
        Just(r#"{"classes": ["a", "b"], "sampling_rate": 200}"#.to_owned()).prop_flat_map(a_mutated),
        Just(r#"{"class_map": {"0": "rest", "3": "pinch"}, "sampling_rate": 1e3}"#.to_owned()).prop_flat_map(a_mutated),
    ]) {
        let path = std::path::Path::new("collection_details.json");
        match orthotact::session::import::parse_libemg_details(path, &text) {
            Ok(d) => {
                prop_assert!(d.classes.len() <= orthotact::session::MAX_CLASSES);
                prop_assert!(d.classes.iter().all(|c| c.is_empty() || orthotact::vocab::is_valid_class_name(c)), "{:?}", d.classes);
                prop_assert!(d.sampling_rate.is_none_or(|r| r.is_finite() && (1.0..=10_000.0).contains(&r)));
            }
            Err(e) => prop_assert!(format!("{e:#}").starts_with("collection_details.json"), "{e:#}"),
        }
    }

    #[test]
    fn libemg_names_read_back_both_spellings_and_any_text_without_panicking(class in 0usize..100, rep in 0usize..1000, upper in any::<bool>(), noise in "\\PC{0,40}") {
        let names = [format!("R_{rep}_C_{class}_EMG.csv"), format!("C_{class}_R_{rep}_emg.csv")];
        for name in names {
            let name = if upper { name.to_uppercase() } else { name };
            prop_assert_eq!(orthotact::session::import::libemg_name(&name), Some((class, rep)), "{}", name);
        }
        let _ = orthotact::session::import::libemg_name(&noise);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(256)))]

    /// Issue 35, item 21: the lab's `current_time`: any text parses or is refused without a
    /// panic, only 17 digits of a real date and time read, and a written stamp reads back to
    /// its millisecond.
    #[test]
    fn lab_timestamps_round_trip_and_any_text_is_checked(ms in 0i64..253_402_300_799_000, text in "[0-9]{0,20}|\\PC{0,30}") {
        use orthotact::session::{lab_timestamp, parse_lab_timestamp};
        let ns = i128::from(ms) * 1_000_000;
        prop_assert_eq!(parse_lab_timestamp(&lab_timestamp(ns)), Some(ns));
        if let Some(read) = parse_lab_timestamp(&text) {
            prop_assert_eq!(text.trim().len(), 17);
            prop_assert_eq!(lab_timestamp(read), text.trim().to_owned());
        }
    }

    /// Bluetooth addresses: the displayed form reads back; any text is refused or read whole.
    #[test]
    fn bluetooth_addresses_round_trip_and_any_text_is_checked(bytes in any::<[u8; 6]>(), text in "([0-9a-fA-F]{2}:){0,6}[0-9a-fA-F]{0,2}|\\PC{0,30}") {
        use orthotact::vocab::BdAddr;
        let addr = BdAddr(bytes);
        prop_assert_eq!(BdAddr::parse(&addr.to_string()), Some(addr));
        if let Some(read) = BdAddr::parse(&text) {
            prop_assert_eq!(read.to_string(), text.to_ascii_lowercase());
        }
    }

    /// `events.jsonl` of any bytes (a real log damaged, or noise): every line is an event or is
    /// counted unreadable, never a panic.
    #[test]
    fn event_logs_read_any_bytes_and_count_what_they_cannot(bytes in prop_oneof![
        damaged(include_bytes!("fixtures/events-2026-12.jsonl"), 400),
        proptest::collection::vec(any::<u8>(), 0..600),
    ]) {
        let log = orthotact::session::event::EventLog::parse(&bytes);
        let lines = bytes.split(|b| *b == b'\n').filter(|l| !l.iter().all(u8::is_ascii_whitespace)).count();
        prop_assert_eq!(log.events.len() + log.unreadable.len(), lines);
        prop_assert_eq!(log.first_error.is_some(), !log.unreadable.is_empty());
    }
}

// ---------------------------------------------------------------------------------------------
// Orthosis messages round-trip; model, checkpoint and run loaders read any file
// ---------------------------------------------------------------------------------------------

fn a_host_message() -> impl Strategy<Value = HostMessage> {
    use orthotact::device::orthosis::protocol::HostCommand as C;
    let command = prop_oneof![
        any::<u32>().prop_map(|version| C::Hello { version }),
        Just(C::Open),
        Just(C::Close),
        Just(C::Hold),
        Just(C::Stop),
        any::<bool>().prop_map(C::Enable),
        (0u8..=100, 0u8..=100).prop_map(|(open, close)| C::Led { open, close }),
        Just(C::Status),
        Just(C::Heartbeat),
    ];
    (any::<u16>(), command).prop_map(|(seq, command)| HostMessage { seq, command })
}

fn a_device_message() -> impl Strategy<Value = DeviceMessage> {
    use orthotact::device::orthosis::TendonState as T;
    use orthotact::device::orthosis::protocol::FaultCode as F;
    // One word: printable, no space, no `*` (the checksum's separator).
    let word = "[!-)+-~]{1,20}";
    let tendon = proptest::sample::select(vec![T::Released, T::Opening, T::Open, T::Releasing, T::Holding, T::Stopped]);
    let fault = proptest::sample::select(vec![F::None, F::HostWatchdog, F::OverCurrent, F::EndStop]);
    prop_oneof![
        (any::<u32>(), word).prop_map(|(version, firmware)| DeviceMessage::Hello { version, firmware }),
        any::<u16>().prop_map(|seq| DeviceMessage::Ack { seq }),
        (any::<u16>(), word).prop_map(|(seq, reason)| DeviceMessage::Nak { seq, reason }),
        (tendon, 0u16..=1000, any::<bool>(), fault.clone()).prop_map(|(tendon, position_permille, enabled, fault)| {
            DeviceMessage::Status { tendon, position_permille, enabled, fault }
        }),
        (fault, "[ -)+-~]{0,40}").prop_map(|(code, text)| DeviceMessage::Fault { code, text }),
    ]
}

/// A JSON document built from the model and run files' own field names, nested and mistyped.
fn a_json_document() -> impl Strategy<Value = String> {
    let key = proptest::sample::select(vec![
        "format",
        "version",
        "config",
        "state",
        "weights",
        "kind",
        "model",
        "input",
        "width",
        "hidden",
        "conv1",
        "epochs",
        "seed",
        "objects",
        "shapes",
        "id",
        "task",
        "method",
        "episodes",
        "noise",
        "status",
        "classes",
        "window",
        "stride",
        "lda",
        "trees",
        "spec",
        "file",
        "description",
        "provenance",
    ]);
    let leaf = prop_oneof![
        Just(serde_json::Value::Null),
        any::<bool>().prop_map(serde_json::Value::from),
        any::<i64>().prop_map(serde_json::Value::from),
        prop_oneof![Just(0.0), Just(-1.0), Just(1e300), any::<f64>()].prop_map(|f| serde_json::json!(f)),
        prop_oneof![
            Just("orthotact-intent-model"),
            Just("orthotact-cnn"),
            Just("lda"),
            Just("tandem"),
            Just("x.safetensors"),
            Just("../../etc/passwd"),
        ]
        .prop_map(serde_json::Value::from),
    ];
    leaf.prop_recursive(4, 40, 6, move |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..4).prop_map(serde_json::Value::Array),
            proptest::collection::vec((key.clone(), inner), 0..6)
                .prop_map(|kv| { serde_json::Value::Object(kv.into_iter().map(|(k, v)| (k.to_owned(), v)).collect()) }),
        ]
    })
    .prop_map(|v| v.to_string())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(256)))]

    /// What the host sends and what the device answers read back as themselves, framed and
    /// checked through the line reader.
    #[test]
    fn orthosis_messages_round_trip_through_frames(host in a_host_message(), device in a_device_message()) {
        let mut reader = LineReader::default();
        let bodies = reader.push(format!("{}{}", frame(&host.body()), frame(&device.body())).as_bytes());
        prop_assert_eq!(bodies.len(), 2);
        prop_assert_eq!(HostMessage::parse(&bodies[0]).unwrap(), host);
        prop_assert_eq!(DeviceMessage::parse(&bodies[1]).unwrap(), device);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(48)))]

    /// Every model, checkpoint and run loader reads any file without panicking; an error names
    /// the file (or the folder) it could not read.
    #[test]
    fn model_checkpoint_and_run_loaders_read_any_file(
        text in prop_oneof![a_json_document(), "\\PC{0,200}"],
        weights in proptest::collection::vec(any::<u8>(), 0..200),
    ) {
        use orthotact::tactile::tandem::cnn;
        use orthotact::tactile::{geotact, runs, tandem3d};
        let dir = tempfile::tempdir().unwrap();
        let json = dir.path().join("model-7.json");
        std::fs::write(&json, &text).unwrap();
        // Weights beside it under the names a header might give.
        for name in ["x.safetensors", "model-7.safetensors", "model-7.pt"] {
            std::fs::write(dir.path().join(name), &weights).unwrap();
        }
        std::fs::write(dir.path().join("run.json"), &text).unwrap();
        std::fs::write(dir.path().join("episodes.jsonl"), format!("{text}\n{text}\n")).unwrap();
        std::fs::write(dir.path().join("checkpoint.json"), &text).unwrap();
        let named = |e: anyhow::Error| -> Result<(), TestCaseError> {
            let e = format!("{e:#}");
            prop_assert!(e.contains(&*dir.path().to_string_lossy()), "the error names no file: {}", e);
            Ok(())
        };
        let cpu = tch::Device::Cpu;
        if let Err(e) = orthotact::intent::model::load(&json) { named(e)?; }
        if let Err(e) = orthotact::learn::maml::load_model(&json, cpu) { named(e)?; }
        if let Err(e) = orthotact::learn::chatemg::load_model(&json, cpu) { named(e)?; }
        if let Err(e) = orthotact::intent::reactemg::load(&json, &Default::default(), cpu) { named(e)?; }
        if let Err(e) = cnn::load(&json, cpu) { named(e)?; }
        if let Err(e) = tandem3d::pointnet::load(&json, &[]) { named(e)?; }
        if let Err(e) = geotact::policy::load(dir.path(), &[]) { named(e)?; }
        match runs::load(dir.path()) {
            Ok((_, episodes, bad)) => prop_assert!(episodes.len() + bad <= 2, "two lines written"),
            Err(e) => named(e)?,
        }
    }
}
