//! The free-space check of the whole planner: a point is free when a depth image shows nothing
//! within `clearance` of it, in front of or around it. It reads the depth image, the camera's
//! intrinsics and pose only — never which surface a ray hit, nor any collider. The README gives
//! the same definition, so that an outside planner reproduces it exactly.

use glam::{DAffine3, DVec3};

use crate::sensing::camera::Intrinsics;
use crate::sensing::nearest::NearestDepth;

/// A depth image with what is needed to test points against it.
#[derive(Clone, Copy, Debug)]
pub struct DepthView<'a> {
    /// Metres along the optical axis, row-major; 0 means no return.
    pub depth: &'a [f32],
    pub intrinsics: Intrinsics,
    /// The inverse of the camera's pose (OpenCV optical frame: x right, y down, z forward).
    pub camera_from_world: DAffine3,
    pub min_range: f64,
    pub max_range: f64,
    /// Pixels that do not block (the target apple's own blob), same layout as `depth`.
    pub ignore: Option<&'a [bool]>,
    /// `depth`'s block minima, if at hand (with `max_range` for no return): a window whose bound
    /// clears the point passes without reading its pixels. The answer is the same without.
    pub nearest: Option<&'a NearestDepth>,
}

/// How far a check must keep from what the image shows, and how densely it samples segments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// Free space required around a point, metres.
    pub radius: f64,
    /// Largest spacing of the points tested along a segment, metres.
    pub step: f64,
}

/// Why a point is not free.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "why", rename_all = "snake_case")]
pub enum Blocked {
    /// Nearer than the camera's least range, or behind it, or beyond its greatest range.
    OutOfRange { z: f64 },
    /// Its window reaches past the image border.
    OutsideImage,
    /// A pixel of its window reads a depth nearer than the point plus the clearance.
    Occupied { u: u32, v: u32, depth: f64 },
}

/// CHECK_VISIBLE: with p = camera_from_world · q, require min_range ≤ p.z ≤ max_range; project p
/// to (u, v); with w = ⌈clearance · fx / p.z⌉, every pixel of [⌊u⌋−w, ⌊u⌋+w] × [⌊v⌋−w, ⌊v⌋+w] lies
/// in the image and reads a depth ≥ p.z + clearance, a depth of 0 (no return) reading as
/// max_range. Pixels in `view.ignore` are skipped.
pub fn check_visible(q: DVec3, view: &DepthView, clearance: f64) -> Result<(), Blocked> {
    let p = view.camera_from_world.transform_point3(q);
    if !(p.z >= view.min_range && p.z <= view.max_range) {
        return Err(Blocked::OutOfRange { z: p.z });
    }
    let k = &view.intrinsics;
    let u = k.fx * p.x / p.z + k.cx;
    let v = k.fy * p.y / p.z + k.cy;
    let w = (clearance * k.fx / p.z).ceil() as i64;
    let (u0, v0) = (u.floor() as i64 - w, v.floor() as i64 - w);
    let (u1, v1) = (u.floor() as i64 + w, v.floor() as i64 + w);
    if u0 < 0 || v0 < 0 || u1 >= k.width as i64 || v1 >= k.height as i64 {
        return Err(Blocked::OutsideImage);
    }
    let needed = p.z + clearance;
    // Ignored pixels only read deeper than their depth, so the bound holds with them too.
    if let Some(nearest) = view.nearest
        && nearest.no_return as f64 == view.max_range
        && nearest.lower_bound((u0 as usize, v0 as usize), (u1 as usize, v1 as usize)).is_some_and(|least| least as f64 >= needed)
    {
        return Ok(());
    }
    let width = k.width as usize;
    for row in v0 as usize..=v1 as usize {
        for col in u0 as usize..=u1 as usize {
            let i = row * width + col;
            if view.ignore.is_some_and(|m| m[i]) {
                continue;
            }
            let d = view.depth[i] as f64;
            let d = if d <= 0.0 { view.max_range } else { d };
            if d < needed {
                return Err(Blocked::Occupied { u: col as u32, v: row as u32, depth: d });
            }
        }
    }
    Ok(())
}

/// The points a segment is tested at: both ends, and evenly between them at most `step` apart.
pub fn segment_points(a: DVec3, b: DVec3, step: f64) -> impl Iterator<Item = DVec3> {
    let n = ((a.distance(b) / step).ceil() as usize).max(1);
    (0..=n).map(move |i| a.lerp(b, i as f64 / n as f64))
}

