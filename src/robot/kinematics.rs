//! Forward kinematics along a URDF chain, the analytic inverse kinematics of the Universal Robots
//! family, and damped-least-squares numeric IK for any other serial chain. Pure: no Bevy.

use glam::{DAffine3, DQuat, DVec3};

use super::model::{JointKind, LinkGeometry, RobotError, RobotModel};

/// Why an IK target has no answer. Never NaN, never a panic.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("the target is not a finite pose")]
    BadTarget,
    #[error("the target is out of reach: the wrist centre is {distance:.3} m from the shoulder, reach is {reach:.3} m")]
    OutOfReach { distance: f64, reach: f64 },
    #[error("no configuration reaches the target (it lies in the arm's own dead zone or a wrist singularity)")]
    NoSolution,
    #[error("solutions exist but every one of them breaks a joint limit")]
    OutsideLimits,
    #[error("numeric IK did not converge: {position_error:.2e} m, {orientation_error:.2e} rad left")]
    NotConverged { position_error: f64, orientation_error: f64 },
}

/// A serial chain from the model's root to one link: the joints on the way, and which of them move.
#[derive(Clone, Debug)]
pub struct Chain {
    /// Fixed or moving joints from the root to the tip, in order: (origin, axis, kind).
    steps: Vec<(DAffine3, DVec3, JointKind)>,
    /// Position limits of the moving joints, in chain order.
    pub limits: Vec<(f64, f64)>,
    /// Speed limits of the moving joints, rad/s or m/s.
    pub velocities: Vec<f64>,
    /// Names of the moving joints.
    pub joint_names: Vec<String>,
    /// The tip link.
    pub tip: String,
}

impl Chain {
    /// The chain from the root to the link named `tip`.
    pub fn new(model: &RobotModel, tip: &str) -> Result<Self, RobotError> {
        let tip_index = model.link(tip)?;
        let mut chain = Chain { steps: Vec::new(), limits: Vec::new(), velocities: Vec::new(), joint_names: Vec::new(), tip: tip.to_owned() };
        for j in model.path_to(tip_index) {
            let joint = &model.joints[j];
            chain.steps.push((joint.origin, joint.axis, joint.kind));
            if joint.is_actuated() {
                chain.limits.push((joint.lower, joint.upper));
                chain.velocities.push(joint.velocity);
                chain.joint_names.push(joint.name.clone());
            }
        }
        Ok(chain)
    }

    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.limits.len()
    }

    /// Walks the chain at joint positions `q`: calls `at_joint` with each moving joint's frame
    /// (in the root frame, before the joint moves), its axis and whether it turns, and returns the
    /// tip's pose.
    fn walk(&self, q: &[f64], mut at_joint: impl FnMut(&DAffine3, DVec3, bool)) -> DAffine3 {
        let mut pose = DAffine3::IDENTITY;
        let mut qi = q.iter();
        for (origin, axis, kind) in &self.steps {
            pose *= *origin;
            match kind {
                JointKind::Revolute | JointKind::Continuous => {
                    at_joint(&pose, *axis, true);
                    pose *= DAffine3::from_axis_angle(*axis, *qi.next().unwrap_or(&0.0));
                }
                JointKind::Prismatic => {
                    at_joint(&pose, *axis, false);
                    pose *= DAffine3::from_translation(*axis * *qi.next().unwrap_or(&0.0));
                }
                JointKind::Fixed => {}
            }
        }
        pose
    }

    /// The tip's pose in the root frame at joint positions `q` (one per moving joint).
    pub fn forward(&self, q: &[f64]) -> DAffine3 {
        self.walk(q, |_, _, _| {})
    }

    /// Where each moving joint is, in the root frame, at joint positions `q`.
    pub fn joint_origins(&self, q: &[f64]) -> Vec<DVec3> {
        let mut origins = Vec::with_capacity(q.len());
        self.walk(q, |pose, _, _| origins.push(pose.translation));
        origins
    }

    /// The tip pose and the geometric Jacobian (rows: linear x y z, angular x y z) at `q`.
    fn jacobian(&self, q: &[f64]) -> (DAffine3, Vec<[f64; 6]>) {
        let mut frames = Vec::with_capacity(q.len());
        let pose = self.walk(q, |pose, axis, revolute| frames.push((pose.translation, pose.matrix3 * axis, revolute)));
        let tip = pose.translation;
        let columns = frames
            .into_iter()
            .map(|(o, z, revolute)| {
                if revolute {
                    let v = z.cross(tip - o);
                    [v.x, v.y, v.z, z.x, z.y, z.z]
                } else {
                    [z.x, z.y, z.z, 0.0, 0.0, 0.0]
                }
            })
            .collect();
        (pose, columns)
    }

    /// Whether every joint of `q` is within its limits (with a tolerance for rounding).
    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.iter().zip(&self.limits).all(|(v, (lo, hi))| *v >= lo - 1e-9 && *v <= hi + 1e-9)
    }
}

/// The pose of every link of `model` in its root frame, with `q` in the order of
/// [`RobotModel::actuated_joints`].
pub fn link_poses(model: &RobotModel, q: &[f64]) -> Vec<DAffine3> {
    let mut position = vec![None; model.joints.len()];
    for (k, j) in model.actuated_joints().into_iter().enumerate() {
        position[j] = Some(k);
    }
    let mut poses = vec![DAffine3::IDENTITY; model.links.len()];
    let mut stack = vec![model.root];
    while let Some(link) = stack.pop() {
        for (j, joint) in model.joints.iter().enumerate().filter(|(_, joint)| joint.parent_link == link) {
            let qj = position[j].and_then(|k| q.get(k)).copied().unwrap_or(0.0);
            poses[joint.child_link] = poses[link] * joint.transform(qj);
            stack.push(joint.child_link);
        }
    }
    poses
}

