//! The `oracle` strategy's free space: the world's true colliders, tested exactly. It is the
//! evidence no camera has (every primitive, occluded or not, at its true place), so a plan on it
//! is an upper bound for plans made from images: the gap between `hpirc` and `oracle` is the
//! cost of seeing the tree only through S's and G's cameras. Pure: no Bevy.
//!
//! HPIRC's search ([`Search`](super::hpirc::Search), [`TcpSpace`]) runs on it unchanged: only
//! the answer to "is this ball free?" differs.

use glam::DVec3;

use super::hpirc::BallFree;
use crate::sensing::raycast::RayScene;

/// A ball is free when it overlaps no primitive of `scene` but those `skip` names (the apple
/// being grasped: its own surface does not block its grasp; G's pedestal, for G's base).
#[derive(Clone, Copy)]
pub struct TrueColliders<'a> {
    pub scene: &'a RayScene,
    pub skip: &'a dyn Fn(u32) -> bool,
}

impl TrueColliders<'_> {
    /// The primitive the ball overlaps, if any.
    pub fn overlapping(&self, center: DVec3, radius: f64) -> Option<u32> {
        self.scene.overlapping_ball(center.as_vec3(), radius as f32, self.skip)
    }
}

impl BallFree for TrueColliders<'_> {
    fn ball_free(&self, center: DVec3, radius: f64) -> bool {
        self.overlapping(center, radius).is_none()
    }
}

#[cfg(test)]
mod tests {
    use glam::{DMat3, Mat3, Vec3};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::planning::hpirc::{GraspShell, Goal, HandBalls, HandRotation, NoPath, Root, Search, TcpSpace, Volume};
    use crate::planning::rrt::Params;
    use crate::sensing::raycast::Shape;

    /// A wall across x = 0.5 (y, z in 0..1), with a square window of side `window` at its middle
    /// (none if 0).
    fn wall(window: f32) -> RayScene {
        let (w, t) = (window / 2.0, 0.01);
        let slab = |y0: f32, y1: f32, z0: f32, z1: f32| Shape::Cuboid {
            center: Vec3::new(0.5, (y0 + y1) / 2.0, (z0 + z1) / 2.0),
            rotation: Mat3::IDENTITY,
            half_extents: Vec3::new(t, (y1 - y0) / 2.0, (z1 - z0) / 2.0),
        };
        let shapes = if window == 0.0 {
            vec![slab(0.0, 1.0, 0.0, 1.0)]
        } else {
            vec![slab(0.0, 0.5 - w, 0.0, 1.0), slab(0.5 + w, 1.0, 0.0, 1.0), slab(0.5 - w, 0.5 + w, 0.0, 0.5 - w), slab(0.5 - w, 0.5 + w, 0.5 + w, 1.0)]
        };
        RayScene::new(&shapes)
    }

    fn hand() -> HandBalls {
        HandBalls { balls: vec![(DVec3::ZERO, 0.03), (DVec3::new(0.0, 0.0, -0.04), 0.03)] }
    }

    fn solve<'a>(scene: &'a RayScene, hand: &'a HandBalls, iterations: usize, seed: u64) -> (Result<Vec<DVec3>, NoPath>, TcpSpace<'a, TrueColliders<'a>>) {
        let space = TcpSpace {
            view: TrueColliders { scene, skip: &|_| false },
            shell: GraspShell { center: DVec3::splat(0.5), r_min: 0.0, r_max: 10.0 },
            volume: Volume { min: DVec3::ZERO, max: DVec3::ONE },
            hand,
            rotation: HandRotation::fixed(DMat3::IDENTITY),
            step: 0.01,
        };
        let mut search = Search::default();
        let roots = [Root { node: 0, position: DVec3::new(0.1, 0.5, 0.5), rotation: DMat3::IDENTITY }];
        let goal = Goal { rotation: DMat3::IDENTITY, pregrasp: DVec3::new(0.9, 0.5, 0.5) };
        let params = Params { epsilon: 0.05, max_iterations: iterations };
        let found = search.grow_in(&space, Some(goal), &roots, params, &mut ChaCha8Rng::seed_from_u64(seed));
        (found.map(|f| f.waypoints.iter().map(|w| w.0).collect()), space)
    }

    #[test]
    fn finds_the_window_and_every_edge_is_exactly_free() {
        let (scene, hand) = (wall(0.2), hand());
        for seed in 0..10 {
            let (found, space) = solve(&scene, &hand, 3_000, seed);
            let path = found.unwrap_or_else(|e| panic!("seed {seed}: {e:?}"));
            // From the root, on the wall's near side, to the goal on its far side.
            assert_eq!((path.first(), path.last()), (Some(&DVec3::new(0.1, 0.5, 0.5)), Some(&DVec3::new(0.9, 0.5, 0.5))), "seed {seed}");
            for w in path.windows(2) {
                assert!(space.hand_free_along(w[0], w[1]), "seed {seed}: edge {:?} → {:?}", w[0], w[1]);
                // Finer than the planner's step: the ball cover clears the wall all along.
                assert!(TcpSpace { step: 0.001, ..space }.hand_free_along(w[0], w[1]));
            }
        }
    }

    #[test]
    fn a_window_narrower_than_the_hand_or_none_fails_within_its_budget() {
        let hand = hand();
        for scene in [wall(0.05), wall(0.0)] {
            let (found, _) = solve(&scene, &hand, 500, 1);
            assert_eq!(found, Err(NoPath::BudgetExhausted));
        }
    }

    #[test]
    fn the_skipped_primitive_does_not_block() {
        let scene = RayScene::new(&[Shape::Sphere { center: Vec3::ZERO, radius: 0.04 }]);
        assert!(!TrueColliders { scene: &scene, skip: &|_| false }.ball_free(DVec3::new(0.05, 0.0, 0.0), 0.02));
        assert!(TrueColliders { scene: &scene, skip: &|id| id == 0 }.ball_free(DVec3::new(0.05, 0.0, 0.0), 0.02));
    }
}
