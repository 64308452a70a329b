//! TANDEM's episodes in the trials monitor ([`Course`]): one trial of a batch at a time on its
//! grid, judged by its discriminator, and a finished episode replayed from its seed and moves, or
//! (an imported real run's) from its stored grids.

use super::trials::{Batch, Trial};
use super::world::{Action, Episode, Grid, MAX_ACTIONS};
use crate::tactile::discriminator::{Discriminator, Judgement};
use crate::tactile::monitor::{Course, Shown};
use crate::tactile::scene::{GridScene, Scene};
use crate::tactile::trials::EpisodeRecord;
use anyhow::Result;

/// TANDEM's grid as the screen shows it, with the finger's cell.
fn grid_scene(grid: &Grid, finger: Option<(usize, usize)>) -> Scene {
    let side = super::world::GRID;
    let cells = (0..side * side).map(|k| grid.get(k % side, k / side)).collect();
    Scene::Grid(GridScene { cells, side, finger, explored: grid.explored() })
}

/// TANDEM's episodes: one trial of a batch at a time, judged by its discriminator.
pub struct GridCourse {
    batch: Batch,
    /// The noise as shown, when not the batch's (an imported real run's).
    noise: Option<String>,
    discriminator: Box<dyn Discriminator>,
    live: Option<Trial>,
    replay: Option<GridReplay>,
}

struct GridReplay {
    source: Replayed,
    at: usize,
    truth: usize,
    /// A recorded episode holds a grid before its first action (one more than its actions).
    first_before: bool,
    judgement: Option<Judgement>,
}

/// What a replay steps through.
enum Replayed {
    /// The simulated episode again, from its seed, by its stored moves.
    Simulated(Episode),
    /// A recorded episode's stored grids; the one shown and the finger's cell.
    Recorded { grid: Grid, finger: Option<(usize, usize)> },
}

impl GridCourse {
    pub fn new(batch: Batch, discriminator: Box<dyn Discriminator>) -> GridCourse {
        GridCourse { batch, discriminator, noise: None, live: None, replay: None }
    }

    /// The course with its noise shown as `noise` (`real robot` for an imported run).
    pub fn labelled(self, noise: String) -> GridCourse {
        GridCourse { noise: Some(noise), ..self }
    }
}

impl Course for GridCourse {
    fn names(&self) -> Vec<String> {
        self.batch.shapes.iter().map(|s| s.name.clone()).collect()
    }

    fn noise(&self) -> String {
        self.noise.clone().unwrap_or_else(|| crate::tactile::trials::noise_text(self.batch.noise))
    }

    fn max_actions(&self) -> usize {
        MAX_ACTIONS
    }

    fn begin(&mut self, index: usize) -> Result<()> {
        self.live = Some(super::trials::begin(&self.batch, index)?);
        Ok(())
    }

    fn live(&self) -> bool {
        self.live.is_some()
    }

    fn advance(&mut self) -> Result<Option<EpisodeRecord>> {
        crate::tactile::trials::step_live(&self.batch, &mut self.live, self.discriminator.as_mut())
    }

    fn replay(&mut self, r: &EpisodeRecord) -> Result<()> {
        let source = if r.steps.is_empty() {
            Replayed::Simulated(Episode::new(&self.batch.shapes, r.object, r.seed, self.batch.noise)?)
        } else {
            Replayed::Recorded { grid: Grid::default(), finger: None }
        };
        let first_before = r.steps.len() > r.actions;
        self.replay = Some(GridReplay { source, at: 0, truth: r.object, first_before, judgement: None });
        Ok(())
    }

    fn replay_step(&mut self, record: &EpisodeRecord) -> Result<bool> {
        let Some(r) = &mut self.replay else { return Ok(false) };
        let changed = match &mut r.source {
            Replayed::Simulated(episode) => {
                let Some(ch) = record.moves.chars().nth(r.at).filter(|c| *c != crate::tactile::trials::DECLARED) else {
                    return Ok(false);
                };
                let Some(a) = Action::from_symbol(ch) else {
                    anyhow::bail!("episode {}: `{ch}` is not a move", record.index);
                };
                episode.step(a)?.revealed
            }
            Replayed::Recorded { grid, finger } => {
                let Some(step) = record.steps.get(r.at) else { return Ok(false) };
                let next = Grid::from_text(&step.grid)
                    .map_err(|e| anyhow::anyhow!("episode {}, grid {}: {e}", record.index, r.at))?;
                *finger = match step.finger.map(|[i, j]| (i as usize, j as usize)) {
                    Some((i, j)) if i >= super::world::GRID || j >= super::world::GRID => {
                        anyhow::bail!(
                            "episode {}, grid {}: the finger's cell [{i}, {j}] is off the grid",
                            record.index,
                            r.at
                        )
                    }
                    cell => cell,
                };
                std::mem::replace(grid, next) != *grid
            }
        };
        if changed || r.judgement.is_none() {
            let grid = match &r.source {
                Replayed::Simulated(e) => e.grid(),
                Replayed::Recorded { grid, .. } => grid,
            };
            r.judgement = self.discriminator.judge(&[grid])?.pop();
        }
        r.at += 1;
        Ok(true)
    }

    fn leave_replay(&mut self) -> bool {
        self.replay.take().is_some()
    }

    fn replaying(&self) -> bool {
        self.replay.is_some()
    }

    fn idle(&self) -> Scene {
        grid_scene(&Grid::default(), None)
    }

    fn shown(&self) -> Option<Shown<'_>> {
        if let Some(r) = &self.replay {
            return Some(match &r.source {
                Replayed::Simulated(e) => Shown {
                    scene: grid_scene(e.grid(), Some(e.finger())),
                    actions: e.actions,
                    truth: r.truth,
                    judgement: r.judgement.as_ref(),
                },
                // A recorded grid per action, and one before the first if the log holds it.
                Replayed::Recorded { grid, finger } => Shown {
                    scene: grid_scene(grid, *finger),
                    actions: if r.first_before { r.at.saturating_sub(1) } else { r.at },
                    truth: r.truth,
                    judgement: r.judgement.as_ref(),
                },
            });
        }
        let t = self.live.as_ref()?;
        let e = &t.episode;
        Some(Shown {
            scene: grid_scene(e.grid(), Some(e.finger())),
            actions: e.actions,
            truth: e.object,
            judgement: t.judgement.as_ref(),
        })
    }
}