/// Balls (root frame: centre, radius) that hold every collision shape of the links of `model`
/// but those in `leave_out`, at joints `q`: a cylinder or capsule as balls along its axis, a box
/// as balls along its longest edge, a sphere as itself. Mesh shapes have no ball cover and are
/// left out (the UR5 URDFs have none).
pub fn link_balls(model: &RobotModel, q: &[f64], leave_out: &[usize]) -> Vec<(DVec3, f64)> {
    let poses = link_poses(model, q);
    let mut balls = Vec::new();
    for (link, pose) in poses.iter().enumerate().filter(|(l, _)| !leave_out.contains(l)) {
        for shape in &model.links[link].collisions {
            let frame = *pose * shape.origin;
            // A segment along the local axis `axis` of half length `half`, swept by `radius`.
            let (axis, half, radius) = match &shape.geometry {
                LinkGeometry::Cylinder { radius, length } | LinkGeometry::Capsule { radius, length } => (DVec3::Z, length / 2.0, *radius),
                LinkGeometry::Sphere { radius } => (DVec3::Z, 0.0, *radius),
                LinkGeometry::Box { size } => {
                    let h = *size / 2.0;
                    let (axis, half, rest) = if h.x >= h.y && h.x >= h.z { (DVec3::X, h.x, h.y.hypot(h.z)) } else if h.y >= h.z { (DVec3::Y, h.y, h.x.hypot(h.z)) } else { (DVec3::Z, h.z, h.x.hypot(h.y)) };
                    (axis, half, rest)
                }
                LinkGeometry::Mesh { .. } => continue,
            };
            let n = ((2.0 * half / radius.max(1e-3)).ceil() as usize).max(1);
            let spacing = 2.0 * half / n as f64;
            let cover = radius.hypot(spacing / 2.0);
            balls.extend((0..=n).map(|i| (frame.transform_point3(axis * (-half + spacing * i as f64)), cover)));
        }
    }
    balls
}

/// A disc of a hand's profile, in the plane across its tip's z axis (tip frame, metres), at
/// the front of the shape it bounds: moving along the axis, the shape sweeps what the disc at
/// its front sweeps, once the hand has left where it started.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileDisc {
    pub center: glam::DVec2,
    pub radius: f64,
    /// How far ahead of the tip the shape reaches along the axis (negative: behind it).
    pub front: f64,
    /// How far ahead of the tip its rear lies (negative: behind it).
    pub back: f64,
}

/// How far a hand (see [`RobotModel::hand_links`]) reaches around its tip, from its collision
/// geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct HandExtent {
    /// Greatest distance of the hand's surface from the tip's z axis, metres.
    pub radius: f64,
    /// How far the hand reaches behind the tip along that axis, metres.
    pub behind: f64,
    /// The hand's profile seen along its axis: what it sweeps moving along it. One disc per
    /// collision shape (bounding the shape's projection across the axis), leaving out discs
    /// inside others; so slim fingers are not treated as wide as the camera on every side.
    pub profile: Vec<ProfileDisc>,
}

impl HandExtent {
    /// Balls (tip frame centre, radius) that hold the whole hand, whichever way it moves: each
    /// profile disc's cylinder, from its back to its front, cut into slices at most the disc's
    /// radius long, a ball at each slice's middle reaching the rim of both its ends. (Where a
    /// ball rounds a cylinder's end it bulges beyond it, by less than the disc's radius.)
    pub fn balls(&self) -> Vec<(DVec3, f64)> {
        self.profile
            .iter()
            .flat_map(|d| {
                let length = (d.front - d.back).max(0.0);
                let n = ((length / d.radius.max(1e-3)).ceil() as usize).max(1);
                let spacing = length / n as f64;
                let radius = d.radius.hypot(spacing / 2.0);
                (0..n).map(move |i| (d.center.extend(d.back + spacing * (i as f64 + 0.5)), radius))
            })
            .collect()
    }
}

