//! The procedural tree and the apples hung on it. The `natural` kind is grown here; the
//! trained kinds (fruiting wall, tall spindle) in `scene::training`.
//!
//! The natural kind: recursive branching, as in an open-centre orchard apple tree: a trunk rises to about a third of
//! the height; four to five scaffold branches leave it at 35–60° above horizontal, spread evenly in
//! azimuth; each branch is drawn as a few slightly bent capsule segments that taper, and splits at
//! its end into two or three children (length × 0.55–0.7, radius × 0.7, 25–50° off the parent,
//! random roll), down to `branching_depth` levels. Branch ends are kept inside the crown ellipsoid
//! (`crown_width` × `crown_depth` × the height above the trunk), and the tree is hedged like a
//! trained fruiting wall: a branch whose wood would cross one of the four vertical faces of the
//! `crown_width` × `crown_depth` box is headed back to it (its children grow from the cut), and
//! leaves whose centre is beyond a face are trimmed, so no wood stands in the alley where the
//! arms work. Leaves cluster along the last two levels. Then its wood up to 3 cm thick bears
//! fruiting spurs with their rosettes, as the trained kinds' laterals do (`training::bear_spurs`,
//! from a stream of its own), and procedural apples hang in clusters from the spurs; on an
//! explicit tree, which has no spurs, they hang on short stems below random points of the
//! thinner branches. Apples never intersect wood or each other. Everything is drawn from ChaCha8
//! streams seeded by the tree's own seed, so the same parameters give the same tree bit for bit.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::spec::{AppleSpec, ApplesSpec, BranchSpec, ExplicitTree, LeafSpec, ProceduralApples, SceneSpec, TreeKind, TreeParams, TreeSpec};

/// The most apples, branches and leaves a scene may hold (a generated tree is checked too).
pub const MAX_APPLES: usize = 500;
pub const MAX_BRANCHES: usize = 20_000;
pub const MAX_LEAVES: usize = 100_000;

/// Length of an apple's stem, from the branch to the top of the apple, metres.
pub const STEM_LENGTH: f64 = 0.03;

/// The scene's tree and apples, in world coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneGeometry {
    pub branches: Vec<BranchSpec>,
    pub leaves: Vec<LeafSpec>,
    pub apples: Vec<AppleSpec>,
}

/// Why a scene's geometry cannot be built: its tree or its apples.
#[derive(Clone, Debug, PartialEq)]
pub enum GeometryError {
    Tree(String),
    Apples(String),
}

impl SceneGeometry {
    /// Builds the tree and places the apples a scene describes. On a tree with fruiting spurs
    /// (the trained kinds) procedural apples hang in clusters from the spurs, and the short
    /// bourse wood each apple of a cluster hangs from joins the branches.
    pub fn build(tree: &TreeSpec, apples: &ApplesSpec) -> Result<Self, GeometryError> {
        let GrownTree { mut tree, spurs } = match tree {
            TreeSpec::Procedural(params) => generate_tree(params),
            TreeSpec::Explicit(explicit) => GrownTree { tree: explicit.clone(), spurs: Vec::new() },
        };
        if tree.leaves.len() > MAX_LEAVES {
            return Err(GeometryError::Tree(format!("would grow more than {MAX_LEAVES} leaves: lower leaf_density, or the crown")));
        }
        let apples = match apples {
            ApplesSpec::Explicit(list) => list.clone(),
            ApplesSpec::Procedural(params) if !spurs.is_empty() => {
                let (apples, bourses) = hang_clusters(&tree.branches, &spurs, params).map_err(GeometryError::Apples)?;
                tree.branches.extend(bourses);
                apples
            }
            ApplesSpec::Procedural(params) => hang_apples(&tree.branches, params).map_err(GeometryError::Apples)?,
        };
        Ok(Self { branches: tree.branches, leaves: tree.leaves, apples })
    }

    /// The geometry of a whole scene: its one tree, or every tree of its row, one after
    /// another in the lists (tree 0's parts first), and at most the limits in all.
    pub fn of_scene(spec: &SceneSpec) -> Result<Self, GeometryError> {
        let mut all = SceneGeometry { branches: Vec::new(), leaves: Vec::new(), apples: Vec::new() };
        for (tree, apples) in spec.row_trees() {
            let one = Self::build(&tree, &apples)?;
            all.branches.extend(one.branches);
            all.leaves.extend(one.leaves);
            all.apples.extend(one.apples);
        }
        if all.leaves.len() > MAX_LEAVES {
            return Err(GeometryError::Tree(format!("the row would grow more than {MAX_LEAVES} leaves: fewer trees, or lower leaf_density")));
        }
        if all.apples.len() > MAX_APPLES {
            return Err(GeometryError::Apples(format!("the row would hang more than {MAX_APPLES} apples: fewer trees, or fewer apples per tree")));
        }
        Ok(all)
    }
}

