//! A voxel occupancy map fused from depth frames, as MoveIt's OctoMap keeps one: the baseline a
//! robotics user would reach for (issue 29), beside the paper's graph of clear paths. Pure: no
//! Bevy.
//!
//! Cells are cubes of `resolution` metres on a grid anchored at the world origin, kept sparse.
//! Each holds OctoMap's log-odds of being occupied, with its defaults: a hit adds
//! ln(0.7 / 0.3), a miss ln(0.4 / 0.6), clamped to [ln(0.12 / 0.88), ln(0.97 / 0.03)]; a cell
//! is occupied above 0, free at or below it, and unknown until a ray has met it. A frame updates
//! each cell at most once, as OctoMap's scan insertion does: the cells its rays pass through
//! before their end are misses, the cells their returns lie in are hits, and a hit wins over a
//! miss in the same frame. A ray runs as far as its pixel shows it free
//! ([`readings`](crate::sensing::classify::readings)): a pixel without a return, and none near
//! it, proves nothing and carves nothing; sky carves up to the insertion's range limit. An
//! occupied cell remembers the class of the pixel that last hit it.

use rustc_hash::{FxHashMap, FxHashSet};

use glam::{DAffine3, DVec3, IVec3};

use crate::sensing::camera::Intrinsics;
use crate::sensing::classify::PixelClass;

/// OctoMap's default update and clamping, as log-odds.
pub const LOG_ODDS_HIT: f32 = 0.847_297_9; // ln(0.7 / 0.3)
pub const LOG_ODDS_MISS: f32 = -0.405_465_1; // ln(0.4 / 0.6)
pub const LOG_ODDS_MIN: f32 = -1.992_430_4; // ln(0.12 / 0.88)
pub const LOG_ODDS_MAX: f32 = 3.476_099_6; // ln(0.97 / 0.03)

/// One cell: its log-odds of being occupied, and the class of the pixel that last hit it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    pub log_odds: f32,
    pub class: Option<PixelClass>,
}

/// What the map says of a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellState {
    Unknown,
    Free,
    /// With the class of the pixel that last hit it.
    Occupied(PixelClass),
}

/// One ray of a frame, in the world: from the camera to `end`, free before `end`'s cell; `hit`
/// the class of the surface there, or none when the ray only shows free space (to `end`
/// included).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapRay {
    pub end: DVec3,
    pub hit: Option<PixelClass>,
}

/// How a frame goes in: every `stride`-th pixel in each direction, each ray cut at `max_range_m`
/// (a ray cut short is free space only).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Insertion {
    pub stride: usize,
    pub max_range_m: f64,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct OccupancyMap {
    resolution: f64,
    cells: FxHashMap<IVec3, Cell>,
}

impl OccupancyMap {
    pub fn new(resolution: f64) -> Self {
        OccupancyMap { resolution, cells: FxHashMap::default() }
    }

    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The cell a point lies in.
    pub fn key(&self, p: DVec3) -> IVec3 {
        (p / self.resolution).floor().as_ivec3()
    }

    /// A cell's centre.
    pub fn center(&self, key: IVec3) -> DVec3 {
        (key.as_dvec3() + 0.5) * self.resolution
    }

    pub fn cell(&self, key: IVec3) -> Option<&Cell> {
        self.cells.get(&key)
    }

    pub fn state(&self, key: IVec3) -> CellState {
        match self.cells.get(&key) {
            None => CellState::Unknown,
            Some(c) if c.log_odds > 0.0 => CellState::Occupied(c.class.unwrap_or(PixelClass::Other)),
            Some(_) => CellState::Free,
        }
    }

    /// Every known cell, in no particular order.
    pub fn cells(&self) -> impl Iterator<Item = (IVec3, &Cell)> {
        self.cells.iter().map(|(k, c)| (*k, c))
    }

    /// The memory the map holds, bytes: its table's buckets (key, cell and one control byte
    /// each, as the standard hash map lays them out).
    pub fn bytes(&self) -> usize {
        self.cells.capacity() * (std::mem::size_of::<(IVec3, Cell)>() + 1)
    }

