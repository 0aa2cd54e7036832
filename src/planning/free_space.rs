//! The free-space check of the whole planner: a point is free when the depth images show nothing
//! hard within `clearance` of it, in front of or around it. It reads the depth image, each
//! pixel's class (from the image alone: `sensing::classify`), the camera's intrinsics and pose
//! only — never which surface a ray hit, nor any collider. The README gives the same
//! definition, so that an outside planner reproduces it exactly.

use glam::{DAffine3, DVec3};

use crate::scene::LeafRule;
use crate::scene::layout::LEAF_THICKNESS;
use crate::sensing::camera::Intrinsics;
use crate::sensing::classify::PixelClass;
use crate::sensing::nearest::NearestDepth;

/// A depth image with what is needed to test points against it.
#[derive(Clone, Copy, Debug)]
pub struct DepthView<'a> {
    /// Metres along the optical axis, row-major; 0 means no return.
    pub depth: &'a [f32],
    /// Each pixel's class, same layout; `None` reads every pixel as a hard surface.
    pub classes: Option<&'a [PixelClass]>,
    /// The depth up to which each pixel shows its ray free ([`readings`](crate::sensing::classify::readings)); `None` reads each
    /// pixel's depth, a pixel without return vouching for nothing.
    pub readings: Option<&'a [f32]>,
    pub intrinsics: Intrinsics,
    /// The inverse of the camera's pose (OpenCV optical frame: x right, y down, z forward).
    pub camera_from_world: DAffine3,
    pub min_range: f64,
    pub max_range: f64,
    /// Pixels that do not block (the target apple's own blob), same layout as `depth`.
    pub ignore: Option<&'a [bool]>,
    /// `readings`, block by block, if at hand: a window
    /// whose bound clears the point passes without reading its pixels. The answer is the same
    /// without.
    pub nearest: Option<&'a NearestDepth>,
    /// How leaf pixels count.
    pub leaves: LeafRule,
    /// Other frames that may show free what this one's leaves hide (with soft leaves). They
    /// vouch with their own pixels only: nothing of theirs is ignored, and they have no
    /// witnesses of their own.
    pub witnesses: &'a [DepthView<'a>],
}

impl<'a> DepthView<'a> {
    /// A view of `depth` with every pixel hard, nothing ignored, no witnesses.
    pub fn plain(depth: &'a [f32], intrinsics: Intrinsics, camera_from_world: DAffine3, min_range: f64, max_range: f64) -> Self {
        DepthView { depth, classes: None, readings: None, intrinsics, camera_from_world, min_range, max_range, ignore: None, nearest: None, leaves: LeafRule::Walls, witnesses: &[] }
    }

    /// The depth up to which pixel `i` shows its ray free.
    fn free_to(&self, i: usize) -> f64 {
        self.readings.map_or(self.depth[i], |r| r[i]) as f64
    }

    fn class(&self, i: usize) -> PixelClass {
        self.classes.map_or(PixelClass::Other, |c| c[i])
    }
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
    /// A pixel of its window shows something hard (or, with leaves as walls, anything) nearer
    /// than the point plus the clearance.
    Occupied { u: u32, v: u32, depth: f64, class: PixelClass },
    /// A pixel of its window shows a surface but no depth: it vouches for nothing on its ray.
    NoReturn { u: u32, v: u32, class: PixelClass },
    /// A pixel of its window shows a leaf in front of the point's clearance, and no witness shows
    /// free what the leaf hides there.
    Hidden { u: u32, v: u32, depth: f64 },
}

/// The thinnest wood a scene may hold is about 5.6 mm across (the generator's twigs end at a
/// radius of 2.8 mm). What a leaf hides is checked from this far behind its back, with this
/// clearance: a piece of wood against the leaf's back then still reaches into the checked part.
pub const HIDDEN_CLEARANCE_M: f64 = 0.0025;