/// A grown tree: its wood and leaves, and the fruiting spurs apples may hang from (none on the
/// natural kind, whose apples hang from any thinner branch).
#[derive(Clone, Debug, PartialEq)]
pub struct GrownTree {
    pub tree: ExplicitTree,
    pub spurs: Vec<Spur>,
}

/// A fruiting spur: a short stub of wood from `base` (on its lateral) to `tip`, where its
/// rosette and its fruit are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spur {
    pub base: DVec3,
    pub tip: DVec3,
}

/// Where an apple's stem meets the branch above it.
pub fn stem_top(apple: &AppleSpec) -> DVec3 {
    apple.position + DVec3::Z * (apple.radius + STEM_LENGTH)
}

/// Distance from `p` to the segment `a`–`b`.
pub fn distance_to_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - p).length()
}

/// Shortest branch segment drawn where the hedge cuts a branch, metres.
const MIN_SEGMENT_M: f64 = 0.01;

/// The trunk's share of the tree's height.
const TRUNK_SHARE: f64 = 0.33;

struct Crown {
    center: DVec3,
    semi_axes: DVec3,
}

impl Crown {
    /// The ellipsoid above the trunk (a third of the height) that the tree is trained to.
    fn of(params: &TreeParams) -> Self {
        let trunk_height = params.height * TRUNK_SHARE;
        let half_height = (params.height - trunk_height) / 2.0;
        Crown {
            center: params.base + DVec3::Z * (trunk_height + half_height * 0.9),
            semi_axes: DVec3::new(params.crown_width / 2.0, params.crown_depth / 2.0, half_height),
        }
    }

    /// > 1 outside the ellipsoid.
    fn level(&self, p: DVec3) -> f64 {
        ((p - self.center) / self.semi_axes).length()
    }
}

/// The four vertical faces a trained tree is hedged to.
pub(super) struct Hedge {
    min: glam::DVec2,
    max: glam::DVec2,
}

impl Hedge {
    pub(super) fn of(params: &TreeParams) -> Self {
        let half = glam::DVec2::new(params.crown_width, params.crown_depth) / 2.0;
        Hedge { min: params.base.truncate() - half, max: params.base.truncate() + half }
    }

    /// Whether `p` lies at least `inset` inside every face (a branch of radius `inset` whose axis
    /// ends there keeps its wood inside the box).
    pub(super) fn contains(&self, p: DVec3, inset: f64) -> bool {
        let p = p.truncate();
        p.cmpge(self.min + inset).all() && p.cmple(self.max - inset).all()
    }

    /// The segment from `from` to `to` of wood `radius` thick, headed back where it would
    /// leave the box: its end, and whether it was headed; `None` where less than
    /// [`MIN_SEGMENT_M`] of it would stay inside.
    pub(super) fn head(&self, from: DVec3, to: DVec3, radius: f64) -> Option<(DVec3, bool)> {
        if self.contains(to, radius) {
            return Some((to, false));
        }
        let cut = self.cut(from, to, radius);
        (cut.distance(from) >= MIN_SEGMENT_M).then_some((cut, true))
    }

    /// Where the segment from `inside` to `outside` comes to `inset` from a face.
    fn cut(&self, inside: DVec3, outside: DVec3, inset: f64) -> DVec3 {
        let (a, d) = (inside.truncate(), (outside - inside).truncate());
        let mut t: f64 = 1.0;
        for axis in 0..2 {
            if d[axis] > 0.0 {
                t = t.min((self.max[axis] - inset - a[axis]) / d[axis]);
            } else if d[axis] < 0.0 {
                t = t.min((self.min[axis] + inset - a[axis]) / d[axis]);
            }
        }
        inside.lerp(outside, t.clamp(0.0, 1.0))
    }
}

struct Grower<'a> {
    params: &'a TreeParams,
    rng: ChaCha8Rng,
    crown: Crown,
    hedge: Hedge,
    tree: ExplicitTree,
}

