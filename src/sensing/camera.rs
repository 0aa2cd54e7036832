//! The pinhole RGB-D camera: intrinsics from resolution and field of view, one exact ray per pixel
//! against the scene's primitives, Lambert-shaded colour, optical-axis depth, and a seeded noise
//! model. Pure: no Bevy. Colour and depth come from the same rays (RealSense's "aligned depth").

use glam::{Affine3A, DVec3, Vec3};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::raycast::{Candidate, Frustum, RayScene};
use crate::scene::CameraSpec;

/// Pinhole intrinsics in the OpenCV convention: pixel (u, v) (integer coordinates at pixel
/// centres) sees the ray ((u − cx)/fx, (v − cy)/fy, 1) in the optical frame (x right, y down,
/// z forward).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    pub fn from_fov(width: u32, height: u32, hfov_deg: f64, vfov_deg: f64) -> Self {
        Self {
            width,
            height,
            fx: width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan(),
            fy: height as f64 / 2.0 / (vfov_deg.to_radians() / 2.0).tan(),
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
        }
    }

    pub fn from_spec(spec: &CameraSpec) -> Self {
        Self::from_fov(spec.width, spec.height, spec.hfov_deg, spec.vfov_deg())
    }

    /// The pixel a camera-frame point projects to (it may lie outside the image), if in front.
    pub fn project(&self, p: Vec3) -> Option<(f64, f64)> {
        (p.z > 1e-6).then(|| (self.fx * p.x as f64 / p.z as f64 + self.cx, self.fy * p.y as f64 / p.z as f64 + self.cy))
    }

    /// The image of a cone of rays (camera frame: unit `axis`, half-angle `alpha`, as a sphere's
    /// outline is), sampled at `n` points; `None` if part of it lies behind the camera.
    pub fn cone_outline(&self, axis: DVec3, alpha: f64, n: usize) -> Option<Vec<(f64, f64)>> {
        let (u_axis, v_axis) = (axis.any_orthonormal_vector(), axis.cross(axis.any_orthonormal_vector()));
        (0..n)
            .map(|i| {
                let t = i as f64 / n as f64 * std::f64::consts::TAU;
                let ray = axis * alpha.cos() + (u_axis * t.cos() + v_axis * t.sin()) * alpha.sin();
                self.project(ray.as_vec3())
            })
            .collect()
    }

    /// The pixel bounds (u0, v0, u1, v1) of a cone's image, see [`cone_outline`](Self::cone_outline).
    pub fn cone_bounds(&self, axis: DVec3, alpha: f64) -> Option<(f64, f64, f64, f64)> {
        let points = self.cone_outline(axis, alpha, 32)?;
        Some(points.iter().fold((f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY), |b, &(u, v)| (b.0.min(u), b.1.min(v), b.2.max(u), b.3.max(v))))
    }

    pub fn contains(&self, u: f64, v: f64) -> bool {
        u >= -0.5 && v >= -0.5 && u < self.width as f64 - 0.5 && v < self.height as f64 - 0.5
    }

    /// Direction (not normalised, z = 1) of the ray through pixel (u, v).
    pub fn ray(&self, u: f64, v: f64) -> Vec3 {
        Vec3::new(((u - self.cx) / self.fx) as f32, ((v - self.cy) / self.fy) as f32, 1.0)
    }
}

/// One layer of surfaces to render: primitives and the base colour of each (linear 0..1 RGB).
pub struct Layer<'a> {
    pub scene: &'a RayScene,
    pub colors: &'a [[f32; 3]],
}

/// An RGB-D frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub intrinsics: Intrinsics,
    /// Metres along the optical axis, 0 where there is no return; row-major.
    pub depth: Vec<f32>,
    /// sRGB colour, row-major.
    pub color: Vec<[u8; 3]>,
    /// What each pixel's ray hit first: `(layer << 24) | primitive`, or `NO_HIT`. Ground truth:
    /// for evaluation and the audit only, never for detection.
    pub hit: Vec<u32>,
    /// |cos| of the angle between each pixel's ray and the surface normal (0 for no hit).
    pub incidence: Vec<f32>,
}

