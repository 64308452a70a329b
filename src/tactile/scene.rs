//! What the monitor shows of an episode, as domain data: the app maps it to the screens'
//! view types (tactile knows nothing of the terminal).

use crate::tactile::tandem::world::Cell;

/// What the finger has learnt, as the task keeps it.
#[derive(Debug, Clone, PartialEq)]
pub enum Scene {
    /// TANDEM's grid.
    Grid(GridScene),
    /// TANDEM3D's contacts.
    Cloud(CloudScene),
    /// GEOTACT's bin from the top.
    Bin(BinScene),
}

/// TANDEM's grid: row-major from the bottom row, `side × side`, with the finger's cell.
#[derive(Debug, Clone, PartialEq)]
pub struct GridScene {
    pub cells: Vec<Cell>,
    pub side: usize,
    /// The finger's cell (column, row), while it is on the grid.
    pub finger: Option<(usize, usize)>,
    /// Cells known.
    pub explored: usize,
}

/// GEOTACT's bin from the top, and what the fingers feel (metres, the bin's centre at 0).
#[derive(Debug, Clone, PartialEq)]
pub struct BinScene {
    /// Grains per cell relative to the fullest (0 to 1), `side × side`, row-major from the bottom
    /// row (−y), each cell `2 · half / side` wide.
    pub density: Vec<f32>,
    pub side: usize,
    pub half: f32,
    /// The fingers' centres (finger 0 first).
    pub fingers: [[f32; 2]; 2],
    /// The object's true position: only once the episode is over.
    pub object: Option<[f32; 2]>,
    /// Each finger's net force over the last steps, oldest first (N).
    pub forces: [Vec<f32>; 2],
    /// The force filter's threshold (N): above it a contact is a push.
    pub threshold: f32,
    /// The action just taken, as words (`forward`, `left · turn +15°`, `grasp`).
    pub action: String,
    /// Set once the grasp is over.
    pub lifted: Option<bool>,
}

/// TANDEM3D's contacts and finger, in the area's frame (metres; z up from the table).
#[derive(Debug, Clone, PartialEq)]
pub struct CloudScene {
    pub contacts: Vec<[f32; 3]>,
    /// The finger's sensing tip.
    pub tip: [f32; 3],
    /// The far end of its body.
    pub top: [f32; 3],
    /// The reach drawn: x and y within ±`half`, z from 0 to `height`.
    pub half: f32,
    pub height: f32,
    /// 1 cm voxels the tip has been in.
    pub explored: usize,
}