/// Grows a tree of its kind from its parameters (see the module doc for the method).
pub fn generate_tree(params: &TreeParams) -> GrownTree {
    match params.kind {
        TreeKind::Natural => super::training::bear_spurs(params, grow_natural(params)),
        TreeKind::FruitingWall | TreeKind::TallSpindle => super::training::grow_trained(params),
    }
}

/// The natural kind's tree.
fn grow_natural(params: &TreeParams) -> ExplicitTree {
    let trunk_height = params.height * TRUNK_SHARE;
    let crown = Crown::of(params);
    let crown_half_height = crown.semi_axes.z;
    let mut grower = Grower {
        params,
        rng: ChaCha8Rng::seed_from_u64(params.seed),
        crown,
        hedge: Hedge::of(params),
        tree: ExplicitTree { branches: Vec::new(), leaves: Vec::new() },
    };
    let top = grower.segment_chain(params.base, DVec3::Z, trunk_height, params.trunk_radius, 0.85, 0).expect("the trunk is never pruned");
    // A leader continues the trunk upward; scaffolds spread around it.
    let leader_len = crown_half_height * 1.2;
    grower.branch(top, DVec3::Z, leader_len, params.trunk_radius * 0.7, 1);
    let scaffolds = grower.rng.random_range(4..=5);
    let phase = grower.rng.random_range(0.0..std::f64::consts::TAU);
    for i in 0..scaffolds {
        // Trained along the row: each scaffold aims at one of evenly spaced points around the
        // crown's outline, and is as long as the crown is wide that way.
        let around = phase + std::f64::consts::TAU * i as f64 / scaffolds as f64 + grower.rng.random_range(-0.3..0.3);
        let aim = glam::DVec2::new(around.cos() * params.crown_width, around.sin() * params.crown_depth) / 2.0;
        let azimuth = aim.y.atan2(aim.x);
        let elevation = grower.rng.random_range(35f64..60.0).to_radians();
        let dir = DVec3::new(azimuth.cos() * elevation.cos(), azimuth.sin() * elevation.cos(), elevation.sin());
        let start = top - DVec3::Z * grower.rng.random_range(0.0..trunk_height * 0.25);
        let len = aim.length() * 0.9;
        grower.branch(start, dir, len, params.trunk_radius * 0.6, 1);
    }
    grower.tree
}

impl Grower<'_> {
    /// A branch of `level` and its children.
    fn branch(&mut self, start: DVec3, dir: DVec3, len: f64, radius: f64, level: u32) {
        let len = self.fit_in_crown(start, dir, len);
        let Some(end) = self.segment_chain(start, dir, len, radius, 0.7, level) else { return };
        let end_dir = (end - start).normalize_or(dir);
        let end_radius = radius * 0.7;
        if level >= self.params.branching_depth || end_radius < 0.004 {
            return;
        }
        let children = self.rng.random_range(2..=3);
        let roll = self.rng.random_range(0.0..std::f64::consts::TAU);
        for c in 0..children {
            let off = self.rng.random_range(25f64..50.0).to_radians();
            let around = roll + std::f64::consts::TAU * c as f64 / children as f64;
            let child_dir = tilt(end_dir, off, around);
            let child_len = len * self.rng.random_range(0.55..0.7);
            self.branch(end, child_dir, child_len, end_radius, level + 1);
        }
    }

    /// Shortens `len` so that the branch ends inside the crown (when it starts inside it).
    fn fit_in_crown(&self, start: DVec3, dir: DVec3, len: f64) -> f64 {
        let mut l = len;
        while l > len * 0.3 && self.crown.level(start + dir * l) > 1.0 && self.crown.level(start) <= 1.0 {
            l *= 0.9;
        }
        l
    }

    /// Draws a branch as three slightly bent, tapering capsules; returns its end point. A branch
    /// that reaches the hedge is headed back there (its children grow from the cut, as after a
    /// heading cut); one that would start with less than [`MIN_SEGMENT_M`] inside is not drawn.
    fn segment_chain(&mut self, start: DVec3, dir: DVec3, len: f64, radius: f64, taper: f64, level: u32) -> Option<DVec3> {
        const SEGMENTS: usize = 3;
        let mut p = start;
        let mut d = dir.normalize();
        let seg_len = len / SEGMENTS as f64;
        for s in 0..SEGMENTS {
            let r0 = radius * (1.0 - (1.0 - taper) * s as f64 / SEGMENTS as f64);
            let Some((next, headed)) = self.hedge.head(p, p + d * seg_len, r0) else {
                return (s > 0).then_some(p);
            };
            self.tree.branches.push(BranchSpec { a: p, b: next, radius: r0 });
            if level + 1 >= self.params.branching_depth && level > 0 {
                self.leaves_along(p, next, r0);
            }
            p = next;
            if headed {
                break;
            }
            // Bend a little, and droop slightly under the branch's own weight.
            let bend = self.rng.random_range(0.0..0.18);
            let around = self.rng.random_range(0.0..std::f64::consts::TAU);
            d = (tilt(d, bend, around) - DVec3::Z * 0.03 * level as f64).normalize();
        }
        Some(p)
    }

    fn leaves_along(&mut self, a: DVec3, b: DVec3, radius: f64) {
        let n = ((b - a).length() * self.params.leaf_density).round() as usize;
        let axis = (b - a).normalize_or(DVec3::Z);
        for _ in 0..n {
            let t = self.rng.random_range(0.0..1.0);
            let around = self.rng.random_range(0.0..std::f64::consts::TAU);
            let out = tilt(axis, std::f64::consts::FRAC_PI_2, around);
            let size = self.params.leaf_size * self.rng.random_range(0.8..1.2);
            let center = a.lerp(b, t) + out * (radius + size * 0.6);
            if !self.hedge.contains(center, 0.0) {
                continue;
            }
            // One past the most a scene may hold is enough for `SceneGeometry::build` to refuse
            // the tree, without allocating millions first.
            if self.tree.leaves.len() > MAX_LEAVES {
                return;
            }
            // Leaves face mostly up and outwards, as they turn to the light.
            let normal = (out * 0.6 + DVec3::Z + tilt(DVec3::Z, 1.0, around) * 0.4).normalize();
            self.tree.leaves.push(LeafSpec { center, normal, size });
        }
    }
}

