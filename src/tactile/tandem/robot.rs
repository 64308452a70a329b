//! What moves the finger. An [`Episode`] drives a [`Robot`]: one cell
//! per move, a contact reading at the target. [`SimRobot`] is the simulated world; [`LineRobot`]
//! speaks the line protocol of `docs/robot-protocol.md` to a real arm's bridge over TCP or a
//! serial port, and [`serve`] is that bridge's simulator, so the real-robot path is tested the
//! same way as the orthosis's.

use super::world::{Action, Episode, FINGER_RADIUS_M, GRID, JITTER_M, Placed, Reading, Robot, Shape, cell_centre};
use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::{BufRead, BufReader, Read, Write};

impl Episode {
    /// Places object `object` of `shapes` for episode `seed` (the simulated robot) and brings the
    /// finger from a random border cell towards the centre until its first contact reading (those
    /// moves are free).
    pub fn new(shapes: &[Shape], object: usize, seed: u64, noise: f64) -> Result<Episode> {
        Episode::with_robot(Box::new(SimRobot::new(shapes, object, seed, noise)?), object, shapes.len())
    }
}

/// The simulated world: the object placed by the episode's seed, exact contact, and sensor noise
/// flipping readings from a stream of its own (so every method sees the same noise).
pub struct SimRobot {
    placed: Placed,
    finger: (usize, usize),
    start: (usize, usize),
    noise: f64,
    noise_rng: ChaCha8Rng,
}

impl SimRobot {
    /// Object `object` of `shapes` at a rotation and jitter drawn from `seed`; the finger on a
    /// border cell drawn from it too.
    pub fn new(shapes: &[Shape], object: usize, seed: u64, noise: f64) -> Result<SimRobot> {
        let shape = shapes.get(object).with_context(|| format!("object {object} of {}", shapes.len()))?;
        if !(0.0..=1.0).contains(&noise) {
            bail!("noise {noise}: a flip probability is within 0–1");
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let angle = rng.random_range(0.0..std::f64::consts::TAU);
        let offset = [rng.random_range(-JITTER_M..=JITTER_M), rng.random_range(-JITTER_M..=JITTER_M)];
        let side = rng.random_range(0..4);
        let along = rng.random_range(0..GRID);
        let start = match side {
            0 => (along, 0),
            1 => (GRID - 1, along),
            2 => (along, GRID - 1),
            _ => (0, along),
        };
        Ok(SimRobot {
            placed: Placed::new(shape, angle, offset),
            finger: start,
            start,
            noise,
            // The noise sequence has its own stream, so placement draws never shift it.
            noise_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6e6f_6973_6500_0000),
        })
    }

    /// A reading at `cell`, noise included (each call draws from the noise stream).
    pub fn sense(&mut self, cell: (usize, usize)) -> bool {
        let truth = self.placed.touches(cell_centre(cell.0, cell.1), FINGER_RADIUS_M);
        let flip = self.noise > 0.0 && self.noise_rng.random_bool(self.noise.min(1.0));
        truth ^ flip
    }
}

impl Robot for SimRobot {
    fn start(&self) -> (usize, usize) {
        self.start
    }

    fn step(&mut self, action: Action) -> Result<Reading> {
        let (di, dj) = action.delta();
        let (i, j) = (self.finger.0 as i64 + di, self.finger.1 as i64 + dj);
        if !(0..GRID as i64).contains(&i) || !(0..GRID as i64).contains(&j) {
            return Ok(Reading::Wall(self.finger));
        }
        let target = (i as usize, j as usize);
        if self.sense(target) {
            return Ok(Reading::Contact(self.finger));
        }
        self.finger = target;
        Ok(Reading::Free(target))
    }
}

/// The protocol's version, sent in `HELLO`.
pub const PROTOCOL_VERSION: u32 = 1;

/// Longest line either side accepts: the longest valid one is under 64 bytes.
pub const MAX_LINE: u64 = 1024;

/// One `\n`-terminated line of at most [`MAX_LINE`] bytes (`None` at the end of the stream): a
/// peer that never sends a newline cannot make the reader hold more.
fn read_line_bounded(reader: &mut impl BufRead) -> std::io::Result<Option<String>> {
    let mut bytes = Vec::new();
    let n = reader.by_ref().take(MAX_LINE + 1).read_until(b'\n', &mut bytes)?;
    if n == 0 {
        return Ok(None);
    }
    if !bytes.ends_with(b"\n") && n as u64 > MAX_LINE {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("a line longer than {MAX_LINE} bytes"),
        ));
    }
    Ok(Some(String::from_utf8_lossy(&bytes).into_owned()))
}

