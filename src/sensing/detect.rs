//! Apple detection from an RGB-D frame alone: colour segmentation in HSV, connected components, a
//! robust circle fit on each blob's silhouette, and back-projection with depth. Pure: no Bevy, and
//! never the ground truth (the frame's `hit` channel is not read here).
//!
//! A half-hidden apple is still located: only the blob's *silhouette* edges enter the circle fit —
//! edge pixels whose outside neighbour is farther away (or sky) — while edges against a nearer
//! occluder (a leaf in front) are left out, since they are the occluder's outline, not the apple's.
//! Distance then comes from every visible apple pixel at once: a sphere of angular radius α seen
//! at angle β off its centre has its front surface at D·(cos β − √(sin²α − sin²β)), so each pixel
//! gives an estimate of the centre distance D, and their median is robust to noise and occlusion.

use glam::{DAffine3, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::camera::Frame;
use crate::scene::DetectionSpec;

/// One detected apple.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Circle in the image, pixels.
    pub center_px: (f64, f64),
    pub radius_px: f64,
    /// Apple centre in the world, metres.
    pub center: DVec3,
    /// Apple radius, metres.
    pub radius: f64,
    /// 0–1: how well the silhouette fits a circle and how much of the disc is seen.
    pub confidence: f64,
    /// Apple-coloured pixels in the blob.
    pub pixels: usize,
    /// The blob's pixel indices (row-major), which may hold other apples touching this one.
    #[serde(skip)]
    pub blob: Vec<u32>,
}

/// Whether a pixel's colour is an apple's: red hues, saturated and bright enough.
pub fn is_apple_colour(rgb: [u8; 3], s: &DetectionSpec) -> bool {
    let [r, g, b] = rgb.map(|c| c as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    if max < s.min_value || max <= 0.0 || (max - min) / max < s.min_saturation || max != r {
        return false;
    }
    // Red is the largest channel: the hue is within ±60° of 0°.
    let hue = 60.0 * (g - b) / (max - min);
    hue.abs() <= s.hue_tolerance_deg
}

/// The least depth step between neighbouring pixels that marks two different surfaces at depth
/// `z`: 2 cm, widened with distance as far as a D435's noise (about 1 % of z² per metre).
fn depth_step(z: f32) -> f32 {
    0.02 + 0.03 * z * z
}

/// Connected components (4-neighbour) of the mask, as pixel-index lists, in scan order. Pixels
/// are joined only across depth steps under [`depth_step`], so apples touching in the image but
/// at different distances become separate blobs.
/// Also returns each pixel's blob label (`u32::MAX` outside every blob).
fn blobs(mask: &[bool], depth: &[f32], width: usize) -> (Vec<Vec<usize>>, Vec<u32>) {
    let mut labels = vec![u32::MAX; mask.len()];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || labels[start] != u32::MAX {
            continue;
        }
        let label = out.len() as u32;
        let mut blob = Vec::new();
        labels[start] = label;
        stack.push(start);
        while let Some(i) = stack.pop() {
            blob.push(i);
            let (u, v) = (i % width, i / width);
            let neighbours = [(u > 0).then(|| i - 1), (u + 1 < width).then(|| i + 1), (v > 0).then(|| i - width), (i + width < mask.len()).then(|| i + width)];
            for j in neighbours.into_iter().flatten() {
                let continuous = depth[i] <= 0.0 || depth[j] <= 0.0 || (depth[i] - depth[j]).abs() < depth_step(depth[i]);
                if mask[j] && labels[j] == u32::MAX && continuous {
                    labels[j] = label;
                    stack.push(j);
                }
            }
        }
        out.push(blob);
    }
    (out, labels)
}

