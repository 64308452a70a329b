//! The discriminator's training data: partial grids from heuristic explorers' episodes (a grid
//! kept whenever a step reveals a pixel, as TANDEM's buffer does), and the cache that keeps a
//! collection's episodes across an interruption.

use super::explorers;
use super::world::{Episode, GRID, Grid, Shape};
use anyhow::{Context, Result, bail};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// Partial grids with the object they came from: the discriminator's training data.
#[derive(Default)]
pub struct GridSet {
    pub grids: Vec<Grid>,
    pub labels: Vec<i64>,
    /// The collection episode of each grid, so validation holds out whole episodes.
    pub episodes: Vec<usize>,
}

/// How training grids are gathered: episodes of heuristic explorers, a grid kept whenever a step
/// reveals a pixel (as TANDEM's buffer does), thinned to `per_episode` spread over the episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collection {
    pub explorers: Vec<String>,
    pub episodes: usize,
    pub noise: f64,
    pub seed: u64,
    pub per_episode: usize,
    pub max_actions: usize,
}

impl Collection {
    /// What a run trains for itself when no discriminator exists yet, so its episodes start
    /// well within two minutes on two cores (issue 34): the three heuristic explorers at the
    /// paper's training noise, 500 episodes of 20 grids (with 4 epochs: 34 s in a release build,
    /// held-out 35 %). [`Collection::better`] is the budget to train by command once.
    pub fn first_use() -> Self {
        Collection { episodes: 500, per_episode: 20, max_actions: 2000, ..Collection::small() }
    }

    /// The better default a lab trains once by command (`trials train-discriminator` with these
    /// numbers and 6 epochs: 115 s in a release build on two cores, held-out 47 %): the first-use
    /// budget until 2026-12-25.
    pub fn better() -> Self {
        Collection { episodes: 1000, per_episode: 20, max_actions: 2000, ..Collection::small() }
    }

    pub fn small() -> Self {
        Collection {
            explorers: vec!["edge-follower".into(), "not-go-back".into(), "random-walk".into()],
            episodes: 300,
            noise: 0.005,
            seed: 1,
            per_episode: 40,
            max_actions: 800,
        }
    }
}

impl GridSet {
    /// `progress(episodes done)` returns false to stop early (the set then holds those episodes).
    pub fn collect(shapes: &[Shape], spec: &Collection, mut progress: impl FnMut(usize) -> bool) -> Result<GridSet> {
        check(spec)?;
        let mut set = GridSet::default();
        for k in 0..spec.episodes {
            let (object, grids) = episode(shapes, spec, k)?;
            set.push(k, object, grids);
            if !progress(k + 1) {
                break;
            }
        }
        Ok(set)
    }

    /// [`collect`](Self::collect), keeping every episode's grids in `cache` as it goes: a
    /// collection stopped (cancelled, or the process killed) goes on from the episodes kept there
    /// on its next try, and one that finished is read back at once. A cache of another collection
    /// or other objects is started afresh; a damaged line ends what is read back (the episodes
    /// before it are kept). Returns the set and how many episodes came from the cache.
    pub fn collect_cached(
        shapes: &[Shape],
        spec: &Collection,
        cache: &Path,
        mut progress: impl FnMut(usize) -> bool,
    ) -> Result<(GridSet, usize)> {
        check(spec)?;
        let names: Vec<String> = shapes.iter().map(|s| s.name.clone()).collect();
        let header = CacheHeader {
            format: CACHE_FORMAT.into(),
            version: CACHE_VERSION,
            collection: spec.clone(),
            objects: names,
        };
        let mut set = read_cache(cache, &header, shapes.len()).unwrap_or_default();
        let kept = set.episodes.last().map_or(0, |k| k + 1);
        // The cache rewritten with what was read back, then appended to episode by episode.
        if let Some(dir) = cache.parent().filter(|d| !d.as_os_str().is_empty()) {
            crate::session::fsutil::create_private_dir_all(dir)
                .with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut text = serde_json::to_string(&header)? + "\n";
        for k in 0..kept {
            text += &episode_line(&set, k)?;
        }
        crate::session::fsutil::write_atomic(cache, text.as_bytes())
            .with_context(|| format!("writing {}", cache.display()))?;
        let mut out = std::io::BufWriter::new(
            crate::session::fsutil::append_private_file(cache)
                .with_context(|| format!("opening {}", cache.display()))?,
        );
        if !progress(kept) {
            return Ok((set, kept));
        }
        for k in kept..spec.episodes {
            let (object, grids) = episode(shapes, spec, k)?;
            set.push(k, object, grids);
            out.write_all(episode_line(&set, k)?.as_bytes())
                .and_then(|_| out.flush())
                .with_context(|| format!("writing {}", cache.display()))?;
            if !progress(k + 1) {
                break;
            }
        }
        Ok((set, kept))
    }

    fn push(&mut self, episode: usize, object: i64, grids: Vec<Grid>) {
        for g in grids {
            self.grids.push(g);
            self.labels.push(object);
            self.episodes.push(episode);
        }
    }
}

fn check(spec: &Collection) -> Result<()> {
    if spec.explorers.is_empty() {
        bail!("collecting training grids needs at least one explorer");
    }
    Ok(())
}

/// Episode `k` of the collection `spec`: its object and the grids kept, spread over it.
fn episode(shapes: &[Shape], spec: &Collection, k: usize) -> Result<(i64, Vec<Grid>)> {
    // Seeds far from the trials' (which start at the run seed) so training never sees a test episode.
    let seed = spec.seed.wrapping_mul(1_000_003).wrapping_add(0x7472_6169_6e00_0000 + k as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let object = rng.random_range(0..shapes.len());
    let name = &spec.explorers[k % spec.explorers.len()];
    let mut explorer = explorers::heuristic(name, seed)?;
    let mut episode = Episode::new(shapes, object, seed, spec.noise)?;
    let mut seen = vec![episode.grid().clone()];
    while episode.actions < spec.max_actions {
        let a = explorer.act(&episode);
        if episode.step(a)?.revealed {
            seen.push(episode.grid().clone());
        }
    }
    let keep = spec.per_episode.min(seen.len());
    let grids = (0..keep)
        .map(|q| {
            let idx = if keep == 1 { seen.len() - 1 } else { q * (seen.len() - 1) / (keep - 1) };
            seen[idx].clone()
        })
        .collect();
    Ok((object as i64, grids))
}

const CACHE_FORMAT: &str = "orthotact-tandem-grids";
/// 2: each episode's line carries a checksum of what it holds.
const CACHE_VERSION: u32 = 2;

/// The cache's first line: what it is a collection of.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct CacheHeader {
    format: String,
    version: u32,
    collection: Collection,
    objects: Vec<String>,
}

/// One episode's line of the cache.
#[derive(Serialize, Deserialize)]
struct CacheEpisode {
    episode: usize,
    object: i64,
    grids: Vec<String>,
    /// FNV-1a of the line's episode, object and grids: a byte changed on disk (a `.` read as a
    /// `#`, another object) would otherwise train the network on what was never seen.
    check: u64,
}

impl CacheEpisode {
    fn new(episode: usize, object: i64, grids: Vec<String>) -> CacheEpisode {
        let mut e = CacheEpisode { episode, object, grids, check: 0 };
        e.check = e.checksum();
        e
    }