/// The [`HandExtent`] of the links rigid with `tip`. Boxes count their corners, spheres and
/// capsules their radius around their centres or ends, cylinders their end rims (sampled, and
/// widened by the sampling's worst shortfall so the bound holds). Each shape's profile disc is
/// centred on it and reaches its farthest corner or rim across the axis; a box much longer
/// across the axis than wide (the wrist camera, 9 × 2.5 cm) is cut into near-square slices
/// across it, a disc each, so that its discs hug it instead of a disc round its whole length.
/// A disc inside another that reaches at least as far ahead is merged into it (the other's
/// cylinder reaching back as far as both), so the balls still hold both shapes. Mesh geometry
/// is not counted.
pub fn hand_extent(model: &RobotModel, tip: usize) -> HandExtent {
    const RIM_POINTS: usize = 64;
    let poses = link_poses(model, &vec![0.0; model.actuated_joints().len()]);
    let tip_from_world = poses[tip].inverse();
    let mut extent = HandExtent { radius: 0.0, behind: 0.0, profile: Vec::new() };
    let mut discs = Vec::new();
    for link in model.hand_links(tip) {
        for shape in &model.links[link].collisions {
            let frame = tip_from_world * poses[link] * shape.origin;
            // The shape's surface as points, each with a radius around it, in pieces (a disc each).
            let mut pieces: Vec<Vec<(DVec3, f64)>> = Vec::new();
            match &shape.geometry {
                LinkGeometry::Box { size } => pieces.extend(box_slices(&frame, *size)),
                LinkGeometry::Sphere { radius } => pieces.push(vec![(frame.translation, *radius)]),
                LinkGeometry::Capsule { radius, length } => pieces.push([-0.5, 0.5].iter().map(|end| (frame.transform_point3(DVec3::Z * end * length), *radius)).collect()),
                LinkGeometry::Cylinder { radius, length } => {
                    let widened = radius / (std::f64::consts::PI / RIM_POINTS as f64).cos();
                    let mut rims = Vec::new();
                    for end in [-0.5, 0.5] {
                        for k in 0..RIM_POINTS {
                            let t = k as f64 / RIM_POINTS as f64 * std::f64::consts::TAU;
                            rims.push((frame.transform_point3(DVec3::new(widened * t.cos(), widened * t.sin(), end * length)), 0.0));
                        }
                    }
                    pieces.push(rims);
                }
                LinkGeometry::Mesh { .. } => {}
            }
            for surface in pieces {
                let center = surface.iter().map(|(p, _)| p.truncate()).sum::<glam::DVec2>() / surface.len() as f64;
                let mut disc = ProfileDisc { center, radius: 0.0, front: f64::NEG_INFINITY, back: f64::INFINITY };
                for (p, r) in surface {
                    extent.radius = extent.radius.max(p.truncate().length() + r);
                    extent.behind = extent.behind.max(-p.z + r);
                    disc.radius = disc.radius.max(p.truncate().distance(disc.center) + r);
                    disc.front = disc.front.max(p.z + r);
                    disc.back = disc.back.min(p.z - r);
                }
                discs.push(disc);
            }
        }
    }
    // A disc inside another that reaches at least as far ahead sweeps nothing more; the other
    // reaches back over it. Of equal discs the first is kept.
    let inside = |a: &ProfileDisc, b: &ProfileDisc| a.center.distance(b.center) + a.radius <= b.radius && a.front <= b.front;
    let container = |i: usize| {
        let d = &discs[i];
        discs.iter().enumerate().find(|&(j, o)| j != i && inside(d, o) && (!inside(o, d) || j < i)).map(|(j, _)| j)
    };
    let mut kept: Vec<(usize, ProfileDisc)> = (0..discs.len()).filter(|&i| container(i).is_none()).map(|i| (i, discs[i])).collect();
    for i in 0..discs.len() {
        // Up the chain of containers to one that is kept.
        let (mut at, mut steps) = (i, 0);
        while let Some(j) = container(at).filter(|_| steps < discs.len()) {
            at = j;
            steps += 1;
        }
        if at != i
            && let Some((_, k)) = kept.iter_mut().find(|(j, _)| *j == at)
        {
            k.back = k.back.min(discs[i].back);
        }
    }
    extent.profile = kept.into_iter().map(|(_, d)| d).collect();
    extent
}

/// A box's corners (tip frame) in slices: cut across the longer of its two sides that lie most
/// across the tip's axis into near-square slices, each slice's eight corners.
fn box_slices(frame: &DAffine3, size: DVec3) -> Vec<Vec<(DVec3, f64)>> {
    let axes = [DVec3::X, DVec3::Y, DVec3::Z];
    // The box's axis nearest the tip's z axis is its depth; the other two lie across.
    let depth = (0..3).max_by(|&a, &b| frame.transform_vector3(axes[a]).z.abs().total_cmp(&frame.transform_vector3(axes[b]).z.abs())).expect("three axes");
    let across: Vec<usize> = (0..3).filter(|&a| a != depth).collect();
    let (long, short) = if size[across[0]] >= size[across[1]] { (across[0], across[1]) } else { (across[1], across[0]) };
    let slices = ((size[long] / size[short].max(1e-6)).round() as usize).clamp(1, 8);
    (0..slices)
        .map(|k| {
            let (lo, hi) = (-0.5 + k as f64 / slices as f64, -0.5 + (k + 1) as f64 / slices as f64);
            (0..8)
                .map(|corner| {
                    let sign = |bit: usize| if corner >> bit & 1 == 1 { 0.5 } else { -0.5 };
                    let mut local = DVec3::new(sign(0) * size.x, sign(1) * size.y, sign(2) * size.z);
                    local[long] = if corner >> long & 1 == 1 { hi } else { lo } * size[long];
                    (frame.transform_point3(local), 0.0)
                })
                .collect()
        })
        .collect()
}

/// Position and orientation error between two poses: metres, radians.
pub fn pose_error(a: &DAffine3, b: &DAffine3) -> (f64, f64) {
    let dp = (a.translation - b.translation).length();
    let rel = DQuat::from_mat3(&(a.matrix3.transpose() * b.matrix3)).normalize();
    // atan2 keeps full precision for tiny angles, where acos(w) would round to zero.
    (dp, 2.0 * rel.xyz().length().atan2(rel.w.abs()))
}

/// Position (m) and rotation-vector (rad) error taking `current` to `target`, in the root frame.
fn twist_error(current: &DAffine3, target: &DAffine3) -> [f64; 6] {
    let dp = target.translation - current.translation;
    let rel = DQuat::from_mat3(&(target.matrix3 * current.matrix3.transpose())).normalize();
    let rel = if rel.w < 0.0 { -rel } else { rel };
    let s = rel.xyz().length();
    let w = if s < 1e-300 { DVec3::ZERO } else { rel.xyz() * (2.0 * s.atan2(rel.w) / s) };
    [dp.x, dp.y, dp.z, w.x, w.y, w.z]
}