pub const NO_HIT: u32 = u32::MAX;
/// Colour of a ray that hits nothing.
pub const SKY: [u8; 3] = [158, 192, 230];
/// Direction towards the light, world frame (sun high, behind the arms).
const LIGHT: Vec3 = Vec3::new(0.3, -0.5, 0.81);

/// Range limits of the depth stream, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthRange {
    pub min: f32,
    pub max: f32,
}

/// Linear light (clamped to 0–1) to an 8-bit sRGB value, by the formula.
fn to_srgb_by_formula(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

const SRGB_BUCKETS: usize = 4096;

/// Where the 8-bit sRGB value steps up, and the value at each of [`SRGB_BUCKETS`] even points.
struct SrgbTable {
    steps: [f32; 255],
    counts: [u8; SRGB_BUCKETS + 1],
}

impl SrgbTable {
    fn get() -> &'static Self {
        SRGB_TABLE.get_or_init(Self::new)
    }

    /// [`to_srgb_by_formula`] without a `powf` per call (it runs three times a pixel): the value is
    /// how many of the 255 points at which the formula steps up lie at or below `linear`, counted
    /// from a table of the counts at 4,096 even points. The same answer for every `f32` (a test
    /// checks all of 0–1).
    #[inline]
    fn encode(&self, linear: f32) -> u8 {
        let c = linear.clamp(0.0, 1.0);
        if c.is_nan() {
            return 0;
        }
        let mut k = self.counts[(c * SRGB_BUCKETS as f32) as usize] as usize;
        while k < 255 && self.steps[k] <= c {
            k += 1;
        }
        while k > 0 && self.steps[k - 1] > c {
            k -= 1;
        }
        k as u8
    }

    fn new() -> Self {
        let steps = srgb_steps();
        let counts = std::array::from_fn(|b| steps.partition_point(|&step| step <= b as f32 / SRGB_BUCKETS as f32) as u8);
        Self { steps, counts }
    }
}

static SRGB_TABLE: std::sync::OnceLock<SrgbTable> = std::sync::OnceLock::new();

/// For each value k in 1..=255, the least `f32` the formula turns into k or more (it never
/// steps down: the test over every `f32` would see it).
fn srgb_steps() -> [f32; 255] {
    std::array::from_fn(|i| {
        let k = i as u8 + 1;
        let (mut lo, mut hi) = (0.0f32.to_bits(), 1.0f32.to_bits());
        // The formula gives k or more at `hi` and less at `lo`: halve the bits between them.
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if to_srgb_by_formula(f32::from_bits(mid)) >= k { hi = mid } else { lo = mid }
        }
        f32::from_bits(hi)
    })
}

/// Renders the view from `world_from_camera` (optical frame) with one ray per pixel, bands of
/// rows in parallel. Exact and noise-free; [`apply_noise`] adds the sensor's noise. The image is
/// cut into tiles of [`TILE`] × [`TILE`] pixels; each layer's BVH is walked once per tile for the
/// primitives the tile's pyramid of rays may meet, and each ray then tries only those.
pub fn render(layers: &[Layer], world_from_camera: &Affine3A, intrinsics: &Intrinsics, range: DepthRange) -> Frame {
    render_with(layers, world_from_camera, intrinsics, range, Casting::Tiles)
}

/// [`render`] walking the BVH for every ray, without tiles: the same frame, the slower way (for
/// the benchmark, which measures what tiles gain).
pub fn render_ray_by_ray(layers: &[Layer], world_from_camera: &Affine3A, intrinsics: &Intrinsics, range: DepthRange) -> Frame {
    render_with(layers, world_from_camera, intrinsics, range, Casting::RayByRay)
}

/// [`render`] testing every primitive for every ray, without the BVH: the reference it must match.
pub fn render_reference(layers: &[Layer], world_from_camera: &Affine3A, intrinsics: &Intrinsics, range: DepthRange) -> Frame {
    render_with(layers, world_from_camera, intrinsics, range, Casting::EveryPrimitive)
}

/// How [`render_with`] finds each ray's hit.
#[derive(Clone, Copy, PartialEq)]
enum Casting {
    /// Among the primitives gathered for the ray's tile.
    Tiles,
    /// Walking the BVH.
    RayByRay,
    /// Against every primitive.
    EveryPrimitive,
}

/// The side of the square tiles [`render`] gathers primitives for, pixels.
const TILE: usize = 16;