    fn checksum(&self) -> u64 {
        let text = format!("{}:{}:{}", self.episode, self.object, self.grids.join(","));
        text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
    }
}

fn episode_line(set: &GridSet, k: usize) -> Result<String> {
    let at: Vec<usize> = (0..set.episodes.len()).filter(|i| set.episodes[*i] == k).collect();
    let object = at.first().map_or(0, |i| set.labels[*i]);
    let grids = at.iter().map(|i| set.grids[*i].to_text()).collect();
    Ok(serde_json::to_string(&CacheEpisode::new(k, object, grids))? + "\n")
}

/// The episodes a cache holds for `header`'s collection, in order from the first; none when it
/// is missing or of another collection.
fn read_cache(path: &Path, header: &CacheHeader, objects: usize) -> Option<GridSet> {
    use std::io::Read as _;
    // No more than the collection can write (a damaged or foreign file is not read whole); a
    // line that is not UTF-8 ends the episodes kept, as any damaged line does.
    let c = &header.collection;
    let most = 4096 + c.episodes.saturating_mul(c.per_episode.saturating_mul(GRID * GRID + 3).saturating_add(128));
    let mut bytes = Vec::new();
    std::fs::File::open(path).ok()?.take(most as u64).read_to_end(&mut bytes).ok()?;
    let text = String::from_utf8_lossy(&bytes);
    let mut lines = text.lines();
    let found: CacheHeader = serde_json::from_str(lines.next()?).ok()?;
    if found != *header {
        tracing::info!("{}: grids of another collection; collecting afresh", path.display());
        return None;
    }
    let mut set = GridSet::default();
    for (k, line) in lines.enumerate() {
        let Ok(e) = serde_json::from_str::<CacheEpisode>(line) else {
            tracing::warn!("{}:{}: not an episode's grids; the {k} episodes before it are kept", path.display(), k + 2);
            break;
        };
        let grids: Result<Vec<Grid>> = e.grids.iter().map(|g| Grid::from_text(g)).collect();
        let fits = e.episode == k
            && e.check == e.checksum()
            && (0..objects as i64).contains(&e.object)
            && e.grids.len() <= header.collection.per_episode
            && k < header.collection.episodes;
        match grids {
            Ok(grids) if fits => set.push(k, e.object, grids),
            _ => {
                tracing::warn!("{}:{}: a damaged episode; the {k} episodes before it are kept", path.display(), k + 2);
                break;
            }
        }
    }
    Some(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shapes() -> Vec<Shape> {
        vec![Shape::rectangle("bar", 0.16, 0.02), Shape::rectangle("square", 0.06, 0.06)]
    }

    fn spec() -> Collection {
        Collection {
            explorers: vec!["not-go-back".into(), "edge-follower".into()],
            episodes: 6,
            noise: 0.005,
            seed: 2,
            per_episode: 4,
            max_actions: 60,
        }
    }

    fn same(a: &GridSet, b: &GridSet) -> bool {
        let text = |s: &GridSet| s.grids.iter().map(Grid::to_text).collect::<Vec<_>>();
        (text(a), &a.labels, &a.episodes) == (text(b), &b.labels, &b.episodes)
    }

    #[test]
    fn a_stopped_collection_goes_on_from_its_cache_to_the_same_grids() {
        let dir = tempfile::tempdir().unwrap();
        let cache = dir.path().join("cnn.grids.jsonl");
        let whole = GridSet::collect(&shapes(), &spec(), |_| true).unwrap();
        assert_eq!(whole.episodes.last(), Some(&5));
        // Stopped after two episodes: both kept.
        let (part, kept) = GridSet::collect_cached(&shapes(), &spec(), &cache, |k| k < 2).unwrap();
        assert_eq!((kept, part.episodes.last()), (0, Some(&1)));
        assert_eq!(crate::session::fsutil::mode(&cache).unwrap() & 0o777, 0o600);
        // The next try reads them back and collects the rest: the same set as in one go.
        let (again, kept) = GridSet::collect_cached(&shapes(), &spec(), &cache, |_| true).unwrap();
        assert_eq!(kept, 2);
        assert!(same(&again, &whole));
        // Finished: read back whole, nothing collected.
        let mut asked = Vec::new();
        let (back, kept) = GridSet::collect_cached(&shapes(), &spec(), &cache, |k| {
            asked.push(k);
            true
        })
        .unwrap();
        assert_eq!((kept, asked), (6, vec![6]));
        assert!(same(&back, &whole));
    }

    #[test]
    fn a_damaged_cache_keeps_the_episodes_before_the_damage_and_another_collection_starts_afresh() {
        let dir = tempfile::tempdir().unwrap();
        let cache = dir.path().join("cnn.grids.jsonl");
        GridSet::collect_cached(&shapes(), &spec(), &cache, |_| true).unwrap();
        let text = std::fs::read_to_string(&cache).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 7, "a header and six episodes");
        for (damage, kept) in [
            // Killed while writing the fourth episode.
            (lines[..4].join("\n") + "\n" + &lines[4][..lines[4].len() / 2], 3),
            // A grid that is not one.
            (lines[..3].join("\n") + "\n" + &lines[3].replacen('?', "x", 1), 2),
            // An object that is not among the two.
            (lines[..2].join("\n") + "\n" + &lines[2].replacen("\"object\":", "\"object\":7", 1), 1),
            // The episodes out of order.
            (format!("{}\n{}\n{}", lines[0], lines[2], lines[1]), 0),
        ] {
            std::fs::write(&cache, damage).unwrap();
            let (set, read) = GridSet::collect_cached(&shapes(), &spec(), &cache, |_| true).unwrap();
            assert_eq!(read, kept);
            assert!(same(&set, &GridSet::collect(&shapes(), &spec(), |_| true).unwrap()));
        }
        // Another seed is another collection: nothing read back.
        let other = Collection { seed: 3, ..spec() };
        let (_, read) = GridSet::collect_cached(&shapes(), &other, &cache, |_| true).unwrap();
        assert_eq!(read, 0);
        // Nor with other objects.
        let mut shapes = shapes();
        shapes[1].name = "cube".into();
        let (_, read) = GridSet::collect_cached(&shapes, &other, &cache, |_| true).unwrap();
        assert_eq!(read, 0);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 64, ..Default::default() })]
        /// Whatever is cut from or written over a cache, reading it neither panics nor keeps
        /// anything but the episodes before the damage, as they were collected.
        #[test]
        fn any_damage_to_a_cache_keeps_only_a_prefix_of_its_episodes(
            cut in 0.0f64..=1.0,
            at in 0.0f64..1.0,
            byte in proptest::prelude::any::<u8>(),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let cache = dir.path().join("cnn.grids.jsonl");
            let (whole, _) = GridSet::collect_cached(&shapes(), &spec(), &cache, |_| true).unwrap();
            let mut bytes = std::fs::read(&cache).unwrap();
            bytes.truncate((bytes.len() as f64 * cut) as usize);
            if !bytes.is_empty() {
                let i = ((bytes.len() as f64 * at) as usize).min(bytes.len() - 1);
                bytes[i] = byte;
            }
            std::fs::write(&cache, &bytes).unwrap();
            let c = spec();
            let header = CacheHeader {
                format: CACHE_FORMAT.into(),
                version: CACHE_VERSION,
                collection: c.clone(),
                objects: shapes().iter().map(|s| s.name.clone()).collect(),
            };
            if let Some(set) = read_cache(&cache, &header, 2) {
                let n = set.grids.len();
                proptest::prop_assert!(n <= whole.grids.len());
                proptest::prop_assert_eq!(&set.labels[..], &whole.labels[..n]);
                proptest::prop_assert_eq!(&set.episodes[..], &whole.episodes[..n]);
                let text = |s: &GridSet| s.grids.iter().map(Grid::to_text).collect::<Vec<_>>();
                proptest::prop_assert_eq!(text(&set), text(&whole)[..n].to_vec());
            }
        }
    }
}
