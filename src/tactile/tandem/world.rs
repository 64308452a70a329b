//! TANDEM's 2D tactile identification world (METHODS.md): a 30 × 30 cm workspace seen as a 60 × 60
//! occupancy grid of 5 mm cells, a round finger tip of 37.5 mm moving one cell per action, and
//! one of the polygons lying at an unknown rotation and a jitter of ±0.5 cm. Contact is exact:
//! a polygon is its triangles (the bottom cap of the OBJ prism, so concave ones stay concave) and
//! the finger touches when its centre is inside one or within its radius of one (parry2d).
//! Sensor noise flips a reading with probability p, from a sequence drawn per episode, so every
//! method sees the same noise on the same episode.

use anyhow::{Context, Result, bail};
use parry2d::math::Vector;
use parry2d::query::PointQuery;
use parry2d::shape::Triangle;
use rand::RngExt;
use std::path::Path;

pub const GRID: usize = 60;
pub const CELL_M: f64 = 0.005;
pub const WORKSPACE_M: f64 = GRID as f64 * CELL_M;
pub const FINGER_RADIUS_M: f64 = 0.0375 / 2.0;
pub const JITTER_M: f64 = 0.005;
pub const MAX_ACTIONS: usize = 2000;

const PAPER_SET: [&str; 10] = [
    include_str!("../../../assets/tandem-polygons/0.obj"),
    include_str!("../../../assets/tandem-polygons/1.obj"),
    include_str!("../../../assets/tandem-polygons/2.obj"),
    include_str!("../../../assets/tandem-polygons/3.obj"),
    include_str!("../../../assets/tandem-polygons/4.obj"),
    include_str!("../../../assets/tandem-polygons/5.obj"),
    include_str!("../../../assets/tandem-polygons/6.obj"),
    include_str!("../../../assets/tandem-polygons/7.obj"),
    include_str!("../../../assets/tandem-polygons/8.obj"),
    include_str!("../../../assets/tandem-polygons/9.obj"),
];

/// A polygon in its own frame (metres), as triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub name: String,
    pub triangles: Vec<[[f64; 2]; 3]>,
}

