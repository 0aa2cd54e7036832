//! Exact ray casting against Pomona's primitives (spheres, capsules, oriented boxes), with a
//! bounding volume hierarchy. Pure: no Bevy, no Rapier.
//!
//! Rapier's own ray cast is iterative for capsules and was found several millimetres off on thin
//! twigs, so the cameras use these closed-form tests instead: the sphere and capsule quadratics
//! (the capsule's written with cross products, which avoids the cancellation of the usual
//! dot-product form for long thin capsules), and the slab test in the box's own frame. The BVH is
//! built with a binned surface-area heuristic and traversed nearest child first; it changes
//! which primitives are tested, never the result of a test, so it returns exactly what testing
//! every primitive returns ([`RayScene::cast_brute_force`], used as the reference in tests).

use glam::{Mat3, Vec3, Vec3A};

/// A primitive in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Sphere { center: Vec3, radius: f32 },
    Capsule { a: Vec3, b: Vec3, radius: f32 },
    /// `rotation` maps box axes to world axes.
    Cuboid { center: Vec3, rotation: Mat3, half_extents: Vec3 },
}

impl Shape {
    fn bounds(&self) -> (Vec3, Vec3) {
        match *self {
            Shape::Sphere { center, radius } => (center - Vec3::splat(radius), center + Vec3::splat(radius)),
            Shape::Capsule { a, b, radius } => (a.min(b) - Vec3::splat(radius), a.max(b) + Vec3::splat(radius)),
            Shape::Cuboid { center, rotation, half_extents } => {
                let extent = rotation.x_axis.abs() * half_extents.x + rotation.y_axis.abs() * half_extents.y + rotation.z_axis.abs() * half_extents.z;
                (center - extent, center + extent)
            }
        }
    }

    /// Distance along the unit ray `dir` from `origin` to the first surface point with
    /// `t_min < t < t_max`, and the outward normal there.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<(f32, Vec3)> {
        match *self {
            Shape::Sphere { center, radius } => {
                let oc = origin - center;
                let b = oc.dot(dir);
                let c = oc.length_squared() - radius * radius;
                let h = b * b - c;
                if h < 0.0 {
                    return None;
                }
                let s = h.sqrt();
                let t = if -b - s > t_min { -b - s } else { -b + s };
                (t > t_min && t < t_max).then(|| (t, (origin + dir * t - center) / radius))
            }
            Shape::Capsule { a, b, radius } => {
                let ba = b - a;
                let oa = origin - a;
                let baba = ba.length_squared();
                let p = ba.cross(dir);
                let q = ba.cross(oa);
                let qa = p.length_squared();
                let qb = p.dot(q);
                let qc = q.length_squared() - radius * radius * baba;
                let h = qb * qb - qa * qc;
                if h < 0.0 {
                    return None;
                }
                let mut best: Option<(f32, Vec3)> = None;
                if qa > 1e-12 {
                    let t = (-qb - h.sqrt()) / qa;
                    let y = oa.dot(ba) + t * dir.dot(ba);
                    if y > 0.0 && y < baba && t > t_min && t < t_max {
                        let axis_point = a + ba * (y / baba);
                        return Some((t, (origin + dir * t - axis_point) / radius));
                    }
                }
                // The ray misses the cylinder body where it would hit it: try the end spheres.
                for end in [a, b] {
                    if let Some(hit) = (Shape::Sphere { center: end, radius }).intersect(origin, dir, t_min, best.map_or(t_max, |h| h.0)) {
                        best = Some(hit);
                    }
                }
                best
            }
            Shape::Cuboid { center, rotation, half_extents } => {
                let o = rotation.transpose() * (origin - center);
                let d = rotation.transpose() * dir;
                let inv = d.recip();
                let t0 = (-half_extents - o) * inv;
                let t1 = (half_extents - o) * inv;
                let near = t0.min(t1);
                let far = t0.max(t1);
                let t_enter = near.max_element();
                let t_exit = far.min_element();
                if t_enter > t_exit || t_exit <= t_min || t_enter >= t_max {
                    return None;
                }
                let (t, axis_t) = if t_enter > t_min { (t_enter, near) } else { (t_exit, far) };
                let mut n = Vec3::ZERO;
                let k = if axis_t.x == t { 0 } else if axis_t.y == t { 1 } else { 2 };
                n[k] = if t == t_enter { -d[k].signum() } else { d[k].signum() };
                (t < t_max).then(|| (t, rotation * n))
            }
        }
    }
}