/// Damped-least-squares numeric IK from `seed`: works for any chain; slower than the analytic
/// solver and finds one solution, not all.
pub fn numeric_ik(chain: &Chain, target: &DAffine3, seed: &[f64]) -> Result<Vec<f64>, IkError> {
    if !(target.translation.is_finite() && target.matrix3.is_finite()) {
        return Err(IkError::BadTarget);
    }
    let mut q = seed.to_vec();
    let mut last = (f64::INFINITY, f64::INFINITY);
    for _ in 0..500 {
        let (pose, jac) = chain.jacobian(&q);
        last = pose_error(&pose, target);
        if last.0 < 1e-10 && last.1 < 1e-10 {
            return if chain.within_limits(&q) { Ok(q) } else { Err(IkError::OutsideLimits) };
        }
        let e = twist_error(&pose, target);
        // Damping shrinks with the error: robust far from the target, fast (Gauss–Newton) near it.
        let err2: f64 = e.iter().map(|v| v * v).sum();
        let lambda2 = 2.5e-3 * err2.min(1.0) + 1e-12;
        // Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e
        let mut jjt = [[0.0; 6]; 6];
        for (r, row) in jjt.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = jac.iter().map(|col| col[r] * col[c]).sum::<f64>() + if r == c { lambda2 } else { 0.0 };
            }
        }
        let Some(y) = solve6(jjt, e) else { break };
        for (qi, col) in q.iter_mut().zip(&jac) {
            *qi += col.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
        }
        for (qi, (lo, hi)) in q.iter_mut().zip(&chain.limits) {
            *qi = qi.clamp(*lo, *hi);
        }
    }
    Err(IkError::NotConverged { position_error: last.0, orientation_error: last.1 })
}

/// Solves a 6×6 linear system by Gaussian elimination with partial pivoting.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let pivot = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..6 {
            let f = a[row][col] / a[col][col];
            for k in col..6 {
                a[row][k] -= f * a[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let s: f64 = (row + 1..6).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

/// Denavit–Hartenberg parameters of a UR arm (α = π/2, 0, 0, π/2, −π/2, 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UrDh {
    pub d1: f64,
    pub a2: f64,
    pub a3: f64,
    pub d4: f64,
    pub d5: f64,
    pub d6: f64,
}

impl UrDh {
    /// The published UR5 parameters.
    pub const UR5: UrDh = UrDh { d1: 0.089159, a2: -0.425, a3: -0.39225, d4: 0.10915, d5: 0.09465, d6: 0.0823 };

    /// Frame 6 (the flange) in the DH base frame.
    pub fn forward(&self, q: &[f64; 6]) -> DAffine3 {
        use std::f64::consts::FRAC_PI_2;
        let alpha = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
        let a = [0.0, self.a2, self.a3, 0.0, 0.0, 0.0];
        let d = [self.d1, 0.0, 0.0, self.d4, self.d5, self.d6];
        (0..6).fold(DAffine3::IDENTITY, |t, i| t * dh_transform(q[i], d[i], a[i], alpha[i]))
    }

    /// Shoulder-to-wrist reach: |a2| + |a3| plus the wrist offsets.
    pub fn reach(&self) -> f64 {
        self.a2.abs() + self.a3.abs() + self.d5.abs() + self.d6.abs()
    }

    /// All joint solutions (up to 8, angles in (−π, π]) putting frame 6 at `t` (DH base frame).
    ///
    /// The classic decomposition (Hawkins 2013): θ1 from the wrist point's offset d4 from the arm
    /// plane, θ5 from the flange's height along joint 2's axis, θ6 from the flange orientation,
    /// then θ2, θ3, θ4 as a planar three-link problem.
    pub fn solve(&self, t: &DAffine3) -> Result<Vec<[f64; 6]>, IkError> {
        let UrDh { d1, a2, a3, d4, d5, d6 } = *self;
        let (n, o, z, p) = (t.matrix3.x_axis, t.matrix3.y_axis, t.matrix3.z_axis, t.translation);
        let p05 = p - z * d6;
        let r = p05.truncate().length();
        if r < d4.abs() {
            return Err(IkError::NoSolution);
        }
        let psi = p05.y.atan2(p05.x);
        let phi = (d4 / r).clamp(-1.0, 1.0).asin();
        let mut solutions = Vec::with_capacity(8);
        let mut out_of_reach = None;
        for th1 in [psi + phi, psi + std::f64::consts::PI - phi] {
            let (s1, c1) = th1.sin_cos();
            let c5 = ((p.x * s1 - p.y * c1 - d4) / d6).clamp(-1.0, 1.0);
            for th5 in [c5.acos(), -c5.acos()] {
                let s5 = th5.sin();
                if s5.abs() < 1e-10 {
                    continue; // wrist singularity: θ6 is not determined
                }
                let th6 = ((-o.x * s1 + o.y * c1) / s5).atan2((n.x * s1 - n.y * c1) / s5);
                // T14 = T01⁻¹ · T06 · T56⁻¹ · T45⁻¹
                let t01 = dh_transform(th1, d1, 0.0, std::f64::consts::FRAC_PI_2);
                let t45 = dh_transform(th5, d5, 0.0, -std::f64::consts::FRAC_PI_2);
                let t56 = dh_transform(th6, d6, 0.0, 0.0);
                let t14 = t01.inverse() * *t * t56.inverse() * t45.inverse();
                let (px, py) = (t14.translation.x, t14.translation.y);
                let c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if c3.abs() > 1.0 + 1e-12 {
                    out_of_reach.get_or_insert((px * px + py * py).sqrt());
                    continue;
                }
                let c3 = c3.clamp(-1.0, 1.0);
                for th3 in [c3.acos(), -c3.acos()] {
                    let th2 = py.atan2(px) - (a3 * th3.sin()).atan2(a2 + a3 * th3.cos());
                    let th234 = t14.matrix3.x_axis.y.atan2(t14.matrix3.x_axis.x);
                    let th4 = th234 - th2 - th3;
                    solutions.push([th1, th2, th3, th4, th5, th6].map(wrap_pi));
                }
            }
        }
        if solutions.is_empty() {
            return Err(match out_of_reach {
                Some(distance) => IkError::OutOfReach { distance, reach: a2.abs() + a3.abs() },
                None => IkError::NoSolution,
            });
        }
        Ok(solutions)
    }
}

fn dh_transform(theta: f64, d: f64, a: f64, alpha: f64) -> DAffine3 {
    DAffine3::from_rotation_z(theta) * DAffine3::from_translation(DVec3::new(a, 0.0, d)) * DAffine3::from_rotation_x(alpha)
}

fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI { w - std::f64::consts::TAU } else { w }
}