    /// One frame's rays from `origin`: each cell updated once, a hit winning over a miss.
    pub fn insert_rays(&mut self, origin: DVec3, rays: &[MapRay]) {
        let mut hits: FxHashMap<IVec3, PixelClass> = FxHashMap::default();
        let mut misses: FxHashSet<IVec3> = FxHashSet::default();
        for ray in rays {
            let end_key = self.key(ray.end);
            traverse(origin, ray.end, self.resolution, |key| {
                if ray.hit.is_none() || key != end_key {
                    misses.insert(key);
                }
            });
            if let Some(class) = ray.hit {
                hits.insert(end_key, class);
            }
        }
        // Sorted, so that the map is the same whatever order the sets iterate in.
        let mut misses: Vec<IVec3> = misses.into_iter().filter(|k| !hits.contains_key(k)).collect();
        misses.sort_by_key(|k| k.to_array());
        for key in misses {
            let cell = self.cells.entry(key).or_insert(Cell { log_odds: 0.0, class: None });
            cell.log_odds = (cell.log_odds + LOG_ODDS_MISS).max(LOG_ODDS_MIN);
        }
        for (key, class) in hits {
            let cell = self.cells.entry(key).or_insert(Cell { log_odds: 0.0, class: None });
            cell.log_odds = (cell.log_odds + LOG_ODDS_HIT).min(LOG_ODDS_MAX);
            cell.class = Some(class);
        }
    }

    /// A depth frame: `depth` (metres along the optical axis, 0 for no return), `readings` (how
    /// far each pixel shows its ray free) and `classes`, row-major.
    pub fn insert_frame(&mut self, intrinsics: &Intrinsics, world_from_camera: &DAffine3, depth: &[f32], readings: &[f32], classes: &[PixelClass], insertion: Insertion) {
        let rays = frame_rays(intrinsics, world_from_camera, depth, readings, classes, insertion);
        self.insert_rays(world_from_camera.translation, &rays);
    }
}

/// How a planner reads the map: which cells a ball may overlap. MoveIt's planning scene checks
/// a robot against the occupied cells of its OctoMap only, so unknown space is free to it;
/// here that holds for the links behind the hand, while the hand, which goes into the canopy,
/// needs every cell it overlaps seen free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapPolicy {
    /// Unknown cells block (for the hand) or not (for the arm behind it).
    pub unknown_blocks: bool,
    /// Cells whose last hit was a leaf do not block (soft leaves).
    pub leaves_yield: bool,
}

/// A planner's free space in the map: a ball is free when every cell it overlaps is free under
/// `policy`. A cell that overlaps `own_apple` (the target's detected sphere, grown by the
/// detection's error) and is unknown or last hit an apple does not block its grasp: the
/// apple's own surface and what it hides, as its own pixels are to the image check; a cell
/// there whose last hit was wood still blocks.
#[derive(Clone, Copy, Debug)]
pub struct MapSpace<'a> {
    pub map: &'a OccupancyMap,
    pub policy: MapPolicy,
    pub own_apple: Option<(DVec3, f64)>,
}

impl MapSpace<'_> {
    /// The first cell the ball overlaps that blocks it, with its state.
    pub fn blocking(&self, center: DVec3, radius: f64) -> Option<(IVec3, CellState)> {
        let res = self.map.resolution;
        let (lo, hi) = (self.map.key(center - DVec3::splat(radius)), self.map.key(center + DVec3::splat(radius)));
        for x in lo.x..=hi.x {
            for y in lo.y..=hi.y {
                for z in lo.z..=hi.z {
                    let key = IVec3::new(x, y, z);
                    let min = key.as_dvec3() * res;
                    // The cell's nearest point to the ball's centre.
                    if (center.clamp(min, min + DVec3::splat(res)) - center).length() > radius {
                        continue;
                    }
                    let state = self.map.state(key);
                    let blocks = match state {
                        CellState::Free => false,
                        CellState::Unknown => self.policy.unknown_blocks,
                        CellState::Occupied(PixelClass::Leaf) => !self.policy.leaves_yield,
                        CellState::Occupied(_) => true,
                    };
                    let own = matches!(state, CellState::Unknown | CellState::Occupied(PixelClass::Apple))
                        && self.own_apple.is_some_and(|(c, r)| (c.clamp(min, min + DVec3::splat(res)) - c).length() <= r);
                    if blocks && !own {
                        return Some((key, state));
                    }
                }
            }
        }
        None
    }
}