fn render_with(layers: &[Layer], world_from_camera: &Affine3A, intrinsics: &Intrinsics, range: DepthRange, casting: Casting) -> Frame {
    let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
    let mut depth = vec![0.0f32; w * h];
    let mut color = vec![SKY; w * h];
    let mut hit = vec![NO_HIT; w * h];
    let mut incidence = vec![0.0f32; w * h];
    let origin: Vec3 = world_from_camera.translation.into();
    let rotation = world_from_camera.matrix3;
    let light = LIGHT.normalize();
    let srgb = SrgbTable::get();
    let band = TILE * w;
    depth
        .par_chunks_mut(band)
        .zip(color.par_chunks_mut(band))
        .zip(hit.par_chunks_mut(band))
        .zip(incidence.par_chunks_mut(band))
        .enumerate()
        .for_each(|(b, (((depth_band, color_band), hit_band), incidence_band))| {
            let v0 = b * TILE;
            let rows = depth_band.len() / w;
            let mut candidates: Vec<Vec<Candidate>> = vec![Vec::new(); layers.len()];
            for u0 in (0..w).step_by(TILE) {
                let columns = TILE.min(w - u0);
                if casting == Casting::Tiles {
                    let frustum = tile_frustum(intrinsics, world_from_camera, (u0, v0), (u0 + columns, v0 + rows));
                    for (layer, found) in layers.iter().zip(&mut candidates) {
                        layer.scene.gather(&frustum, f32::INFINITY, found);
                    }
                }
                for dv in 0..rows {
                    for u in u0..u0 + columns {
                        let (dir, inv_len) = pixel_ray(intrinsics, &rotation, u, v0 + dv);
                        let mut best: Option<(f32, u32, Vec3, [f32; 3])> = None;
                        for (layer_index, (layer, found)) in layers.iter().zip(&candidates).enumerate() {
                            let t_max = best.map_or(f32::INFINITY, |b| b.0);
                            let cast = match casting {
                                Casting::Tiles => layer.scene.cast_among(found, origin, dir, RAY_START_M, t_max),
                                Casting::RayByRay => layer.scene.cast(origin, dir, RAY_START_M, t_max),
                                Casting::EveryPrimitive => layer.scene.cast_brute_force(origin, dir, RAY_START_M, t_max),
                            };
                            if let Some(found) = cast {
                                best = Some((found.t, ((layer_index as u32) << 24) | found.id, found.normal, layer.colors[found.id as usize]));
                            }
                        }
                        let i = dv * w + u;
                        if let Some((t, id, normal, base)) = best {
                            let n = if normal.dot(dir) > 0.0 { -normal } else { normal };
                            let shade = 0.35 + 0.65 * n.dot(light).max(0.0);
                            color_band[i] = base.map(|c| srgb.encode(c * shade));
                            hit_band[i] = id;
                            incidence_band[i] = n.dot(dir).abs();
                            let z = t * inv_len;
                            if z >= range.min && z <= range.max {
                                depth_band[i] = z;
                            }
                        }
                    }
                }
            }
        });
    Frame { intrinsics: *intrinsics, depth, color, hit, incidence }
}

