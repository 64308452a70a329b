//! What the identification tasks' explorers and trials share (TANDEM's grid, TANDEM3D's contact
//! cloud): an [`Identification`] episode, the [`Explorer`] that moves its finger, and the
//! [`Trial`] that runs one episode with its explorer, judged whenever a step changed what the
//! discriminator sees.

use super::discriminator::{Discriminator, Judgement};
use super::trials::{DECLARED, Decision, EpisodeRecord, batched_policies};
use anyhow::Result;

/// An identification episode as its trial drives it.
pub trait Identification {
    type Action: Copy;
    /// What its discriminator judges (a grid, a contact cloud).
    type Seen: ?Sized;
    /// How an action is written among the episode's stored moves.
    fn symbol(action: Self::Action) -> char;
    /// Takes the action; whether what the discriminator sees changed.
    fn take(&mut self, action: Self::Action) -> Result<bool>;
    fn finished(&self) -> bool;
    /// The object the episode is of, and how many there are.
    fn object(&self) -> usize;
    fn objects(&self) -> usize;
    /// Counts an explorer's naming of the object as an action.
    fn declared(&mut self);
    /// A move the task's rule makes instead of a heuristic's (TANDEM3D's return to the object
    /// after long without a contact).
    fn forced(&self) -> Option<Self::Action> {
        None
    }
    fn seen(&self) -> &Self::Seen;
    /// The episode's own fields of its record (actions, explored, contacts, grid).
    fn record(&self, judged: EpisodeRecord) -> EpisodeRecord;
}

/// Moves the finger of an episode `E`: a heuristic or a learnt policy.
pub trait Explorer<E: Identification> {
    fn name(&self) -> &'static str;
    fn act(&mut self, episode: &E) -> E::Action;

    /// The next decision, when the episode's discriminator may be consulted (info-gain does);
    /// only an agent that identifies objects itself (all-in-one) ever declares.
    fn decide(&mut self, episode: &E, _: &mut dyn Discriminator<E::Seen>) -> Result<Decision<E::Action>> {
        Ok(Decision::Move(self.act(episode)))
    }

    /// Whether the task's rule for heuristics applies to it ([`Identification::forced`]); a
    /// learnt explorer acts as it learnt to.
    fn returns(&self) -> bool {
        true
    }

    /// A learnt explorer's policy and observation, for a batch of trials to evaluate in one
    /// forward; the heuristics have none.
    fn policy_input(&self, _: &E) -> Option<super::cotrain::PolicyInput> {
        None
    }

    /// The decision from the distribution the batch computed for [`Explorer::policy_input`].
    fn decide_given(&mut self, episode: &E, _distribution: Vec<f32>) -> Result<Decision<E::Action>> {
        Ok(Decision::Move(self.act(episode)))
    }
}

/// An episode in progress with its explorer.
pub struct Trial<E: Identification> {
    pub index: usize,
    pub seed: u64,
    pub episode: E,
    explorer: Box<dyn Explorer<E>>,
    pub judgement: Option<Judgement>,
    pub moves: String,
    /// What the discriminator sees changed since its last judgement.
    pending: bool,
}

impl<E: Identification> Trial<E> {
    pub fn start(index: usize, seed: u64, episode: E, explorer: Box<dyn Explorer<E>>) -> Trial<E> {
        Trial { index, seed, episode, explorer, judgement: None, moves: String::new(), pending: true }
    }

    pub fn done(&self) -> bool {
        self.judgement.as_ref().is_some_and(|j| j.confident) || self.episode.finished()
    }

    /// Whether what the discriminator sees changed since the last judgement.
    pub fn pending(&self) -> bool {
        self.pending
    }

    /// One decision: the task's forced move, or the explorer's. A declaration (all-in-one)
    /// counts as an action and ends the episode with that answer; it is stored as `!` after the
    /// moves.
    pub fn advance(&mut self, discriminator: &mut dyn Discriminator<E::Seen>) -> Result<()> {
        self.advance_given(discriminator, None)
    }

    /// [`Trial::advance`] with the policy's distribution when a batch computed it.
    fn advance_given(&mut self, discriminator: &mut dyn Discriminator<E::Seen>, given: Option<Vec<f32>>) -> Result<()> {
        let forced = self.episode.forced().filter(|_| self.explorer.returns());
        let decision = match (forced, given) {
            (Some(a), _) => Decision::Move(a),
            (None, Some(p)) => self.explorer.decide_given(&self.episode, p)?,
            (None, None) => self.explorer.decide(&self.episode, discriminator)?,
        };
        match decision {
            Decision::Move(a) => {
                self.moves.push(E::symbol(a));
                if self.episode.take(a)? {
                    self.pending = true;
                }
            }
            Decision::Declare(k) => {
                self.episode.declared();
                self.moves.push(DECLARED);
                self.judgement = Some(Judgement::declared(k, self.episode.objects()));
                self.pending = false;
            }
        }
        Ok(())
    }

    pub fn record(&self) -> EpisodeRecord {
        let judged = EpisodeRecord::judged(self.index, self.seed, self.episode.object(), self.judgement.as_ref());
        self.episode.record(EpisodeRecord { moves: self.moves.clone(), ..judged })
    }
}

/// Judges, in one batch, every trial whose evidence changed.
pub fn judge_pending<E: Identification>(
    trials: &mut [Trial<E>],
    discriminator: &mut dyn Discriminator<E::Seen>,
) -> Result<()> {
    let idx: Vec<usize> = (0..trials.len()).filter(|k| trials[*k].pending).collect();
    if idx.is_empty() {
        return Ok(());
    }
    let seen: Vec<&E::Seen> = idx.iter().map(|k| trials[*k].episode.seen()).collect();
    let judged = discriminator.judge(&seen)?;
    for (k, j) in idx.into_iter().zip(judged) {
        trials[k].judgement = Some(j);
        trials[k].pending = false;
    }
    Ok(())
}

/// One decision of every trial; the learnt explorers' policies run in one forward.
pub fn advance_all<E: Identification>(
    trials: &mut [Trial<E>],
    discriminator: &mut dyn Discriminator<E::Seen>,
) -> Result<()> {
    let given = batched_policies(trials, |t| t.explorer.policy_input(&t.episode))?;
    for (t, g) in trials.iter_mut().zip(given) {
        t.advance_given(discriminator, g)?;
    }
    Ok(())
}