/// A segment is free iff every one of its [`segment_points`] is; the first blocked point and why.
pub fn check_segment(a: DVec3, b: DVec3, view: &DepthView, clearance: Clearance) -> Result<(), (DVec3, Blocked)> {
    segment_points(a, b, clearance.step).try_for_each(|q| check_visible(q, view, clearance.radius).map_err(|why| (q, why)))
}

/// A body bounded by balls (world centre, radius) is free iff every ball's centre passes
/// [`check_visible`] with its radius as the clearance; the first blocked centre and why.
pub fn check_balls(balls: impl IntoIterator<Item = (DVec3, f64)>, view: &DepthView) -> Result<(), (DVec3, Blocked)> {
    balls.into_iter().try_for_each(|(c, r)| check_visible(c, view, r).map_err(|why| (c, why)))
}

/// The pixels of `view` whose depth puts their point within `radius` of `center` (world): a
/// detected apple's own surface, found from the image and the detection alone. Only the
/// window around the sphere's projection is searched.
pub fn pixels_within(view: &DepthView, center: DVec3, radius: f64) -> Vec<u32> {
    let p = view.camera_from_world.transform_point3(center);
    let k = &view.intrinsics;
    if p.z <= radius {
        return Vec::new();
    }
    let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
    let w = (radius * k.fx / (p.z - radius)).ceil();
    let cols = (u - w).floor().max(0.0) as u32..((u + w).ceil() as u32 + 1).min(k.width);
    let rows = (v - w).floor().max(0.0) as u32..((v + w).ceil() as u32 + 1).min(k.height);
    let mut inside = Vec::new();
    for row in rows {
        for col in cols.clone() {
            let i = row * k.width + col;
            let d = view.depth[i as usize] as f64;
            if d <= 0.0 {
                continue;
            }
            let q = k.ray(col as f64, row as f64).as_dvec3() * d;
            if q.distance(p) <= radius {
                inside.push(i);
            }
        }
    }
    inside
}

