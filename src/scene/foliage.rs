//! Leaves that yield. Each leaf hangs from its twig by its petiole: a hinge at the base of its
//! blade, the end of its length nearer the branch it grows on. An arm link that pushes the blade swings it about the
//! hinge, by the least turn that takes the blade out of the link, up to [`MAX_SWING_RAD`] from
//! where it hangs; when the link has gone it springs back, its swing decaying with the time
//! constant [`SPRING_BACK_S`]. Pure and deterministic: the same links in the same ticks give the
//! same swings, bit for bit.
//!
//! The blade is taken as the capsule round the segment from its hinge through its centre to
//! its far edge, as wide as the blade's half width: a little more than the blade, so that a
//! leaf swung clear of a link's balls is clear of the link.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::{DQuat, DVec3};

use super::layout::{LEAF_ASPECT, LEAF_THICKNESS, Pose};
use super::tree::distance_to_segment;
use super::SceneGeometry;

/// The most a leaf swings from where it hangs: past it, the leaf stays there and the link goes
/// through it (the arm's links are kinematic), which the physics reports as a leaf contact.
pub const MAX_SWING_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;
/// A swung leaf's swing decays as exp(−t / SPRING_BACK_S) once nothing pushes it.
pub const SPRING_BACK_S: f64 = 0.3;
/// A swing smaller than this (about half a degree) snaps back to rest, radians.
const AT_REST_RAD: f64 = 0.01;
/// Side of the cells leaves are bucketed in (by their hinges) to find those near a link, metres.
const CELL_M: f64 = 0.2;
/// Passes over the balls near a leaf in one tick: a leaf pushed out of one ball into another is
/// pushed again.
const PASSES: usize = 3;

/// One leaf's hinge and blade, in the leaf's own frame (as `layout::world_parts` poses it).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Blade {
    /// The hinge, in the leaf's frame.
    hinge: DVec3,
    /// From the hinge to the far edge, through the centre, metres.
    length: f64,
    /// The capsule's radius round that segment.
    half_width: f64,
}

/// A leaf pushed in a tick: its swing from where it hangs after the push, and whether it had
/// reached [`MAX_SWING_RAD`] (the link then goes through it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Push {
    pub leaf: usize,
    pub swing_rad: f64,
    pub at_limit: bool,
}

/// Every leaf's blade and its swing now.
#[derive(Clone, Debug)]
pub struct Foliage {
    blades: Vec<Blade>,
    /// Each leaf's turn about its hinge (world frame), after its pose at rest.
    swings: Vec<DQuat>,
    /// Leaves by the cell of their hinge at rest, each leaf's hinge (world), and the version of
    /// the rest poses they were found from.
    cells: HashMap<u64, Vec<usize>, BuildHasherDefault<CellHasher>>,
    hinges: Vec<DVec3>,
    /// The box round every hinge, grown by `reach`: a ball outside it reaches no leaf.
    bounds: (DVec3, DVec3),
    bucketed: u64,
    reach: f64,
}

impl Foliage {
    /// The scene's leaves, all at rest: each hinged at the end of its blade's length nearer the
    /// branch it grows on.
    pub fn new(geometry: &SceneGeometry) -> Self {
        let blades: Vec<Blade> = geometry
            .leaves
            .iter()
            .map(|leaf| {
                let rotation = DQuat::from_rotation_arc(DVec3::Z, leaf.normal.normalize());
                let (hx, hy) = (leaf.size / 2.0, leaf.size * LEAF_ASPECT / 2.0);
                // The petiole is at the blade's base: the end of its length nearer the twig.
                let toward_twig = geometry
                    .branches
                    .iter()
                    .map(|b| {
                        let t = ((leaf.center - b.a).dot(b.b - b.a) / (b.b - b.a).length_squared().max(1e-18)).clamp(0.0, 1.0);
                        (distance_to_segment(leaf.center, b.a, b.b), b.a.lerp(b.b, t))
                    })
                    .min_by(|x, y| x.0.total_cmp(&y.0))
                    .map_or(-1.0, |(_, p)| (rotation.inverse() * (p - leaf.center)).x);
                let hinge = DVec3::new(if toward_twig > 0.0 { hx } else { -hx }, 0.0, 0.0);
                let (length, half_width) = (leaf.size, hy + LEAF_THICKNESS / 2.0);
                Blade { hinge, length, half_width }
            })
            .collect();
        let reach = blades.iter().map(|b| b.length + b.half_width).fold(0.0, f64::max);
        Foliage { swings: vec![DQuat::IDENTITY; blades.len()], hinges: vec![DVec3::ZERO; blades.len()], blades, cells: HashMap::default(), bounds: (DVec3::ZERO, DVec3::ZERO), bucketed: u64::MAX, reach }
    }