impl Shape {
    /// Whether the ball at `center` with `radius` overlaps the primitive (touching counts).
    pub fn overlaps_ball(&self, center: Vec3, radius: f32) -> bool {
        match *self {
            Shape::Sphere { center: c, radius: r } => center.distance_squared(c) <= (r + radius) * (r + radius),
            Shape::Capsule { a, b, radius: r } => {
                let ab = b - a;
                let s = ((center - a).dot(ab) / ab.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
                center.distance_squared(a + ab * s) <= (r + radius) * (r + radius)
            }
            Shape::Cuboid { center: c, rotation, half_extents } => {
                let local = rotation.transpose() * (center - c);
                let outside = (local.abs() - half_extents).max(Vec3::ZERO);
                outside.length_squared() <= radius * radius
            }
        }
    }
}

/// The first thing a ray hits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f32,
    /// Index of the primitive in the list the scene was built from.
    pub id: u32,
    pub normal: Vec3,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    min: Vec3A,
    max: Vec3A,
    /// Leaf: first primitive; inner node: index of the left child (the right one follows it).
    first: u32,
    /// Number of primitives in a leaf, 0 for an inner node.
    count: u32,
}

/// Primitives and their BVH.
#[derive(Clone, Debug, Default)]
pub struct RayScene {
    shapes: Vec<Shape>,
    /// `ids[i]` is the caller's index of `shapes[i]` (shapes are reordered for the BVH).
    ids: Vec<u32>,
    /// Each of `shapes`' axis-aligned bounding box, kept for the tiles that gather them.
    bounds: Vec<(Vec3A, Vec3A)>,
    nodes: Vec<Node>,
}

const LEAF_SIZE: usize = 2;
const BINS: usize = 16;

fn surface_area(min: Vec3, max: Vec3) -> f32 {
    let e = (max - min).max(Vec3::ZERO);
    2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
}

impl RayScene {
    /// Builds the BVH over `shapes`; hits report indices into this list.
    pub fn new(shapes: &[Shape]) -> Self {
        let bounds: Vec<(Vec3, Vec3)> = shapes.iter().map(Shape::bounds).collect();
        let mut order: Vec<u32> = (0..shapes.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * shapes.len().max(1));
        nodes.push(Node { min: Vec3A::ZERO, max: Vec3A::ZERO, first: 0, count: 0 });
        if !shapes.is_empty() {
            build(&bounds, &mut order, 0, shapes.len(), 0, &mut nodes);
        }
        Self {
            shapes: order.iter().map(|&i| shapes[i as usize]).collect(),
            bounds: order.iter().map(|&i| (bounds[i as usize].0.into(), bounds[i as usize].1.into())).collect(),
            ids: order,
            nodes,
        }
    }