/// `dir` turned by `angle` away from itself, towards the azimuth `around` (about `dir`).
pub(super) fn tilt(dir: DVec3, angle: f64, around: f64) -> DVec3 {
    let d = dir.normalize();
    let u = d.any_orthonormal_vector();
    let v = d.cross(u);
    let side = u * around.cos() + v * around.sin();
    (d * angle.cos() + side * angle.sin()).normalize()
}

/// Apples hang from branches up to this thick (spurs on scaffolds included), metres.
const HOST_MAX_RADIUS_M: f64 = 0.04;

/// Hangs `params.count` apples on the thinner branches; fails if they do not fit.
pub fn hang_apples(branches: &[BranchSpec], params: &ProceduralApples) -> Result<Vec<AppleSpec>, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let hosts: Vec<&BranchSpec> = branches.iter().filter(|b| b.radius < HOST_MAX_RADIUS_M && b.a.z.min(b.b.z) > 0.4).collect();
    if hosts.is_empty() && params.count > 0 {
        return Err("the tree has no branch thin enough to hang apples on".to_owned());
    }
    let (r_min, r_max) = params.radius_range;
    let mut apples: Vec<AppleSpec> = Vec::new();
    let max_tries = params.count as usize * 500;
    for _ in 0..max_tries {
        if apples.len() == params.count as usize {
            break;
        }
        let host = hosts[rng.random_range(0..hosts.len())];
        let radius = if r_max > r_min { rng.random_range(r_min..=r_max) } else { r_min };
        let attach = host.a.lerp(host.b, rng.random_range(0.2..0.95)) - DVec3::Z * host.radius;
        let position = attach - DVec3::Z * (STEM_LENGTH + radius);
        let clear_of_wood = branches.iter().all(|b| distance_to_segment(position, b.a, b.b) > b.radius + radius + 0.003);
        let clear_of_apples = apples.iter().all(|o| o.position.distance(position) > o.radius + radius + 0.01);
        if clear_of_wood && clear_of_apples && position.z - radius > 0.2 {
            apples.push(AppleSpec { label: None, position, radius });
        }
    }
    if apples.len() < params.count as usize {
        return Err(format!("only {} of {} apples fit on the tree without touching wood or each other", apples.len(), params.count));
    }
    Ok(apples)
}

/// Shares of clusters of one, two and three apples on a spur after hand thinning, which leaves
/// "1 or 2" fruit per cluster and keeps the odd triple.
const CLUSTER_SHARES: [f64; 3] = [0.55, 0.35, 0.10];
/// Radius of the bourse wood a cluster's apples hang from, metres.
pub const BOURSE_RADIUS_M: f64 = 0.003;
/// Least gap between two apples, metres.
const APPLE_GAP_M: f64 = 0.01;

