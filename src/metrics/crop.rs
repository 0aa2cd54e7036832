//! A tree's crop and canopy as an orchard scientist would measure them, from the scene's true
//! geometry: how much leaf it carries over the ground it shades (leaf area index) and in the
//! space it fills (leaf area density), and how deep its apples hang behind the canopy face G
//! looks at. `pomona crop` sets these beside published orchard figures (README, "The crop
//! against real orchards"). Pure: no Bevy.

use glam::{DVec2, DVec3};

use crate::scene::SceneGeometry;
use crate::scene::layout::LEAF_ASPECT;

/// The canopy face G looks at lies this far into the leaves along G's line of sight: the
/// depth that this share of leaves lies in front of. A lower share would follow a stray leaf.
pub const FACE_LEAF_SHARE: f64 = 0.05;

/// One tree's canopy figures.
#[derive(Clone, Debug, PartialEq)]
pub struct Canopy {
    /// One-sided area of all leaves, m².
    pub leaf_area_m2: f64,
    /// Area of the canopy's footprint on the ground (the convex hull of the leaves' centres
    /// seen from above), m².
    pub footprint_m2: f64,
    /// The footprint times the height the leaves span, m³: the canopy as a prism.
    pub volume_m3: f64,
    /// Each apple's depth behind the canopy face, along G's horizontal line of sight (negative
    /// in front of it), metres, in the scene's order.
    pub apple_depths_m: Vec<f64>,
}

impl Canopy {
    /// Leaf area index: leaf area over the ground the canopy covers.
    pub fn leaf_area_index(&self) -> f64 {
        self.leaf_area_m2 / self.footprint_m2
    }

    /// Leaf area density: leaf area over the canopy's volume, m² / m³.
    pub fn leaf_area_density(&self) -> f64 {
        self.leaf_area_m2 / self.volume_m3
    }
}

/// The canopy figures of `geometry`, seen along `toward` (from G into the tree; only its
/// horizontal part counts). `None` for a tree with fewer than three leaves, whose footprint
/// has no area.
pub fn canopy(geometry: &SceneGeometry, toward: DVec3) -> Option<Canopy> {
    let axis = toward.with_z(0.0).try_normalize()?;
    let centres: Vec<DVec3> = geometry.leaves.iter().map(|l| l.center).collect();
    let footprint_m2 = hull_area(&centres.iter().map(|c| c.truncate()).collect::<Vec<_>>());
    if centres.len() < 3 || footprint_m2 <= 0.0 {
        return None;
    }
    let (low, high) = centres.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| (lo.min(c.z), hi.max(c.z)));
    let leaf_area_m2 = geometry.leaves.iter().map(|l| l.size * l.size * LEAF_ASPECT).sum();
    let mut depths: Vec<f64> = centres.iter().map(|c| c.dot(axis)).collect();
    depths.sort_by(f64::total_cmp);
    let face = quantile(&depths, FACE_LEAF_SHARE);
    let apple_depths_m = geometry.apples.iter().map(|a| a.position.dot(axis) - face).collect();
    Some(Canopy { leaf_area_m2, footprint_m2, volume_m3: footprint_m2 * (high - low), apple_depths_m })
}

/// The value of `sorted` (ascending, not empty) that `share` of its values lie before (nearest
/// rank, rounding down).
pub fn quantile(sorted: &[f64], share: f64) -> f64 {
    sorted[((share * sorted.len() as f64) as usize).min(sorted.len() - 1)]
}

/// The area of the convex hull of `points` (Andrew's monotone chain, then the shoelace sum).
fn hull_area(points: &[DVec2]) -> f64 {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return 0.0;
    }
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::with_capacity(2 * p.len());
    for pass in [p.clone(), p.iter().rev().copied().collect()] {
        let floor = hull.len();
        for &q in &pass {
            while hull.len() >= floor + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    (0..hull.len()).map(|i| hull[i].perp_dot(hull[(i + 1) % hull.len()])).sum::<f64>().abs() / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{AppleSpec, LeafSpec};

    fn leaf(x: f64, y: f64, z: f64) -> LeafSpec {
        LeafSpec { center: DVec3::new(x, y, z), normal: DVec3::Y, size: 0.1 }
    }

    #[test]
    fn a_hull_has_the_area_of_its_outline_whatever_lies_inside() {
        let square = [DVec2::ZERO, DVec2::X, DVec2::ONE, DVec2::Y, DVec2::splat(0.5), DVec2::new(0.2, 0.7), DVec2::X];
        assert!((hull_area(&square) - 1.0).abs() < 1e-12);
        let triangle = [DVec2::ZERO, DVec2::new(2.0, 0.0), DVec2::new(0.0, 3.0), DVec2::new(1.0, 0.0)];
        assert!((hull_area(&triangle) - 3.0).abs() < 1e-12);
        assert_eq!(hull_area(&[DVec2::ZERO, DVec2::X, DVec2::new(2.0, 0.0)]), 0.0, "points on a line have no area");
    }

    /// A block of leaves 1 m wide (x), 0.5 m deep (y) and 2 m tall, a leaf every 10 cm: the
    /// figures follow from the count, and an apple's depth from the face's 5 % of leaves.
    #[test]
    fn a_block_of_leaves_gives_its_index_density_and_depths() {
        let mut leaves = Vec::new();
        for i in 0..=10 {
            for j in 0..=5 {
                for k in 0..=20 {
                    leaves.push(leaf(i as f64 * 0.1, j as f64 * 0.1, 1.0 + k as f64 * 0.1));
                }
            }
        }
        let apples = vec![AppleSpec { label: None, position: DVec3::new(0.5, 0.3, 1.5), radius: 0.04 }];
        let geometry = SceneGeometry { branches: Vec::new(), leaves, apples };
        // G looks along +y (slanted upward: only the horizontal part counts).
        let c = canopy(&geometry, DVec3::new(0.0, 1.0, 0.4)).expect("a canopy");
        let count = 11.0 * 6.0 * 21.0;
        assert!((c.leaf_area_m2 - count * 0.1 * 0.1 * LEAF_ASPECT).abs() < 1e-9);
        assert!((c.footprint_m2 - 0.5).abs() < 1e-9 && (c.volume_m3 - 1.0).abs() < 1e-9, "{c:?}");
        assert!((c.leaf_area_index() - count * 0.006 / 0.5).abs() < 1e-9);
        assert!((c.leaf_area_density() - count * 0.006).abs() < 1e-9);
        // The face: 5 % of the 1386 leaves lie in front of it, all in the first layer (y = 0,
        // a sixth of them), so it is at y = 0 and the apple hangs 0.3 m behind it.
        assert!((c.apple_depths_m[0] - 0.3).abs() < 1e-9, "{:?}", c.apple_depths_m);
        assert!(canopy(&SceneGeometry { leaves: geometry.leaves[..2].to_vec(), ..geometry.clone() }, DVec3::Y).is_none());
    }
}
