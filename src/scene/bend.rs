//! A branch pushed aside by a person's hand: the branch turns about its base, and so does all
//! that grows from it (the branches that start on it, theirs in turn, and the leaves and apples
//! of them all). Pure geometry, shared by the simulation (which moves the bodies and the stems'
//! anchors), the cameras' static layer, the audit (where each apple hangs now, in place of where
//! it grew) and replays (which redo the logged turns).
//!
//! Scenes do not say which branch grows from which, so the topology is read from the geometry:
//! a branch grows from the branch whose axis passes nearest its base, if that is within the
//! other's radius and [`ATTACH_TOLERANCE_M`]; a leaf and an apple's stem belong to the branch
//! nearest them.

use glam::{DQuat, DVec3};

use super::layout::{Part, PartKind, Pose, capsule_between};
use super::tree::{distance_to_segment, stem_top};
use super::SceneGeometry;

/// How far beyond a branch's surface another branch's base may lie and still grow from it, m.
pub const ATTACH_TOLERANCE_M: f64 = 0.02;

/// A rigid motion, `p ↦ rotation · p + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Motion {
    rotation: DQuat,
    translation: DVec3,
}

impl Motion {
    const NONE: Motion = Motion { rotation: DQuat::IDENTITY, translation: DVec3::ZERO };

    fn point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// This motion followed by a turn of `rotation` about `pivot`.
    fn then_turn(&self, rotation: DQuat, pivot: DVec3) -> Motion {
        Motion { rotation: (rotation * self.rotation).normalize(), translation: rotation * (self.translation - pivot) + pivot }
    }
}

/// What grows from one branch, itself included, by scene index.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Beyond {
    pub branches: Vec<usize>,
    pub leaves: Vec<usize>,
    pub apples: Vec<usize>,
}

/// The tree as hands have bent it: each branch's, leaf's and apple stem's motion from where it
/// grew. A part nobody moved keeps its pose exactly.
#[derive(Clone, Debug)]
pub struct Bends {
    branches: Vec<Motion>,
    leaves: Vec<Motion>,
    apples: Vec<Motion>,
    beyond: Vec<Beyond>,
    /// Turns made so far: the static layer is rebuilt when this changes.
    pub turns: u64,
}