impl Shape {
    /// Reads an extruded polygon (trimesh's OBJ export): the faces whose three vertices lie at the
    /// lowest z are the polygon's exact triangulation.
    pub fn from_obj(path: &Path) -> Result<Shape> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let name = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
        Shape::parse_obj(&name, &text, &path.display().to_string())
    }

    /// `origin` names the text in errors (`file:line`).
    pub fn parse_obj(name: &str, text: &str, origin: &str) -> Result<Shape> {
        let mut vertices: Vec<[f64; 3]> = Vec::new();
        let mut faces: Vec<[usize; 3]> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let mut parts = line.split_whitespace();
            let what = || format!("{origin}:{}", i + 1);
            match parts.next() {
                Some("v") => {
                    let v: Vec<f64> = parts.map(|p| p.parse::<f64>()).collect::<Result<_, _>>().with_context(what)?;
                    if v.len() < 3 {
                        bail!("{}: a vertex needs x y z", what());
                    }
                    // Metres: an object on the tabletop is well within 10 m, and never NaN.
                    if let Some(bad) = v[..3].iter().find(|x| !(x.is_finite() && x.abs() <= 10.0)) {
                        bail!("{}: vertex coordinate {bad} is not within ±10 m", what());
                    }
                    vertices.push([v[0], v[1], v[2]]);
                }
                Some("f") => {
                    // `f a b c`, or `a/t/n` forms: the vertex index is the first number.
                    let idx: Vec<usize> = parts
                        .map(|p| p.split('/').next().unwrap_or("").parse::<usize>())
                        .collect::<Result<_, _>>()
                        .with_context(what)?;
                    if idx.len() != 3 || idx.contains(&0) {
                        bail!("{}: faces must be triangles of 1-based vertex indices", what());
                    }
                    faces.push([idx[0] - 1, idx[1] - 1, idx[2] - 1]);
                }
                _ => {}
            }
        }
        if let Some(bad) = faces.iter().flatten().find(|i| **i >= vertices.len()) {
            bail!("{origin}: face vertex {} does not exist ({} vertices)", bad + 1, vertices.len());
        }
        let z0 = vertices.iter().map(|v| v[2]).fold(f64::INFINITY, f64::min);
        let triangles: Vec<[[f64; 2]; 3]> = faces
            .iter()
            .filter(|f| f.iter().all(|i| (vertices[*i][2] - z0).abs() < 1e-9))
            .map(|f| f.map(|i| [vertices[i][0], vertices[i][1]]))
            .collect();
        if triangles.is_empty() {
            bail!("{origin}: no triangles on the bottom cap: not an extruded polygon");
        }
        Ok(Shape { name: name.to_string(), triangles })
    }

    /// The paper's ten polygons, built in.
    pub fn paper_set() -> Vec<Shape> {
        PAPER_SET
            .iter()
            .enumerate()
            .map(|(k, text)| {
                Shape::parse_obj(&k.to_string(), text, &format!("assets/tandem-polygons/{k}.obj"))
                    .expect("the built-in polygons parse")
            })
            .collect()
    }

    /// The polygons of `dir`, or the paper's set when `None`.
    pub fn load_set(dir: Option<&Path>) -> Result<Vec<Shape>> {
        match dir {
            Some(d) => Shape::load_dir(d),
            None => Ok(Shape::paper_set()),
        }
    }

    /// A random polygon of 3 to `max_sides` sides within `radius` of its centre: vertices at
    /// sorted random angles and radii in [0.3, 1] × `radius`. It is star-shaped about the centre
    /// (often concave), so the fan of triangles from the centre is an exact decomposition.
    pub fn random(name: &str, max_sides: usize, radius: f64, rng: &mut impl rand::Rng) -> Shape {
        use std::f64::consts::{PI, TAU};
        let sides = rng.random_range(3..=max_sides.max(3));
        // Neighbouring vertices at least 20° and less than 180° apart (cyclically): the fan from
        // the centre then never folds over itself. Rejection keeps the angles uniform otherwise.
        let gaps_ok = |a: &[f64]| {
            (0..a.len()).all(|k| {
                let gap = if k + 1 < a.len() { a[k + 1] - a[k] } else { a[0] + TAU - a[k] };
                (0.35..PI - 0.05).contains(&gap)
            })
        };
        let mut angles: Vec<f64> = Vec::new();
        for attempt in 0.. {
            angles = (0..sides).map(|_| rng.random_range(0.0..TAU)).collect();
            angles.sort_by(f64::total_cmp);
            if gaps_ok(&angles) {
                break;
            }
            if attempt == 10_000 {
                // Practically unreachable; evenly spaced angles always satisfy the rule.
                angles = (0..sides).map(|k| k as f64 * TAU / sides as f64).collect();
                break;
            }
        }
        let points: Vec<[f64; 2]> = angles
            .iter()
            .map(|a| {
                let r = radius * rng.random_range(0.3..=1.0);
                [r * a.cos(), r * a.sin()]
            })
            .collect();
        let triangles = (0..sides).map(|k| [[0.0, 0.0], points[k], points[(k + 1) % sides]]).collect();
        Shape { name: name.to_string(), triangles }
    }

    /// The polygon as a prism of `height` in the OBJ form [`Shape::from_obj`] reads.
    pub fn to_obj(&self, height: f64) -> String {
        let mut out = String::from("# orthotact: polygon extruded along z; the z = 0 faces are its triangles\n");
        for z in [0.0, height] {
            for t in &self.triangles {
                for v in t {
                    out.push_str(&format!("v {:.8} {:.8} {:.8}\n", v[0], v[1], z));
                }
            }
        }
        let n = self.triangles.len() * 3;
        for k in 0..self.triangles.len() {
            let b = 3 * k + 1;
            out.push_str(&format!("f {} {} {}\n", b, b + 1, b + 2));
            out.push_str(&format!("f {} {} {}\n", n + b, n + b + 2, n + b + 1));
        }
        out
    }

    /// `0.obj`, `1.obj`, … in numeric order.
    pub fn load_dir(dir: &Path) -> Result<Vec<Shape>> {
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "obj"))
            .collect();
        paths.sort_by_key(|p| {
            let stem = p.file_stem().unwrap_or_default().to_string_lossy().into_owned();
            (stem.parse::<u64>().unwrap_or(u64::MAX), stem)
        });
        if paths.is_empty() {
            bail!("no .obj files in {}", dir.display());
        }
        paths.iter().map(|p| Shape::from_obj(p)).collect()
    }

    /// A `w` × `h` rectangle centred on the origin, as two triangles (a test and calibration shape).
    pub fn rectangle(name: &str, w: f64, h: f64) -> Shape {
        let (a, b, c, d) = ([-w / 2.0, -h / 2.0], [w / 2.0, -h / 2.0], [w / 2.0, h / 2.0], [-w / 2.0, h / 2.0]);
        Shape { name: name.into(), triangles: vec![[a, b, c], [a, c, d]] }
    }

    /// Edges that belong to one triangle only: the polygon's outline.
    pub fn outline(&self) -> Vec<[[f64; 2]; 2]> {
        // Vertices compared at nanometre resolution, an edge keyed by its two ends in order.
        type Key = ((i64, i64), (i64, i64));
        let key = |p: [f64; 2]| ((p[0] * 1e9).round() as i64, (p[1] * 1e9).round() as i64);
        let mut count: std::collections::HashMap<Key, (usize, [[f64; 2]; 2])> = Default::default();
        for t in &self.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (ka, kb) = (key(a), key(b));
                let k = if ka < kb { (ka, kb) } else { (kb, ka) };
                count.entry(k).or_insert((0, [a, b])).0 += 1;
            }
        }
        let mut edges: Vec<_> = count.into_iter().filter(|(_, (n, _))| *n == 1).map(|(k, (_, e))| (k, e)).collect();
        edges.sort_by_key(|(k, _)| *k);
        edges.into_iter().map(|(_, e)| e).collect()
    }

    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|[a, b, c]| ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs() / 2.0)
            .sum()
    }
}