/// Hangs `params.count` apples from the spurs in clusters of one to three, at most one cluster
/// a spur: a single apple hangs straight below its spur's tip; the apples of a larger cluster
/// hang side by side, each from a short bourse stub leaving the tip, far enough out that they do
/// not touch. Returns the apples and the bourse stubs; fails if they do not fit clear of wood.
pub fn hang_clusters(branches: &[BranchSpec], spurs: &[Spur], params: &ProceduralApples) -> Result<(Vec<AppleSpec>, Vec<BranchSpec>), String> {
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let (r_min, r_max) = params.radius_range;
    let mut apples: Vec<AppleSpec> = Vec::new();
    let mut bourses: Vec<BranchSpec> = Vec::new();
    let mut used = vec![false; spurs.len()];
    let want = params.count as usize;
    for _ in 0..want * 200 {
        if apples.len() == want || spurs.is_empty() {
            break;
        }
        let s = rng.random_range(0..spurs.len());
        if used[s] {
            continue;
        }
        let draw: f64 = rng.random_range(0.0..1.0);
        let n = if draw < CLUSTER_SHARES[0] { 1 } else if draw < CLUSTER_SHARES[0] + CLUSTER_SHARES[1] { 2 } else { 3 };
        let n = n.min(want - apples.len());
        let radii: Vec<f64> = (0..n).map(|_| if r_max > r_min { rng.random_range(r_min..=r_max) } else { r_min }).collect();
        let phase = rng.random_range(0.0..std::f64::consts::TAU);
        let tip = spurs[s].tip;
        // Neighbours in a ring of n round the tip's plumb line stand 2·r_max + gap apart.
        let ring = match n {
            1 => 0.0,
            2 => r_max + APPLE_GAP_M / 2.0,
            _ => (2.0 * r_max + APPLE_GAP_M) / 3f64.sqrt(),
        };
        let cluster: Vec<(AppleSpec, Option<BranchSpec>)> = radii
            .iter()
            .enumerate()
            .map(|(k, &radius)| {
                let around = phase + std::f64::consts::TAU * k as f64 / n as f64;
                let attach = tip + DVec3::new(around.cos(), around.sin(), 0.0) * ring - DVec3::Z * SPUR_STEM_DROP_M;
                let apple = AppleSpec { label: None, position: attach - DVec3::Z * (STEM_LENGTH + radius), radius };
                (apple, (ring > 0.0).then_some(BranchSpec { a: tip, b: attach, radius: BOURSE_RADIUS_M }))
            })
            .collect();
        let stubs: Vec<&BranchSpec> = cluster.iter().filter_map(|(_, b)| b.as_ref()).collect();
        let fits = cluster.iter().all(|(a, _)| {
            let p = a.position;
            let clear_of_wood = branches.iter().chain(bourses.iter()).chain(stubs.iter().copied()).all(|b| distance_to_segment(p, b.a, b.b) > b.radius + a.radius + 0.003);
            let clear_of_apples = apples.iter().all(|o| o.position.distance(p) > o.radius + a.radius + APPLE_GAP_M - 1e-9);
            clear_of_wood && clear_of_apples && p.z - a.radius > 0.2
        });
        let stubs_clear = stubs.iter().all(|b| apples.iter().all(|o| distance_to_segment(o.position, b.a, b.b) > o.radius + b.radius + 0.003));
        if fits && stubs_clear {
            used[s] = true;
            for (a, b) in cluster {
                apples.push(a);
                bourses.extend(b);
            }
        }
    }
    if apples.len() < want {
        return Err(format!("only {} of {want} apples fit on the tree's {} spurs without touching wood or each other", apples.len(), spurs.len()));
    }
    Ok((apples, bourses))
}