impl Bends {
    /// The tree as it grew, with its topology read from `geometry`.
    pub fn new(geometry: &SceneGeometry) -> Self {
        let branches = &geometry.branches;
        let nearest_branch = |p: DVec3| {
            branches.iter().enumerate().map(|(i, b)| (i, distance_to_segment(p, b.a, b.b))).min_by(|x, y| x.1.total_cmp(&y.1)).map(|(i, _)| i)
        };
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); branches.len()];
        for (j, branch) in branches.iter().enumerate() {
            let parent = branches
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != j)
                .map(|(i, b)| (i, distance_to_segment(branch.a, b.a, b.b) - b.radius))
                .filter(|(_, gap)| *gap <= ATTACH_TOLERANCE_M)
                .min_by(|x, y| x.1.total_cmp(&y.1));
            if let Some((i, _)) = parent {
                children[i].push(j);
            }
        }
        let mut leaves_of: Vec<Vec<usize>> = vec![Vec::new(); branches.len()];
        for (k, leaf) in geometry.leaves.iter().enumerate() {
            if let Some(i) = nearest_branch(leaf.center) {
                leaves_of[i].push(k);
            }
        }
        let mut apples_of: Vec<Vec<usize>> = vec![Vec::new(); branches.len()];
        for (k, apple) in geometry.apples.iter().enumerate() {
            if let Some(i) = nearest_branch(stem_top(apple)) {
                apples_of[i].push(k);
            }
        }
        let beyond = (0..branches.len())
            .map(|root| {
                let mut seen = vec![false; branches.len()];
                let mut stack = vec![root];
                let mut out = Beyond::default();
                while let Some(i) = stack.pop() {
                    if std::mem::replace(&mut seen[i], true) {
                        continue;
                    }
                    out.branches.push(i);
                    out.leaves.extend(&leaves_of[i]);
                    out.apples.extend(&apples_of[i]);
                    stack.extend(children[i].iter().rev());
                }
                out.branches.sort_unstable();
                out.leaves.sort_unstable();
                out.apples.sort_unstable();
                out
            })
            .collect();
        Bends {
            branches: vec![Motion::NONE; branches.len()],
            leaves: vec![Motion::NONE; geometry.leaves.len()],
            apples: vec![Motion::NONE; geometry.apples.len()],
            beyond,
            turns: 0,
        }
    }

    /// What grows from `branch`, itself included; `None` if there is no such branch.
    pub fn beyond(&self, branch: usize) -> Option<&Beyond> {
        self.beyond.get(branch)
    }

    /// Where `branch`'s base is now.
    pub fn base(&self, geometry: &SceneGeometry, branch: usize) -> Option<DVec3> {
        Some(self.branches.get(branch)?.point(geometry.branches[branch].a))
    }

    /// Turns `branch` and all that grows from it by `rotation` about the branch's base, and
    /// returns what moved; `None` if there is no such branch.
    pub fn turn(&mut self, geometry: &SceneGeometry, branch: usize, rotation: DQuat) -> Option<&Beyond> {
        let pivot = self.base(geometry, branch)?;
        let rotation = rotation.normalize();
        let beyond = &self.beyond[branch];
        for &i in &beyond.branches {
            self.branches[i] = self.branches[i].then_turn(rotation, pivot);
        }
        for &i in &beyond.leaves {
            self.leaves[i] = self.leaves[i].then_turn(rotation, pivot);
        }
        for &i in &beyond.apples {
            self.apples[i] = self.apples[i].then_turn(rotation, pivot);
        }
        self.turns += 1;
        Some(beyond)
    }

    /// A branch's or a leaf's pose now, from its pose as it grew (as `layout::world_parts` gives
    /// it); any other part's pose unchanged.
    pub fn pose(&self, kind: PartKind, grown: Pose) -> Pose {
        let motion = match kind {
            PartKind::Branch(i) => self.branches.get(i),
            PartKind::Leaf(i) => self.leaves.get(i),
            _ => None,
        };
        match motion {
            Some(m) if *m != Motion::NONE => Pose { translation: m.point(grown.translation), rotation: (m.rotation * grown.rotation).normalize() },
            _ => grown,
        }
    }

    /// `part` (as `layout::world_parts` gives it, where it grew) where it is now.
    pub fn bent(&self, part: &Part) -> Part {
        Part { pose: self.pose(part.kind, part.pose), ..part.clone() }
    }

    /// The tree as it grew again, its topology kept: no turn made.
    pub fn straighten(&mut self) {
        for m in self.branches.iter_mut().chain(&mut self.leaves).chain(&mut self.apples) {
            *m = Motion::NONE;
        }
        self.turns = 0;
    }

    /// A point carried with apple `apple`'s stem: its stem's top, or the apple's centre while it
    /// hangs from it.
    pub fn with_stem(&self, apple: usize, grown: DVec3) -> DVec3 {
        match self.apples.get(apple) {
            Some(m) if *m != Motion::NONE => m.point(grown),
            _ => grown,
        }
    }

    /// Where apple `apple` hangs now, if it is still on its stem: where it grew, carried along
    /// with its branch.
    pub fn hangs_at(&self, geometry: &SceneGeometry, apple: usize) -> DVec3 {
        self.with_stem(apple, geometry.apples[apple].position)
    }

    /// Branch `branch`'s axis now, base to tip.
    pub fn axis(&self, geometry: &SceneGeometry, branch: usize) -> Option<(DVec3, DVec3)> {
        let m = self.branches.get(branch)?;
        let b = &geometry.branches[branch];
        Some((m.point(b.a), m.point(b.b)))
    }
}