impl crate::planning::hpirc::BallFree for MapSpace<'_> {
    fn ball_free(&self, center: DVec3, radius: f64) -> bool {
        self.blocking(center, radius).is_none()
    }
}

/// A next-best-view score: how many unknown cells within `radius` of `target` a camera at
/// `camera` would see, each cell counted when `in_view` holds its centre (in the camera's range
/// and image) and the way from the camera to it crosses no occupied cell (leaves aside when
/// they yield, as the planner takes them). What lies behind an unknown cell is not known to be
/// hidden, so it counts too.
pub fn unknown_in_view(map: &OccupancyMap, target: DVec3, radius: f64, camera: DVec3, leaves_yield: bool, in_view: impl Fn(DVec3) -> bool) -> usize {
    let (lo, hi) = (map.key(target - DVec3::splat(radius)), map.key(target + DVec3::splat(radius)));
    let mut count = 0;
    for x in lo.x..=hi.x {
        for y in lo.y..=hi.y {
            for z in lo.z..=hi.z {
                let key = IVec3::new(x, y, z);
                let center = map.center(key);
                if center.distance(target) > radius || map.state(key) != CellState::Unknown || !in_view(center) {
                    continue;
                }
                let mut hidden = false;
                traverse(camera, center, map.resolution, |k| {
                    hidden |= k != key && matches!(map.state(k), CellState::Occupied(class) if !(leaves_yield && class == PixelClass::Leaf));
                });
                count += !hidden as usize;
            }
        }
    }
    count
}

/// The rays [`OccupancyMap::insert_frame`] takes from a frame.
pub fn frame_rays(intrinsics: &Intrinsics, world_from_camera: &DAffine3, depth: &[f32], readings: &[f32], classes: &[PixelClass], insertion: Insertion) -> Vec<MapRay> {
    let width = intrinsics.width as usize;
    let stride = insertion.stride.max(1);
    let mut rays = Vec::new();
    for v in (0..intrinsics.height as usize).step_by(stride) {
        for u in (0..width).step_by(stride) {
            let i = v * width + u;
            let free_to = readings[i] as f64;
            if free_to <= 0.0 {
                continue;
            }
            let dir = intrinsics.ray(u as f64, v as f64).as_dvec3();
            // Range along the ray, not along the optical axis.
            let cut = (insertion.max_range_m / dir.length()).min(free_to);
            let returned = depth[i] > 0.0 && (depth[i] as f64) <= cut;
            let z = if returned { depth[i] as f64 } else { cut };
            let end = world_from_camera.transform_point3(dir * z);
            rays.push(MapRay { end, hit: returned.then_some(classes[i]) });
        }
    }
    rays
}