    /// Leaf `leaf`'s turn about its hinge from where it hangs, radians.
    pub fn swing_rad(&self, leaf: usize) -> f64 {
        angle(self.swings[leaf])
    }

    /// Leaf `leaf`'s turn about its hinge from where it hangs.
    pub fn swing(&self, leaf: usize) -> DQuat {
        self.swings[leaf]
    }

    /// The leaves swung now, in index order.
    pub fn swung(&self) -> impl Iterator<Item = usize> + '_ {
        self.swings.iter().enumerate().filter(|(_, s)| **s != DQuat::IDENTITY).map(|(i, _)| i)
    }

    /// Leaf `leaf`'s pose now, from its pose at rest.
    pub fn pose(&self, leaf: usize, rest: Pose) -> Pose {
        self.swung_pose(leaf, rest, self.swings[leaf])
    }

    /// Leaf `leaf`'s pose turned by `swing` about its hinge from its pose at rest (a recording's
    /// swing, in playback).
    pub fn swung_pose(&self, leaf: usize, rest: Pose, swing: DQuat) -> Pose {
        if swing == DQuat::IDENTITY {
            return rest;
        }
        let hinge = rest.translation + rest.rotation * self.blades[leaf].hinge;
        Pose { translation: hinge + swing * (rest.translation - hinge), rotation: (swing * rest.rotation).normalize() }
    }

    /// One tick of `dt` seconds: every swung leaf springs back towards rest, then every leaf
    /// that a ball of `balls` (world centre, radius: the arms' links) overlaps swings out of it.
    /// `rest` gives each leaf's pose at rest (the tree as hands have bent it), and `rest_version`
    /// changes whenever those poses do. Returns the leaves that changed (sprang back or were
    /// pushed), in index order, and the pushes.
    pub fn step(&mut self, rest: impl Fn(usize) -> Pose, rest_version: u64, balls: &[(DVec3, f64)], dt: f64) -> (Vec<usize>, Vec<Push>) {
        if self.bucketed != rest_version {
            self.bucket(&rest);
            self.bucketed = rest_version;
        }
        let mut changed = Vec::new();
        let back = 1.0 - (-dt / SPRING_BACK_S).exp();
        for (i, swing) in self.swings.iter_mut().enumerate() {
            if *swing != DQuat::IDENTITY {
                *swing = if angle(*swing) < AT_REST_RAD { DQuat::IDENTITY } else { swing.slerp(DQuat::IDENTITY, back).normalize() };
                changed.push(i);
            }
        }
        // (leaf, ball) pairs whose ball reaches the leaf's blade wherever it swings.
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for (k, &(c, r)) in balls.iter().enumerate() {
            if (c + r).cmplt(self.bounds.0).any() || (c - r).cmpgt(self.bounds.1).any() {
                continue;
            }
            let span = r + self.reach;
            let (lo, hi) = (cell(c - DVec3::splat(span)), cell(c + DVec3::splat(span)));
            for x in lo.0..=hi.0 {
                for y in lo.1..=hi.1 {
                    for z in lo.2..=hi.2 {
                        for &leaf in self.cells.get(&key((x, y, z))).into_iter().flatten() {
                            let blade = self.blades[leaf];
                            if self.hinges[leaf].distance(c) <= r + blade.length + blade.half_width {
                                pairs.push((leaf, k));
                            }
                        }
                    }
                }
            }
        }
        pairs.sort_unstable();
        let mut pushes = Vec::new();
        for group in pairs.chunk_by(|a, b| a.0 == b.0) {
            let leaf = group[0].0;
            let near: Vec<(DVec3, f64)> = group.iter().map(|&(_, k)| balls[k]).collect();
            let pose = rest(leaf);
            let blade = self.blades[leaf];
            let hinge = self.hinges[leaf];
            let along = (pose.translation - hinge).normalize_or(pose.rotation * DVec3::X);
            let mut swing = self.swings[leaf];
            let (mut pushed, mut at_limit) = (false, false);
            for _ in 0..PASSES {
                for &(c, r) in &near {
                    let direction = swing * along;
                    if let Some(turn) = out_of_ball(hinge, direction, blade.length, c, r + blade.half_width) {
                        swing = (turn * swing).normalize();
                        pushed = true;
                    } else if c.distance(hinge) <= r + blade.half_width {
                        at_limit = true;
                    }
                }
            }
            if pushed && angle(swing) > MAX_SWING_RAD {
                swing = DQuat::IDENTITY.slerp(swing, MAX_SWING_RAD / angle(swing)).normalize();
                at_limit = true;
            }
            if pushed || at_limit {
                if swing != self.swings[leaf] {
                    changed.push(leaf);
                }
                self.swings[leaf] = swing;
                pushes.push(Push { leaf, swing_rad: angle(swing), at_limit });
            }
        }
        changed.sort_unstable();
        changed.dedup();
        (changed, pushes)
    }

    fn bucket(&mut self, rest: &impl Fn(usize) -> Pose) {
        self.cells.clear();
        for (i, blade) in self.blades.iter().enumerate() {
            let pose = rest(i);
            self.hinges[i] = pose.translation + pose.rotation * blade.hinge;
            self.cells.entry(key(cell(self.hinges[i]))).or_default().push(i);
        }
        let (lo, hi) = self.hinges.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &h| (lo.min(h), hi.max(h)));
        self.bounds = (lo - self.reach, hi + self.reach);
    }
}