/// A branch's pose as it grew (the capsule between its ends).
pub fn grown_branch_pose(geometry: &SceneGeometry, branch: usize) -> Pose {
    let b = &geometry.branches[branch];
    capsule_between(b.a, b.b, b.radius).1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{AppleSpec, BranchSpec, LeafSpec};

    /// A trunk with a limb from its middle, a twig from the limb's tip, and a second limb; a
    /// leaf and an apple on the twig, a leaf on the trunk.
    fn tree() -> SceneGeometry {
        let branch = |a: [f64; 3], b: [f64; 3], radius| BranchSpec { a: DVec3::from_array(a), b: DVec3::from_array(b), radius };
        SceneGeometry {
            branches: vec![
                branch([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.05),
                branch([0.04, 0.0, 0.5], [0.5, 0.0, 0.6], 0.03),
                branch([0.5, 0.0, 0.6], [0.7, 0.0, 0.9], 0.01),
                branch([-0.04, 0.0, 0.7], [-0.5, 0.0, 0.8], 0.03),
            ],
            leaves: vec![
                LeafSpec { center: DVec3::new(0.62, 0.02, 0.78), normal: DVec3::Z, size: 0.05 },
                LeafSpec { center: DVec3::new(0.0, 0.07, 0.2), normal: DVec3::X, size: 0.05 },
            ],
            apples: vec![AppleSpec { label: None, position: DVec3::new(0.6, 0.0, 0.69), radius: 0.04 }],
        }
    }

    #[test]
    fn what_grows_from_a_branch_is_read_from_where_branches_start() {
        let bends = Bends::new(&tree());
        assert_eq!(bends.beyond(0).unwrap(), &Beyond { branches: vec![0, 1, 2, 3], leaves: vec![0, 1], apples: vec![0] });
        assert_eq!(bends.beyond(1).unwrap(), &Beyond { branches: vec![1, 2], leaves: vec![0], apples: vec![0] });
        assert_eq!(bends.beyond(2).unwrap(), &Beyond { branches: vec![2], leaves: vec![0], apples: vec![0] });
        assert_eq!(bends.beyond(3).unwrap(), &Beyond { branches: vec![3], leaves: vec![], apples: vec![] });
        assert!(bends.beyond(4).is_none());
    }

    #[test]
    fn a_turn_moves_the_branch_and_what_grows_from_it_about_its_base_and_nothing_else() {
        let geometry = tree();
        let mut bends = Bends::new(&geometry);
        let before_trunk = grown_branch_pose(&geometry, 0);
        let quarter = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
        bends.turn(&geometry, 1, quarter).unwrap();
        assert_eq!(bends.turns, 1);
        // The limb's base stays; its tip turns a quarter about the y axis through the base.
        let (a, b) = bends.axis(&geometry, 1).unwrap();
        assert!(a.distance(geometry.branches[1].a) < 1e-12);
        let expected_tip = geometry.branches[1].a + quarter * (geometry.branches[1].b - geometry.branches[1].a);
        assert!(b.distance(expected_tip) < 1e-12, "{b} against {expected_tip}");
        // The twig goes with it, still starting at the limb's tip; so does the apple's stem.
        assert!(bends.axis(&geometry, 2).unwrap().0.distance(b) < 1e-12);
        let apple = geometry.apples[0].position;
        assert!(bends.hangs_at(&geometry, 0).distance(geometry.branches[1].a + quarter * (apple - geometry.branches[1].a)) < 1e-12);
        // The trunk, the other limb and the trunk's leaf keep their poses exactly.
        assert_eq!(bends.pose(PartKind::Branch(0), before_trunk), before_trunk);
        assert_eq!(bends.axis(&geometry, 3).unwrap(), (geometry.branches[3].a, geometry.branches[3].b));
        let leaf = Pose { translation: geometry.leaves[1].center, rotation: DQuat::IDENTITY };
        assert_eq!(bends.pose(PartKind::Leaf(1), leaf), leaf);
        // The twig's leaf turned with it, and its blade too.
        let moved = bends.pose(PartKind::Leaf(0), Pose { translation: geometry.leaves[0].center, rotation: DQuat::IDENTITY });
        assert!(moved.rotation.angle_between(quarter) < 1e-9);
    }

    #[test]
    fn turns_compose_and_turns_back_in_reverse_order_restore_the_tree() {
        let geometry = tree();
        let mut bends = Bends::new(&geometry);
        let a = DQuat::from_rotation_x(0.3);
        let b = DQuat::from_rotation_z(-0.2);
        bends.turn(&geometry, 2, a).unwrap();
        bends.turn(&geometry, 1, b).unwrap();
        // The twig's base moved with the limb's turn.
        let tip = geometry.branches[1].a + b * (geometry.branches[1].b - geometry.branches[1].a);
        assert!(bends.base(&geometry, 2).unwrap().distance(tip) < 1e-12);
        bends.turn(&geometry, 1, b.inverse()).unwrap();
        bends.turn(&geometry, 2, a.inverse()).unwrap();
        let mut straightened = bends.clone();
        straightened.turn(&geometry, 0, a).unwrap();
        straightened.straighten();
        assert_eq!((straightened.turns, straightened.axis(&geometry, 3)), (0, Some((geometry.branches[3].a, geometry.branches[3].b))));
        for i in 0..4 {
            let (p, q) = bends.axis(&geometry, i).unwrap();
            assert!(p.distance(geometry.branches[i].a) < 1e-12 && q.distance(geometry.branches[i].b) < 1e-12, "branch {i}");
        }
        assert!(bends.hangs_at(&geometry, 0).distance(geometry.apples[0].position) < 1e-12);
    }

    #[test]
    fn a_turn_of_no_branch_is_refused() {
        let geometry = tree();
        let mut bends = Bends::new(&geometry);
        assert!(bends.turn(&geometry, 9, DQuat::from_rotation_x(0.1)).is_none());
        assert_eq!(bends.turns, 0);
    }
}