/// CHECK_VISIBLE: with p = camera_from_world · q, require min_range ≤ p.z ≤ max_range; the
/// ball of radius `clearance` round p, grown by the spacing of neighbouring pixels' rays at its
/// far side ([`ray_spacing`]), must lie in the image (its silhouette's bounding square of pixels,
/// round (⌊u⌋, ⌊v⌋)); every pixel of that square whose ray passes through the grown ball must
/// show its ray free ([`readings`](crate::sensing::classify::readings): its depth; the whole
/// range for sky; for a surface without return, the nearest return within two pixels) up to
/// where the ray leaves it. Pixels in `view.ignore` are skipped. A pixel that falls short blocks, except
/// where the part of its ray within the point's clearance is shown free by one of
/// `view.witnesses` ([`check_segment`], clearance [`HIDDEN_CLEARANCE_M`]): for a surface without
/// any return, all of that part; with soft leaves, for a leaf, the part from [`LEAF_THICKNESS`]
/// + 2 · [`HIDDEN_CLEARANCE_M`] behind it on (a leaf does not block at its own depth).
///
/// Builds before 2026-12-21 read every pixel of the square ⌈clearance · fx / p.z⌉ round the
/// projection up to p.z + clearance: a twig beside the ball, or behind its middle, blocked it.
pub fn check_visible(q: DVec3, view: &DepthView, clearance: f64) -> Result<(), Blocked> {
    let p = view.camera_from_world.transform_point3(q);
    if !(p.z >= view.min_range && p.z <= view.max_range) {
        return Err(Blocked::OutOfRange { z: p.z });
    }
    let k = &view.intrinsics;
    let grown = clearance + ray_spacing(k, p.z + clearance);
    if p.z <= grown {
        return Err(Blocked::OutOfRange { z: p.z });
    }
    let u = k.fx * p.x / p.z + k.cx;
    let v = k.fy * p.y / p.z + k.cy;
    // The silhouette of a ball of radius r at depth z spans r · f / √(z² − r²) pixels each side.
    let w = (grown * k.fx.max(k.fy) / (p.z * p.z - grown * grown).sqrt()).ceil() as i64;
    let (u0, v0) = (u.floor() as i64 - w, v.floor() as i64 - w);
    let (u1, v1) = (u.floor() as i64 + w, v.floor() as i64 + w);
    if u0 < 0 || v0 < 0 || u1 >= k.width as i64 || v1 >= k.height as i64 {
        return Err(Blocked::OutsideImage);
    }
    // No ray leaves the grown ball deeper than this.
    let needed = p.z + grown;
    // Ignored pixels only read deeper than what they vouch for, so the bound holds with them too.
    if let Some(nearest) = view.nearest
        && nearest.lower_bound((u0 as usize, v0 as usize), (u1 as usize, v1 as usize)).is_some_and(|least| least as f64 >= needed)
    {
        return Ok(());
    }
    let width = k.width as usize;
    // Pixels that do not block by themselves, but whose ray within the clearance must be shown
    // free by a witness from this depth on: a soft leaf's from behind its back, a surface
    // without return's from the camera.
    let mut hidden = Vec::new();
    for row in v0 as usize..=v1 as usize {
        for col in u0 as usize..=u1 as usize {
            let i = row * width + col;
            if view.ignore.is_some_and(|m| m[i]) || view.free_to(i) >= needed {
                continue;
            }
            let depth = view.free_to(i);
            if leaves_ball(k.ray(col as f64, row as f64).as_dvec3(), p, grown).is_none_or(|leaves_at| depth >= leaves_at) {
                continue;
            }
            let (u, v, class) = (col as u32, row as u32, view.class(i));
            match class {
                _ if depth <= 0.0 => hidden.push((u, v, None)),
                PixelClass::Leaf if view.leaves == LeafRule::Soft => hidden.push((u, v, Some(depth))),
                _ => return Err(Blocked::Occupied { u, v, depth, class }),
            }
        }
    }
    let witnessed = |&(u, v, leaf): &(u32, u32, Option<f64>)| match leaf {
        Some(depth) => witnessed_along(view, p, clearance, (u, v), depth + LEAF_THICKNESS + 2.0 * HIDDEN_CLEARANCE_M, None),
        None => witnessed_along(view, p, clearance, (u, v), 0.0, Some(p.z + clearance)),
    };
    match hidden.into_iter().find(|h| !witnessed(h)) {
        Some((u, v, Some(depth))) => Err(Blocked::Hidden { u, v, depth }),
        Some((u, v, None)) => Err(Blocked::NoReturn { u, v, class: view.class(v as usize * width + u as usize) }),
        None => Ok(()),
    }
}

/// How far apart neighbouring pixels' rays lie at depth `z`: anything thinner could pass
/// between them unseen.
fn ray_spacing(k: &Intrinsics, z: f64) -> f64 {
    z / k.fx.min(k.fy)
}

/// The depth at which the ray `ray · t` (camera frame, z = 1, t its depth) leaves the ball of
/// `radius` round `p`, if it meets it.
fn leaves_ball(ray: DVec3, p: DVec3, radius: f64) -> Option<f64> {
    let a = ray.length_squared();
    let nearest_t = ray.dot(p) / a;
    let half_chord_squared = (radius * radius - (p.length_squared() - nearest_t * nearest_t * a)) / a;
    (half_chord_squared >= 0.0).then(|| nearest_t + half_chord_squared.sqrt())
}