/// The representative of angle `a` (mod 2π) within `[lo, hi]` nearest to `near`, if any.
fn nearest_within(a: f64, lo: f64, hi: f64, near: f64) -> Option<f64> {
    let tau = std::f64::consts::TAU;
    let k = ((near - a) / tau).round();
    [k - 1.0, k, k + 1.0]
        .into_iter()
        .map(|k| a + k * tau)
        .filter(|v| *v >= lo - 1e-9 && *v <= hi + 1e-9)
        .min_by(|x, y| (x - near).abs().total_cmp(&(y - near).abs()))
        .map(|v| v.clamp(lo, hi))
}

/// Analytic IK for a URDF chain built like a UR arm. The URDF's root and tip frames differ from
/// the DH base and flange frames by fixed transforms, found once from the model:
/// `chain.forward(q) = base · dh.forward(q) · tip`. In the UR URDFs (ur_description's layout,
/// which `assets/urdf/ur5.urdf` follows) `base` is a half turn about Z, so the zero-pose flange
/// at (−0.81725, −0.19145, −0.005491) in the DH frame sits at (+0.81725, +0.19145, −0.005491) in
/// the URDF's base_link frame; `tip` is the identity for `tool0` and the TCP offset for `tcp`.
#[derive(Clone, Debug)]
pub struct UrIk {
    pub dh: UrDh,
    base: DAffine3,
    tip: DAffine3,
}

impl UrIk {
    /// Recognises a UR-like chain: six revolute joints in the ur_description layout whose forward
    /// kinematics agree with the DH model at random configurations. `None` otherwise.
    pub fn for_chain(chain: &Chain) -> Option<Self> {
        if chain.dof() != 6 || chain.steps.iter().any(|s| s.2 == JointKind::Prismatic) {
            return None;
        }
        let moving: Vec<usize> = (0..chain.steps.len()).filter(|&i| chain.steps[i].2 != JointKind::Fixed).collect();
        let o = |i: usize| chain.steps[moving[i]].0.translation;
        // The tip's offset along joint 6's axis (in joint 6's frame) plays the role of d6.
        let after6 = chain.steps[moving[5] + 1..].iter().fold(DAffine3::IDENTITY, |t, s| t * s.0);
        let d6 = after6.translation.dot(chain.steps[moving[5]].1);
        let dh = UrDh { d1: o(0).z, a2: -o(2).z, a3: -o(3).z, d4: o(1).y + o(2).y + o(4).y, d5: o(5).z, d6 };
        if d6.abs() < 1e-6 || dh.a2.abs() < 1e-6 || dh.a3.abs() < 1e-6 {
            return None;
        }
        let probes: [[f64; 6]; 4] = [[0.3, -1.1, 0.7, -0.4, 1.2, 0.5], [-2.0, 0.4, -1.9, 2.2, -0.6, 1.7], [1.0, 2.0, 1.5, -1.0, 0.3, -2.5], [0.0; 6]];
        for quarter in 0..4 {
            let base = DAffine3::from_rotation_z(quarter as f64 * std::f64::consts::FRAC_PI_2);
            let tip = (base * dh.forward(&[0.0; 6])).inverse() * chain.forward(&[0.0; 6]);
            let agrees = probes.iter().all(|q| {
                let (dp, dr) = pose_error(&chain.forward(q), &(base * dh.forward(q) * tip));
                dp < 1e-9 && dr < 1e-9
            });
            if agrees {
                return Some(UrIk { dh, base, tip });
            }
        }
        None
    }

    /// Every joint solution (up to 8) putting the chain's tip at `target` (root frame), each
    /// wrapped into the joint limits as near `near` as the limits allow; solutions that no
    /// wrapping brings within the limits are dropped.
    pub fn solve_all(&self, chain: &Chain, target: &DAffine3, near: &[f64]) -> Result<Vec<[f64; 6]>, IkError> {
        if !(target.translation.is_finite() && target.matrix3.is_finite()) || (target.matrix3.determinant() - 1.0).abs() > 1e-6 {
            return Err(IkError::BadTarget);
        }
        let flange = self.base.inverse() * *target * self.tip.inverse();
        let raw = self.dh.solve(&flange)?;
        let wrapped: Vec<[f64; 6]> = raw
            .iter()
            .filter_map(|sol| {
                let mut q = [0.0; 6];
                for i in 0..6 {
                    let (lo, hi) = chain.limits[i];
                    q[i] = nearest_within(sol[i], lo, hi, near.get(i).copied().unwrap_or(0.0))?;
                }
                Some(q)
            })
            .collect();
        if wrapped.is_empty() { Err(IkError::OutsideLimits) } else { Ok(wrapped) }
    }
}

