//! The pinhole RGB-D camera: intrinsics from resolution and field of view, one exact ray per pixel
//! against the scene's primitives, Lambert-shaded colour, optical-axis depth, and a seeded noise
//! model. Pure: no Bevy. Colour and depth come from the same rays (RealSense's "aligned depth").

use glam::{Affine3A, DVec3, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::raycast::RayScene;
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

fn to_srgb(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Renders the view from `world_from_camera` (optical frame) with one ray per pixel, rows in
/// parallel. Exact and noise-free; [`apply_noise`] adds the sensor's noise.
pub fn render(layers: &[Layer], world_from_camera: &Affine3A, intrinsics: &Intrinsics, range: DepthRange) -> Frame {
    render_with(layers, world_from_camera, intrinsics, range, RayScene::cast)
}

/// [`render`] testing every primitive for every ray, without the BVH: the reference it must match.
pub fn render_reference(layers: &[Layer], world_from_camera: &Affine3A, intrinsics: &Intrinsics, range: DepthRange) -> Frame {
    render_with(layers, world_from_camera, intrinsics, range, RayScene::cast_brute_force)
}

type CastFn = fn(&RayScene, Vec3, Vec3, f32, f32) -> Option<super::raycast::Hit>;

fn render_with(layers: &[Layer], world_from_camera: &Affine3A, intrinsics: &Intrinsics, range: DepthRange, cast: CastFn) -> Frame {
    let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
    let mut depth = vec![0.0f32; w * h];
    let mut color = vec![SKY; w * h];
    let mut hit = vec![NO_HIT; w * h];
    let mut incidence = vec![0.0f32; w * h];
    let origin: Vec3 = world_from_camera.translation.into();
    let rotation = world_from_camera.matrix3;
    let light = LIGHT.normalize();
    depth
        .par_chunks_mut(w)
        .zip(color.par_chunks_mut(w))
        .zip(hit.par_chunks_mut(w))
        .zip(incidence.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, (((depth_row, color_row), hit_row), incidence_row))| {
            for u in 0..w {
                let ray_cam = intrinsics.ray(u as f64, v as f64);
                let inv_len = ray_cam.length_recip();
                let dir = Vec3::from(rotation * glam::Vec3A::from(ray_cam * inv_len));
                let mut best: Option<(f32, u32, Vec3, [f32; 3])> = None;
                for (layer_index, layer) in layers.iter().enumerate() {
                    let t_max = best.map_or(f32::INFINITY, |b| b.0);
                    if let Some(found) = cast(layer.scene, origin, dir, 1e-4, t_max) {
                        best = Some((found.t, ((layer_index as u32) << 24) | found.id, found.normal, layer.colors[found.id as usize]));
                    }
                }
                if let Some((t, id, normal, base)) = best {
                    let n = if normal.dot(dir) > 0.0 { -normal } else { normal };
                    let shade = 0.35 + 0.65 * n.dot(light).max(0.0);
                    color_row[u] = base.map(|c| to_srgb(c * shade));
                    hit_row[u] = id;
                    incidence_row[u] = n.dot(dir).abs();
                    let z = t * inv_len;
                    if z >= range.min && z <= range.max {
                        depth_row[u] = z;
                    }
                }
            }
        });
    Frame { intrinsics: *intrinsics, depth, color, hit, incidence }
}

/// The D435-like noise model: depth noise with σ = `depth_sigma_per_m2` · z² (2 % at 2 m by
/// default), dropouts at depth edges and where the surface is seen at a grazing angle (the
/// chance rising to 1 as the incidence goes from `grazing_cos` to edge-on), and
/// Gaussian colour noise. Rows draw from streams derived from `seed`, so the result does not
/// depend on the number of threads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    pub depth_sigma_per_m2: f32,
    /// Chance a pixel next to a depth jump over 5 cm returns nothing.
    pub edge_dropout: f32,
    /// Below this |cos| of the incidence angle returns start to drop out.
    pub grazing_cos: f32,
    pub color_sigma: f32,
}

impl Default for Noise {
    fn default() -> Self {
        Self { depth_sigma_per_m2: 0.01, edge_dropout: 0.5, grazing_cos: 0.15, color_sigma: 4.0 }
    }
}

fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    // Box–Muller.
    let u1: f32 = rng.random_range(f32::EPSILON..1.0);
    let u2: f32 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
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
    frame.depth.par_chunks_mut(w).zip(frame.color.par_chunks_mut(w)).enumerate().for_each(|(v, (depth_row, color_row))| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(v as u64);
        for u in 0..w {
            let i = v * w + u;
            let z = depth_row[u];
            if z > 0.0 {
                let grazing = incidence[i] < noise.grazing_cos && rng.random::<f32>() > incidence[i] / noise.grazing_cos;
                if grazing || (is_edge(i) && rng.random::<f32>() < noise.edge_dropout) {
                    depth_row[u] = 0.0;
                } else {
                    depth_row[u] = (z + gaussian(&mut rng) * noise.depth_sigma_per_m2 * z * z).max(0.0);
                }
            }
            for c in color_row[u].iter_mut() {
                *c = (*c as f32 + gaussian(&mut rng) * noise.color_sigma).round().clamp(0.0, 255.0) as u8;
            }
        }
    });
}