/// Whether a witness shows free the part of pixel (u, v)'s ray that lies within `clearance` of
/// p (camera frame), from `from` metres along the ray on, with a clearance of
/// [`HIDDEN_CLEARANCE_M`] or, given a depth `widen_to`, as much more as covers the space
/// between neighbouring pixels' rays out to that depth (behind a leaf the clearance must stay
/// thinner than wood; where the pixel shows nothing, no such bound holds).
fn witnessed_along(view: &DepthView, p: DVec3, clearance: f64, (u, v): (u32, u32), from: f64, widen_to: Option<f64>) -> bool {
    let ray = view.intrinsics.ray(u as f64, v as f64).as_dvec3();
    let length = ray.length();
    // Depths t (along the optical axis) at which ray · t lies within `clearance` of p.
    let (a, b, c) = (ray.length_squared(), -2.0 * ray.dot(p), p.length_squared() - clearance * clearance);
    let discriminant = b * b - 4.0 * a * c;
    if discriminant < 0.0 {
        return true;
    }
    let (t_in, t_out) = ((-b - discriminant.sqrt()) / (2.0 * a), (-b + discriminant.sqrt()) / (2.0 * a));
    let t_from = t_in.max(from / length).max(0.0);
    if t_from > t_out {
        return true;
    }
    // Neighbouring pixels' rays lie t_out / fx apart at t_out: the witnesses' clearance must cover
    // what lies between them.
    let radius = widen_to.map_or(HIDDEN_CLEARANCE_M, |z| HIDDEN_CLEARANCE_M.max(z / view.intrinsics.fx.min(view.intrinsics.fy)));
    if t_out > 2.0 * radius * view.intrinsics.fx.min(view.intrinsics.fy) {
        return false;
    }
    let world_from_camera = view.camera_from_world.inverse();
    let (a, b) = (world_from_camera.transform_point3(ray * t_from), world_from_camera.transform_point3(ray * t_out));
    let around = Clearance { radius, step: radius };
    view.witnesses.iter().any(|w| check_segment(a, b, w, around).is_ok())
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

/// The pixels of `view` whose reading puts their point within `radius` of `center` (world): a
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
            let d = view.free_to(i as usize);
            if d <= 0.0 || d >= view.max_range {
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
    own.extend(blob.iter().copied().filter(|&i| view.free_to(i as usize) >= front));
    own
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensing::classify::readings;

    const W: u32 = 64;
    const H: u32 = 48;

    fn intrinsics() -> Intrinsics {
        Intrinsics { width: W, height: H, fx: 50.0, fy: 50.0, cx: 31.5, cy: 23.5 }
    }

    /// A view from the world origin looking along +Z (camera frame = world frame).
    fn view(depth: &[f32]) -> DepthView<'_> {
        DepthView::plain(depth, intrinsics(), DAffine3::IDENTITY, 0.1, 10.0)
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
            let classes: Vec<PixelClass> = depth.iter().map(|&d| if d > 0.0 || rng.random::<bool>() { PixelClass::Wood } else { PixelClass::Sky }).collect();
            let readings = readings(&depth, &classes, W as usize, 10.0);
            let nearest = NearestDepth::new(&readings, W as usize, H as usize);
            for ignored in [None, Some(ignore.as_slice())] {
                let plain = DepthView { ignore: ignored, classes: Some(&classes), readings: Some(&readings), ..view(&depth) };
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
        // The ball grows by the rays' spacing at its far side, (p.z + 0.1) / 50: at p.z = 1.86 it
        // reaches 1.86 + 0.1 + 0.039 = 1.999, still free; a little further it is not.
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 1.86), &v, 0.1), Ok(()));
        assert!(matches!(check_visible(DVec3::new(0.0, 0.0, 1.88), &v, 0.1), Err(Blocked::Occupied { .. })));
        assert!(matches!(check_visible(DVec3::new(0.0, 0.0, 1.95), &v, 0.1), Err(Blocked::Occupied { .. })));
    }

    #[test]
    fn range_and_image_border_limit_what_can_be_certified() {
        let depth = wall(20.0);
        let v = view(&depth);
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 0.05), &v, 0.01), Err(Blocked::OutOfRange { z: 0.05 }));
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, -1.0), &v, 0.01), Err(Blocked::OutOfRange { z: -1.0 }));
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 11.0), &v, 0.01), Err(Blocked::OutOfRange { z: 11.0 }));
        // u = 50 · 0.55 + 31.5 = 59; the ball grown by the rays' spacing (0.1 + 1.1 / 50) spans
        // w = ⌈0.122 · 50 / √(1 − 0.122²)⌉ = 7 pixels: column 66 is past the border (63).
        assert_eq!(check_visible(DVec3::new(0.55, 0.0, 1.0), &v, 0.1), Err(Blocked::OutsideImage));
        // u = 55, ⌊u⌋ + w = 62: inside.
        assert_eq!(check_visible(DVec3::new(0.47, 0.0, 1.0), &v, 0.1), Ok(()));
    }

    #[test]
    fn no_return_is_free_only_where_the_pixel_shows_sky() {
        let depth = wall(0.0);
        let sky = vec![PixelClass::Sky; depth.len()];
        let sky_readings = readings(&depth, &sky, W as usize, 10.0);
        let v = DepthView { classes: Some(&sky), readings: Some(&sky_readings), ..view(&depth) };
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 9.6), &v, 0.1), Ok(()));
        assert!(check_visible(DVec3::new(0.0, 0.0, 9.95), &v, 0.1).is_err());
        // A surface with no return (nearer than the least range, or a dropout) vouches for
        // nothing, and without classes every pixel is a surface.
        let bark = vec![PixelClass::Wood; depth.len()];
        let bark_readings = readings(&depth, &bark, W as usize, 10.0);
        let v = DepthView { classes: Some(&bark), readings: Some(&bark_readings), ..view(&depth) };
        assert!(matches!(check_visible(DVec3::new(0.0, 0.0, 1.0), &v, 0.1), Err(Blocked::NoReturn { class: PixelClass::Wood, .. })));
        assert!(matches!(check_visible(DVec3::new(0.0, 0.0, 1.0), &view(&depth), 0.1), Err(Blocked::NoReturn { .. })));
    }

    /// A twig 5 cm in front of the lens, nearer than the camera's least range, returns no depth;
    /// the corridor behind it, free as far as the wall 2 m away reads, is blocked by it. The
    /// frame is rendered by the camera model itself.
    #[test]
    fn a_twig_before_the_least_range_blocks_the_corridor_behind_it() {
        use crate::sensing::camera::{DepthRange, Layer, render};
        use crate::sensing::classify::classify;
        use crate::sensing::raycast::{RayScene, Shape};
        use glam::{Mat3, Vec3};
        let shapes = vec![
            Shape::Capsule { a: Vec3::new(-0.2, 0.0, 0.05), b: Vec3::new(0.2, 0.0, 0.05), radius: 0.004 },
            Shape::Cuboid { center: Vec3::new(0.0, 0.0, 2.0), rotation: Mat3::IDENTITY, half_extents: Vec3::new(5.0, 5.0, 0.01) },
        ];
        let scene = RayScene::new(&shapes);
        let colors = [crate::scene::Material::Bark.base_color().map(crate::sensing::srgb_to_linear), crate::scene::Material::Ground.base_color().map(crate::sensing::srgb_to_linear)];
        let k = Intrinsics::from_fov(160, 120, 87.0, 58.0);
        let frame = render(&[Layer { scene: &scene, colors: &colors }], &glam::Affine3A::IDENTITY, &k, DepthRange { min: 0.1, max: 10.0 });
        let classes = classify(&frame, &crate::scene::DetectionSpec::default());
        let centre = (k.height as usize / 2) * k.width as usize + k.width as usize / 2;
        assert_eq!((frame.depth[centre], classes[centre]), (0.0, PixelClass::Wood), "the twig shows, without depth");
        let r = readings(&frame.depth, &classes, k.width as usize, 10.0);
        let v = DepthView { classes: Some(&classes), readings: Some(&r), ..DepthView::plain(&frame.depth, k, DAffine3::IDENTITY, 0.1, 10.0) };
        let c = Clearance { radius: 0.02, step: 0.01 };
        let behind = check_segment(DVec3::new(0.0, 0.0, 0.3), DVec3::new(0.0, 0.0, 1.0), &v, c);
        assert!(matches!(behind, Err((_, Blocked::NoReturn { class: PixelClass::Wood, .. }))), "{behind:?}");
        // Beside the twig the same corridor is free.
        assert_eq!(check_segment(DVec3::new(0.0, -0.3, 0.6), DVec3::new(0.0, -0.3, 1.0), &v, c), Ok(()));
    }

    /// With soft leaves a leaf in front of the point does not block it at its own depth, but
    /// what it hides does until a witness shows it free; wood behind the leaf that the witness
    /// sees blocks; with leaves as walls the leaf itself blocks.
    #[test]
    fn a_leaf_hides_what_lies_behind_it_until_a_witness_shows_it() {
        // A leaf 0.15 m ahead over the middle of a view of a wall at 3 m; the point 0.19 m ahead
        // with 4 cm of clearance reaches behind it. (In this coarse test image, pixel rays lie
        // close enough for the witnesses' clearance to cover them out to 0.25 m.)
        let mut depth = wall(3.0);
        let mut classes = vec![PixelClass::Other; depth.len()];
        for row in 18..30 {
            for col in 26..38 {
                depth[row * W as usize + col] = 0.15;
                classes[row * W as usize + col] = PixelClass::Leaf;
            }
        }
        let (q, clearance) = (DVec3::new(0.0, 0.0, 0.19), 0.04);
        let walls = DepthView { classes: Some(&classes), ..view(&depth) };
        assert!(matches!(check_visible(q, &walls, clearance), Err(Blocked::Occupied { class: PixelClass::Leaf, .. })));
        let soft = DepthView { leaves: LeafRule::Soft, ..walls };
        assert!(matches!(check_visible(q, &soft, clearance), Err(Blocked::Hidden { .. })), "no witness: what the leaf hides is unknown");
        // A witness from the side, 2 m off along x and looking along −x, sees the space behind the
        // leaf free as far as its own wall 4 m away.
        let side = DAffine3::from_cols(DVec3::NEG_Z, DVec3::NEG_Y, DVec3::NEG_X, DVec3::new(2.0, 0.0, 0.19));
        let far_wall = wall(4.0);
        let witnesses = [DepthView { camera_from_world: side.inverse(), ..view(&far_wall) }];
        assert_eq!(check_visible(q, &DepthView { witnesses: &witnesses, ..soft }, clearance), Ok(()));
        // With leaves as walls, the witness does not free the leaf's own place.
        assert!(check_visible(q, &DepthView { witnesses: &witnesses, ..walls }, clearance).is_err());
        // The witness sees a twig across the way 2 cm behind the point, inside its clearance: at
        // x = 0 and z = 0.21 the twig is 2 m from the witness, in its column 31.
        let mut twig = wall(4.0);
        for row in 0..H as usize {
            for col in 30..=32 {
                twig[row * W as usize + col] = 1.99;
            }
        }
        let witnesses = [DepthView { camera_from_world: side.inverse(), ..view(&twig) }];
        assert!(matches!(check_visible(q, &DepthView { witnesses: &witnesses, ..soft }, clearance), Err(Blocked::Hidden { .. })));
        // A point in front of the leaf, its clearance short of it, is free with no witness.
        assert_eq!(check_visible(DVec3::new(0.0, 0.0, 0.12), &soft, 0.02), Ok(()));
    }

    /// A pixel blocks only where its ray passes through the ball (grown by the rays' spacing) and
    /// shows something before the ray leaves it: not the corners of the ball's square, and not
    /// what lies beside it or behind where the ray leaves.
    #[test]
    fn a_pixel_blocks_only_where_its_ray_meets_the_ball() {
        // q = (0, 0, 1), clearance 0.1: the rays' spacing at 1.1 m is 1.1 / 50 = 0.022, so the
        // grown ball has radius 0.122. Pixel (c, r)'s ray is ((c − 31.5) / 50, (r − 23.5) / 50, 1);
        // it passes about 50 · |offset| / 50 = |offset| from q at depth 1.
        // (column, row, obstacle depth, blocks):
        for (col, row, depth, blocks) in [
            // Through the middle: the ray leaves the grown ball at about 1.12.
            (31, 23, 1.05, true),
            (31, 23, 1.125, false),
            // 0.09 off, leaving it at about 1.07; the old square rule blocked anything short of 1.1.
            (36, 23, 1.02, true),
            (36, 23, 1.08, false),
            (31, 28, 1.02, true),
            // 0.11 off: outside the ball itself, within its growth, leaving it at about 1.04.
            (37, 23, 1.03, true),
            (37, 23, 1.05, false),
            // 0.13 off, and the square's corner (0.127 off): the ray misses, however near the obstacle.
            (38, 23, 0.5, false),
            (36, 28, 0.5, false),
            (26, 18, 0.5, false),
        ] {
            let mut image = wall(5.0);
            image[row * W as usize + col] = depth;
            let r = check_visible(DVec3::new(0.0, 0.0, 1.0), &view(&image), 0.1);
            assert_eq!(r.is_err(), blocks, "pixel ({col}, {row}) at {depth}: {r:?}");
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
