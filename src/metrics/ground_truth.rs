//! Ground truth for evaluation and metrics only: how much of each apple a camera really sees, and
//! how well detections match the real apples. Pure: no Bevy. Perception and planning never call
//! this.

use glam::{DAffine3, DVec3};

use crate::sensing::camera::Frame;

/// A true apple as a frame shows it: centre, radius, and the `hit` value of its pixels.
#[derive(Clone, Copy, Debug)]
pub struct TrueApple {
    pub center: DVec3,
    pub radius: f64,
    pub hit_id: u32,
}

/// For each apple, the share of the pixels it would cover with nothing in front (counting those
/// beyond the image border) that do show it: 0 for an apple outside the view, below 1 for one
/// hidden in part or cut by the border.
pub fn visible_fractions(frame: &Frame, world_from_camera: &DAffine3, apples: &[TrueApple]) -> Vec<f64> {
    let k = &frame.intrinsics;
    let camera_from_world = world_from_camera.inverse();
    apples
        .iter()
        .map(|apple| {
            let c = camera_from_world.transform_point3(apple.center);
            let distance = c.length();
            if distance <= apple.radius || c.z <= 0.0 {
                return 0.0;
            }
            // Bounding box of the silhouette cone's image.
            let Some((u0, v0, u1, v1)) = k.cone_bounds(c / distance, (apple.radius / distance).asin()) else { return 0.0 };
            let (w, h) = (k.width as i64, k.height as i64);
            if u1 < -0.5 || v1 < -0.5 || u0 > w as f64 - 0.5 || v0 > h as f64 - 0.5 {
                return 0.0;
            }
            let (mut covered, mut shown) = (0usize, 0usize);
            for v in v0.floor() as i64..=v1.ceil() as i64 {
                for u in u0.floor() as i64..=u1.ceil() as i64 {
                    let d = k.ray(u as f64, v as f64).as_dvec3().normalize();
                    let along = d.dot(c);
                    if along > 0.0 && (c - d * along).length_squared() <= apple.radius * apple.radius {
                        covered += 1;
                        let inside = (0..w).contains(&u) && (0..h).contains(&v);
                        shown += (inside && frame.hit[(v * w + u) as usize] == apple.hit_id) as usize;
                    }
                }
            }
            if covered == 0 { 0.0 } else { shown as f64 / covered as f64 }
        })
        .collect()
}

/// How detections compare with the apples views really show; scores of several views add up.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DetectionScore {
    pub detections: usize,
    /// Detections whose centre lies inside a real apple seen in the view.
    pub true_positives: usize,
    /// Apples at least half visible.
    pub targets: usize,
    /// Of those, the ones some detection found.
    pub found: usize,
    /// For each found target: distance between detected and true centre, metres.
    pub center_errors: Vec<f64>,
    /// For each found target: |detected − true| / true radius.
    pub radius_errors: Vec<f64>,
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

impl DetectionScore {
    pub fn precision(&self) -> f64 {
        if self.detections == 0 { 1.0 } else { self.true_positives as f64 / self.detections as f64 }
    }

    pub fn recall(&self) -> f64 {
        if self.targets == 0 { 1.0 } else { self.found as f64 / self.targets as f64 }
    }

    pub fn median_center_error_m(&self) -> f64 {
        median(&self.center_errors)
    }

    pub fn median_radius_error(&self) -> f64 {
        median(&self.radius_errors)
    }

    pub fn add(&mut self, other: &DetectionScore) {
        self.detections += other.detections;
        self.true_positives += other.true_positives;
        self.targets += other.targets;
        self.found += other.found;
        self.center_errors.extend(&other.center_errors);
        self.radius_errors.extend(&other.radius_errors);
    }
}

/// Matches each detection (centre, radius) to the real apple its centre falls in, if any, and
/// scores one view. `visible` is each apple's visible fraction in the view.
pub fn score_detections(detections: &[(DVec3, f64)], apples: &[TrueApple], visible: &[f64]) -> DetectionScore {
    let mut score = DetectionScore { detections: detections.len(), ..Default::default() };
    let mut best = vec![None::<(f64, f64)>; apples.len()];
    for &(center, radius) in detections {
        let nearest = (0..apples.len()).filter(|&i| visible[i] > 0.0).map(|i| (i, apples[i].center.distance(center))).min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, d)) = nearest
            && d < apples[i].radius
        {
            score.true_positives += 1;
            let radius_error = (radius - apples[i].radius).abs() / apples[i].radius;
            if best[i].is_none_or(|b| d < b.0) {
                best[i] = Some((d, radius_error));
            }
        }
    }
    for i in (0..apples.len()).filter(|&i| visible[i] >= 0.5) {
        score.targets += 1;
        if let Some((d, r)) = best[i] {
            score.found += 1;
            score.center_errors.push(d);
            score.radius_errors.push(r);
        }
    }
    score
}