/// The cone of rays {d : d·c = cos α} through the given unit rays (least squares for more than
/// three): a sphere's outline seen by a pinhole camera is exactly such a cone, whatever the
/// intrinsics and however far off-axis, where its image is an ellipse, not a circle.
fn cone_through(rays: &[DVec3]) -> Option<(DVec3, f64)> {
    if rays.len() < 3 {
        return None;
    }
    // In a frame whose z axis is the mean ray, the rays' tips lie on the plane z = a·x + b·y + e;
    // fitting that plane is well conditioned even for the narrow cones of distant apples.
    let m = rays.iter().sum::<DVec3>().normalize();
    let (u, v) = (m.any_orthonormal_vector(), m.cross(m.any_orthonormal_vector()));
    let (mut ata, mut atb) = (glam::DMat3::ZERO, DVec3::ZERO);
    for d in rays {
        let row = DVec3::new(d.dot(u), d.dot(v), 1.0);
        ata += glam::DMat3::from_cols(row * row.x, row * row.y, row * row.z);
        atb += row * d.dot(m);
    }
    if ata.determinant().abs() < 1e-30 {
        return None;
    }
    let sol = ata.inverse() * atb;
    let (a, b, e) = (sol.x, sol.y, sol.z);
    let len = (a * a + b * b + 1.0).sqrt();
    let c = (u * -a + v * -b + m) / len;
    let cos_alpha = e / len;
    (c.is_finite() && cos_alpha > 0.0 && cos_alpha < 1.0).then(|| (c, cos_alpha.acos()))
}

/// Detects apples in a frame seen from `world_from_camera` (optical frame).
pub fn detect(frame: &Frame, world_from_camera: &DAffine3, settings: &DetectionSpec) -> Vec<Detection> {
    let k = &frame.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let mask: Vec<bool> = frame.color.iter().map(|&c| is_apple_colour(c, settings)).collect();
    let mut detections = Vec::new();
    let (blobs, labels) = blobs(&mask, &frame.depth, w);
    for (label, blob) in blobs.iter().enumerate() {
        if blob.len() < settings.min_area_px {
            continue;
        }
        detections.extend(detect_blob(frame, &labels, label as u32, blob, w, h, world_from_camera, settings));
    }
    detections
}

#[allow(clippy::too_many_arguments)]
fn detect_blob(frame: &Frame, labels: &[u32], label: u32, blob: &[usize], w: usize, h: usize, world_from_camera: &DAffine3, settings: &DetectionSpec) -> Vec<Detection> {
    let k = &frame.intrinsics;
    // Silhouette: blob pixels next to a non-blob pixel that lies farther away (or has no return).
    let mut silhouette = Vec::new();
    let mut edge_count = 0usize;
    for &i in blob {
        let (u, v) = (i % w, i / w);
        let z = frame.depth[i];
        let (mut edge, mut outline, mut hidden) = (false, false, false);
        for (du, dv) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
            let (nu, nv) = (u as i64 + du, v as i64 + dv);
            if nu < 0 || nv < 0 || nu >= w as i64 || nv >= h as i64 {
                (edge, hidden) = (true, true); // cut by the image border
                continue;
            }
            let j = nv as usize * w + nu as usize;
            if labels[j] == label {
                continue;
            }
            edge = true;
            let zn = frame.depth[j];
            if z <= 0.0 {
                continue; // no depth here: the kind of edge cannot be told
            }
            if zn <= 0.0 || zn > z + depth_step(z) {
                outline = true; // sky or background behind: the apple's own outline
            } else if zn < z - depth_step(z) / 2.0 {
                hidden = true; // something in front: its outline, not the apple's
            }
            // Otherwise the same surface continues (a hole in the colour mask): no outline.
        }
        if edge {
            edge_count += 1;
            if outline && !hidden {
                silhouette.push((u as f64, v as f64));
            }
        }
    }
    let area = blob.len() as f64;
    let ray = |u: f64, v: f64| k.ray(u, v).as_dvec3().normalize();
    let directions: Vec<DVec3> = silhouette.iter().map(|&(u, v)| ray(u, v)).collect();
    let pixel_angle = 1.0 / k.fx.min(k.fy);
    let cones = if directions.len() >= 8 {
        fit_cones(&directions, pixel_angle, blob[0] as u64)
    } else {
        let sum = blob.iter().fold(DVec3::ZERO, |acc, &i| acc + ray((i % w) as f64, (i / w) as f64));
        vec![(sum.normalize(), (area / std::f64::consts::PI).sqrt() * pixel_angle, 0.5)]
    };
    let outline_share = if edge_count > 0 { silhouette.len() as f64 / edge_count as f64 } else { 0.0 };
    cones
        .into_iter()
        .filter_map(|(center_ray, alpha, inlier_ratio)| {
            if !(alpha > 1.5 * pixel_angle && alpha < 0.6) {
                return None;
            }
            let sin_alpha = alpha.sin();
            let mut distances: Vec<f64> = blob
                .iter()
                .filter_map(|&i| {
                    let z = frame.depth[i] as f64;
                    if z <= 0.0 {
                        return None;
                    }
                    let ray = k.ray((i % w) as f64, (i / w) as f64).as_dvec3();
                    let range = z * ray.length();
                    let cos_beta = ray.normalize().dot(center_ray).min(1.0);
                    let sin2_beta = 1.0 - cos_beta * cos_beta;
                    if sin2_beta > (0.85 * sin_alpha).powi(2) {
                        return None;
                    }
                    Some(range / (cos_beta - (sin_alpha * sin_alpha - sin2_beta).max(0.0).sqrt()))
                })
                .collect();
            if distances.is_empty() {
                return None;
            }
            distances.sort_by(f64::total_cmp);
            let distance = distances[distances.len() / 2];
            let radius = distance * sin_alpha;
            if radius < settings.radius_range_m.0 || radius > settings.radius_range_m.1 {
                return None;
            }
            if shows_background(frame, labels, label, center_ray, alpha, distance - radius) > 0.15 {
                return None; // the fitted disc shows what lies behind it: not this apple's outline
            }
            let (cu, cv) = k.project(center_ray.as_vec3())?;
            let r = alpha.tan() * (k.fx + k.fy) / 2.0;
            let coverage = (area / (std::f64::consts::PI * r * r)).min(1.0);
            Some(Detection {
                center_px: (cu, cv),
                radius_px: r,
                center: world_from_camera.transform_point3(center_ray * distance),
                radius,
                confidence: (inlier_ratio * coverage.sqrt() * (0.5 + 0.5 * outline_share)).clamp(0.0, 1.0),
                pixels: blob.len(),
                blob: blob.iter().map(|&i| i as u32).collect(),
            })
        })
        .collect()
}