/// A shape placed in the workspace (workspace centre = origin).
pub struct Placed {
    triangles: Vec<Triangle>,
}

impl Placed {
    pub fn new(shape: &Shape, angle: f64, offset: [f64; 2]) -> Placed {
        let (s, c) = angle.sin_cos();
        let place = |p: [f64; 2]| {
            Vector::new((c * p[0] - s * p[1] + offset[0]) as f32, (s * p[0] + c * p[1] + offset[1]) as f32)
        };
        Placed {
            triangles: shape.triangles.iter().map(|t| Triangle::new(place(t[0]), place(t[1]), place(t[2]))).collect(),
        }
    }

    /// Whether a finger of `radius` centred at `centre` touches (or overlaps) the shape.
    pub fn touches(&self, centre: [f64; 2], radius: f64) -> bool {
        let p = Vector::new(centre[0] as f32, centre[1] as f32);
        let r2 = (radius * radius) as f32;
        self.triangles.iter().any(|t| {
            let proj = t.project_local_point(p, true);
            proj.is_inside || (p - proj.point).length_squared() <= r2
        })
    }

    /// Distance from `point` to the shape (0 inside).
    pub fn distance(&self, point: [f64; 2]) -> f64 {
        let p = Vector::new(point[0] as f32, point[1] as f32);
        self.triangles
            .iter()
            .map(|t| {
                let proj = t.project_local_point(p, true);
                if proj.is_inside { 0.0 } else { (p - proj.point).length() as f64 }
            })
            .fold(f64::INFINITY, f64::min)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    Unexplored,
    Free,
    Contact,
}

impl Cell {
    pub fn symbol(self) -> char {
        match self {
            Cell::Unexplored => '?',
            Cell::Free => '.',
            Cell::Contact => '#',
        }
    }

