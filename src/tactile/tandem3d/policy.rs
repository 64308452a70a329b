//! TANDEM3D's explorer network (METHODS.md): PointNet++ of its own on the contact cloud with one
//! more point for the finger's pose, flagged by a seventh feature, then an actor head (the twelve
//! moves, and all-in-one's one action per object) and a critic head on the same feature. Ours,
//! where the thesis is silent: the finger's point is its tip with its axis in the normal's place,
//! and every position is relative to the workspace's centre (the discriminator centres its
//! clouds on themselves: it needs the shape, the explorer also where it is).

use super::pointnet::{PointNet, PointNetConfig};
use super::world::{Action3, Contact, REACH_TOP_M};
use crate::tactile::cotrain::Heads;
use crate::tactile::ppo::PolicyNet;
use parry3d::math::{Pose, Vec3};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Device, Tensor};

/// Metres to the network's units (decimetres, as the discriminator's).
const SCALE: f32 = 10.0;
/// Features per point: position, normal (the finger's axis), flag.
const FEATURES: usize = 7;

/// The explorer's PointNet++ and its number of actions (its `classes`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExplorerConfig {
    pub net: PointNetConfig,
}

impl ExplorerConfig {
    pub fn small() -> Self {
        ExplorerConfig { net: PointNetConfig { finger: true, ..PointNetConfig::small(Action3::COUNT as i64) } }
    }

    pub fn paper() -> Self {
        ExplorerConfig { net: PointNetConfig { finger: true, ..PointNetConfig::paper(Action3::COUNT as i64) } }
    }
}

impl Heads for ExplorerConfig {
    const MOVES: i64 = Action3::COUNT as i64;

    fn set_actions(&mut self, actions: i64) {
        self.net.classes = actions;
    }

    fn check(&self) -> anyhow::Result<()> {
        if !self.net.finger {
            anyhow::bail!("an explorer's PointNet++ takes the finger's point (finger: true)");
        }
        self.net.check()
    }
}

pub struct ExplorerNet {
    pub net: PointNet,
    pub config: ExplorerConfig,
    critic: nn::Linear,
}

impl ExplorerNet {
    pub fn new(config: &ExplorerConfig, seed: i64, device: Device) -> ExplorerNet {
        let net = PointNet::new(config.net.clone(), seed, device);
        let feature = *config.net.head.last().or(config.net.global.last()).unwrap_or(&1);
        let critic = nn::linear(net.vs.root() / "critic", feature, 1, Default::default());
        ExplorerNet { net, config: config.clone(), critic }
    }
}

impl PolicyNet for ExplorerNet {
    fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        // No dropout: PPO's ratios need the same network that acted.
        let h = self.net.features(obs, false);
        (self.net.out(&h), self.critic.forward(&h).squeeze_dim(-1))
    }

    fn var_store(&self) -> &nn::VarStore {
        &self.net.vs
    }

    fn var_store_mut(&mut self) -> &mut nn::VarStore {
        &mut self.net.vs
    }
}

/// The workspace's centre: over the area's centre, halfway up the reach.
fn centre() -> Vec3 {
    Vec3::new(0.0, 0.0, REACH_TOP_M / 2.0)
}

/// One episode's observation, `points` rows: the finger's point first (farthest-point sampling
/// starts there, so it is always a centroid), then the contacts spread over the rest, repeated in
/// order to fill it; no contact yet is the finger's point alone, repeated.
pub fn observation(contacts: &[Contact], finger: &Pose, points: usize) -> Vec<f32> {
    let c = centre();
    let tip = (finger.translation - c) * SCALE;
    let axis = finger.rotation * Vec3::Z;
    let mut out = Vec::with_capacity(points * FEATURES);
    out.extend([tip.x, tip.y, tip.z, axis.x, axis.y, axis.z, 1.0]);
    let rest = points.saturating_sub(1);
    for k in 0..rest {
        if contacts.is_empty() {
            out.extend([tip.x, tip.y, tip.z, axis.x, axis.y, axis.z, 1.0]);
            continue;
        }
        let i = if contacts.len() > rest { k * contacts.len() / rest } else { k % contacts.len() };
        let p = (contacts[i].point - c) * SCALE;
        let n = contacts[i].normal;
        out.extend([p.x, p.y, p.z, n.x, n.y, n.z, 0.0]);
    }
    out
}

/// A batch of observations as the network takes them, `[n, points, 7]`.
pub fn batch(observations: &[Vec<f32>], points: usize, device: Device) -> Tensor {
    let flat: Vec<f32> = observations.iter().flatten().copied().collect();
    Tensor::from_slice(&flat).view([observations.len() as i64, points as i64, FEATURES as i64]).to_device(device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Rot3;

    #[test]
    fn the_finger_comes_first_flagged_and_contacts_fill_the_rest_unflagged() {
        let finger = Pose::from_parts(Vec3::new(0.1, 0.0, 0.15), Rot3::IDENTITY);
        let contact = Contact { point: Vec3::new(0.0, 0.05, 0.15), normal: Vec3::X };
        let obs = observation(&[contact], &finger, 4);
        assert_eq!(obs.len(), 4 * FEATURES);
        // Decimetres from the workspace's centre; the finger's axis points up.
        assert_eq!(&obs[..7], &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
        for row in obs[7..].chunks(7) {
            assert_eq!(row, &[0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0]);
        }
        // Nothing felt yet: the finger alone, so the network still knows where it is.
        let alone = observation(&[], &finger, 3);
        assert!(alone.chunks(7).all(|r| r == &obs[..7]));
    }

    #[test]
    fn the_explorer_gives_one_distribution_and_value_per_observation() {
        let config = ExplorerConfig::small();
        let net = ExplorerNet::new(&config, 1, Device::Cpu);
        let finger = Pose::from_parts(Vec3::new(-0.15, -0.15, 0.1), Rot3::IDENTITY);
        let contacts: Vec<Contact> = (0..40)
            .map(|k| Contact { point: Vec3::new(0.01 * (k % 7) as f32, 0.013 * (k % 5) as f32, 0.1), normal: Vec3::Y })
            .collect();
        let points = config.net.points;
        let obs =
            batch(&[observation(&contacts, &finger, points), observation(&[], &finger, points)], points, Device::Cpu);
        let (logits, values) = net.forward(&obs);
        assert_eq!((logits.size(), values.size()), (vec![2, 12], vec![2]));
        // Its first policy is near uniform over the twelve actions.
        let p = logits.softmax(-1, tch::Kind::Float);
        let entropy = -(&p * p.log()).sum_dim_intlist(-1, false, tch::Kind::Float).min().double_value(&[]);
        assert!(entropy > 0.99 * (12f64).ln(), "entropy {entropy}");
        let (a, lp, v) = net.act(&obs, Some(&mut rand::SeedableRng::seed_from_u64(1)));
        assert!(a.iter().all(|x| (0..12).contains(x)) && lp.iter().all(|p| p.is_finite() && *p <= 0.0));
        assert_eq!(v.len(), 2);
    }
}