/// The share of the pixels inside a cone that show something farther than `front` (or nothing)
/// while not belonging to the blob: an apple there would have hidden them.
fn shows_background(frame: &Frame, labels: &[u32], label: u32, center: DVec3, alpha: f64, front: f64) -> f64 {
    let k = &frame.intrinsics;
    let (w, h) = (k.width as i64, k.height as i64);
    let Some((u0, v0, u1, v1)) = k.cone_bounds(center, alpha) else { return 1.0 };
    let cos_alpha = alpha.cos();
    let (mut inside, mut behind) = (0usize, 0usize);
    for v in (v0.floor() as i64).max(0)..=(v1.ceil() as i64).min(h - 1) {
        for u in (u0.floor() as i64).max(0)..=(u1.ceil() as i64).min(w - 1) {
            let ray = k.ray(u as f64, v as f64).as_dvec3();
            let cos_beta = ray.normalize().dot(center);
            // Only the disc's inner part: its rim is where the fit may be a pixel off.
            if cos_beta < cos_alpha + (1.0 - cos_alpha) * 0.3 {
                continue;
            }
            inside += 1;
            let i = (v * w + u) as usize;
            let range = frame.depth[i] as f64 * ray.length();
            if labels[i] != label && (frame.depth[i] <= 0.0 || range > front + depth_step(frame.depth[i]) as f64) {
                behind += 1;
            }
        }
    }
    if inside == 0 { 1.0 } else { behind as f64 / inside as f64 }
}