/// An apple's stem leaves the underside of its spur (or bourse) this far below the tip's axis.
const SPUR_STEM_DROP_M: f64 = 0.005;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_parameters_give_the_same_tree() {
        let p = TreeParams::default();
        assert_eq!(generate_tree(&p), generate_tree(&p));
        let other = generate_tree(&TreeParams { seed: 2, ..p.clone() });
        assert_ne!(generate_tree(&p), other);
        // The natural kind bears spurs on its thinner wood, its fruit's, as the trained kinds do.
        let grown = generate_tree(&p);
        assert!(!grown.spurs.is_empty());
        let bare = GrownTree { tree: grow_natural(&p), spurs: Vec::new() };
        assert_eq!(grown.tree.branches[..bare.tree.branches.len()], bare.tree.branches[..], "the spurs come after the wood, from a stream of their own");
    }

    #[test]
    fn tree_is_branchy_and_leafy_and_tapers() {
        let t = generate_tree(&TreeParams::default()).tree;
        assert!(t.branches.len() > 80, "{} branches", t.branches.len());
        assert!(t.leaves.len() > 200, "{} leaves", t.leaves.len());
        let trunk = t.branches[0].radius;
        assert!(t.branches.iter().all(|b| b.radius <= trunk && b.radius > 0.0));
    }

    #[test]
    fn the_tree_is_hedged_to_its_crown_box() {
        for seed in 0..20 {
            let p = TreeParams { seed, ..TreeParams::default() };
            let t = generate_tree(&p).tree;
            let half = glam::DVec2::new(p.crown_width, p.crown_depth) / 2.0 + 1e-9;
            // The wood, not only the axis: a capsule lies within the box when both its ends lie
            // its radius inside.
            let inside = |q: DVec3, r: f64| ((q - p.base).truncate().abs() - half).max_element() <= -r;
            assert!(t.branches.iter().all(|b| inside(b.a, b.radius - 1e-9) && inside(b.b, b.radius - 1e-9)), "seed {seed}");
            assert!(t.leaves.iter().all(|l| inside(l.center, 0.0)), "seed {seed}");
            assert!(t.branches.len() > 60, "seed {seed}: {} branches", t.branches.len());
        }
    }

    #[test]
    fn apples_hang_clear_of_wood_and_each_other() {
        let t = generate_tree(&TreeParams::default()).tree;
        let params = ProceduralApples { count: 25, radius_range: (0.035, 0.045), seed: 9 };
        let apples = hang_apples(&t.branches, &params).unwrap();
        assert_eq!(apples.len(), 25);
        for (i, a) in apples.iter().enumerate() {
            assert!((0.035..=0.045).contains(&a.radius));
            assert!(t.branches.iter().all(|b| distance_to_segment(a.position, b.a, b.b) > b.radius + a.radius));
            assert!(apples[i + 1..].iter().all(|o| o.position.distance(a.position) > o.radius + a.radius));
        }
    }

    #[test]
    fn trained_trees_hang_clusters_of_one_to_three_from_their_spurs_clear_of_wood() {
        let p = TreeParams { kind: TreeKind::FruitingWall, height: 3.0, crown_width: 1.2, crown_depth: 0.5, seed: 4, ..TreeParams::default() };
        let apples = ApplesSpec::Procedural(ProceduralApples { count: 50, radius_range: (0.035, 0.045), seed: 2 });
        let g = SceneGeometry::build(&TreeSpec::Procedural(p.clone()), &apples).unwrap();
        let grown = generate_tree(&p);
        assert_eq!(g.apples.len(), 50);
        // Each apple's stem top is a spur's tip (a single) or the end of a bourse stub from one.
        let mut per_spur = vec![0; grown.spurs.len()];
        for a in &g.apples {
            let top = stem_top(a) + DVec3::Z * SPUR_STEM_DROP_M;
            let spur = grown.spurs.iter().position(|s| s.tip.distance(top) < 1e-9 || g.branches.iter().any(|b| b.radius == BOURSE_RADIUS_M && b.a == s.tip && b.b.distance(top - DVec3::Z * SPUR_STEM_DROP_M) < 1e-9));
            per_spur[spur.expect("an apple off any spur")] += 1;
            assert!(g.branches.iter().all(|b| distance_to_segment(a.position, b.a, b.b) > b.radius + a.radius), "an apple in wood");
        }
        assert!(per_spur.iter().all(|&n| n <= 3));
        assert!(per_spur.iter().any(|&n| n == 1) && per_spur.iter().any(|&n| n >= 2), "{per_spur:?}");
        for (i, a) in g.apples.iter().enumerate() {
            assert!(g.apples[i + 1..].iter().all(|o| o.position.distance(a.position) > o.radius + a.radius));
        }
    }

    #[test]
    fn too_many_apples_is_an_error() {
        let t = ExplicitTree {
            branches: vec![BranchSpec { a: DVec3::new(0.0, 0.0, 1.0), b: DVec3::new(0.1, 0.0, 1.0), radius: 0.01 }],
            leaves: vec![],
        };
        let err = hang_apples(&t.branches, &ProceduralApples { count: 50, ..Default::default() }).unwrap_err();
        assert!(err.contains("of 50 apples fit"), "{err}");
    }
}
