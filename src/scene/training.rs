//! Trees as growers train them for high-density orchards: the fruiting wall and the tall spindle
//! (README, "Tree kinds", with the figures' sources).
//!
//! Both have a central leader and laterals; they differ in how the laterals are laid out:
//! - **fruiting wall**: tiers of laterals along the row, both ways from the leader, each headed
//!   about halfway to the next tree, the canopy hedged to `crown_depth` across the row;
//! - **tall spindle**: short, weak laterals in a spiral all round the leader, each under half its
//!   diameter, longest at the bottom and shorter up the tree (a cone `crown_width` wide at its
//!   foot), bent to about horizontal.
//!
//! On every lateral (and, sparser, on the leader) fruiting spurs stand every 8–14 cm: short stubs
//! of two- and three-year wood, each with a rosette of six to ten leaves; some spurs and the
//! laterals carry one-year shoots with leaves along them. The apples hang from the spurs
//! ([`super::tree::hang_clusters`]). Everything is drawn from one ChaCha8 stream seeded by the
//! tree's seed.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::spec::{BranchSpec, ExplicitTree, LeafSpec, TreeKind, TreeParams};
use super::tree::{GrownTree, Hedge, MAX_LEAVES, Spur, tilt};

/// The trunk's height below the first laterals, metres: the fruiting wall's first wire, and
/// the tall spindle's lowest feathers.
const WALL_TRUNK_M: f64 = 0.5;
const SPINDLE_TRUNK_M: f64 = 0.6;
/// Vertical spacing of the wall's tiers of laterals, metres (a wire every 0.3–0.5 m, a tier per
/// wire and one between).
const WALL_TIER_M: (f64, f64) = (0.22, 0.32);
/// Vertical spacing of the spindle's laterals, metres.
const SPINDLE_LATERAL_M: (f64, f64) = (0.07, 0.12);
/// Spacing of spurs along the fruiting wood, metres.
const SPUR_SPACING_M: (f64, f64) = (0.05, 0.10);
/// A spur's length and radius, metres.
const SPUR_LENGTH_M: (f64, f64) = (0.02, 0.05);
const SPUR_RADIUS_M: f64 = 0.005;
/// Leaves in a spur's rosette ("six to ten spur leaves").
const ROSETTE_LEAVES: (usize, usize) = (6, 10);
/// Spur leaves' and shoot leaves' length as a share of the tree's `leaf_size`: shoot leaves
/// have about half as much area again (1.1² / 0.9² ≈ 1.5).
const SPUR_LEAF_SHARE: f64 = 0.9;
const SHOOT_LEAF_SHARE: f64 = 1.1;
/// A spindle's lateral forks into up to this many secondary fruiting branches, each this share
/// of what is left of the lateral beyond the fork.
const SPINDLE_FORKS: usize = 2;
const FORK_LENGTH_SHARE: (f64, f64) = (0.5, 0.8);
/// A leaf's petiole, from the spur to the blade's base, metres (2–5 cm).
const PETIOLE_M: (f64, f64) = (0.02, 0.04);
/// The share of spurs that also push a short bourse shoot, and its length, metres.
const BOURSE_SHOOT_SHARE: f64 = 0.3;
const BOURSE_SHOOT_M: (f64, f64) = (0.05, 0.2);
/// One-year shoots: one per this much lateral (with probability one half) on the spindle, and
/// on the wall, whose horizontal laterals push more upright shoots; their length and radius,
/// metres.
const SHOOT_EVERY_M: f64 = 0.25;
const WALL_SHOOT_EVERY_M: f64 = 0.15;
const SHOOT_M: (f64, f64) = (0.2, 0.45);
const SHOOT_RADIUS_M: f64 = 0.004;
/// A lateral's radius is at most this share of the leader's where it leaves it (a branch over
/// half the leader's diameter is pruned away), and at most [`LATERAL_MAX_RADIUS_M`].
const LATERAL_SHARE: f64 = 0.5;
const LATERAL_MAX_RADIUS_M: f64 = 0.022;

/// A trained tree stands at least this tall: its trunk, and room for laterals above it.
pub const TRAINED_MIN_HEIGHT_M: f64 = 1.0;