/// A robot behind a bridge that speaks the line protocol (TCP socket, serial port, pipe).
pub struct LineRobot<S: Read + Write> {
    reader: BufReader<S>,
    start: (usize, usize),
    /// What the bridge called itself in `HELLO`.
    pub bridge: String,
}

fn parse_cell(parts: &[&str], line: &str) -> Result<(usize, usize)> {
    let [i, j] = parts else { bail!("robot bridge: `{line}`: expected two cell indices") };
    let (i, j): (usize, usize) = (
        i.parse().with_context(|| format!("robot bridge: `{line}`: bad cell index"))?,
        j.parse().with_context(|| format!("robot bridge: `{line}`: bad cell index"))?,
    );
    if i >= GRID || j >= GRID {
        bail!("robot bridge: `{line}`: cell ({i}, {j}) is outside the {GRID} × {GRID} grid");
    }
    Ok((i, j))
}

impl<S: Read + Write> LineRobot<S> {
    /// Greets the bridge and starts a trial of `object` (the simulator places it from `seed`; a
    /// real bridge has the operator place it and moves the arm to its start cell).
    pub fn connect(stream: S, object: usize, seed: u64, noise: f64) -> Result<LineRobot<S>> {
        let mut robot = LineRobot { reader: BufReader::new(stream), start: (0, 0), bridge: String::new() };
        let hello = robot.request(&format!("HELLO orthotact {PROTOCOL_VERSION}"))?;
        match hello.split_whitespace().collect::<Vec<_>>().as_slice() {
            ["HELLO", name, v] if v.parse() == Ok(PROTOCOL_VERSION) => robot.bridge = name.to_string(),
            ["HELLO", _, v] => bail!("robot bridge speaks protocol version {v}, orthotact {PROTOCOL_VERSION}"),
            _ => bail!("robot bridge: `{hello}` is not a HELLO"),
        }
        let start = robot.request(&format!("TRIAL {object} {seed} {noise}"))?;
        match start.split_whitespace().collect::<Vec<_>>().as_slice() {
            ["START", rest @ ..] => robot.start = parse_cell(rest, &start)?,
            _ => bail!("robot bridge: `{start}` is not a START"),
        }
        Ok(robot)
    }

    fn request(&mut self, line: &str) -> Result<String> {
        let stream = self.reader.get_mut();
        stream.write_all(format!("{line}\n").as_bytes()).context("robot bridge: cannot send")?;
        stream.flush().context("robot bridge: cannot send")?;
        let Some(reply) = read_line_bounded(&mut self.reader).context("robot bridge: no reply")? else {
            bail!("robot bridge closed the connection after `{line}`");
        };
        let reply = reply.trim().to_string();
        if let Some(msg) = reply.strip_prefix("ERR") {
            bail!("robot bridge refused `{line}`:{msg}");
        }
        Ok(reply)
    }
}

impl<S: Read + Write + Send> Robot for LineRobot<S> {
    fn start(&self) -> (usize, usize) {
        self.start
    }

    fn step(&mut self, action: Action) -> Result<Reading> {
        let reply = self.request(&format!("MOVE {}", action.symbol()))?;
        let parts: Vec<&str> = reply.split_whitespace().collect();
        match parts.as_slice() {
            ["FREE", rest @ ..] => Ok(Reading::Free(parse_cell(rest, &reply)?)),
            ["CONTACT", rest @ ..] => Ok(Reading::Contact(parse_cell(rest, &reply)?)),
            ["WALL", rest @ ..] => Ok(Reading::Wall(parse_cell(rest, &reply)?)),
            _ => bail!("robot bridge: `{reply}` is not FREE, CONTACT or WALL"),
        }
    }

    fn close(&mut self) -> Result<()> {
        let bye = self.request("BYE")?;
        if bye != "BYE" {
            bail!("robot bridge: `{bye}` in answer to BYE");
        }
        Ok(())
    }
}