    /// The scene with the primitives `moved` names (by the index they were built with) replaced,
    /// and its BVH refitted: the same tree, each node's box grown or shrunk round what it now
    /// holds, bottom up. Cheaper than a rebuild for a few primitives moved a little (leaves
    /// swung aside); the casts' answers are exact either way.
    pub fn refitted(&self, moved: &[(u32, Shape)]) -> Self {
        let mut scene = self.clone();
        let mut at = vec![0u32; self.ids.len()];
        for (k, &id) in self.ids.iter().enumerate() {
            at[id as usize] = k as u32;
        }
        for &(id, shape) in moved {
            let k = at[id as usize] as usize;
            let (lo, hi) = shape.bounds();
            scene.shapes[k] = shape;
            scene.bounds[k] = (lo.into(), hi.into());
        }
        // Children follow their parents in the list: walking it backwards meets them first.
        for n in (0..scene.nodes.len()).rev() {
            let node = scene.nodes[n];
            let (min, max) = if node.count > 0 {
                scene.bounds[node.first as usize..(node.first + node.count) as usize].iter().fold((Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY)), |(a, b), &(lo, hi)| (a.min(lo), b.max(hi)))
            } else if node.first > 0 {
                let (l, r) = (scene.nodes[node.first as usize], scene.nodes[node.first as usize + 1]);
                (l.min.min(r.min), l.max.max(r.max))
            } else {
                continue;
            };
            scene.nodes[n].min = min;
            scene.nodes[n].max = max;
        }
        scene
    }

    /// Each primitive's axis-aligned bounding box.
    pub fn primitive_bounds(&self) -> impl Iterator<Item = (Vec3, Vec3)> + '_ {
        self.bounds.iter().map(|&(min, max)| (min.into(), max.into()))
    }

    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// The nearest hit with `t_min < t < t_max` along the unit ray.
    pub fn cast(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        if self.shapes.is_empty() {
            return None;
        }
        let inv = Vec3A::from(dir).recip();
        let origin_a = Vec3A::from(origin);
        let mut best: Option<(f32, usize, Vec3)> = None;
        let mut t_far = t_max;
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if node.count > 0 {
                let start = node.first as usize;
                for (k, shape) in self.shapes[start..start + node.count as usize].iter().enumerate() {
                    if let Some((t, n)) = shape.intersect(origin, dir, t_min, t_far) {
                        t_far = t;
                        best = Some((t, start + k, n));
                    }
                }
                continue;
            }
            let (l, r) = (node.first as usize, node.first as usize + 1);
            let tl = slab(&self.nodes[l], origin_a, inv, t_far);
            let tr = slab(&self.nodes[r], origin_a, inv, t_far);
            // Push the far child first so the near one is visited first.
            match (tl, tr) {
                (Some(a), Some(b)) => {
                    let (near, far) = if a <= b { (l, r) } else { (r, l) };
                    stack[top] = far as u32;
                    stack[top + 1] = near as u32;
                    top += 2;
                }
                (Some(_), None) => {
                    stack[top] = l as u32;
                    top += 1;
                }
                (None, Some(_)) => {
                    stack[top] = r as u32;
                    top += 1;
                }
                (None, None) => {}
            }
        }
        best.map(|(t, i, normal)| Hit { t, id: self.ids[i], normal })
    }

    /// The caller's index of a primitive the ball overlaps, other than those `skip` names, if
    /// any (which one, when several do, is the BVH's order).
    pub fn overlapping_ball(&self, center: Vec3, radius: f32, skip: impl Fn(u32) -> bool) -> Option<u32> {
        if self.shapes.is_empty() {
            return None;
        }
        let c = Vec3A::from(center);
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if (c.clamp(node.min, node.max) - c).length_squared() > radius * radius {
                continue;
            }
            if node.count > 0 {
                let start = node.first as usize;
                for k in start..start + node.count as usize {
                    if !skip(self.ids[k]) && self.shapes[k].overlaps_ball(center, radius) {
                        return Some(self.ids[k]);
                    }
                }
                continue;
            }
            stack[top] = node.first;
            stack[top + 1] = node.first + 1;
            top += 2;
        }
        None
    }

    /// The same as [`cast`](Self::cast) by testing every primitive: the reference.
    pub fn cast_brute_force(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (i, shape) in self.shapes.iter().enumerate() {
            if let Some((t, normal)) = shape.intersect(origin, dir, t_min, best.map_or(t_max, |b| b.t)) {
                best = Some(Hit { t, id: self.ids[i], normal });
            }
        }
        best
    }
}

/// A pyramid of rays from one origin (a tile of a camera's pixels): the inward normals of its four
/// side planes, which pass through the origin.
#[derive(Clone, Copy, Debug)]
pub struct Frustum {
    pub origin: Vec3A,
    pub normals: [Vec3A; 4],
}

impl Frustum {
    /// Whether the box may hold points inside the pyramid within `t_max` of its apex (never
    /// false where it does).
    #[inline]
    fn may_meet(&self, min: Vec3A, max: Vec3A, t_max: f32) -> bool {
        let nearest = self.origin.clamp(min, max);
        if nearest.distance_squared(self.origin) > t_max * t_max {
            return false;
        }
        self.normals.iter().all(|&n| {
            // The box's corner furthest along the normal.
            let corner = Vec3A::select(n.cmpge(Vec3A::ZERO), max, min);
            n.dot(corner - self.origin) >= 0.0
        })
    }
}

/// A primitive that rays within a frustum may meet: its bounds, and a lower bound on the distance
/// from the frustum's apex to it.
#[derive(Clone, Copy, Debug)]
pub struct Candidate {
    min: Vec3A,
    max: Vec3A,
    near: f32,
    index: u32,
}