/// A cell's key: its three coordinates, 21 bits each.
fn cell(p: DVec3) -> (i64, i64, i64) {
    let c = (p / CELL_M).floor();
    (c.x as i64, c.y as i64, c.z as i64)
}

fn key((x, y, z): (i64, i64, i64)) -> u64 {
    let bits = |v: i64| (v as u64) & 0x1F_FFFF;
    bits(x) | bits(y) << 21 | bits(z) << 42
}

/// Hashes a cell's key with one multiplication (SipHash's care for hostile keys is not needed
/// for cell coordinates, and it was a tenth of a tick).
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0100_0000_01B3);
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (v ^ (v >> 29)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// The angle of a rotation, radians (0 to π).
fn angle(q: DQuat) -> f64 {
    2.0 * q.w.abs().min(1.0).acos()
}

/// The least turn about `hinge` that takes the segment from `hinge` along the unit `direction`
/// for `length` out of the ball (centre `c`, radius `rho`), if the segment is in it; `None`
/// when it is not, or when the ball holds the hinge (no turn can take the segment out).
fn out_of_ball(hinge: DVec3, direction: DVec3, length: f64, c: DVec3, rho: f64) -> Option<DQuat> {
    let v = c - hinge;
    let d = v.length();
    let along = v.dot(direction).clamp(0.0, length);
    if (hinge + direction * along).distance(c) >= rho || d <= rho {
        return None;
    }
    // The least angle from v at which the segment clears the ball: tangent to it if the
    // tangent point lies on the segment, else with its far end on the ball.
    let tangent = (d * d - rho * rho).sqrt();
    let least = if tangent <= length { (rho / d).asin() } else { ((length * length + d * d - rho * rho) / (2.0 * length * d)).clamp(-1.0, 1.0).acos() };
    let axis = v.cross(direction);
    let axis = if axis.length_squared() > 1e-18 { axis.normalize() } else { v.any_orthonormal_vector() };
    let target = DQuat::from_axis_angle(axis, least) * (v / d);
    Some(DQuat::from_rotation_arc(direction, target))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{BranchSpec, LeafSpec};

    /// A twig along y at z = 1, and one leaf lying flat beside it, its centre 5 cm out along +x
    /// (its length along x): hinged at x = 0.02, its tip at x = 0.08.
    fn one_leaf() -> (SceneGeometry, Pose) {
        let geometry = SceneGeometry {
            branches: vec![BranchSpec { a: DVec3::new(0.0, -0.5, 1.0), b: DVec3::new(0.0, 0.5, 1.0), radius: 0.005 }],
            leaves: vec![LeafSpec { center: DVec3::new(0.05, 0.0, 1.0), normal: DVec3::Z, size: 0.06 }],
            apples: vec![],
        };
        let leaf = &geometry.leaves[0];
        let rest = Pose { translation: leaf.center, rotation: DQuat::from_rotation_arc(DVec3::Z, leaf.normal) };
        (geometry, rest)
    }

    #[test]
    fn the_hinge_is_the_blade_base_nearer_the_twig() {
        let (geometry, rest) = one_leaf();
        let foliage = Foliage::new(&geometry);
        let hinge = rest.translation + rest.rotation * foliage.blades[0].hinge;
        assert!((hinge - DVec3::new(0.02, 0.0, 1.0)).length() < 1e-9, "{hinge}");
    }

    /// A ball coming down onto the leaf's far half swings it down, out of the ball, about its
    /// hinge; when the ball has gone the leaf springs back to rest, and the same pushes give
    /// the same swings.
    #[test]
    fn a_pushed_leaf_swings_clear_and_springs_back() {
        let (geometry, rest) = one_leaf();
        let mut foliage = Foliage::new(&geometry);
        let ball = (DVec3::new(0.06, 0.0, 1.02), 0.015);
        let (changed, pushes) = foliage.step(|_| rest, 0, &[ball], 1.0 / 60.0);
        assert_eq!(changed, vec![0]);
        assert_eq!(pushes.len(), 1);
        assert!(pushes[0].swing_rad > 0.3 && !pushes[0].at_limit, "{pushes:?}");
        // The blade's capsule now clears the ball, its hinge where it was.
        let pose = foliage.pose(0, rest);
        let blade = foliage.blades[0];
        let hinge = pose.translation + pose.rotation * blade.hinge;
        let tip = hinge + (pose.translation - hinge) * 2.0;
        assert!(distance_to_segment(ball.0, hinge, tip) >= ball.1 + blade.half_width - 1e-9);
        assert!(pose.translation.z < rest.translation.z, "swung down, away from the ball above");
        assert!((hinge - DVec3::new(0.02, 0.0, 1.0)).length() < 1e-9);
        // With the ball gone, it springs back: after 3 s (10 time constants) it is at rest.
        for _ in 0..180 {
            foliage.step(|_| rest, 0, &[], 1.0 / 60.0);
        }
        assert_eq!(foliage.swing_rad(0), 0.0);
        assert_eq!(foliage.swung().count(), 0);
        // Bit for bit the same the second time.
        let mut again = Foliage::new(&geometry);
        assert_eq!(again.step(|_| rest, 0, &[ball], 1.0 / 60.0).1, pushes);
    }

    /// A ball that would take more than the limit holds the leaf at the limit, and says so; a
    /// ball round the hinge cannot push it at all; a ball far off touches nothing.
    #[test]
    fn a_leaf_swings_no_further_than_its_limit() {
        let (geometry, rest) = one_leaf();
        let half_width = Foliage::new(&geometry).blades[0].half_width;
        // On the blade's axis, 5 cm from the hinge, reaching to within half a millimetre of it:
        // clearing it takes a turn of asin(0.99) = 82°.
        let mut foliage = Foliage::new(&geometry);
        let (_, pushes) = foliage.step(|_| rest, 0, &[(DVec3::new(0.07, 0.0, 1.0), 0.0495 - half_width)], 1.0 / 60.0);
        assert!(pushes[0].at_limit && (pushes[0].swing_rad - MAX_SWING_RAD).abs() < 1e-9, "{pushes:?}");
        let mut foliage = Foliage::new(&geometry);
        let (changed, pushes) = foliage.step(|_| rest, 0, &[(DVec3::new(0.02, 0.0, 1.0), 0.01)], 1.0 / 60.0);
        assert!(changed.is_empty() && pushes.len() == 1 && pushes[0].at_limit && pushes[0].swing_rad == 0.0, "{pushes:?}");
        let mut foliage = Foliage::new(&geometry);
        assert_eq!(foliage.step(|_| rest, 0, &[(DVec3::new(0.5, 0.5, 0.5), 0.05)], 1.0 / 60.0), (vec![], vec![]));
    }
}