/// The bridge simulator: answers one connection with [`SimRobot`]s over `shapes` until `BYE` or
/// the end of the stream. Malformed requests get `ERR` and are counted; returns that count.
pub fn serve<S: Read + Write>(stream: S, shapes: &[Shape]) -> Result<usize> {
    let mut reader = BufReader::new(stream);
    let mut robot: Option<SimRobot> = None;
    let mut bad = 0;
    loop {
        let Some(line) = read_line_bounded(&mut reader)? else { return Ok(bad) };
        let parts: Vec<&str> = line.split_whitespace().collect();
        let reply = match parts.as_slice() {
            ["HELLO", _, v] if v.parse() == Ok(PROTOCOL_VERSION) => format!("HELLO orthotact-sim {PROTOCOL_VERSION}"),
            ["HELLO", _, v] => format!("ERR protocol version {v}: this bridge speaks {PROTOCOL_VERSION}"),
            ["TRIAL", object, seed, noise] => {
                // A refused trial ends the previous one too: no MOVE may drive it on.
                robot = None;
                match (object.parse::<usize>(), seed.parse::<u64>(), noise.parse::<f64>()) {
                    (Ok(o), Ok(s), Ok(n)) => match SimRobot::new(shapes, o, s, n) {
                        Ok(r) => {
                            let start = r.start();
                            robot = Some(r);
                            format!("START {} {}", start.0, start.1)
                        }
                        Err(e) => format!("ERR {e}"),
                    },
                    _ => "ERR TRIAL needs an object index, a seed and a noise probability".into(),
                }
            }
            ["MOVE", a] => match (robot.as_mut(), a.chars().next().and_then(Action::from_symbol)) {
                (None, _) => "ERR no trial: send TRIAL first".into(),
                (_, None) => format!("ERR `{a}` is not U, R, D or L"),
                (Some(r), Some(action)) => match r.step(action)? {
                    Reading::Free(c) => format!("FREE {} {}", c.0, c.1),
                    Reading::Contact(c) => format!("CONTACT {} {}", c.0, c.1),
                    Reading::Wall(c) => format!("WALL {} {}", c.0, c.1),
                },
            },
            ["BYE"] => {
                let s = reader.get_mut();
                s.write_all(b"BYE\n")?;
                s.flush()?;
                return Ok(bad);
            }
            _ => format!("ERR `{}` is not a request", line.trim()),
        };
        if reply.starts_with("ERR") {
            bad += 1;
        }
        let s = reader.get_mut();
        s.write_all(format!("{reply}\n").as_bytes())?;
        s.flush()?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tactile::tandem::world::Episode;
    use std::net::{TcpListener, TcpStream};

    /// A 6 cm square.
    fn square() -> Shape {
        Shape::rectangle("square", 0.06, 0.06)
    }

    #[test]
    fn noise_flips_readings_from_a_sequence_fixed_per_episode() {
        let shapes = vec![square()];
        let readings = |seed: u64, noise: f64| {
            let mut r = SimRobot::new(&shapes, 0, seed, noise).unwrap();
            (0..200).map(|k| r.sense((k % GRID, 0))).collect::<Vec<bool>>()
        };
        assert!(readings(5, 0.0).iter().all(|c| !c), "no false contacts on a far row without noise");
        assert!(readings(5, 1.0).iter().all(|c| *c), "p = 1 flips every reading");
        assert_eq!(readings(5, 0.3), readings(5, 0.3), "the same episode sees the same noise");
        assert_ne!(readings(5, 0.3), readings(6, 0.3));
        let rate = readings(7, 0.3).iter().filter(|c| **c).count() as f64 / 200.0;
        assert!((0.2..0.4).contains(&rate), "{rate}");
    }

    #[test]
    fn an_episode_over_tcp_to_the_bridge_simulator_is_the_simulated_episode() {
        let shapes = vec![square()];
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let served = shapes.clone();
        let server = std::thread::spawn(move || {
            let (stream, _) = listener.accept().unwrap();
            serve(stream, &served).unwrap()
        });
        let stream = TcpStream::connect(addr).unwrap();
        let remote = LineRobot::connect(stream.try_clone().unwrap(), 0, 9, 0.01).unwrap();
        assert_eq!(remote.bridge, "orthotact-sim");
        let mut over_tcp = Episode::with_robot(Box::new(remote), 0, 1).unwrap();
        let mut local = Episode::new(&shapes, 0, 9, 0.01).unwrap();
        let mut x = crate::tactile::tandem::explorers::EdgeFollower::new(2);
        let mut y = crate::tactile::tandem::explorers::EdgeFollower::new(2);
        use crate::tactile::tandem::explorers::Explorer;
        for _ in 0..150 {
            let (a, b) = (x.act(&over_tcp), y.act(&local));
            assert_eq!(a, b);
            assert_eq!(over_tcp.step(a).unwrap(), local.step(b).unwrap());
        }
        assert_eq!(over_tcp.grid(), local.grid());
        over_tcp.close().unwrap();
        assert_eq!(server.join().unwrap(), 0, "BYE answered, nothing malformed");
        drop(stream);
    }

    #[test]
    fn the_bridge_answers_bad_requests_with_err_and_keeps_going() {
        let shapes = vec![square()];
        let script = "HELLO orthotact 1\nMOVE U\nTRIAL 0 1 0\nMOVE X\nJUMP\nTRIAL 7 1 0\nMOVE U\nHELLO orthotact 2\nTRIAL 0 1 0\nMOVE U\nBYE\n";
        let (stream, out) = duplex(script);
        let bad = serve(stream, &shapes).unwrap();
        let text = String::from_utf8(out.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(bad, 6, "{text}");
        assert_eq!(lines[0], "HELLO orthotact-sim 1");
        assert!(lines[1].starts_with("ERR no trial"));
        assert!(lines[2].starts_with("START "));
        assert!(lines[3].contains("`X` is not U, R, D or L"));
        assert!(lines[4].contains("`JUMP` is not a request"));
        assert!(lines[5].starts_with("ERR object 7"));
        assert!(lines[6].starts_with("ERR no trial"), "a refused TRIAL ends the previous one: {}", lines[6]);
        assert!(lines[7].contains("protocol version 2"));
        assert!(lines[8].starts_with("START "));
        assert!(lines[9].starts_with("FREE ") || lines[9].starts_with("CONTACT ") || lines[9].starts_with("WALL "));
        assert_eq!(lines[10], "BYE");
    }

    #[test]
    fn a_bridge_that_answers_nonsense_is_an_error_naming_the_line() {
        let (stream, _) = duplex("HELLO arm 1\nSTART 3 0\nMAYBE\n");
        let mut r = LineRobot::connect(stream, 0, 1, 0.0).unwrap();
        assert_eq!(r.start(), (3, 0));
        let err = r.step(Action::Up).unwrap_err().to_string();
        assert!(err.contains("`MAYBE`"), "{err}");
        let err = r.step(Action::Up).unwrap_err().to_string();
        assert!(err.contains("closed the connection"), "{err}");
        let (stream, sink) = duplex("HELLO arm 2\n");
        assert!(LineRobot::connect(stream, 0, 1, 0.0).err().unwrap().to_string().contains("version 2"));
        assert!(String::from_utf8(sink.lock().unwrap().clone()).unwrap().starts_with("HELLO orthotact 1\n"));
    }

    #[test]
    fn a_reply_that_disagrees_on_the_fingers_place_stops_the_episode() {
        // The bridge starts the finger at (3, 0), then reports a contact with the finger at (9, 9).
        let (stream, _) = duplex("HELLO arm 1\nSTART 3 0\nCONTACT 9 9\n");
        let robot = LineRobot::connect(stream, 0, 1, 0.0).unwrap();
        // The approach's first move gets the contradicting reply.
        let err = Episode::with_robot(Box::new(robot), 0, 1).err().unwrap().to_string();
        assert!(err.contains("disagrees"), "{err}");
    }

    /// Reads from a script, writes into a buffer the test keeps a handle on.
    struct Duplex {
        input: std::io::Cursor<Vec<u8>>,
        output: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
    }

    fn duplex(script: &str) -> (Duplex, std::sync::Arc<std::sync::Mutex<Vec<u8>>>) {
        let output = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        (Duplex { input: std::io::Cursor::new(script.as_bytes().to_vec()), output: output.clone() }, output)
    }

    impl Read for Duplex {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            self.input.read(buf)
        }
    }

    impl Write for Duplex {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.output.lock().unwrap().write(buf)
        }

        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
}