impl RayScene {
    /// Sets `out` to the primitives whose bounds may meet `frustum` within `t_max`, the nearest
    /// first, for [`cast_among`](Self::cast_among).
    pub fn gather(&self, frustum: &Frustum, t_max: f32, out: &mut Vec<Candidate>) {
        out.clear();
        if self.shapes.is_empty() {
            return;
        }
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if !frustum.may_meet(node.min, node.max, t_max) {
                continue;
            }
            if node.count == 0 {
                stack[top] = node.first;
                stack[top + 1] = node.first + 1;
                top += 2;
                continue;
            }
            for k in node.first..node.first + node.count {
                let (min, max) = self.bounds[k as usize];
                if node.count == 1 || frustum.may_meet(min, max, t_max) {
                    // Shrunk a little, so that no hit's rounded distance falls below it.
                    let near = frustum.origin.clamp(min, max).distance(frustum.origin) * (1.0 - 1e-5);
                    out.push(Candidate { min, max, near, index: k });
                }
            }
        }
        out.sort_unstable_by(|a, b| a.near.total_cmp(&b.near).then(a.index.cmp(&b.index)));
    }

    /// [`cast`](Self::cast) for a ray from the apex of a frustum, within it, among the primitives
    /// [`gather`](Self::gather) found for that frustum: the same nearest hit, with no tree to
    /// walk. Primitives are tried nearest bound first and the search stops at the first one that
    /// cannot come nearer than the best hit so far.
    pub fn cast_among(&self, candidates: &[Candidate], origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let inv = Vec3A::from(dir).recip();
        let origin_a = Vec3A::from(origin);
        let mut best: Option<(f32, u32, Vec3)> = None;
        let mut t_far = t_max;
        for c in candidates {
            if c.near >= t_far {
                break;
            }
            let t0 = (c.min - origin_a) * inv;
            let t1 = (c.max - origin_a) * inv;
            if t0.min(t1).max_element() > t0.max(t1).min_element().min(t_far) {
                continue;
            }
            if let Some((t, n)) = self.shapes[c.index as usize].intersect(origin, dir, t_min, t_far) {
                t_far = t;
                best = Some((t, c.index, n));
            }
        }
        best.map(|(t, i, normal)| Hit { t, id: self.ids[i as usize], normal })
    }
}

/// Entry distance of the ray into the node's box, if it enters before `t_far`.
#[inline]
fn slab(node: &Node, origin: Vec3A, inv: Vec3A, t_far: f32) -> Option<f32> {
    let t0 = (node.min - origin) * inv;
    let t1 = (node.max - origin) * inv;
    let t_enter = t0.min(t1).max_element().max(0.0);
    let t_exit = t0.max(t1).min_element().min(t_far);
    (t_enter <= t_exit).then_some(t_enter)
}