/// The pixels of a detected apple (centre, radius, and its colour `blob`) that do not block
/// its own grasp: those whose point lies within its sphere grown by `tolerance` (the rim colour
/// segmentation leaves out), and the blob's pixels no nearer than the sphere's front, less
/// `blob_tolerance` (depth noise scatters the apple's own face that far in front of it). A blob
/// may hold another apple touching this one in the image; where that apple hangs in front, it
/// hides the space round this one, and it blocks like anything else.
pub fn own_pixels(view: &DepthView, center: DVec3, radius: f64, tolerance: f64, blob_tolerance: f64, blob: &[u32]) -> Vec<u32> {
    let front = view.camera_from_world.transform_point3(center).z - radius - blob_tolerance;
    let mut own = pixels_within(view, center, radius + tolerance);
    own.extend(blob.iter().copied().filter(|&i| view.depth[i as usize] as f64 >= front));
    own
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: u32 = 64;
    const H: u32 = 48;

    fn intrinsics() -> Intrinsics {
        Intrinsics { width: W, height: H, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 }
    }

    /// A view from the world origin looking along +Z (camera frame = world frame).
    fn view(depth: &[f32]) -> DepthView<'_> {
        DepthView { depth, intrinsics: intrinsics(), camera_from_world: DAffine3::IDENTITY, min_range: 0.1, max_range: 10.0, ignore: None, nearest: None }
    }

    fn wall(z: f32) -> Vec<f32> {
        vec![z; (W * H) as usize]
    }

    /// With the frame's block minima at hand, every check gives the same answer (the same
    /// blocking pixel included) as reading every pixel, with and without ignored pixels.
    #[test]
    fn block_minima_change_no_answer() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let (mut passed_at_a_glance, mut blocked) = (0, 0);
        for _ in 0..40 {
            let depth: Vec<f32> = (0..W * H).map(|_| if rng.random::<f32>() < 0.05 { 0.0 } else { rng.random_range(1.0..6.0) }).collect();
            let ignore: Vec<bool> = (0..W * H).map(|_| rng.random::<f32>() < 0.2).collect();
            let nearest = NearestDepth::new(&depth, W as usize, H as usize, 10.0);
            for ignored in [None, Some(ignore.as_slice())] {
                let plain = DepthView { ignore: ignored, ..view(&depth) };
                let quick = DepthView { nearest: Some(&nearest), ..plain };
                for _ in 0..200 {
                    let q = DVec3::new(rng.random_range(-0.8..0.8), rng.random_range(-0.6..0.6), 1.0) * rng.random_range(0.3..4.0);
                    let clearance = rng.random_range(0.0..0.3);
                    let answer = check_visible(q, &plain, clearance);
                    assert_eq!(check_visible(q, &quick, clearance), answer, "{q} with clearance {clearance}");
                    blocked += matches!(answer, Err(Blocked::Occupied { .. })) as usize;
                    let k = intrinsics();
                    let w = (clearance * k.fx / q.z).ceil() as usize;
                    let (u, v) = ((k.fx * q.x / q.z + k.cx).floor() as usize, (k.fy * q.y / q.z + k.cy).floor() as usize);
                    passed_at_a_glance += (answer.is_ok() && u >= w && v >= w && nearest.lower_bound((u - w, v - w), (u + w, v + w)).is_some_and(|b| b as f64 >= q.z + clearance)) as usize;
                }
            }
        }
        assert!(passed_at_a_glance > 500 && blocked > 500, "{passed_at_a_glance} passed by the minima, {blocked} blocked: the test cannot tell");
    }

    /// A blob's pixels count as the apple's own only at or behind its front: an apple in
    /// front that the colour blob took in blocks.
    #[test]
    fn a_blob_pixel_nearer_than_the_apple_is_not_its_own() {
        let mut depth = wall(2.0);
        // The apple, centre 1.0 m ahead, radius 0.05: its face reads 0.95 over its middle pixels;
        // a nearer apple at 0.6 m beside it, in the same blob; a farther pixel of the blob at 1.2.
        let (face, nearer, farther) = (23 * W + 31, 23 * W + 40, 23 * W + 20);
        depth[face as usize] = 0.95;
        depth[nearer as usize] = 0.6;
        depth[farther as usize] = 1.2;
        let v = view(&depth);
        let own = own_pixels(&v, DVec3::new(0.0, 0.0, 1.0), 0.05, 0.01, 0.01, &[face, nearer, farther]);
        assert!(own.contains(&face) && own.contains(&farther), "{own:?}");
        assert!(!own.contains(&nearer), "{own:?}");
        // A noisy pixel of its own face, 3 cm in front of it, is its own within a 4 cm blob
        // tolerance, and the apple in front still is not.
        depth[face as usize] = 0.92;
        let v = view(&depth);
        assert!(!own_pixels(&v, DVec3::new(0.0, 0.0, 1.0), 0.05, 0.01, 0.01, &[face, nearer]).contains(&face));
        let own = own_pixels(&v, DVec3::new(0.0, 0.0, 1.0), 0.05, 0.01, 0.04, &[face, nearer]);
        assert!(own.contains(&face) && !own.contains(&nearer), "{own:?}");
    }

    #[test]
    fn a_point_is_free_in_front_of_a_wall_with_room_to_spare() {
        let depth = wall(2.0);
        let v = view(&depth);
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 1.0), &v, 0.1), Ok(()));
        // p.z + clearance = 2.0 exactly is still free; a hair further is not.
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 1.9), &v, 0.1), Ok(()));
        assert!(matches!(check_visible(DVec3::new(0.0, 0.0, 1.95), &v, 0.1), Err(Blocked::Occupied { .. })));
    }

    #[test]
    fn range_and_image_border_limit_what_can_be_certified() {
        let depth = wall(20.0);
        let v = view(&depth);
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 0.05), &v, 0.01), Err(Blocked::OutOfRange { z: 0.05 }));
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, -1.0), &v, 0.01), Err(Blocked::OutOfRange { z: -1.0 }));
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 11.0), &v, 0.01), Err(Blocked::OutOfRange { z: 11.0 }));
        // u = 50 · 0.55 + 31.5 = 59, w = ⌈0.1 · 50⌉ = 5: column 64 is past the border (63).
        assert_eq!(check_visible(DVec3::new(0.55, 0.0, 1.0), &v, 0.1), Err(Blocked::OutsideImage));
        // u = 57.5, ⌊u⌋ + w = 62: inside.
        assert_eq!(check_visible(DVec3::new(0.52, 0.0, 1.0), &v, 0.1), Ok(()));
    }

    #[test]
    fn no_return_reads_as_the_greatest_range() {
        let depth = wall(0.0);
        let v = view(&depth);
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 9.85), &v, 0.1), Ok(()));
        assert!(check_visible(DVec3::new(0.0, 0.0, 9.95), &v, 0.1).is_err());
    }

    #[test]
    fn the_window_is_exactly_w_pixels_each_side() {
        // A near obstacle at one pixel: q projects to (31.5, 23.5), so ⌊u⌋ = 31, ⌊v⌋ = 23; at
        // z = 1 with clearance 0.1, w = 5: columns 26..=36 and rows 18..=28 are tested.
        for (col, row, blocks) in [(26, 23, true), (36, 23, true), (25, 23, false), (37, 23, false), (31, 18, true), (31, 28, true), (31, 17, false), (31, 29, false), (36, 28, true)] {
            let mut depth = wall(5.0);
            depth[row * W as usize + col] = 0.5;
            let v = view(&depth);
            let r = check_visible(DVec3::new(0.0, 0.0, 1.0), &v, 0.1);
            assert_eq!(r.is_err(), blocks, "pixel ({col}, {row}): {r:?}");
        }
    }

    #[test]
    fn ignored_pixels_do_not_block() {
        let mut depth = wall(5.0);
        let mut ignore = vec![false; depth.len()];
        for i in [23 * W as usize + 31, 24 * W as usize + 32] {
            depth[i] = 1.02;
            ignore[i] = true;
        }
        let mut v = view(&depth);
        assert!(check_visible(DVec3::new(0.0, 0.0, 1.0), &v, 0.1).is_err());
        v.ignore = Some(&ignore);
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 1.0), &v, 0.1), Ok(()));
    }

    #[test]
    fn the_camera_pose_is_applied() {
        // Camera at (0, 0, -1) in the world: the world point (0, 0, 0.8) is 1.8 m in front.
        let depth = wall(2.0);
        let mut v = view(&depth);
        v.camera_from_world = DAffine3::from_translation(DVec3::new(0.0, 0.0, 1.0));
        assert!(check_visible(DVec3::new(0.0, 0.0, 0.8), &v, 0.25).is_err());
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 0.8), &v, 0.15), Ok(()));
    }

    #[test]
    fn a_segment_is_free_only_if_every_sampled_point_is() {
        // A post at 1.02 m covering columns 40..=45: the segment from x = 0 to x = 0.3 at z = 1
        // (u from 31.5 to 46.5, w = 3) runs into its window; the one from x = −0.3 to 0 does not.
        let mut depth = wall(5.0);
        for row in 0..H as usize {
            for col in 40..=45 {
                depth[row * W as usize + col] = 1.02;
            }
        }
        let v = view(&depth);
        let c = Clearance { radius: 0.05, step: 0.01 };
        assert_eq!(check_segment(DVec3::new(-0.3, 0.0, 1.0), DVec3::new(0.0, 0.0, 1.0), &v, c), Ok(()));
        let (at, why) = check_segment(DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.3, 0.0, 1.0), &v, c).unwrap_err();
        assert!(matches!(why, Blocked::Occupied { u: 40, .. }), "{why:?} at {at}");
        let points: Vec<DVec3> = segment_points(DVec3::ZERO, DVec3::X, 0.3).collect();
        assert_eq!(points.len(), 5, "ends included, spacing at most 0.3");
        assert!(points.windows(2).all(|p| p[0].distance(p[1]) <= 0.3 + 1e-12));
    }

    #[test]
    fn the_pixels_within_a_sphere_are_those_whose_points_lie_in_it() {
        // A wall at z = 1 and a sphere of radius 0.1 centred on it, on the optical axis: the
        // wall's points within 0.1 of the centre form a disc of 0.1 · fx = 5 pixels' radius.
        let depth = wall(1.0);
        let inside = pixels_within(&view(&depth), DVec3::new(0.0, 0.0, 1.0), 0.1);
        let at = |u: u32, v: u32| inside.contains(&(v * W + u));
        assert!(at(32, 24) && at(36, 24) && at(32, 28));
        assert!(!at(38, 24) && !at(32, 30) && !at(36, 28));
        // No pixel of a sphere off the wall.
        assert!(pixels_within(&view(&depth), DVec3::new(0.0, 0.0, 1.5), 0.1).is_empty());
    }
}