/// Sequential RANSAC: the cones (centre ray, angular radius, share of the outline on it) that
/// explain a blob's outline rays, best first. One blob can hold several apples that touch in the
/// image at nearly the same depth; each leaves its own arc of outline. Seeded by `seed`, so the
/// same frame always gives the same result.
fn fit_cones(directions: &[DVec3], pixel_angle: f64, seed: u64) -> Vec<(DVec3, f64, f64)> {
    const MAX_APPLES_PER_BLOB: usize = 4;
    let tolerance = 1.5 * pixel_angle;
    let on_cone = |d: &DVec3, c: DVec3, a: f64| (d.dot(c).clamp(-1.0, 1.0).acos() - a).abs() < tolerance;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut remaining: Vec<DVec3> = directions.to_vec();
    let mut cones = Vec::new();
    while cones.len() < MAX_APPLES_PER_BLOB && remaining.len() >= 8 {
        let mut best: Option<((DVec3, f64), usize)> = None;
        for _ in 0..60 {
            let mut pick = || remaining[rng.random_range(0..remaining.len())];
            let Some((c, a)) = cone_through(&[pick(), pick(), pick()]) else { continue };
            let inliers = remaining.iter().filter(|d| on_cone(d, c, a)).count();
            if best.is_none_or(|b| inliers > b.1) {
                best = Some(((c, a), inliers));
            }
        }
        let Some(((c, a), count)) = best else { break };
        // Later cones must explain a fair share of the outline, or they are fitting noise.
        if count < 8 || (!cones.is_empty() && count < directions.len() / 5) {
            break;
        }
        let inliers: Vec<DVec3> = remaining.iter().copied().filter(|d| on_cone(d, c, a)).collect();
        let (c, a) = cone_through(&inliers).unwrap_or((c, a));
        remaining.retain(|d| !on_cone(d, c, a));
        // The outline runs through edge pixel centres: the disc reaches half a pixel further.
        cones.push((c, a + 0.5 * pixel_angle, inliers.len() as f64 / directions.len() as f64));
    }
    cones
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_fit_recovers_a_cone() {
        let c = DVec3::new(0.3, -0.2, 1.0).normalize();
        let u = c.any_orthonormal_vector();
        let v = c.cross(u);
        let alpha: f64 = 0.05;
        let rays: Vec<DVec3> = (0..40).map(|i| {
            let t = i as f64 * 0.15;
            c * alpha.cos() + (u * t.cos() + v * t.sin()) * alpha.sin()
        }).collect();
        let (found, a) = cone_through(&rays).unwrap();
        assert!(found.distance(c) < 1e-9 && (a - alpha).abs() < 1e-9);
        let (found, a) = cone_through(&rays[..3]).unwrap();
        assert!(found.distance(c) < 1e-9 && (a - alpha).abs() < 1e-9);
    }

    #[test]
    fn red_is_apple_and_bark_and_leaves_are_not() {
        let s = DetectionSpec::default();
        assert!(is_apple_colour([200, 20, 18], &s));
        assert!(is_apple_colour([90, 6, 8], &s));
        assert!(!is_apple_colour([107, 77, 51], &s)); // bark
        assert!(!is_apple_colour([56, 133, 46], &s)); // leaf
        assert!(!is_apple_colour([158, 192, 230], &s)); // sky
    }
}

#[cfg(test)]
mod render_tests {
    use super::*;
    use crate::sensing::camera::{DepthRange, Intrinsics, Layer, render};
    use crate::sensing::raycast::{RayScene, Shape};
    use glam::{Affine3A, Vec3};

    #[test]
    fn a_lone_sphere_is_found_where_it_is() {
        let k = Intrinsics::from_fov(640, 480, 87.0, 58.0);
        for center in [Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.3, -0.2, 1.2), Vec3::new(-0.5, 0.3, 0.9)] {
            let scene = RayScene::new(&[Shape::Sphere { center, radius: 0.04 }]);
            let colors = [[0.6, 0.006, 0.005]];
            let frame = render(&[Layer { scene: &scene, colors: &colors }], &Affine3A::IDENTITY, &k, DepthRange { min: 0.1, max: 10.0 });
            let found = detect(&frame, &DAffine3::IDENTITY, &DetectionSpec::default());
            assert_eq!(found.len(), 1, "{center}");
            let err = found[0].center.as_vec3().distance(center);
            assert!(err < 0.003, "{center}: centre off by {err} m ({:?})", found[0]);
            assert!((found[0].radius - 0.04).abs() < 0.004, "{center}: radius {}", found[0].radius);
        }
    }
}