fn build(bounds: &[(Vec3, Vec3)], order: &mut [u32], start: usize, end: usize, node: usize, nodes: &mut Vec<Node>) {
    let (mut min, mut max) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    let (mut cmin, mut cmax) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &i in &order[start..end] {
        let (lo, hi) = bounds[i as usize];
        min = min.min(lo);
        max = max.max(hi);
        let c = (lo + hi) * 0.5;
        cmin = cmin.min(c);
        cmax = cmax.max(c);
    }
    let count = end - start;
    nodes[node] = Node { min: min.into(), max: max.into(), first: start as u32, count: count as u32 };
    if count <= LEAF_SIZE {
        return;
    }
    // Binned SAH over the centroid bounds' axes.
    let leaf_cost = count as f32 * surface_area(min, max);
    let mut best: Option<(f32, usize, f32)> = None;
    for axis in 0..3 {
        let extent = cmax[axis] - cmin[axis];
        if extent <= 1e-9 {
            continue;
        }
        let mut bins = [(Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY), 0usize); BINS];
        let bin_of = |c: f32| (((c - cmin[axis]) / extent * BINS as f32) as usize).min(BINS - 1);
        for &i in &order[start..end] {
            let (lo, hi) = bounds[i as usize];
            let b = &mut bins[bin_of((lo[axis] + hi[axis]) * 0.5)];
            b.0 = b.0.min(lo);
            b.1 = b.1.max(hi);
            b.2 += 1;
        }
        for split in 1..BINS {
            let side = |range: std::ops::Range<usize>| {
                range.fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY), 0usize), |acc, k| {
                    (acc.0.min(bins[k].0), acc.1.max(bins[k].1), acc.2 + bins[k].2)
                })
            };
            let (l, r) = (side(0..split), side(split..BINS));
            if l.2 == 0 || r.2 == 0 {
                continue;
            }
            let cost = l.2 as f32 * surface_area(l.0, l.1) + r.2 as f32 * surface_area(r.0, r.1);
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, axis, cmin[axis] + extent * split as f32 / BINS as f32));
            }
        }
    }
    let mid = match best {
        Some((cost, axis, plane)) if cost < leaf_cost || count > 16 => {
            let slice = &mut order[start..end];
            let mut left = 0;
            for k in 0..slice.len() {
                let (lo, hi) = bounds[slice[k] as usize];
                if (lo[axis] + hi[axis]) * 0.5 < plane {
                    slice.swap(left, k);
                    left += 1;
                }
            }
            start + left
        }
        // All centroids in one place (or a split does not pay): split the list in half.
        _ if count > 16 => start + count / 2,
        _ => return,
    };
    let mid = if mid == start || mid == end { start + count / 2 } else { mid };
    let left = nodes.len();
    nodes.push(nodes[node]);
    nodes.push(nodes[node]);
    nodes[node] = Node { min: min.into(), max: max.into(), first: left as u32, count: 0 };
    build(bounds, order, start, mid, left, nodes);
    build(bounds, order, mid, end, left + 1, nodes);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn closed_form_hits() {
        let o = Vec3::ZERO;
        let sphere = Shape::Sphere { center: Vec3::new(0.0, 0.0, 2.0), radius: 0.5 };
        assert_eq!(sphere.intersect(o, Vec3::Z, 0.0, 10.0).unwrap().0, 1.5);
        let capsule = Shape::Capsule { a: Vec3::new(-1.0, 0.0, 3.0), b: Vec3::new(1.0, 0.0, 3.0), radius: 0.25 };
        let (t, n) = capsule.intersect(o, Vec3::Z, 0.0, 10.0).unwrap();
        assert!((t - 2.75).abs() < 1e-6 && (n + Vec3::Z).length() < 1e-5);
        // Through the end cap: aim at the tip of the capsule's end sphere.
        let d = Vec3::new(1.2, 0.0, 3.0).normalize();
        let (t, _) = capsule.intersect(o, d, 0.0, 10.0).unwrap();
        let p = d * t;
        assert!(((p - Vec3::new(1.0, 0.0, 3.0)).length() - 0.25).abs() < 1e-5);
        let cuboid = Shape::Cuboid { center: Vec3::new(0.0, 0.0, 5.0), rotation: Mat3::from_rotation_x(0.3), half_extents: Vec3::new(0.5, 0.5, 0.1) };
        let (t, n) = cuboid.intersect(o, Vec3::Z, 0.0, 10.0).unwrap();
        assert!((t - (5.0 - 0.1 / 0.3f32.cos())).abs() < 1e-5, "{t}");
        assert!((n - Mat3::from_rotation_x(0.3) * -Vec3::Z).length() < 1e-5);
        assert!(cuboid.intersect(o, -Vec3::Z, 0.0, 10.0).is_none());
    }

    #[test]
    fn bvh_agrees_with_brute_force_on_random_scenes() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let shapes = random_shapes(&mut rng);
        let scene = RayScene::new(&shapes);
        let mut hits = 0;
        for _ in 0..20_000 {
            let dir = Vec3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), 1.0).normalize();
            let fast = scene.cast(Vec3::ZERO, dir, 0.0, 10.0);
            let slow = scene.cast_brute_force(Vec3::ZERO, dir, 0.0, 10.0);
            assert_eq!(fast.map(|h| (h.id, h.t)), slow.map(|h| (h.id, h.t)));
            hits += fast.is_some() as usize;
        }
        assert!(hits > 2_000, "only {hits} hits: the test scene is too sparse to mean anything");
    }

    /// Moving a tenth of the primitives and refitting answers every ray as a scene built anew
    /// from the moved list does.
    #[test]
    fn a_refitted_scene_agrees_with_one_built_anew() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let mut shapes = random_shapes(&mut rng);
        let scene = RayScene::new(&shapes);
        let offset = Vec3::new(0.3, -0.2, 0.1);
        let moved: Vec<(u32, Shape)> = (0..shapes.len()).step_by(10).map(|i| {
            let shape = match shapes[i] {
                Shape::Sphere { center, radius } => Shape::Sphere { center: center + offset, radius },
                Shape::Capsule { a, b, radius } => Shape::Capsule { a: a + offset, b: b + offset, radius },
                Shape::Cuboid { center, rotation, half_extents } => Shape::Cuboid { center: center + offset, rotation, half_extents },
            };
            (i as u32, shape)
        }).collect();
        for &(i, shape) in &moved {
            shapes[i as usize] = shape;
        }
        let (refitted, rebuilt) = (scene.refitted(&moved), RayScene::new(&shapes));
        let mut hits = 0;
        for _ in 0..20_000 {
            let dir = Vec3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), 1.0).normalize();
            let a = refitted.cast(Vec3::ZERO, dir, 0.0, 10.0);
            assert_eq!(a.map(|h| (h.id, h.t)), rebuilt.cast(Vec3::ZERO, dir, 0.0, 10.0).map(|h| (h.id, h.t)));
            hits += a.is_some_and(|h| moved.iter().any(|m| m.0 == h.id)) as usize;
        }
        assert!(hits > 100, "only {hits} hits on moved primitives");
    }

    #[test]
    fn ball_overlaps_in_closed_form() {
        let capsule = Shape::Capsule { a: Vec3::ZERO, b: Vec3::X, radius: 0.1 };
        assert!(capsule.overlaps_ball(Vec3::new(0.5, 0.25, 0.0), 0.151));
        assert!(!capsule.overlaps_ball(Vec3::new(0.5, 0.25, 0.0), 0.149));
        assert!(!capsule.overlaps_ball(Vec3::new(1.3, 0.0, 0.0), 0.19), "past the end cap");
        let cuboid = Shape::Cuboid { center: Vec3::ZERO, rotation: Mat3::from_rotation_z(std::f32::consts::FRAC_PI_4), half_extents: Vec3::splat(0.5) };
        // The box's corner along world x lies at 0.5·√2.
        assert!(cuboid.overlaps_ball(Vec3::new(0.8, 0.0, 0.0), 0.1));
        assert!(!cuboid.overlaps_ball(Vec3::new(0.8, 0.0, 0.0), 0.08));
        assert!(cuboid.overlaps_ball(Vec3::ZERO, 0.01), "inside");
        let sphere = Shape::Sphere { center: Vec3::Z, radius: 0.5 };
        assert!(sphere.overlaps_ball(Vec3::ZERO, 0.51) && !sphere.overlaps_ball(Vec3::ZERO, 0.49));
    }

    #[test]
    fn ball_queries_through_the_bvh_agree_with_testing_every_primitive() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let shapes = random_shapes(&mut rng);
        let scene = RayScene::new(&shapes);
        let mut overlapping = 0;
        for _ in 0..5_000 {
            let c = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(1.0..3.0));
            let r = rng.random_range(0.0..0.12);
            let skipped = rng.random_range(0..shapes.len() as u32);
            let fast = scene.overlapping_ball(c, r, |id| id == skipped);
            let every: Vec<u32> = (0..shapes.len() as u32).filter(|&i| i != skipped && shapes[i as usize].overlaps_ball(c, r)).collect();
            assert_eq!(fast.is_some(), !every.is_empty());
            assert!(fast.is_none_or(|id| every.contains(&id)));
            overlapping += fast.is_some() as usize;
        }
        assert!(overlapping > 500 && overlapping < 4_500, "{overlapping} of 5000: the test scene cannot tell");
    }

    fn random_shapes(rng: &mut ChaCha8Rng) -> Vec<Shape> {
        let mut shapes = Vec::new();
        for i in 0..600 {
            let c = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(1.0..3.0));
            shapes.push(match i % 3 {
                0 => Shape::Sphere { center: c, radius: rng.random_range(0.01..0.05) },
                1 => Shape::Capsule { a: c, b: c + Vec3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), 0.1), radius: rng.random_range(0.002..0.03) },
                _ => Shape::Cuboid {
                    center: c,
                    rotation: Mat3::from_euler(glam::EulerRot::XYZ, rng.random(), rng.random(), rng.random()),
                    half_extents: Vec3::new(0.04, 0.03, 0.001),
                },
            });
        }
        shapes
    }
}