/// Every cell the segment `a` → `b` passes through, `a`'s first and `b`'s last, each once
/// (Amanatides and Woo's traversal on a grid of `resolution`).
pub fn traverse(a: DVec3, b: DVec3, resolution: f64, mut visit: impl FnMut(IVec3)) {
    let key = |p: DVec3| (p / resolution).floor().as_ivec3();
    let (mut cell, last) = (key(a), key(b));
    visit(cell);
    let d = b - a;
    let step = IVec3::new(d.x.signum() as i32, d.y.signum() as i32, d.z.signum() as i32);
    // Parameter t along the segment (0 at a, 1 at b) at which the next boundary is crossed on
    // each axis, and how much t one cell takes.
    let axis = |i: usize| -> (f64, f64) {
        if d[i] == 0.0 {
            return (f64::INFINITY, f64::INFINITY);
        }
        let boundary = (cell[i] + i32::from(d[i] > 0.0)) as f64 * resolution;
        ((boundary - a[i]) / d[i], resolution / d[i].abs())
    };
    let (mut next, delta): (Vec<f64>, Vec<f64>) = (0..3).map(axis).unzip();
    let most = (last - cell).abs().element_sum() as usize;
    for _ in 0..most {
        let i = if next[0] <= next[1] && next[0] <= next[2] { 0 } else if next[1] <= next[2] { 1 } else { 2 };
        if next[i] > 1.0 {
            break;
        }
        cell[i] += step[i];
        next[i] += delta[i];
        visit(cell);
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Whether the segment `a` → `b` meets the closed box of `key` (the slab test).
    fn meets(a: DVec3, b: DVec3, key: IVec3, resolution: f64) -> bool {
        let (lo, hi) = (key.as_dvec3() * resolution, (key.as_dvec3() + 1.0) * resolution);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let d = b - a;
        for i in 0..3 {
            if d[i].abs() < 1e-15 {
                if a[i] < lo[i] || a[i] > hi[i] {
                    return false;
                }
                continue;
            }
            let (ta, tb) = ((lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        t0 <= t1
    }

    #[test]
    fn the_traversal_visits_exactly_the_cells_a_segment_meets() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let res = 0.025;
        for _ in 0..300 {
            let a = DVec3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3));
            let b = a + DVec3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
            let mut visited = Vec::new();
            traverse(a, b, res, |k| visited.push(k));
            let (lo, hi) = ((a.min(b) / res).floor().as_ivec3() - 1, (a.max(b) / res).floor().as_ivec3() + 1);
            let mut met = Vec::new();
            for x in lo.x..=hi.x {
                for y in lo.y..=hi.y {
                    for z in lo.z..=hi.z {
                        if meets(a, b, IVec3::new(x, y, z), res) {
                            met.push(IVec3::new(x, y, z));
                        }
                    }
                }
            }
            let mut sorted = visited.clone();
            sorted.sort_by_key(|k| k.to_array());
            sorted.dedup();
            assert_eq!(sorted.len(), visited.len(), "a cell visited twice");
            met.sort_by_key(|k| k.to_array());
            assert_eq!(sorted, met, "{a} → {b}");
            assert_eq!((visited[0], *visited.last().unwrap()), ((a / res).floor().as_ivec3(), (b / res).floor().as_ivec3()));
        }
    }

    /// A small synthetic frame: a wall of `class` at `z` metres with a hole of sky and a patch
    /// without return in it.
    fn frame(z: f32, class: PixelClass) -> (Intrinsics, Vec<f32>, Vec<f32>, Vec<PixelClass>) {
        let k = Intrinsics::from_fov(12, 9, 60.0, 46.0);
        let n = (k.width * k.height) as usize;
        let (mut depth, mut classes) = (vec![z; n], vec![class; n]);
        for i in 0..n {
            let (u, v) = (i % 12, i / 12);
            if u < 3 && v < 3 {
                depth[i] = 0.0;
                classes[i] = PixelClass::Sky;
            } else if u >= 9 && v >= 6 {
                depth[i] = 0.0;
                classes[i] = PixelClass::Other;
            } else if u == 6 {
                depth[i] = z * 0.6;
                classes[i] = PixelClass::Leaf;
            }
        }
        let readings = crate::sensing::classify::readings(&depth, &classes, 12, 10.0);
        (k, depth, readings, classes)
    }

    #[test]
    fn a_ball_is_free_in_the_map_exactly_when_no_cell_it_overlaps_blocks() {
        // A map with cells of every state; balls tested against every cell by sampling points.
        let mut map = OccupancyMap::new(0.1);
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        for _ in 0..60 {
            let key = IVec3::new(rng.random_range(-3..3), rng.random_range(-3..3), rng.random_range(-3..3));
            let (log_odds, class) = match rng.random_range(0..3) {
                0 => (LOG_ODDS_MISS, None),
                1 => (LOG_ODDS_HIT, Some(PixelClass::Leaf)),
                _ => (LOG_ODDS_HIT, Some(PixelClass::Wood)),
            };
            map.cells.insert(key, Cell { log_odds, class });
        }
        for policy in [MapPolicy { unknown_blocks: true, leaves_yield: true }, MapPolicy { unknown_blocks: false, leaves_yield: false }] {
            let space = MapSpace { map: &map, policy, own_apple: None };
            for _ in 0..300 {
                let center = DVec3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3));
                let radius = rng.random_range(0.01..0.15);
                // Brute force: every cell of the region, by its box's distance to the centre.
                let mut blocked = false;
                for x in -6..6 {
                    for y in -6..6 {
                        for z in -6..6 {
                            let key = IVec3::new(x, y, z);
                            let min = key.as_dvec3() * 0.1;
                            let d = (center.clamp(min, min + DVec3::splat(0.1)) - center).length();
                            let blocks = match map.state(key) {
                                CellState::Free => false,
                                CellState::Unknown => policy.unknown_blocks,
                                CellState::Occupied(PixelClass::Leaf) => !policy.leaves_yield,
                                CellState::Occupied(_) => true,
                            };
                            blocked |= d <= radius && blocks;
                        }
                    }
                }
                assert_eq!(space.blocking(center, radius).is_some(), blocked, "{center} {radius} {policy:?}");
            }
        }
        // The target apple's own cells (apple or unknown, overlapping its grown sphere) do not
        // block its grasp; a wood cell there does, and so do apple cells beyond the sphere.
        let mut one = OccupancyMap::new(0.1);
        one.cells.insert(IVec3::ZERO, Cell { log_odds: LOG_ODDS_HIT, class: Some(PixelClass::Apple) });
        one.cells.insert(IVec3::X, Cell { log_odds: LOG_ODDS_HIT, class: Some(PixelClass::Wood) });
        let hand = MapPolicy { unknown_blocks: true, leaves_yield: true };
        let apple = Some((DVec3::new(-0.02, 0.05, 0.05), 0.03));
        let space = MapSpace { map: &one, policy: hand, own_apple: apple };
        assert_eq!(space.blocking(DVec3::splat(0.05), 0.01), None, "the apple's own cell");
        assert_eq!(space.blocking(DVec3::new(-0.05, 0.05, 0.05), 0.01), None, "the unknown cell it reaches into");
        assert_eq!(space.blocking(DVec3::new(0.15, 0.05, 0.05), 0.01), Some((IVec3::X, CellState::Occupied(PixelClass::Wood))));
        let elsewhere = MapSpace { own_apple: Some((DVec3::splat(-0.5), 0.03)), ..space };
        assert_eq!(elsewhere.blocking(DVec3::splat(0.05), 0.01), Some((IVec3::ZERO, CellState::Occupied(PixelClass::Apple))));
    }

    #[test]
    fn the_view_score_counts_unknown_cells_in_view_that_nothing_occupied_hides() {
        // Round a target at the origin, cells of 0.1 m: a wall of occupied cells at x = 0.3
        // hides the target from a camera at x = 1, not from one at x = −1.
        let mut map = OccupancyMap::new(0.1);
        for y in -3..3 {
            for z in -3..3 {
                map.cells.insert(IVec3::new(3, y, z), Cell { log_odds: LOG_ODDS_HIT, class: Some(PixelClass::Wood) });
            }
        }
        let everywhere = |_: DVec3| true;
        let open = unknown_in_view(&map, DVec3::ZERO, 0.15, DVec3::new(-1.0, 0.0, 0.0), true, everywhere);
        // The cells whose centres lie within 0.15 m of the origin: the eight round it.
        assert_eq!(open, 8);
        assert_eq!(unknown_in_view(&map, DVec3::ZERO, 0.15, DVec3::new(1.0, 0.0, 0.0), true, everywhere), 0);
        // A leaf wall hides nothing when leaves yield; known free cells never count.
        for cell in map.cells.values_mut() {
            cell.class = Some(PixelClass::Leaf);
        }
        assert_eq!(unknown_in_view(&map, DVec3::ZERO, 0.15, DVec3::new(1.0, 0.0, 0.0), true, everywhere), 8);
        assert_eq!(unknown_in_view(&map, DVec3::ZERO, 0.15, DVec3::new(1.0, 0.0, 0.0), false, everywhere), 0);
        map.cells.insert(IVec3::new(0, 0, 0), Cell { log_odds: LOG_ODDS_MISS, class: None });
        assert_eq!(unknown_in_view(&map, DVec3::ZERO, 0.15, DVec3::new(-1.0, 0.0, 0.0), true, everywhere), 7);
        // Out of the camera's view, nothing counts: of the four cells above z = 0, one is free.
        assert_eq!(unknown_in_view(&map, DVec3::ZERO, 0.15, DVec3::new(-1.0, 0.0, 0.0), true, |p: DVec3| p.z > 0.0), 3);
    }

    #[test]
    fn a_map_of_two_frames_matches_brute_force_ray_traversal_in_every_cell() {
        let res = 0.05;
        let insertion = Insertion { stride: 1, max_range_m: 1.5 };
        let poses = [
            DAffine3::from_rotation_translation(glam::DQuat::from_rotation_y(0.3) * glam::DQuat::from_rotation_x(-0.2), DVec3::new(0.013, -0.021, 0.007)),
            DAffine3::from_rotation_translation(glam::DQuat::from_rotation_y(-0.25), DVec3::new(0.31, 0.043, -0.052)),
        ];
        let frames = [frame(0.9, PixelClass::Wood), frame(1.1, PixelClass::Apple)];
        let mut map = OccupancyMap::new(res);
        let mut all_rays = Vec::new();
        for (pose, (k, depth, readings, classes)) in poses.iter().zip(&frames) {
            map.insert_frame(k, pose, depth, readings, classes, insertion);
            all_rays.push((pose.translation, frame_rays(k, pose, depth, readings, classes, insertion)));
        }
        // The rays themselves: sky carves to the range limit; of the patch without return, the
        // pixels near a return carve to what it shows, the one with none near carves nothing;
        // every return ends in a hit.
        let rays = &all_rays[0].1;
        assert_eq!(rays.len(), 12 * 9 - 1);
        for sky in [0, 1, 2, 12, 13, 14, 24, 25, 26] {
            assert_eq!(rays[sky].hit, None);
            assert!((rays[sky].end.distance(poses[0].translation) - 1.5).abs() < 1e-9, "sky ray {sky}");
        }
        assert_eq!(rays.iter().filter(|r| r.hit.is_some()).count(), 12 * 9 - 18);
        // Brute force: every cell near the frames, against every ray, as OctoMap's update says.
        let mut expected: HashMap<IVec3, Cell> = HashMap::new();
        for (origin, rays) in &all_rays {
            let keys: Vec<IVec3> = rays.iter().map(|r| (r.end / res).floor().as_ivec3()).collect();
            let (lo, hi) = rays.iter().fold((*origin, *origin), |(lo, hi), r| (lo.min(r.end), hi.max(r.end)));
            let (lo, hi) = ((lo / res).floor().as_ivec3() - 1, (hi / res).floor().as_ivec3() + 1);
            for x in lo.x..=hi.x {
                for y in lo.y..=hi.y {
                    for z in lo.z..=hi.z {
                        let key = IVec3::new(x, y, z);
                        let hit = rays.iter().zip(&keys).rev().find(|(r, k)| r.hit.is_some() && **k == key).map(|(r, _)| r.hit.unwrap());
                        let missed = rays.iter().zip(&keys).any(|(r, k)| meets(*origin, r.end, key, res) && (r.hit.is_none() || *k != key));
                        if hit.is_none() && !missed {
                            continue;
                        }
                        let c = expected.entry(key).or_insert(Cell { log_odds: 0.0, class: None });
                        if let Some(class) = hit {
                            c.log_odds = (c.log_odds + LOG_ODDS_HIT).min(LOG_ODDS_MAX);
                            c.class = Some(class);
                        } else {
                            c.log_odds = (c.log_odds + LOG_ODDS_MISS).max(LOG_ODDS_MIN);
                        }
                    }
                }
            }
        }
        assert_eq!(map.cells.len(), expected.len());
        for (key, want) in &expected {
            let got = map.cell(*key).unwrap_or_else(|| panic!("{key} unknown in the map"));
            assert!((got.log_odds - want.log_odds).abs() < 1e-6 && got.class == want.class, "{key}: {got:?} against {want:?}");
        }
        // All three states occur, and both classes hit.
        let states: Vec<CellState> = expected.keys().map(|k| map.state(*k)).collect();
        assert!(states.contains(&CellState::Free) && states.contains(&CellState::Occupied(PixelClass::Wood)) && states.contains(&CellState::Occupied(PixelClass::Apple)));
        assert_eq!(map.state(IVec3::new(1000, 0, 0)), CellState::Unknown);
        assert!(map.bytes() >= expected.len() * std::mem::size_of::<(IVec3, Cell)>());
    }
}