    pub fn from_symbol(ch: char) -> Option<Cell> {
        match ch {
            '?' => Some(Cell::Unexplored),
            '.' => Some(Cell::Free),
            '#' => Some(Cell::Contact),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Action {
    Up,
    Right,
    Down,
    Left,
}

impl Action {
    pub const ALL: [Action; 4] = [Action::Up, Action::Right, Action::Down, Action::Left];

    pub fn delta(self) -> (i64, i64) {
        match self {
            Action::Up => (0, 1),
            Action::Right => (1, 0),
            Action::Down => (0, -1),
            Action::Left => (-1, 0),
        }
    }

    /// A quarter turn clockwise (`Up` → `Right`).
    pub fn clockwise(self) -> Action {
        Action::ALL[(self as usize + 1) % 4]
    }

    pub fn counter_clockwise(self) -> Action {
        Action::ALL[(self as usize + 3) % 4]
    }

    pub fn reverse(self) -> Action {
        Action::ALL[(self as usize + 2) % 4]
    }

    /// `U`, `R`, `D`, `L`: how an episode's actions are stored.
    pub fn symbol(self) -> char {
        ['U', 'R', 'D', 'L'][self as usize]
    }

    pub fn from_symbol(ch: char) -> Option<Action> {
        ['U', 'R', 'D', 'L'].iter().position(|c| *c == ch).map(|k| Action::ALL[k])
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepOutcome {
    pub moved: bool,
    pub contact: bool,
    /// The target cell was unexplored before.
    pub revealed: bool,
}

/// The centre of cell `(i, j)` (i along x, j along y), metres from the workspace centre.
pub fn cell_centre(i: usize, j: usize) -> [f64; 2] {
    [-WORKSPACE_M / 2.0 + (i as f64 + 0.5) * CELL_M, -WORKSPACE_M / 2.0 + (j as f64 + 0.5) * CELL_M]
}

/// What the finger has learnt of the workspace: one [`Cell`] per 5 mm square.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grid {
    cells: Vec<Cell>,
    /// Cells not `Unexplored`, kept as cells change: explorers ask every step.
    explored: usize,
}

impl Default for Grid {
    fn default() -> Self {
        Grid { cells: vec![Cell::Unexplored; GRID * GRID], explored: 0 }
    }
}

impl Grid {
    pub fn get(&self, i: usize, j: usize) -> Cell {
        self.cells[i + j * GRID]
    }

    pub fn set(&mut self, i: usize, j: usize, cell: Cell) {
        let old = std::mem::replace(&mut self.cells[i + j * GRID], cell);
        match (old == Cell::Unexplored, cell == Cell::Unexplored) {
            (true, false) => self.explored += 1,
            (false, true) => self.explored -= 1,
            _ => {}
        }
    }

    pub fn explored(&self) -> usize {
        self.explored
    }

    /// The contact cells, `(i, j)` in row-major order.
    pub fn contacts(&self) -> Vec<(usize, usize)> {
        (0..GRID * GRID).filter(|k| self.cells[*k] == Cell::Contact).map(|k| (k % GRID, k / GRID)).collect()
    }

    /// Two planes of `GRID × GRID` (free, contact), row-major in `j`, then `i`: the discriminator's input.
    pub fn planes(&self) -> Vec<f32> {
        let mut out = vec![0.0; 2 * GRID * GRID];
        for (k, c) in self.cells.iter().enumerate() {
            match c {
                Cell::Free => out[k] = 1.0,
                Cell::Contact => out[GRID * GRID + k] = 1.0,
                Cell::Unexplored => {}
            }
        }
        out
    }

    /// The grid turned `quarter_turns` × 90° counter-clockwise about the workspace centre: the
    /// same episode with the object turned by as much, since placements are uniform in angle.
    pub fn rotated(&self, quarter_turns: u8) -> Grid {
        let mut out = self.clone();
        for j in 0..GRID {
            for i in 0..GRID {
                let (x, y) = match quarter_turns % 4 {
                    0 => (i, j),
                    1 => (GRID - 1 - j, i),
                    2 => (GRID - 1 - i, GRID - 1 - j),
                    _ => (j, GRID - 1 - i),
                };
                out.cells[x + y * GRID] = self.cells[i + j * GRID];
            }
        }
        out
    }

    /// One character per cell (`?` unexplored, `.` free, `#` contact), row-major in `j`: the form
    /// episodes are stored in.
    pub fn to_text(&self) -> String {
        self.cells.iter().map(|c| c.symbol()).collect()
    }

    pub fn from_text(text: &str) -> Result<Grid> {
        let cells: Vec<Cell> = text
            .chars()
            .map(|ch| Cell::from_symbol(ch).with_context(|| format!("`{ch}` is not a grid cell (?, . or #)")))
            .collect::<Result<_>>()?;
        if cells.len() != GRID * GRID {
            bail!("a grid has {} cells, not {}", cells.len(), GRID * GRID);
        }
        let explored = cells.iter().filter(|c| **c != Cell::Unexplored).count();
        Ok(Grid { cells, explored })
    }
}

/// What one move read (the simulated world and real robots are in `robot`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reading {
    /// Nothing touched: the finger is now at this cell.
    Free((usize, usize)),
    /// Contact at the target cell: the finger stayed where it was, at this cell.
    Contact((usize, usize)),
    /// The move would leave the workspace: nothing happened; the finger is at this cell.
    Wall((usize, usize)),
}

/// `Send` so vectorised environments can step on worker threads.
pub trait Robot: Send {
    /// Where the finger starts (a border cell), once per episode.
    fn start(&self) -> (usize, usize);
    fn step(&mut self, action: Action) -> Result<Reading>;
    /// Ends the session with the robot (a bridge is told `BYE`).
    fn close(&mut self) -> Result<()> {
        Ok(())
    }
}

pub struct Episode {
    pub object: usize,
    objects: usize,
    robot: Box<dyn Robot>,
    grid: Grid,
    finger: (usize, usize),
    pub actions: usize,
    /// Cells the approach revealed: the grid keeps them, explored pixels leave them out.
    approach_cells: usize,
}

impl Episode {
    /// An episode on any robot; `object` (of `objects`) is the truth the experimenter placed.
    pub fn with_robot(robot: Box<dyn Robot>, object: usize, objects: usize) -> Result<Episode> {
        let start = robot.start();
        if start.0 >= GRID || start.1 >= GRID {
            bail!("the robot starts outside the grid at {start:?}");
        }
        let mut e =
            Episode { object, objects, robot, grid: Grid::default(), finger: start, actions: 0, approach_cells: 0 };
        e.grid.set(start.0, start.1, Cell::Free);
        e.approach()?;
        e.approach_cells = e.grid.explored();
        Ok(e)
    }

    /// Straight towards the centre, one cell at a time, until a contact is read. As in the
    /// paper's public code (`floating_finger_env.py`, `reset`), its moves are not actions and the
    /// cells it reveals are left out of explored pixels; the grid, and so the discriminator, keeps them.
    fn approach(&mut self) -> Result<()> {
        let centre = GRID / 2;
        for _ in 0..2 * GRID {
            let (i, j) = self.finger;
            let di = (centre as i64 - i as i64).signum();
            let dj = (centre as i64 - j as i64).signum();
            let action = if (centre as i64 - i as i64).abs() >= (centre as i64 - j as i64).abs() {
                if di > 0 { Action::Right } else { Action::Left }
            } else if dj > 0 {
                Action::Up
            } else {
                Action::Down
            };
            if di == 0 && dj == 0 {
                return Ok(());
            }
            if self.act(action)?.contact {
                return Ok(());
            }
        }
        Ok(())
    }

    fn act(&mut self, action: Action) -> Result<StepOutcome> {
        let (di, dj) = action.delta();
        let (i, j) = (self.finger.0 as i64 + di, self.finger.1 as i64 + dj);
        let inside = (0..GRID as i64).contains(&i) && (0..GRID as i64).contains(&j);
        let reading = self.robot.step(action)?;
        let target = (i as usize, j as usize);
        let contact = match reading {
            Reading::Wall(at) if !inside && at == self.finger => {
                return Ok(StepOutcome { moved: false, contact: false, revealed: false });
            }
            Reading::Free(at) if inside && at == target => false,
            Reading::Contact(at) if inside && at == self.finger => true,
            other => bail!(
                "the robot answered {other:?} to {action:?} from {:?}: it disagrees on the finger's place",
                self.finger
            ),
        };
        let revealed = self.grid.get(target.0, target.1) == Cell::Unexplored;
        self.grid.set(target.0, target.1, if contact { Cell::Contact } else { Cell::Free });
        if !contact {
            self.finger = target;
        }
        Ok(StepOutcome { moved: !contact, contact, revealed })
    }

    /// Ends the episode's session with its robot (a bridge is told `BYE`).
    pub fn close(&mut self) -> Result<()> {
        self.robot.close()
    }

    /// One explorer action (counted).
    pub fn step(&mut self, action: Action) -> Result<StepOutcome> {
        self.actions += 1;
        self.act(action)
    }

    pub fn finished(&self) -> bool {
        self.actions >= MAX_ACTIONS
    }

    pub fn finger(&self) -> (usize, usize) {
        self.finger
    }

    pub fn cell(&self, i: usize, j: usize) -> Cell {
        self.grid.get(i, j)
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// How many objects the episode's object is one of.
    pub fn objects(&self) -> usize {
        self.objects
    }

    /// The grid as three planes of `GRID × GRID` (free, contact, finger), row-major in `j`, then
    /// `i`: the explorer's input. The discriminator gets [`Grid::planes`], without the finger.
    pub fn encode(&self, with_finger: bool) -> Vec<f32> {
        let mut out = self.grid.planes();
        out.resize(3 * GRID * GRID, 0.0);
        if with_finger {
            out[2 * GRID * GRID + self.finger.1 * GRID + self.finger.0] = 1.0;
        }
        out
    }

    /// Pixels the episode's actions revealed (the approach's are not counted).
    pub fn explored(&self) -> usize {
        self.grid.explored() - self.approach_cells
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A 4 cm square centred on the origin.
    fn square() -> Shape {
        Shape::rectangle("square", 0.04, 0.04)
    }

    /// An L: a 6 × 2 cm bar along x and a 2 × 6 cm bar along y sharing the corner at (−3, −3) cm.
    fn ell() -> Shape {
        let t = |x0: f64, y0: f64, w: f64, h: f64| {
            let (a, b, c, d) = ([x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]);
            [[a, b, c], [a, c, d]]
        };
        let mut triangles = t(-0.03, -0.03, 0.06, 0.02).to_vec();
        triangles.extend(t(-0.03, -0.01, 0.02, 0.04));
        Shape { name: "ell".into(), triangles }
    }

    #[test]
    fn contact_against_a_side_and_a_corner_is_exact() {
        let p = Placed::new(&square(), 0.0, [0.0, 0.0]);
        let r = FINGER_RADIUS_M;
        assert!(p.touches([0.02 + r - 1e-4, 0.0], r), "just inside the radius of the right side");
        assert!(!p.touches([0.02 + r + 1e-4, 0.0], r), "just outside");
        // Off the corner along the diagonal: contact only within r of the corner itself.
        let d = (r - 1e-4) / 2f64.sqrt();
        assert!(p.touches([0.02 + d, 0.02 + d], r));
        let d = (r + 1e-4) / 2f64.sqrt();
        assert!(!p.touches([0.02 + d, 0.02 + d], r), "the corner is round for a ball, not square");
        assert!(p.touches([0.0, 0.0], r), "inside");
        // Rotation by 90° and an offset move the square with it.
        let moved = Placed::new(&square(), std::f64::consts::FRAC_PI_2, [0.05, 0.0]);
        assert!(moved.touches([0.05 + 0.02 + r - 1e-4, 0.0], r));
        assert!(!moved.touches([0.0, 0.0], r - 0.02));
    }

    #[test]
    fn a_concave_notch_is_not_filled_in() {
        let p = Placed::new(&ell(), 0.0, [0.0, 0.0]);
        // In the notch, inside the convex hull (x + y < 2 cm): 1.5 cm from both arms.
        assert!(!p.touches([0.005, 0.005], 0.0149), "the notch is empty");
        assert!(p.touches([0.005, 0.005], 0.0151), "and bounded by the arms");
        assert!((ell().area() - 0.002).abs() < 1e-12, "6×2 + 2×4 cm²");
    }

    #[test]
    fn the_papers_polygons_load_from_their_obj_files() {
        let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/tandem-polygons"));
        let shapes = Shape::load_dir(dir).unwrap();
        assert_eq!(shapes.len(), 10);
        assert_eq!(
            shapes.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
            ["0", "1", "2", "3", "4", "5", "6", "7", "8", "9"]
        );
        for s in &shapes {
            // Radius ≤ 10 cm: at most π·0.1² of area, and no vertex farther than that.
            assert!(s.area() > 1e-4 && s.area() < std::f64::consts::PI * 0.01, "{}: {}", s.name, s.area());
            assert!(s.triangles.iter().flatten().all(|v| v[0].hypot(v[1]) <= 0.1 + 1e-9), "{}", s.name);
        }
    }

    #[test]
    fn a_quarter_turn_of_the_grid_is_a_quarter_turn_of_the_object() {
        // A cell right of the centre goes above it; four turns are no turn.
        let mut g = Grid::default();
        g.set(40, 30, Cell::Contact);
        g.set(41, 30, Cell::Free);
        let r = g.rotated(1);
        assert_eq!(r.get(GRID - 1 - 30, 40), Cell::Contact);
        assert_eq!(r.get(GRID - 1 - 30, 41), Cell::Free);
        assert_eq!(r.explored(), 2);
        assert_eq!(g.rotated(1).rotated(1), g.rotated(2));
        assert_eq!(g.rotated(4), g);
        // Geometrically: contact with a shape turned by 90° is the turned grid's contact.
        let shape = Shape { name: "t".into(), triangles: vec![[[0.0, 0.0], [0.08, 0.0], [0.0, 0.03]]] };
        let (a, b) =
            (Placed::new(&shape, 0.3, [0.0, 0.0]), Placed::new(&shape, 0.3 + std::f64::consts::FRAC_PI_2, [0.0, 0.0]));
        let mut ga = Grid::default();
        let mut gb = Grid::default();
        for j in 0..GRID {
            for i in 0..GRID {
                let c =
                    |p: &Placed| if p.touches(cell_centre(i, j), FINGER_RADIUS_M) { Cell::Contact } else { Cell::Free };
                ga.set(i, j, c(&a));
                gb.set(i, j, c(&b));
            }
        }
        let differing = (0..GRID * GRID).filter(|k| ga.rotated(1).cells[*k] != gb.cells[*k]).count();
        assert!(differing < 10, "{differing} cells differ (only float ties on the boundary may)");
    }

    #[test]
    fn the_built_in_set_is_the_papers() {
        let built_in = Shape::paper_set();
        assert_eq!(built_in.len(), 10);
        let assets = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/tandem-polygons"));
        assert_eq!(built_in, Shape::load_dir(assets).unwrap());
        // The shared data folder holds the originals, when it is beside the checkout.
        if let Some(shared) = crate::files::shared_data("tandem-polygons") {
            assert_eq!(built_in, Shape::load_dir(&shared).unwrap());
        }
        let empty = tempfile::tempdir().unwrap();
        assert!(Shape::load_dir(empty.path()).unwrap_err().to_string().contains("no .obj files"));
    }

    #[test]
    fn random_polygons_are_seeded_bounded_and_survive_their_obj_file() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let set: Vec<Shape> = (0..20).map(|k| Shape::random(&k.to_string(), 8, 0.1, &mut rng)).collect();
        let mut again = ChaCha8Rng::seed_from_u64(4);
        assert_eq!(set[0], Shape::random("0", 8, 0.1, &mut again));
        let dir = tempfile::tempdir().unwrap();
        for s in &set {
            assert!((3..=8).contains(&s.outline().len()), "{}: {} sides", s.name, s.outline().len());
            // Every fan triangle turns counter-clockwise: none folds back over another.
            for [a, b, c] in &s.triangles {
                let cross = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
                assert!(cross > 0.0, "{}: a folded triangle", s.name);
            }
            assert!(s.triangles.iter().flatten().all(|v| v[0].hypot(v[1]) <= 0.1 + 1e-12));
            assert!(s.area() > 0.0);
            let path = dir.path().join(format!("{}.obj", s.name));
            std::fs::write(&path, s.to_obj(0.05)).unwrap();
            let back = Shape::from_obj(&path).unwrap();
            assert!((back.area() - s.area()).abs() < 1e-9, "{}", s.name);
        }
    }

    #[test]
    fn a_broken_obj_names_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.obj");
        std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv x 1 0\nf 1 2 3\n").unwrap();
        assert!(Shape::from_obj(&path).unwrap_err().to_string().contains("bad.obj:3"));
        std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
        assert!(Shape::from_obj(&path).unwrap_err().to_string().contains("face vertex 9"));
    }

    #[test]
    fn an_episode_starts_at_the_first_contact_and_its_approach_is_neither_actions_nor_explored() {
        let shapes = vec![square()];
        let mut e = Episode::new(&shapes, 0, 3, 0.0).unwrap();
        // The grid keeps every cell the approach crossed; the episode's counts start at zero.
        let visited = (0..GRID)
            .flat_map(|i| (0..GRID).map(move |j| (i, j)))
            .filter(|(i, j)| e.cell(*i, *j) != Cell::Unexplored)
            .count();
        assert!(visited > 5, "the border is far from a 6 cm square: {visited}");
        assert_eq!((e.actions, e.explored()), (0, 0));
        let contacts = (0..GRID)
            .flat_map(|i| (0..GRID).map(move |j| (i, j)))
            .filter(|(i, j)| e.cell(*i, *j) == Cell::Contact)
            .count();
        assert_eq!(contacts, 1, "the approach stops at its first contact");
        let (i, j) = e.finger();
        assert!(!Placed::new(&square(), 0.0, [0.0, 0.0]).touches(cell_centre(i, j), FINGER_RADIUS_M - 0.01));
        let enc = e.encode(true);
        assert_eq!(enc.len(), 3 * GRID * GRID);
        assert_eq!(enc[2 * GRID * GRID..].iter().sum::<f32>(), 1.0);
        assert_eq!(e.encode(false)[2 * GRID * GRID..].iter().sum::<f32>(), 0.0);
        // Each later move is one action; a pixel counts as explored when an action reveals it.
        let mut revealed = 0;
        for a in Action::ALL {
            revealed += usize::from(e.step(a).unwrap().revealed);
        }
        assert_eq!(e.actions, 4);
        assert!(revealed > 0);
        assert_eq!(e.explored(), revealed);
    }

    #[test]
    fn walls_stop_the_finger_and_revisits_reveal_nothing() {
        // An object outside the workspace: nothing is ever touched, the approach ends at the centre.
        let far = Shape { name: "far".into(), triangles: vec![[[0.5, 0.5], [0.501, 0.5], [0.5, 0.501]]] };
        let mut e = Episode::new(&[far], 0, 1, 0.0).unwrap();
        while e.finger().0 > 0 {
            e.step(Action::Left).unwrap();
        }
        let before = e.finger();
        let out = e.step(Action::Left).unwrap();
        assert!(!out.moved && !out.revealed);
        assert_eq!(e.finger(), before);
        let there = e.step(Action::Right).unwrap();
        let back = e.step(Action::Left).unwrap();
        assert!(there.moved && back.moved && !back.revealed, "{there:?} {back:?}");
    }
}