/// The inverse kinematics of one chain: analytic where the chain is a UR arm, numeric otherwise.
#[derive(Clone, Debug)]
pub struct ArmKinematics {
    pub chain: Chain,
    pub analytic: Option<UrIk>,
}

impl ArmKinematics {
    pub fn new(model: &RobotModel, tip: &str) -> Result<Self, RobotError> {
        let chain = Chain::new(model, tip)?;
        let analytic = UrIk::for_chain(&chain);
        Ok(Self { chain, analytic })
    }

    /// The solution nearest `current` (in summed joint distance) putting the tip at `target`.
    pub fn solve_nearest(&self, target: &DAffine3, current: &[f64]) -> Result<Vec<f64>, IkError> {
        match &self.analytic {
            Some(ur) => {
                let solutions = ur.solve_all(&self.chain, target, current)?;
                let distance = |q: &[f64; 6]| q.iter().zip(current).map(|(a, b)| (a - b).abs()).sum::<f64>();
                let best = solutions.into_iter().min_by(|a, b| distance(a).total_cmp(&distance(b))).expect("solve_all returns at least one");
                Ok(best.to_vec())
            }
            None => numeric_ik(&self.chain, target, current),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::path::Path;

    #[test]
    fn link_balls_hold_every_collision_shape() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let dof = model.actuated_joints().len();
        for _ in 0..20 {
            let q: Vec<f64> = (0..dof).map(|_| rng.random_range(-3.0..3.0)).collect();
            let balls = link_balls(&model, &q, &[]);
            let poses = link_poses(&model, &q);
            let mut tested = 0;
            for (link, pose) in poses.iter().enumerate() {
                for shape in &model.links[link].collisions {
                    let frame = *pose * shape.origin;
                    // Surface points: the rims and the middle of cylinders, the corners of boxes.
                    let points: Vec<DVec3> = match shape.geometry {
                        LinkGeometry::Cylinder { radius, length } => (0..3)
                            .flat_map(|k| (0..8).map(move |a| (k, a)))
                            .map(|(k, a)| {
                                let t = a as f64 * std::f64::consts::TAU / 8.0;
                                DVec3::new(radius * t.cos(), radius * t.sin(), length * (k as f64 / 2.0 - 0.5))
                            })
                            .collect(),
                        LinkGeometry::Box { size } => (0..8).map(|c| size / 2.0 * DVec3::new([-1.0, 1.0][c & 1], [-1.0, 1.0][(c >> 1) & 1], [-1.0, 1.0][c >> 2])).collect(),
                        _ => vec![],
                    };
                    for p in points.into_iter().map(|p| frame.transform_point3(p)) {
                        tested += 1;
                        assert!(balls.iter().any(|(c, r)| c.distance(p) <= r + 1e-9), "link {} point {p} in no ball", model.links[link].name);
                    }
                }
            }
            assert!(tested > 50);
        }
        // Leaving a link out leaves its balls out.
        let fewer = link_balls(&model, &vec![0.0; dof], &[model.root]);
        assert!(fewer.len() < link_balls(&model, &vec![0.0; dof], &[]).len());
    }

    fn ur5(urdf: &str, tip: &str) -> ArmKinematics {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf").join(urdf), &assets).unwrap();
        ArmKinematics::new(&model, tip).unwrap()
    }

    #[test]
    fn zero_pose_flange_matches_the_published_dh_model() {
        let dh = UrDh::UR5.forward(&[0.0; 6]).translation;
        assert!((dh - DVec3::new(-0.81725, -0.19145, -0.005491)).length() < 1e-9, "DH {dh}");
        let arm = ur5("ur5.urdf", "tool0");
        let urdf = arm.chain.forward(&[0.0; 6]).translation;
        // base_link is the DH base turned by pi about Z.
        assert!((urdf - DVec3::new(0.81725, 0.19145, -0.005491)).length() < 1e-9, "URDF {urdf}");
        let ur = arm.analytic.as_ref().expect("the UR5 URDF is recognised as a UR arm");
        assert_eq!(ur.dh, UrDh { d6: 0.0823, ..UrDh::UR5 });
    }

    fn random_q(rng: &mut ChaCha8Rng, chain: &Chain) -> [f64; 6] {
        std::array::from_fn(|i| rng.random_range(chain.limits[i].0..chain.limits[i].1))
    }

    #[test]
    fn fk_ik_fk_round_trip_over_ten_thousand_configurations() {
        for (urdf, tip) in [("ur5.urdf", "tool0"), ("ur5_gripper.urdf", "tcp")] {
            let arm = ur5(urdf, tip);
            let ur = arm.analytic.as_ref().unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(42);
            let (mut worst_p, mut worst_r, mut total) = (0.0f64, 0.0f64, 0usize);
            for _ in 0..10_000 {
                let q = random_q(&mut rng, &arm.chain);
                let target = arm.chain.forward(&q);
                let solutions = ur.solve_all(&arm.chain, &target, &q).unwrap_or_else(|e| panic!("{q:?}: {e}"));
                assert!(!solutions.is_empty() && solutions.len() <= 8);
                total += solutions.len();
                for sol in &solutions {
                    assert!(arm.chain.within_limits(sol), "{sol:?} outside limits");
                    let (dp, dr) = pose_error(&arm.chain.forward(sol), &target);
                    worst_p = worst_p.max(dp);
                    worst_r = worst_r.max(dr);
                }
                // The nearest solution is the configuration we started from.
                let nearest = arm.solve_nearest(&target, &q).unwrap();
                let dq: f64 = nearest.iter().zip(&q).map(|(a, b)| (a - b).abs()).sum();
                assert!(dq < 1e-6, "nearest solution {nearest:?} is not {q:?}");
            }
            assert!(worst_p < 1e-6 && worst_r < 1e-6, "{urdf}: worst error {worst_p:e} m, {worst_r:e} rad");
            assert!(total > 60_000, "{urdf}: only {total} solutions for 10,000 targets");
        }
    }

    #[test]
    fn link_poses_agree_with_chain_fk() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let q = [0.3, -1.0, 1.2, -0.5, 0.7, 2.0];
        let poses = link_poses(&model, &q);
        for tip in ["tcp", "camera_link", "wrist_2_link", "left_finger"] {
            let chain = Chain::new(&model, tip).unwrap();
            let (dp, dr) = pose_error(&poses[model.link(tip).unwrap()], &chain.forward(&q));
            assert!(dp < 1e-12 && dr < 1e-12, "{tip}");
        }
    }