/// Grows a trained tree of `params.kind` (not `Natural`, which `tree::generate_tree` grows).
pub fn grow_trained(params: &TreeParams) -> GrownTree {
    let mut t = Trainer { params, rng: ChaCha8Rng::seed_from_u64(params.seed), hedge: Hedge::of(params), tree: ExplicitTree { branches: Vec::new(), leaves: Vec::new() }, spurs: Vec::new() };
    let trunk_m = if params.kind == TreeKind::FruitingWall { WALL_TRUNK_M } else { SPINDLE_TRUNK_M };
    let base = params.base;
    let r0 = params.trunk_radius;
    t.limb(base, DVec3::Z, trunk_m, r0, 0.9, 0.0, false);
    let leader = t.limb(base + DVec3::Z * trunk_m, DVec3::Z, params.height - trunk_m, r0 * 0.9, 0.3, 0.04, true);
    let leader_radius_at = |z: f64| {
        let s = ((z - base.z - trunk_m) / (params.height - trunk_m)).clamp(0.0, 1.0);
        r0 * 0.9 * (1.0 - 0.7 * s)
    };
    let along_leader = |z: f64| leader.iter().find(|(a, b, _)| z <= b.z.max(a.z)).map_or(base + DVec3::Z * z, |(a, b, _)| a.lerp(*b, ((z - a.z) / (b.z - a.z).max(1e-9)).clamp(0.0, 1.0)));
    let top = base.z + params.height - 0.15;
    match params.kind {
        TreeKind::FruitingWall => {
            let mut z = base.z + trunk_m + t.rng.random_range(0.0..0.05);
            while z < top {
                for side in [-1.0, 1.0] {
                    let elevation = t.rng.random_range(-5f64..10.0).to_radians();
                    let across = t.rng.random_range(-0.06..0.06);
                    let dir = DVec3::new(side * elevation.cos(), across, elevation.sin()).normalize();
                    let len = params.crown_width / 2.0 * t.rng.random_range(0.85..1.0);
                    let radius = (leader_radius_at(z) * LATERAL_SHARE).min(LATERAL_MAX_RADIUS_M);
                    let start = along_leader(z);
                    let wood = t.limb(start, dir, len, radius, 0.5, 0.06, true);
                    t.fruiting_wood(&wood, 1.0);
                }
                z += t.rng.random_range(WALL_TIER_M.0..WALL_TIER_M.1);
            }
        }
        TreeKind::TallSpindle => {
            let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
            let mut around = t.rng.random_range(0.0..std::f64::consts::TAU);
            let mut z = base.z + trunk_m + t.rng.random_range(0.0..0.05);
            while z < top - 0.15 {
                around += golden + t.rng.random_range(-0.3..0.3);
                let elevation = t.rng.random_range(-20f64..10.0).to_radians();
                let dir = DVec3::new(around.cos() * elevation.cos(), around.sin() * elevation.cos(), elevation.sin());
                // The cone: full length at the foot, a fifth of it near the top.
                let up = (z - base.z - trunk_m) / (params.height - trunk_m);
                let cone = 1.0 - 0.8 * up;
                let len = params.crown_width / 2.0 * cone * t.rng.random_range(0.8..1.05);
                let radius = (leader_radius_at(z) * LATERAL_SHARE).min(LATERAL_MAX_RADIUS_M);
                let start = along_leader(z);
                let wood = t.limb(start, dir, len, radius, 0.5, 0.08, true);
                t.fruiting_wood(&wood, cone);
                // Secondary fruiting branches fork from the lateral's older part.
                for _ in 0..t.rng.random_range(0..=SPINDLE_FORKS) {
                    let Some(&(a, b, r)) = wood.get(t.rng.random_range(0..2)) else { break };
                    let from = a.lerp(b, t.rng.random_range(0.3..1.0));
                    let left = (len - from.distance(start)).max(0.0) * t.rng.random_range(FORK_LENGTH_SHARE.0..FORK_LENGTH_SHARE.1);
                    let side = tilt((b - a).normalize_or(dir), t.rng.random_range(0.4..0.8), t.rng.random_range(0.0..std::f64::consts::TAU));
                    if left > 0.1 {
                        let fork = t.limb(from, side, left, r * 0.6, 0.6, 0.08, true);
                        t.fruiting_wood(&fork, cone);
                    }
                }
                z += t.rng.random_range(SPINDLE_LATERAL_M.0..SPINDLE_LATERAL_M.1);
            }
        }
        TreeKind::Natural => unreachable!("the natural kind is grown by tree::generate_tree"),
    }
    // The leader bears spurs too, sparser than the laterals.
    let upper: Vec<(DVec3, DVec3, f64)> = leader.iter().copied().filter(|(_, b, _)| b.z > base.z + trunk_m + 0.3).collect();
    t.spurs_along(&upper, 2.0);
    GrownTree { tree: t.tree, spurs: t.spurs }
}