/// The pyramid holding the rays of pixels `from.0..to.0` × `from.1..to.1`, grown by a pixel on
/// every side so that rounding cannot put a ray of the tile outside it.
fn tile_frustum(intrinsics: &Intrinsics, world_from_camera: &Affine3A, from: (usize, usize), to: (usize, usize)) -> Frustum {
    let (u0, v0, u1, v1) = (from.0 as f64 - 1.0, from.1 as f64 - 1.0, to.0 as f64, to.1 as f64);
    let corner = |u: f64, v: f64| glam::DVec3::new((u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, 1.0);
    let corners = [corner(u0, v0), corner(u0, v1), corner(u1, v1), corner(u1, v0)];
    let middle = corner((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    let rotation = world_from_camera.matrix3.as_dmat3();
    let normals = std::array::from_fn(|k| {
        let n = corners[k].cross(corners[(k + 1) % 4]);
        let inward = if n.dot(middle) < 0.0 { -n } else { n };
        glam::Vec3A::from((rotation * inward).as_vec3())
    });
    Frustum { origin: world_from_camera.translation, normals }
}

/// The world-frame unit direction of pixel (u, v)'s ray, and the reciprocal of the length of its
/// z = 1 direction (which turns distance along the ray into depth along the optical axis).
#[inline]
fn pixel_ray(intrinsics: &Intrinsics, rotation: &glam::Mat3A, u: usize, v: usize) -> (Vec3, f32) {
    let ray_cam = intrinsics.ray(u as f64, v as f64);
    let inv_len = ray_cam.length_recip();
    (Vec3::from(*rotation * glam::Vec3A::from(ray_cam * inv_len)), inv_len)
}

/// Which pixels' rays meet any of `scene`'s primitives (at any range): where known geometry covers
/// the image, as [`render`]'s `hit` shows it. Rays are cast only inside the rectangle that the
/// primitives' bounding boxes project to, grown by two pixels against rounding: no ray outside it
/// can meet them, so the mask is the one casting every pixel's ray gives, at a fraction of the
/// cost when the primitives cover a small part of the view.
pub fn coverage(scene: &RayScene, world_from_camera: &Affine3A, intrinsics: &Intrinsics) -> Vec<bool> {
    let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
    let mut covered = vec![false; w * h];
    let Some((u0, v0, u1, v1)) = projected_window(scene, world_from_camera, intrinsics) else {
        return covered;
    };
    let origin: Vec3 = world_from_camera.translation.into();
    for v in v0..v1 {
        for u in u0..u1 {
            let (dir, _) = pixel_ray(intrinsics, &world_from_camera.matrix3, u, v);
            covered[v * w + u] = scene.cast(origin, dir, RAY_START_M, f32::INFINITY).is_some();
        }
    }
    covered
}

/// Which pixels show `body` (say, a robot's own links where they stood): those whose reading
/// (`readings`, z; 0 where a pixel shows nothing) puts what they see within `padding` of it.
/// Depth pipelines filter their robot's own body out this way (MoveIt's self filter, with its
/// padding); something more than `padding` in front of the body still shows as itself.
pub fn showing(body: &RayScene, world_from_camera: &Affine3A, intrinsics: &Intrinsics, readings: &[f32], padding: f32) -> Vec<bool> {
    let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
    let mut shown = vec![false; w * h];
    let Some((u0, v0, u1, v1)) = projected_window(body, world_from_camera, intrinsics) else {
        return shown;
    };
    // Only the pixels whose rays may meet the body (its window, grown by two pixels) are
    // tried: a reading further out in the image, in the padding round the body, still shows as
    // itself, which errs on the side of something being there.
    for v in v0..v1 {
        for u in u0..u1 {
            let i = v * w + u;
            if readings[i] > 0.0 {
                let at = world_from_camera.transform_point3(intrinsics.ray(u as f64, v as f64) * readings[i]);
                shown[i] = body.overlapping_ball(at, padding, |_| false).is_some();
            }
        }
    }
    shown
}

/// Where rays start, metres from the camera: nearer surfaces are not seen.
const RAY_START_M: f32 = 1e-4;

/// The pixel rectangle (columns `u0..u1`, rows `v0..v1`) outside which no ray meets `scene`, if any
/// ray can. Each bounding box is clipped to the half-space in front of the camera (a hit within the
/// field of view lies at least half its distance in front), and its corners and edge crossings
/// projected.
fn projected_window(scene: &RayScene, world_from_camera: &Affine3A, intrinsics: &Intrinsics) -> Option<(usize, usize, usize, usize)> {
    const MARGIN_PX: f64 = 2.0;
    let near = RAY_START_M as f64 * 0.5;
    let camera_from_world = world_from_camera.inverse();
    let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
    for (min, max) in scene.primitive_bounds() {
        let corners: Vec<glam::DVec3> = (0..8)
            .map(|k| {
                let corner = Vec3::new(if k & 1 == 0 { min.x } else { max.x }, if k & 2 == 0 { min.y } else { max.y }, if k & 4 == 0 { min.z } else { max.z });
                camera_from_world.transform_point3(corner).as_dvec3()
            })
            .collect();
        let mut points: Vec<glam::DVec3> = corners.iter().copied().filter(|c| c.z >= near).collect();
        for a in 0..8 {
            for axis in [1, 2, 4] {
                let b = a | axis;
                let (p, q) = (corners[a], corners[b]);
                if b != a && (p.z - near) * (q.z - near) < 0.0 {
                    points.push(p + (q - p) * ((near - p.z) / (q.z - p.z)));
                }
            }
        }
        for p in points {
            let (u, v) = (intrinsics.fx * p.x / p.z + intrinsics.cx, intrinsics.fy * p.y / p.z + intrinsics.cy);
            lo = (lo.0.min(u), lo.1.min(v));
            hi = (hi.0.max(u), hi.1.max(v));
        }
    }
    let clamp = |x: f64, n: u32| x.clamp(0.0, n as f64) as usize;
    let (u0, u1) = (clamp((lo.0 - MARGIN_PX).floor(), intrinsics.width), clamp((hi.0 + MARGIN_PX).ceil() + 1.0, intrinsics.width));
    let (v0, v1) = (clamp((lo.1 - MARGIN_PX).floor(), intrinsics.height), clamp((hi.1 + MARGIN_PX).ceil() + 1.0, intrinsics.height));
    (u0 < u1 && v0 < v1).then_some((u0, v0, u1, v1))
}

/// The D435-like noise model: depth noise with σ = `depth_sigma_per_m2` · z² (2 % at 2 m by
/// default), dropouts at depth edges and where the surface is seen at a grazing angle (the
/// chance rising to 1 as the incidence goes from `grazing_cos` to edge-on), and Gaussian
/// colour noise of `color_sigma` levels, rounded to whole levels. Rows draw from streams derived
/// from `seed`, so the result does not depend on the number of threads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    pub depth_sigma_per_m2: f32,
    /// Chance a pixel next to a depth jump over 5 cm returns nothing.
    pub edge_dropout: f32,
    /// Below this |cos| of the incidence angle returns start to drop out.
    pub grazing_cos: f32,
    pub color_sigma: f32,
}

impl Noise {
    /// The depth noise's σ at depth `z`, metres.
    pub fn depth_sigma(&self, z: f64) -> f64 {
        self.depth_sigma_per_m2 as f64 * z * z
    }
}

impl Default for Noise {
    fn default() -> Self {
        Self { depth_sigma_per_m2: 0.01, edge_dropout: 0.5, grazing_cos: 0.15, color_sigma: 4.0 }
    }
}

/// Standard normal draws, two from each Box–Muller transform.
#[derive(Default)]
struct Normals {
    spare: Option<f32>,
}

impl Normals {
    fn next(&mut self, rng: &mut ChaCha8Rng) -> f32 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1: f32 = rng.random_range(f32::EPSILON..1.0);
        let u2: f32 = rng.random();
        let r = (-2.0 * u1.ln()).sqrt();
        let (sin, cos) = (std::f32::consts::TAU * u2).sin_cos();
        self.spare = Some(r * sin);
        r * cos
    }
}

/// Gaussian noise of σ levels rounded to whole levels, drawn from 16 random bits: entry i is the
/// level whose share of the normal distribution holds the quantile (i + ½) / 2¹⁶. The chances
/// are the rounded Gaussian's to within 2⁻¹⁶ (levels beyond about 4.3 σ are not drawn), for one
/// table lookup a channel instead of a logarithm and a cosine.
struct RoundedGaussian {
    levels: Vec<i16>,
}

impl RoundedGaussian {
    const DRAWS: usize = 1 << 16;

    fn new(sigma: f32) -> Self {
        let sigma = sigma as f64;
        if sigma <= 0.0 {
            return Self { levels: vec![0; Self::DRAWS] };
        }
        let reach = (8.0 * sigma).ceil() as i64;
        let boundary = |level: i64| (level as f64 + 0.5) / sigma;
        let mut levels = Vec::with_capacity(Self::DRAWS);
        let mut level = -reach;
        let mut below = normal_cdf(boundary(level));
        for i in 0..Self::DRAWS {
            let quantile = (i as f64 + 0.5) / Self::DRAWS as f64;
            while below <= quantile && level < reach {
                below += normal_mass(boundary(level), boundary(level + 1));
                level += 1;
            }
            levels.push(level.clamp(i16::MIN as i64, i16::MAX as i64) as i16);
        }
        Self { levels }
    }

    /// The table for `sigma`, built once for each σ the process meets (a scene has one), not
    /// once a frame.
    fn shared(sigma: f32) -> std::sync::Arc<Self> {
        static TABLES: std::sync::Mutex<Vec<(u32, std::sync::Arc<RoundedGaussian>)>> = std::sync::Mutex::new(Vec::new());
        let mut tables = TABLES.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, table)) = tables.iter().find(|(bits, _)| *bits == sigma.to_bits()) {
            return table.clone();
        }
        let table = std::sync::Arc::new(Self::new(sigma));
        tables.push((sigma.to_bits(), table.clone()));
        table
    }

    #[inline]
    fn sample(&self, bits: u16) -> i16 {
        self.levels[bits as usize]
    }
}

