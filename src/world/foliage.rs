//! Leaves that yield, in the simulation: after the arms move in a tick, every leaf their links
//! push swings out of the way about its petiole ([`scene::foliage`](crate::scene::foliage)), and
//! swung leaves spring back. The leaves have no colliders (`world`'s spawning says why): the cameras see
//! them where they are through a refitted layer, the viewer through their transforms; a leaf
//! held at its swing limit is one a link goes through, counted as a push `at_limit`.

use bevy::prelude::*;

use super::WorldPart;
use super::hand::TreeBends;
use crate::robot::Arm;
use crate::robot::kinematics::link_balls;
use crate::scene::foliage::{Foliage, Push};
use crate::scene::layout::{PartKind, Pose};
use crate::sim::{CurrentScene, SimClock, SimSettings, SimSystems};

pub(crate) fn plugin(app: &mut App) {
    let scene = app.world().resource::<CurrentScene>().0.clone();
    app.insert_resource(LeafSwings { foliage: Foliage::new(&scene.geometry), changed: Vec::new(), pushes: Vec::new(), version: 0, entities: Vec::new(), arm_balls: Vec::new() })
        .add_systems(FixedUpdate, swing_leaves.after(SimSystems::Act).before(SimSystems::Physics));
}

/// The leaves' swings, what changed in the last tick, and every push so far.
#[derive(Resource, Debug)]
pub struct LeafSwings {
    pub foliage: Foliage,
    /// Leaves whose swing changed in the last tick, in index order.
    pub changed: Vec<usize>,
    /// Every push, with its tick, in order.
    pub pushes: Vec<(u64, Push)>,
    /// Counts the ticks in which some leaf's swing changed: what the cameras' layer of leaves
    /// was refitted for.
    pub version: u64,
    /// Each leaf's entity, by scene index (found at the first tick).
    entities: Vec<Entity>,
    /// Each arm's joints when its links' balls (world) were last worked out, and the balls.
    arm_balls: Vec<(crate::scene::ArmRole, Vec<f64>, Vec<(glam::DVec3, f64)>)>,
}

impl LeafSwings {
    /// Leaf `leaf`'s pose now: where it hangs (the tree as hands have bent it), swung.
    pub fn pose(&self, tree: &TreeBends, leaf: usize) -> Option<Pose> {
        tree.pose_now(PartKind::Leaf(leaf)).map(|rest| self.foliage.pose(leaf, rest))
    }
}

/// Swings the leaves the arms' links push this tick and springs the others back, then moves
/// those that changed (transform and global transform, which the viewer draws; the cameras
/// refit their layer from [`LeafSwings`]).
pub(crate) fn swing_leaves(world: &mut World) {
    let dt = world.resource::<SimSettings>().timestep_s;
    let tick = world.resource::<SimClock>().tick;
    let started = std::time::Instant::now();
    // The links' balls, worked out again only for an arm that moved.
    let known = std::mem::take(&mut world.resource_mut::<LeafSwings>().arm_balls);
    let mut arm_balls: Vec<(crate::scene::ArmRole, Vec<f64>, Vec<(glam::DVec3, f64)>)> = world
        .query::<&Arm>()
        .iter(world)
        .map(|a| match known.iter().find(|(role, q, _)| *role == a.role && *q == a.q) {
            Some(same) => same.clone(),
            None => (a.role, a.q.clone(), link_balls(&a.model, &a.q, &[]).into_iter().map(|(c, r)| (a.world_from_base.transform_point3(c), r)).collect()),
        })
        .collect();
    arm_balls.sort_by(|a, b| a.0.cmp(&b.0));
    world.resource_mut::<LeafSwings>().arm_balls = arm_balls;
    let balls: Vec<(glam::DVec3, f64)> = world.resource::<LeafSwings>().arm_balls.iter().flat_map(|(_, _, b)| b.iter().copied()).collect();
    if world.resource::<LeafSwings>().entities.is_empty() {
        let mut leaves: Vec<(usize, Entity)> = world.query::<(Entity, &WorldPart)>().iter(world).filter_map(|(e, p)| match p.kind {
            PartKind::Leaf(i) => Some((i, e)),
            _ => None,
        }).collect();
        leaves.sort_by_key(|(i, _)| *i);
        world.resource_mut::<LeafSwings>().entities = leaves.into_iter().map(|(_, e)| e).collect();
    }
    let poses: Vec<(Entity, Pose)> = world.resource_scope(|world, mut swings: Mut<LeafSwings>| {
        let tree = world.resource::<TreeBends>();
        let rest = |i: usize| tree.pose_now(PartKind::Leaf(i)).expect("every leaf grew somewhere");
        let (changed, pushes) = swings.foliage.step(rest, tree.bends.turns, &balls, dt);
        swings.pushes.extend(pushes.into_iter().map(|p| (tick, p)));
        if !changed.is_empty() {
            swings.version += 1;
        }
        let poses = changed.iter().filter_map(|&i| Some((*swings.entities.get(i)?, swings.foliage.pose(i, rest(i))))).collect();
        swings.changed = changed;
        poses
    });
    for (entity, pose) in poses {
        if let Some(mut e) = world.get_entity_mut(entity).ok() {
            let transform = super::pose_to_transform(pose);
            if let Some(mut t) = e.get_mut::<Transform>() {
                *t = transform;
            }
            if let Some(mut g) = e.get_mut::<GlobalTransform>() {
                *g = GlobalTransform::from(transform);
            }
        }
    }
    if let Some(mut split) = world.get_resource_mut::<crate::sim::TimeSplit>() {
        split.leaves_s += started.elapsed().as_secs_f64();
    }
}