    #[test]
    fn the_grippers_hand_extent_comes_from_its_camera_and_wrist() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let tcp = model.link("tcp").unwrap();
        let names: Vec<&str> = model.hand_links(tcp).iter().map(|&l| model.links[l].name.as_str()).collect();
        for link in ["wrist_3_link", "tool0", "camera_link", "gripper_link", "left_finger", "right_finger", "tcp"] {
            assert!(names.contains(&link), "{link} not in the hand {names:?}");
        }
        assert!(!names.contains(&"wrist_2_link"));
        let hand = hand_extent(&model, tcp);
        // The camera box's outer corner: 0.045 across, 0.075 + 0.0125 off the tool axis.
        assert!((hand.radius - 0.045f64.hypot(0.0875)).abs() < 1e-9, "{hand:?}");
        // The wrist-3 cylinder ends 0.0823 behind the flange, which is 0.12 behind the TCP.
        assert!((hand.behind - 0.2023).abs() < 1e-9, "{hand:?}");
        // The profile: the gripper body (the wrist's narrower disc, behind it, lies inside it and
        // is merged into it), the camera in four slices and each finger in two, each as wide as
        // its cross-section and at its front.
        assert_eq!(hand.profile.len(), 1 + 4 + 2 + 2, "{hand:?}");
        let finger = hand.profile.iter().find(|d| (d.center - glam::DVec2::new(0.055, 0.005)).length() < 1e-9).expect("a slice of the left finger");
        assert!((finger.radius - 0.005f64.hypot(0.005)).abs() < 1e-9);
        assert!((finger.front - 0.03).abs() < 1e-9);
        let body = hand.profile.iter().find(|d| d.center.length() < 1e-9).expect("the gripper body's disc");
        assert!((body.front + 0.07).abs() < 1e-9, "the gripper body ends 0.07 m behind the TCP: {body:?}");
        assert!((body.back + 0.2023).abs() < 1e-9, "the body's cylinder reaches back over wrist 3: {body:?}");
        // It reaches 0.09 m on the camera's side of the axis (the camera's slices, 2.25 × 2.5 cm)
        // but about 0.04 m opposite it.
        let reach = |side: glam::DVec2| hand.profile.iter().map(|d| d.center.dot(side) + d.radius).fold(0.0, f64::max);
        assert!((reach(glam::DVec2::NEG_Y) - (0.075 + 0.01125f64.hypot(0.0125))).abs() < 1e-9, "{}", reach(glam::DVec2::NEG_Y));
        assert!((reach(glam::DVec2::Y) - 0.04).abs() < 1e-4, "{}", reach(glam::DVec2::Y));
    }

    /// Points on a URDF shape's surface (its frame `frame`, tip frame), about `spacing` apart,
    /// and the distance of a point from the solid shape (0 inside).
    fn surface_points(geometry: &LinkGeometry, frame: &DAffine3, spacing: f64) -> Vec<DVec3> {
        let grid = |len: f64| -> Vec<f64> {
            let n = ((len / spacing).ceil() as usize).max(1);
            (0..=n).map(|i| -len / 2.0 + len * i as f64 / n as f64).collect()
        };
        let mut local = Vec::new();
        match geometry {
            LinkGeometry::Box { size } => {
                for (x, y, z) in grid(size.x).iter().flat_map(|&x| grid(size.y).into_iter().flat_map(move |y| grid(size.z).into_iter().map(move |z| (x, y, z)))) {
                    let on_face = (x.abs() - size.x / 2.0).abs() < 1e-12 || (y.abs() - size.y / 2.0).abs() < 1e-12 || (z.abs() - size.z / 2.0).abs() < 1e-12;
                    if on_face {
                        local.push(DVec3::new(x, y, z));
                    }
                }
            }
            LinkGeometry::Cylinder { radius, length } => {
                let around = ((std::f64::consts::TAU * radius / spacing).ceil() as usize).max(8);
                for z in grid(*length) {
                    for k in 0..around {
                        let t = k as f64 / around as f64 * std::f64::consts::TAU;
                        local.push(DVec3::new(radius * t.cos(), radius * t.sin(), z));
                    }
                }
            }
            other => panic!("no sampling for {other:?}"),
        }
        local.into_iter().map(|p| frame.transform_point3(p)).collect()
    }

    fn distance_outside(geometry: &LinkGeometry, frame: &DAffine3, p: DVec3) -> f64 {
        let q = frame.inverse().transform_point3(p);
        match geometry {
            LinkGeometry::Box { size } => (q.abs() - *size / 2.0).max(DVec3::ZERO).length(),
            LinkGeometry::Cylinder { radius, length } => glam::DVec2::new((q.truncate().length() - radius).max(0.0), (q.z.abs() - length / 2.0).max(0.0)).length(),
            other => panic!("no distance for {other:?}"),
        }
    }

    #[test]
    fn the_hands_balls_hold_every_shape_of_its_links_and_say_how_far_beyond_they_reach() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let tip = model.link("tcp").unwrap();
        let balls = hand_extent(&model, tip).balls();
        let poses = link_poses(&model, &[0.0; 6]);
        let tip_from_world = poses[tip].inverse();
        let shapes: Vec<(String, LinkGeometry, DAffine3)> = model
            .hand_links(tip)
            .into_iter()
            .flat_map(|l| model.links[l].collisions.iter().map(move |c| (l, c)))
            .map(|(l, c)| (model.links[l].name.clone(), c.geometry.clone(), tip_from_world * poses[l] * c.origin))
            .collect();
        assert!(shapes.iter().any(|(name, ..)| name == "wrist_3_link"), "wrist 3 is part of the hand");
        // No point of any shape lies outside the cover.
        for (name, geometry, frame) in &shapes {
            for p in surface_points(geometry, frame, 0.002) {
                assert!(balls.iter().any(|(c, r)| c.distance(p) <= r + 1e-9), "{name}: {p} outside every ball");
            }
        }
        // How far the cover reaches beyond the shapes: the worst point of each ball's surface.
        let mut worst = (0.0f64, DVec3::ZERO);
        for &(c, r) in &balls {
            for k in 0..400 {
                // Points spread over the sphere (a Fibonacci lattice).
                let z = 1.0 - 2.0 * (k as f64 + 0.5) / 400.0;
                let t = k as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
                let p = c + DVec3::new((1.0 - z * z).sqrt() * t.cos(), (1.0 - z * z).sqrt() * t.sin(), z) * r;
                let beyond = shapes.iter().map(|(_, g, f)| distance_outside(g, f, p)).fold(f64::INFINITY, f64::min);
                if beyond > worst.0 {
                    worst = (beyond, p);
                }
            }
        }
        println!("the hand's {} balls reach at most {:.1} mm beyond its shapes (at {:.3?}, tip frame)", balls.len(), worst.0 * 1e3, worst.1.to_array());
        // Where a ball rounds an end of the body's cylinder (radius 4 cm; the worst is the back
        // of wrist 3, by 27 mm) it bulges beyond it by less than that radius; nowhere more.
        assert!(worst.0 < 0.04, "{worst:?}");
    }

    #[test]
    fn the_hands_balls_hold_every_disc_cylinder() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let extent = hand_extent(&model, model.link("tcp").unwrap());
        let balls = extent.balls();
        for d in &extent.profile {
            for k in 0..16 {
                let t = k as f64 / 16.0 * std::f64::consts::TAU;
                let rim = d.center + glam::DVec2::new(t.cos(), t.sin()) * d.radius;
                for j in 0..=20 {
                    let p = rim.extend(d.back + (d.front - d.back) * j as f64 / 20.0);
                    assert!(balls.iter().any(|(c, r)| c.distance(p) <= r + 1e-12), "{p} outside every ball");
                }
            }
        }
        // Not much more than the hand: no ball is wider than 1.2 times its disc.
        let widest = extent.profile.iter().map(|d| d.radius).fold(0.0, f64::max);
        assert!(balls.iter().all(|(_, r)| *r <= 1.2 * widest), "{balls:?}");
    }

    #[test]
    fn targets_beyond_reach_fail_cleanly() {
        let arm = ur5("ur5.urdf", "tool0");
        for distance in [0.95, 1.2, 5.0] {
            let target = DAffine3::from_translation(DVec3::new(distance, 0.3, 0.2));
            let err = arm.solve_nearest(&target, &[0.0; 6]).unwrap_err();
            assert!(matches!(err, IkError::OutOfReach { .. } | IkError::NoSolution), "{distance}: {err:?}");
        }
        let nan = DAffine3::from_translation(DVec3::new(f64::NAN, 0.0, 0.0));
        assert_eq!(arm.solve_nearest(&nan, &[0.0; 6]), Err(IkError::BadTarget));
    }

    #[test]
    fn numeric_ik_agrees_with_the_analytic_solver() {
        let arm = ur5("ur5_gripper.urdf", "tcp");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let q = random_q(&mut rng, &arm.chain);
            let seed: Vec<f64> = q.iter().map(|v| v + rng.random_range(-0.2..0.2)).collect();
            let target = arm.chain.forward(&q);
            let sol = numeric_ik(&arm.chain, &target, &seed).unwrap();
            let (dp, dr) = pose_error(&arm.chain.forward(&sol), &target);
            assert!(dp < 1e-8 && dr < 1e-8, "{dp} {dr}");
        }
    }
}