/// The standard normal distribution function, from −10 (to about 10⁻¹²).
fn normal_cdf(x: f64) -> f64 {
    normal_mass(-10.0, x.clamp(-10.0, 10.0)).clamp(0.0, 1.0)
}

/// The standard normal distribution's mass between `a` and `b` (a ≤ b), by Simpson's rule at
/// steps of at most 1/200.
fn normal_mass(a: f64, b: f64) -> f64 {
    let steps = (((b - a) * 200.0).ceil() as usize).max(2).next_multiple_of(2);
    let h = (b - a) / steps as f64;
    let pdf = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let inner: f64 = (1..steps).map(|k| pdf(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 }).sum();
    h / 3.0 * (pdf(a) + inner + pdf(b))
}

pub fn apply_noise(frame: &mut Frame, noise: &Noise, seed: u64) {
    let w = frame.intrinsics.width as usize;
    let exact = frame.depth.clone();
    let incidence = &frame.incidence;
    let is_edge = |i: usize| {
        let (u, v) = (i % w, i / w);
        let z = exact[i];
        let neighbours = [(u > 0).then(|| i - 1), (u + 1 < w).then(|| i + 1), (v > 0).then(|| i - w), (i + w < exact.len()).then(|| i + w)];
        neighbours.into_iter().flatten().any(|j| (exact[j] - z).abs() > 0.05)
    };
    let color_noise = RoundedGaussian::shared(noise.color_sigma);
    frame.depth.par_chunks_mut(w).zip(frame.color.par_chunks_mut(w)).enumerate().for_each(|(v, (depth_row, color_row))| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(v as u64);
        let mut normals = Normals::default();
        for u in 0..w {
            let i = v * w + u;
            let z = depth_row[u];
            if z > 0.0 {
                let grazing = incidence[i] < noise.grazing_cos && rng.random::<f32>() > incidence[i] / noise.grazing_cos;
                if grazing || (is_edge(i) && rng.random::<f32>() < noise.edge_dropout) {
                    depth_row[u] = 0.0;
                } else {
                    depth_row[u] = (z + normals.next(&mut rng) * noise.depth_sigma_per_m2 * z * z).max(0.0);
                }
            }
            let bits = rng.next_u64();
            for (k, c) in color_row[u].iter_mut().enumerate() {
                *c = (*c as i16).saturating_add(color_noise.sample((bits >> (16 * k)) as u16)).clamp(0, 255) as u8;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensing::raycast::Shape;
    use glam::{Mat3, Quat};

    /// Every `f32` from `from` to `to` (both finite, `from < to`), in parallel: whether `same`
    /// holds for all of them.
    fn every_f32(from: f32, to: f32, same: impl Fn(f32) -> bool + Sync) -> bool {
        // Non-negative floats order as their bits, negative ones in reverse.
        let ordered = |x: f32| if x.is_sign_negative() { -((x.to_bits() & 0x7FFF_FFFF) as i64) } else { x.to_bits() as i64 };
        let float = |k: i64| if k < 0 { f32::from_bits((-k) as u32 | 0x8000_0000) } else { f32::from_bits(k as u32) };
        (ordered(from)..=ordered(to)).into_par_iter().all(|k| same(float(k)))
    }

    #[test]
    fn srgb_steps_give_the_formulas_value_for_every_f32() {
        assert!(every_f32(-0.0, 1.0, |c| SrgbTable::get().encode(c) == to_srgb_by_formula(c)));
        for c in [-1.0, -1e-30, 1.5, 1e30, f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
            assert_eq!(SrgbTable::get().encode(c), to_srgb_by_formula(c), "{c}");
        }
        let srgb = SrgbTable::get();
        assert_eq!((srgb.encode(0.0), srgb.encode(0.5), srgb.encode(1.0)), (0, 188, 255));
    }

    /// The rounded Gaussian's levels come with the chances of a normal distribution of σ levels,
    /// rounded; the paired normal draws have mean 0 and variance 1.
    #[test]
    fn noise_draws_follow_their_distributions() {
        let noise = RoundedGaussian::new(4.0);
        let levels: Vec<f64> = noise.levels.iter().map(|&l| l as f64).collect();
        let mean = levels.iter().sum::<f64>() / levels.len() as f64;
        let sd = (levels.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / levels.len() as f64).sqrt();
        // A normal of σ = 4 rounded to integers has variance 16 + 1/12.
        assert!(mean.abs() < 1e-3 && (sd - (16.0f64 + 1.0 / 12.0).sqrt()).abs() < 0.01, "mean {mean}, sd {sd}");
        let share = |k: i16| noise.levels.iter().filter(|&&l| l == k).count() as f64 / RoundedGaussian::DRAWS as f64;
        for k in -8..=8 {
            let expected = normal_cdf((k as f64 + 0.5) / 4.0) - normal_cdf((k as f64 - 0.5) / 4.0);
            assert!((share(k) - expected).abs() <= 2.0 / RoundedGaussian::DRAWS as f64, "level {k}: {} against {expected}", share(k));
        }
        assert!((normal_cdf(1.0) - 0.841_344_746_068_543).abs() < 1e-10 && (normal_cdf(0.0) - 0.5).abs() < 1e-12);
        assert!(RoundedGaussian::new(0.0).levels.iter().all(|&l| l == 0));
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut normals = Normals::default();
        let draws: Vec<f64> = (0..200_000).map(|_| normals.next(&mut rng) as f64).collect();
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        let var = draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / draws.len() as f64;
        let beyond_two = draws.iter().filter(|d| d.abs() > 2.0).count() as f64 / draws.len() as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.02 && (beyond_two - 0.0455).abs() < 0.002, "mean {mean}, variance {var}, beyond 2σ {beyond_two}");
    }

    /// Tiles (including the ragged ones at the right and bottom edges) give the frame that
    /// testing every primitive gives, and so does walking the BVH ray by ray.
    #[test]
    fn tiled_rendering_is_exact_against_every_primitive() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let shapes: Vec<Shape> = (0..400)
            .map(|i| {
                let c = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(0.5..3.0));
                match i % 3 {
                    0 => Shape::Sphere { center: c, radius: rng.random_range(0.01..0.08) },
                    1 => Shape::Capsule { a: c, b: c + Vec3::new(rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4), 0.1), radius: rng.random_range(0.003..0.03) },
                    _ => Shape::Cuboid { center: c, rotation: Mat3::from_euler(glam::EulerRot::XYZ, rng.random(), rng.random(), rng.random()), half_extents: Vec3::new(0.05, 0.03, 0.001) },
                }
            })
            .collect();
        let (near, far) = shapes.split_at(150);
        let (near, far) = (RayScene::new(near), RayScene::new(far));
        let colors = vec![[0.4, 0.5, 0.6]; 400];
        let layers = [Layer { scene: &near, colors: &colors }, Layer { scene: &far, colors: &colors }];
        let k = Intrinsics::from_fov(77, 45, 87.0, 58.0);
        let range = DepthRange { min: 0.1, max: 10.0 };
        for turn in 0..4 {
            let pose = Affine3A::from_rotation_translation(Quat::from_rotation_y(turn as f32 * 0.2 - 0.3), Vec3::new(0.1 * turn as f32, 0.0, -0.5));
            let reference = render_reference(&layers, &pose, &k, range);
            let hits = reference.hit.iter().filter(|&&h| h != NO_HIT).count();
            assert!(hits > 500 && hits < reference.hit.len() - 200, "{hits} hits: the view cannot tell");
            assert_eq!(render(&layers, &pose, &k, range), reference);
            assert_eq!(render_ray_by_ray(&layers, &pose, &k, range), reference);
        }
    }

    #[test]
    fn a_body_shows_where_its_padding_holds_the_reading() {
        // A link 1 m ahead, a twig in front of its left part, and depth noise of 1 cm.
        let k = Intrinsics::from_fov(96, 72, 87.0, 70.9);
        let range = DepthRange { min: 0.1, max: 10.0 };
        let pose = Affine3A::IDENTITY;
        let link = Shape::Capsule { a: Vec3::new(-0.3, 0.0, 1.0), b: Vec3::new(0.3, 0.0, 1.0), radius: 0.05 };
        let twig = Shape::Capsule { a: Vec3::new(-0.2, -0.3, 0.6), b: Vec3::new(-0.2, 0.3, 0.6), radius: 0.02 };
        let (body, world) = (RayScene::new(&[link]), RayScene::new(&[link, twig]));
        let colors = vec![[0.0; 3]; 2];
        let frame = render(&[Layer { scene: &world, colors: &colors }], &pose, &k, range);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let readings: Vec<f32> = frame.depth.iter().map(|&d| if d > 0.0 { d + rng.random_range(-0.01..0.01) } else { 0.0 }).collect();
        let shown = showing(&body, &pose, &k, &readings, 0.03);
        for i in 0..readings.len() {
            assert_eq!(shown[i], frame.hit[i] == 0, "pixel {i}: hit {}, reading {}", frame.hit[i], readings[i]);
        }
        assert!(frame.hit.iter().filter(|&&h| h == 0).count() > 50 && frame.hit.iter().filter(|&&h| h == 1).count() > 20, "the view shows both the link and the twig");
        // A reading 5 cm nearer than the link, where something would stand before it, is not
        // the link's; one 1.5 cm nearer is, within the padding.
        // (the link's nearest pixel, which faces the camera: at a grazing edge a reading 5 cm
        // nearer may still lie within 3 cm of the link)
        let on_link = (0..readings.len()).filter(|&i| frame.hit[i] == 0).min_by(|&a, &b| frame.depth[a].total_cmp(&frame.depth[b])).expect("the link is in view");
        for (nearer, expected) in [(0.05, false), (0.015, true)] {
            let mut moved = readings.clone();
            moved[on_link] = frame.depth[on_link] - nearer;
            assert_eq!(showing(&body, &pose, &k, &moved, 0.03)[on_link], expected, "{nearer} m nearer");
        }
    }

    /// The windowed mask equals the full render's on small groups of primitives placed all around
    /// the camera: in front, off to the side, straddling the camera's plane, behind it, and
    /// around the camera itself.
    #[test]
    fn coverage_is_the_full_renders_hit_mask() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let k = Intrinsics::from_fov(96, 72, 87.0, 70.9);
        let range = DepthRange { min: 0.1, max: 10.0 };
        let (mut partial, mut empty) = (0, 0);
        for _ in 0..200 {
            let pose = Affine3A::from_rotation_translation(Quat::from_euler(glam::EulerRot::XYZ, rng.random(), rng.random(), rng.random()), Vec3::new(rng.random(), rng.random(), rng.random()));
            let shapes: Vec<Shape> = (0..rng.random_range(1..5))
                .map(|i| {
                    let local = Vec3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), rng.random_range(-0.1..0.4));
                    let c = pose.transform_point3(local);
                    match i % 3 {
                        0 => Shape::Sphere { center: c, radius: rng.random_range(0.005..0.05) },
                        1 => Shape::Capsule { a: c, b: c + Vec3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2)), radius: rng.random_range(0.005..0.03) },
                        _ => Shape::Cuboid { center: c, rotation: Mat3::from_euler(glam::EulerRot::XYZ, rng.random(), rng.random(), rng.random()), half_extents: Vec3::new(0.04, 0.02, 0.005) },
                    }
                })
                .collect();
            let scene = RayScene::new(&shapes);
            let colors = vec![[0.0; 3]; shapes.len()];
            let full = render(&[Layer { scene: &scene, colors: &colors }], &pose, &k, range);
            let expected: Vec<bool> = full.hit.iter().map(|&h| h != NO_HIT).collect();
            assert_eq!(coverage(&scene, &pose, &k), expected);
            let covered = expected.iter().filter(|&&c| c).count();
            partial += (covered > 0 && covered < expected.len() / 3) as usize;
            empty += (covered == 0) as usize;
        }
        assert!(partial >= 50 && empty >= 10, "{partial} views partly covered, {empty} empty: the test cannot tell a window from the full frame");
    }
}