/// The natural kind's wood that bears spurs: branches this thin or thinner, two- and three-year
/// wood and the scaffolds' outer parts (the trunk and the scaffolds' bases bear none).
const NATURAL_SPUR_WOOD_RADIUS_M: f64 = 0.03;

/// Fruiting spurs, with their rosettes and bourse shoots, along a grown natural tree's thinner
/// wood. They draw on a stream of their own, so that the wood and the twigs' leaves grown
/// before stay exactly as they were.
pub(super) fn bear_spurs(params: &TreeParams, tree: ExplicitTree) -> GrownTree {
    let rng = ChaCha8Rng::seed_from_u64(crate::rng::derive_seed(params.seed, "tree.spurs"));
    let mut t = Trainer { params, rng, hedge: Hedge::of(params), tree, spurs: Vec::new() };
    let wood: Vec<(DVec3, DVec3, f64)> = t.tree.branches.iter().filter(|b| b.radius <= NATURAL_SPUR_WOOD_RADIUS_M).map(|b| (b.a, b.b, b.radius)).collect();
    t.spurs_along(&wood, 1.0);
    GrownTree { tree: t.tree, spurs: t.spurs }
}

struct Trainer<'a> {
    params: &'a TreeParams,
    rng: ChaCha8Rng,
    hedge: Hedge,
    tree: ExplicitTree,
    spurs: Vec<Spur>,
}

impl Trainer<'_> {
    /// Draws a limb as four slightly bent, tapering capsules from `start` along `dir`; returns
    /// the segments drawn. The hedge heads it back where it would leave the crown box.
    /// `droop` bends it down a little more at each segment (under the fruit's weight).
    fn limb(&mut self, start: DVec3, dir: DVec3, len: f64, radius: f64, taper: f64, bend: f64, droop: bool) -> Vec<(DVec3, DVec3, f64)> {
        const SEGMENTS: usize = 4;
        let mut drawn = Vec::with_capacity(SEGMENTS);
        let mut p = start;
        let mut d = dir.normalize();
        let seg_len = len / SEGMENTS as f64;
        for s in 0..SEGMENTS {
            let r = radius * (1.0 - (1.0 - taper) * s as f64 / SEGMENTS as f64);
            let Some((next, headed)) = self.hedge.head(p, p + d * seg_len, r) else { break };
            self.tree.branches.push(BranchSpec { a: p, b: next, radius: r });
            drawn.push((p, next, r));
            p = next;
            if headed {
                break;
            }
            let around = self.rng.random_range(0.0..std::f64::consts::TAU);
            let turn = self.rng.random_range(0.0..bend.max(1e-9));
            d = tilt(d, turn, around);
            if droop && d.z.abs() < 0.9 {
                d = (d - DVec3::Z * 0.04).normalize();
            }
        }
        drawn
    }

    /// Spurs with their rosettes along a lateral, and one-year shoots from it, `vigour` times
    /// as long as a full lateral's (the spindle's shorter laterals up the cone push shorter
    /// shoots, which keeps it a cone).
    fn fruiting_wood(&mut self, wood: &[(DVec3, DVec3, f64)], vigour: f64) {
        self.spurs_along(wood, 1.0);
        let Some(&(_, tip, _)) = wood.last() else { return };
        let dir = wood.last().map_or(DVec3::Z, |(a, b, _)| (*b - *a).normalize_or(DVec3::Z));
        // The lateral's tip extends by a shoot; others rise from along it, toward the light.
        self.shoot(tip, (dir + DVec3::Z * 0.5).normalize(), vigour);
        let length: f64 = wood.iter().map(|(a, b, _)| a.distance(*b)).sum();
        let every = if self.params.kind == TreeKind::FruitingWall { WALL_SHOOT_EVERY_M } else { SHOOT_EVERY_M };
        let shoots = (length / every).floor() as usize;
        for _ in 0..shoots {
            if self.rng.random_bool(0.5) {
                let (a, b, r) = wood[self.rng.random_range(0..wood.len())];
                let from = a.lerp(b, self.rng.random_range(0.0..1.0));
                let up = tilt(DVec3::Z, self.rng.random_range(0.5..1.2), self.rng.random_range(0.0..std::f64::consts::TAU));
                self.shoot(from + up * r, up, vigour);
            }
        }
    }

    /// Spurs every [`SPUR_SPACING_M`] × `sparser` along the segments, each pointing away from
    /// the wood in a random direction round it, with a rosette at its tip.
    fn spurs_along(&mut self, wood: &[(DVec3, DVec3, f64)], sparser: f64) {
        for &(a, b, r) in wood {
            let axis = (b - a).normalize_or(DVec3::Z);
            let seg = a.distance(b);
            let mut s = self.rng.random_range(0.0..SPUR_SPACING_M.1 * sparser);
            while s < seg {
                let around = self.rng.random_range(0.0..std::f64::consts::TAU);
                let out = tilt(axis, std::f64::consts::FRAC_PI_2, around);
                let base = a + axis * s + out * r * 0.8;
                let tip = base + out * self.rng.random_range(SPUR_LENGTH_M.0..SPUR_LENGTH_M.1);
                s += self.rng.random_range(SPUR_SPACING_M.0..SPUR_SPACING_M.1) * sparser;
                if !self.hedge.contains(tip, SPUR_RADIUS_M) {
                    continue;
                }
                self.tree.branches.push(BranchSpec { a: base, b: tip, radius: SPUR_RADIUS_M });
                self.spurs.push(Spur { base, tip });
                self.rosette(tip, out);
                if self.rng.random_bool(BOURSE_SHOOT_SHARE) {
                    let len = self.rng.random_range(BOURSE_SHOOT_M.0..BOURSE_SHOOT_M.1);
                    self.shoot_of(tip, (out + DVec3::Z).normalize(), len);
                }
            }
        }
    }

    /// A one-year shoot of [`SHOOT_M`] × `vigour` from `from` along `dir`.
    fn shoot(&mut self, from: DVec3, dir: DVec3, vigour: f64) {
        let len = self.rng.random_range(SHOOT_M.0..SHOOT_M.1) * vigour;
        self.shoot_of(from, dir, len);
    }

    /// A thin shoot with leaves along it at the tree's `leaf_density`.
    fn shoot_of(&mut self, from: DVec3, dir: DVec3, len: f64) {
        let wood = self.limb(from, dir, len, SHOOT_RADIUS_M, 0.6, 0.15, false);
        for (a, b, r) in wood {
            let n = (a.distance(b) * self.params.leaf_density).round() as usize;
            let axis = (b - a).normalize_or(DVec3::Z);
            for _ in 0..n {
                let around = self.rng.random_range(0.0..std::f64::consts::TAU);
                let out = tilt(axis, self.rng.random_range(0.6..1.3), around);
                let at = a.lerp(b, self.rng.random_range(0.0..1.0)) + out * r;
                self.leaf(at, out, around, SHOOT_LEAF_SHARE);
            }
        }
    }

    /// Six to ten leaves round a spur's tip, splayed from its axis.
    fn rosette(&mut self, tip: DVec3, axis: DVec3) {
        let n = self.rng.random_range(ROSETTE_LEAVES.0..=ROSETTE_LEAVES.1);
        let phase = self.rng.random_range(0.0..std::f64::consts::TAU);
        for k in 0..n {
            let around = phase + std::f64::consts::TAU * k as f64 / n as f64 + self.rng.random_range(-0.3..0.3);
            let out = tilt(axis, self.rng.random_range(0.7..1.4), around);
            self.leaf(tip, out, around, SPUR_LEAF_SHARE);
        }
    }

    /// A leaf `share` of the tree's leaf size whose petiole leaves `from` along `out`; trimmed
    /// where it would stand beyond the hedge.
    fn leaf(&mut self, from: DVec3, out: DVec3, around: f64, share: f64) {
        let size = self.params.leaf_size * share * self.rng.random_range(0.85..1.15);
        let center = from + out * (self.rng.random_range(PETIOLE_M.0..PETIOLE_M.1) + size / 2.0);
        // One past the most a scene may hold is enough for `SceneGeometry::build` to refuse it.
        if !self.hedge.contains(center, 0.0) || self.tree.leaves.len() > MAX_LEAVES {
            return;
        }
        // Blades turn to the light: mostly up, partly along their petiole.
        let normal = (out * 0.5 + DVec3::Z + tilt(DVec3::Z, 1.0, around) * 0.4).normalize();
        self.tree.leaves.push(LeafSpec { center, normal, size });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tree::generate_tree;

    fn params(kind: TreeKind, seed: u64) -> TreeParams {
        TreeParams { kind, base: DVec3::new(0.65, 0.8, 0.0), height: 3.0, crown_width: 1.2, crown_depth: 0.5, trunk_radius: 0.05, leaf_size: 0.07, leaf_density: 40.0, seed, ..TreeParams::default() }
    }

    #[test]
    fn trained_trees_are_the_same_for_the_same_seed_and_hedged_to_their_box() {
        for kind in [TreeKind::FruitingWall, TreeKind::TallSpindle] {
            for seed in 0..10 {
                let p = params(kind, seed);
                let t = generate_tree(&p);
                assert_eq!(t, generate_tree(&p), "{kind:?} {seed}");
                let half = glam::DVec2::new(p.crown_width, p.crown_depth) / 2.0 + 1e-9;
                let inside = |q: DVec3, r: f64| ((q - p.base).truncate().abs() - half).max_element() <= -r;
                assert!(t.tree.branches.iter().all(|b| inside(b.a, b.radius - 1e-9) && inside(b.b, b.radius - 1e-9)), "{kind:?} {seed}");
                assert!(t.tree.leaves.iter().all(|l| inside(l.center, 0.0)), "{kind:?} {seed}");
                assert!(t.tree.branches.iter().all(|b| b.a.z.max(b.b.z) <= p.base.z + p.height + 0.2), "{kind:?} {seed}");
            }
        }
    }

    #[test]
    fn trained_trees_bear_spurs_with_rosettes_on_laterals_thinner_than_half_the_leader() {
        for kind in [TreeKind::FruitingWall, TreeKind::TallSpindle] {
            let p = params(kind, 3);
            let t = generate_tree(&p);
            assert!(t.spurs.len() > 60, "{kind:?}: {} spurs", t.spurs.len());
            // Every spur is wood of the tree, with leaves round its tip.
            for s in &t.spurs {
                assert!(t.tree.branches.iter().any(|b| b.a == s.base && b.b == s.tip && b.radius == SPUR_RADIUS_M));
                let near = t.tree.leaves.iter().filter(|l| l.center.distance(s.tip) < PETIOLE_M.1 + p.leaf_size).count();
                assert!(near >= 1, "{kind:?}: a spur without leaves at {:?}", s.tip);
            }
            // The trunk's and the leader's four segments each come first; all other wood is
            // under half the leader's diameter.
            let trunk = t.tree.branches[0].radius;
            let rest = &t.tree.branches[8..];
            assert!(rest.iter().all(|b| b.radius <= (trunk * 0.9 * LATERAL_SHARE).min(LATERAL_MAX_RADIUS_M) + 1e-12), "{kind:?}");
            assert!(rest.iter().filter(|b| b.radius > SHOOT_RADIUS_M).count() > 40, "{kind:?}: laterals and spurs");
        }
    }

    #[test]
    fn the_wall_is_wider_along_the_row_and_the_spindle_narrows_upward() {
        let extent = |t: &GrownTree, p: &TreeParams, z: (f64, f64)| {
            let mut xs: Vec<f64> = t.tree.leaves.iter().filter(|l| (z.0..z.1).contains(&l.center.z)).map(|l| (l.center.x - p.base.x).abs()).collect();
            xs.sort_by(f64::total_cmp);
            xs[xs.len() * 9 / 10]
        };
        let p = params(TreeKind::TallSpindle, 5);
        let t = generate_tree(&TreeParams { crown_depth: 1.2, ..p.clone() });
        let (low, high) = (extent(&t, &p, (0.7, 1.2)), extent(&t, &p, (2.3, 2.8)));
        assert!(high < low * 0.7, "the spindle's half width {low:.2} m low, {high:.2} m high");
        let w = params(TreeKind::FruitingWall, 5);
        let t = generate_tree(&w);
        assert!(extent(&t, &w, (0.6, 2.5)) > 0.45, "the wall's laterals reach along the row");
    }
}
