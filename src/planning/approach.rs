//! G's approach to an apple it sees: a straight corridor to the apple, along the camera's ray
//! or near it, certified point by point in the image that saw it (the hand's profile, as balls,
//! passes [`check_visible`](super::free_space::check_visible)) from the grasp back past the
//! pre-grasp point; and the IK that puts G's hand on it with the forearm behind the hand. Pure.
//!
//! The camera's ray is the line the image knows best: whatever trails the hand along it (the
//! wrist, the forearm) stays between the camera and the hand, in the space the image showed
//! empty. Where the branch an apple hangs from lies across that line, the ray is raised or
//! turned a little. A corridor starts at the point nearest the camera from which the whole way
//! on is free; the short entry from G's pose to it lies in the camera's near field, where G's
//! own hand is.

use std::fmt;

use glam::{DAffine3, DMat3, DVec3};

use super::free_space::{Blocked, DepthView, check_balls, check_visible, segment_points};
use crate::graph::{Certificate, Corridor};
use crate::scene::PREGRASP_STANDOFF_M;
use crate::robot::kinematics::{ArmKinematics, HandExtent, link_poses};
use crate::robot::model::RobotModel;

/// A corridor must reach back to within this distance of the camera: beyond it the entry from
/// G's pose would cross space no image vouched for.
pub const MAX_ENTRY_FROM_CAMERA_M: f64 = 0.3;

/// Rolls about the approach axis tried, in order, in quarter turns: 180° first, which hangs the
/// wrist camera below the axis, away from the branch an apple hangs from.
const ROLLS: [u32; 4] = [2, 1, 3, 0];

/// Largest joint change between IK samples along a straight move: beyond it the solution
/// branch jumps and the arm would not follow the line.
const MAX_JOINT_STEP_RAD: f64 = 0.35;
const IK_SAMPLES: usize = 24;

/// G's arm, as far as an approach needs it.
#[derive(Clone, Copy, Debug)]
pub struct Hand<'a> {
    pub kin: &'a ArmKinematics,
    pub model: &'a RobotModel,
    pub world_from_base: DAffine3,
    pub extent: &'a HandExtent,
    /// The TCP link and the links rigid with it.
    pub hand_links: &'a [usize],
    /// Free space required beyond the hand's balls, metres.
    pub margin: f64,
}

impl Hand<'_> {
    /// The hand's profile discs as balls at their fronts with the TCP at `tcp` (world), grown by
    /// the margin: tested at every point of a corridor, they cover what the hand sweeps along it.
    pub fn profile_at(&self, tcp: &DAffine3) -> impl Iterator<Item = (DVec3, f64)> + '_ {
        let tcp = *tcp;
        self.extent.profile.iter().map(move |d| (tcp.transform_point3(d.center.extend(d.front)), d.radius + self.margin))
    }
}

/// Why an apple has no approach from a view.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoApproach {
    /// The image does not show the corridor free.
    Blocked { at: [f64; 3], from_camera_m: f64, why: Blocked },
    /// No IK solution follows the corridor (or the entry to it).
    Unreachable { at: [f64; 3], reason: String },
    /// Every solution puts part of the arm ahead of the hand.
    ForearmAhead { at: [f64; 3], link: String },
}

impl fmt::Display for NoApproach {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = |a: &[f64; 3]| format!("({:.3}, {:.3}, {:.3})", a[0], a[1], a[2]);
        match self {
            NoApproach::Blocked { at, from_camera_m, why } => write!(f, "corridor blocked at {} ({from_camera_m:.3} m from the camera): {why:?}", p(at)),
            NoApproach::Unreachable { at, reason } => write!(f, "no IK along the approach at {}: {reason}", p(at)),
            NoApproach::ForearmAhead { at, link } => write!(f, "{link} would lead the hand at {}", p(at)),
        }
    }
}

/// Half-angle of the cap of approach directions round the line from G to the apple: the whole
/// side of the apple that faces G, from below, from above and from either side.
pub const CAP_HALF_ANGLE_DEG: f64 = 90.0;

/// Directions spread over the cap (equal areas, the cap's axis first): about 20° apart, every
/// direction of the cap within 20° of one of them.
pub const CAP_DIRECTIONS: usize = 48;

/// One way into an apple: the hand moves along `direction` (the TCP's z axis) turned as
/// `rotation`; `off_axis_rad` is its angle from the line from G, the score approaches are ranked
/// by (least first: the straighter the way in, the less the arm must turn its wrist to it and
/// the shorter G's way round to it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachFrame {
    pub direction: DVec3,
    pub rotation: DMat3,
    pub off_axis_rad: f64,
}

/// Every approach to an apple that G sees along `toward` (from G's camera or its shoulder to
/// the apple): [`CAP_DIRECTIONS`] directions over the cap of [`CAP_HALF_ANGLE_DEG`] round it,
/// each with the hand's four rolls about it, ranked by their angle from `toward` (rolls in
/// [`ROLLS`] order). The one set G's certification, S's goal choice and the oracle all draw
/// from.
pub fn approach_frames(toward: DVec3) -> Vec<ApproachFrame> {
    let axis = toward.normalize_or(DVec3::Y);
    let (u, v) = axis.any_orthonormal_pair();
    let cos_max = CAP_HALF_ANGLE_DEG.to_radians().cos();
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut frames = Vec::with_capacity(CAP_DIRECTIONS * ROLLS.len());
    for i in 0..CAP_DIRECTIONS {
        // Equal-area rings from the axis (i = 0) to the rim (the last), turned by the golden angle.
        let cos = 1.0 - (1.0 - cos_max) * i as f64 / (CAP_DIRECTIONS - 1) as f64;
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let phi = golden * i as f64;
        let direction = (axis * cos + (u * phi.cos() + v * phi.sin()) * sin).normalize();
        let base = hand_frame(direction, axis);
        for roll in ROLLS {
            let rotation = base * DMat3::from_rotation_z(roll as f64 * std::f64::consts::FRAC_PI_2);
            frames.push(ApproachFrame { direction, rotation, off_axis_rad: cos.clamp(-1.0, 1.0).acos() });
        }
    }
    frames
}

/// The hand's frame moving along `direction` at roll 0: as a camera looking that way, its
/// y axis as near world −Z as the direction allows (for a way in straight up or down, away from
/// `toward`, the line from G).
fn hand_frame(direction: DVec3, toward: DVec3) -> DMat3 {
    let z = direction;
    let y = [DVec3::NEG_Z, -toward, toward.any_orthonormal_vector()]
        .into_iter()
        .find_map(|down| {
            let across = down - z * z.dot(down);
            (across.length() > 1e-3).then(|| across.normalize())
        })
        .expect("some reference lies off the direction");
    DMat3::from_cols(y.cross(z), y, z)
}

/// A straight corridor to an apple (centre, radius) that `view` shows free for the hand's
/// profile, tested every `step` metres: from the grasp (the TCP at the apple's centre, the
/// fingertips ahead of it) back through the pre-grasp point to a start within
/// [`MAX_ENTRY_FROM_CAMERA_M`] of the camera (to the nearest test point).
/// Returns it with the joints that follow it from G's pose (`from_tcp`, world; joints
/// `from_joints`) and on to the apple's centre. The corridor's rotation has its z axis along the
/// way in; `certificate` names the image `view` is. The approaches of [`approach_frames`] round
/// the camera's ray are tried in turn, skipping those whose line passes too far from the camera
/// for any start to lie within reach of it; the first failure is the one reported.
#[allow(clippy::too_many_arguments)]
pub fn plan_approach(view: &DepthView, step: f64, center: DVec3, radius: f64, hand: &Hand, from_tcp: &DAffine3, from_joints: &[f64], certificate: Certificate) -> Result<Corridor, NoApproach> {
    let camera = view.camera_from_world.inverse().translation;
    let mut first_failure = None;
    for frame in approach_frames(center - camera) {
        let direction = frame.direction;
        let pregrasp = center - direction * (radius + PREGRASP_STANDOFF_M);
        let nearest = pregrasp - direction * (pregrasp - camera).dot(direction).max(0.0);
        if nearest.distance(camera) > MAX_ENTRY_FROM_CAMERA_M + step {
            first_failure.get_or_insert(NoApproach::Blocked { at: nearest.to_array(), from_camera_m: nearest.distance(camera), why: Blocked::OutsideImage });
            continue;
        }
        let attempt = corridor(view, step, camera, center, radius, direction, frame.rotation, hand)
            .and_then(|(start, pregrasp)| joints_along(hand, from_tcp, from_joints, frame.rotation, start, pregrasp, center).map(|joints| (start, pregrasp, joints)));
        match attempt {
            Ok((start, pregrasp, (start_joints, end_joints))) => return Ok(Corridor { rotation: frame.rotation, turn_from: None, start, end: pregrasp, start_joints, end_joints, certificate }),
            Err(e) => {
                first_failure.get_or_insert(e);
            }
        }
    }
    Err(first_failure.expect("at least one direction was tried"))
}

/// The start and pre-grasp point of the corridor along `direction` with the hand at `frame`:
/// the grasp and the corridor back from it as far as the image shows them free, until the
/// corridor comes within reach of the camera's near field.
#[allow(clippy::too_many_arguments)]
fn corridor(view: &DepthView, step: f64, camera: DVec3, center: DVec3, radius: f64, direction: DVec3, frame: DMat3, hand: &Hand) -> Result<(DVec3, DVec3), NoApproach> {
    let free = |p: DVec3| {
        check_balls(hand.profile_at(&DAffine3::from_mat3_translation(frame, p)), view)
            .map_err(|(_, why)| NoApproach::Blocked { at: p.to_array(), from_camera_m: p.distance(camera), why })
    };
    let pregrasp = center - direction * (radius + PREGRASP_STANDOFF_M);
    grasp_free(view, step, center, pregrasp, frame, hand)?;
    // Back along the corridor's line to the point nearest the camera.
    let nearest = (pregrasp - camera).dot(direction).max(0.0);
    let steps = (nearest / step).ceil() as usize;
    let mut start = pregrasp;
    // Test points lie `step` apart: the one that first comes within reach may miss it by that.
    let near_enough = |p: DVec3| p.distance(camera) <= MAX_ENTRY_FROM_CAMERA_M + step;
    for i in 1..=steps {
        let p = pregrasp - direction * (nearest * i as f64 / steps as f64);
        match free(p) {
            Ok(()) => start = p,
            Err(_) if near_enough(start) => break,
            Err(e) => return Err(e),
        }
    }
    if !near_enough(start) {
        return Err(NoApproach::Blocked { at: start.to_array(), from_camera_m: start.distance(camera), why: Blocked::OutsideImage });
    }
    Ok((start, pregrasp))
}

/// The first TCP pose of `tcps` at which `view` shows something in the hand's way: a ball of its
/// profile reads [`Blocked::Occupied`]. Balls outside the image or its range are no evidence
/// either way. For moves that explore (a look from elsewhere), not for claims of free space.
pub fn seen_in_the_way(view: &DepthView, hand: &Hand, tcps: impl IntoIterator<Item = DAffine3>) -> Option<DVec3> {
    tcps.into_iter().find_map(|tcp| {
        hand.profile_at(&tcp)
            .any(|(c, r)| matches!(super::free_space::check_visible(c, view, r), Err(Blocked::Occupied { .. })))
            .then_some(tcp.translation)
    })
}

/// The joints at `start` and `pregrasp` for a TCP orientation `frame`, following the entry (from
/// `from_tcp`, slerped) and the corridor on to the grasp point as a straight move does: each IK
/// solution nearest the last, with no jump, and the arm behind the hand throughout the corridor.
fn joints_along(hand: &Hand, from_tcp: &DAffine3, from_joints: &[f64], frame: DMat3, start: DVec3, pregrasp: DVec3, grasp: DVec3) -> Result<(Vec<f64>, Vec<f64>), NoApproach> {
    let from_rotation = glam::DQuat::from_mat3(&from_tcp.matrix3);
    let to_rotation = glam::DQuat::from_mat3(&frame);
    let entry: Vec<DAffine3> = (1..=IK_SAMPLES)
        .map(|i| {
            let s = i as f64 / IK_SAMPLES as f64;
            DAffine3::from_rotation_translation(from_rotation.slerp(to_rotation, s), from_tcp.translation.lerp(start, s))
        })
        .collect();
    let entered = track(hand, from_joints, &entry, |_, _| Ok(()))?;
    let at = |p: DVec3| DAffine3::from_mat3_translation(frame, p);
    let corridor: Vec<DAffine3> = (0..=IK_SAMPLES).map(|i| at(start.lerp(pregrasp, i as f64 / IK_SAMPLES as f64))).collect();
    let behind = |q: &[f64], pose: &DAffine3| arm_behind_hand(hand, q, pose);
    let along = track(hand, entered.last().expect("samples"), &corridor, behind)?;
    let grasp_poses: Vec<DAffine3> = (1..=IK_SAMPLES / 4).map(|i| at(pregrasp.lerp(grasp, i as f64 / (IK_SAMPLES / 4) as f64))).collect();
    track(hand, along.last().expect("samples"), &grasp_poses, behind)?;
    Ok((along[0].clone(), along.last().expect("samples").clone()))
}

/// The joints that follow the TCP poses `poses` (world) in turn from `from_joints`, as a move
/// through them does: each IK solution nearest the last, none jumping by more than
/// [`MAX_JOINT_STEP_RAD`], and each passing `check` (joints, pose).
pub fn track(hand: &Hand, from_joints: &[f64], poses: &[DAffine3], check: impl Fn(&[f64], &DAffine3) -> Result<(), NoApproach>) -> Result<Vec<Vec<f64>>, NoApproach> {
    let base_from_world = hand.world_from_base.inverse();
    let mut q = from_joints.to_vec();
    let mut joints = Vec::with_capacity(poses.len());
    for pose in poses {
        let next = hand.kin.solve_nearest(&(base_from_world * *pose), &q).map_err(|e| NoApproach::Unreachable { at: pose.translation.to_array(), reason: e.to_string() })?;
        if let Some(jump) = next.iter().zip(&q).map(|(a, b)| (a - b).abs()).find(|d| *d > MAX_JOINT_STEP_RAD) {
            return Err(NoApproach::Unreachable { at: pose.translation.to_array(), reason: format!("the IK solution jumps by {jump:.2} rad") });
        }
        check(&next, pose)?;
        q = next;
        joints.push(q.clone());
    }
    Ok(joints)
}

/// Whether `view` shows the grasp free: the hand's profile at `frame` at every point from the
/// pre-grasp point on until the TCP reaches the apple's centre.
pub fn grasp_free(view: &DepthView, step: f64, center: DVec3, pregrasp: DVec3, frame: DMat3, hand: &Hand) -> Result<(), NoApproach> {
    grasp_free_in(std::slice::from_ref(view), step, center, pregrasp, frame, hand).map(|_| ())
}

/// [`grasp_free`] on the union of what several views show free: each ball of the hand's profile,
/// all along, passes in `views[0]` or in one of the others (a scene that does not move: what
/// any image showed free is free). Returns the indices of the other views that vouched for a
/// ball the first did not, ascending; or the first ball no view shows free, as the first view
/// blocks it.
pub fn grasp_free_in(views: &[DepthView], step: f64, center: DVec3, pregrasp: DVec3, frame: DMat3, hand: &Hand) -> Result<Vec<usize>, NoApproach> {
    let Some((first, others)) = views.split_first() else { return Ok(Vec::new()) };
    let camera = first.camera_from_world.inverse().translation;
    let mut vouched = std::collections::BTreeSet::new();
    for p in segment_points(pregrasp, center, step) {
        for (c, r) in hand.profile_at(&DAffine3::from_mat3_translation(frame, p)) {
            let Err(why) = check_visible(c, first, r) else { continue };
            match others.iter().position(|v| check_visible(c, v, r).is_ok()) {
                Some(k) => vouched.insert(k + 1),
                None => return Err(NoApproach::Blocked { at: p.to_array(), from_camera_m: p.distance(camera), why }),
            };
        }
    }
    Ok(vouched.into_iter().collect())
}

/// The forearm and wrist do not lead the hand: the joints from the elbow (the third moving joint)
/// up to the last one, which turns the hand itself, lie behind the TCP along its axis (the z axis
/// at `tcp`). Where G travels between way-points its shoulder and upper arm may stand anywhere,
/// and its elbow beside the hand; what follows the hand must not go ahead of it.
pub fn forearm_behind_hand(hand: &Hand, q: &[f64], tcp: &DAffine3) -> Result<(), NoApproach> {
    let axis = tcp.matrix3.z_axis;
    let origins = hand.kin.chain.joint_origins(q);
    let trailing = origins.len().saturating_sub(1);
    for (joint, origin) in origins.iter().enumerate().take(trailing).skip(2) {
        let origin = hand.world_from_base.transform_point3(*origin);
        if (origin - tcp.translation).dot(axis) > 0.0 {
            return Err(NoApproach::ForearmAhead { at: tcp.translation.to_array(), link: hand.kin.chain.joint_names[joint].clone() });
        }
    }
    Ok(())
}

/// Every link origin outside the hand lies behind the hand's back along the approach axis (the
/// TCP's z axis at `tcp`): the forearm and wrist trail the hand instead of leading it.
pub fn arm_behind_hand(hand: &Hand, q: &[f64], tcp: &DAffine3) -> Result<(), NoApproach> {
    let axis = tcp.matrix3.z_axis;
    let poses = link_poses(hand.model, q);
    for (link, pose) in poses.iter().enumerate() {
        if hand.hand_links.contains(&link) {
            continue;
        }
        let origin = hand.world_from_base.transform_point3(pose.translation);
        if (origin - tcp.translation).dot(axis) > -hand.extent.behind + 1e-6 {
            return Err(NoApproach::ForearmAhead { at: tcp.translation.to_array(), link: hand.model.links[link].name.clone() });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::scan::look_pose;
    use crate::robot::kinematics::hand_extent;
    use crate::sensing::camera::Intrinsics;
    use std::path::Path;

    struct Rig {
        model: RobotModel,
        kin: ArmKinematics,
        hand_links: Vec<usize>,
        extent: HandExtent,
        base: DAffine3,
    }

    fn rig() -> Rig {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let kin = ArmKinematics::new(&model, "tcp").unwrap();
        let tcp = model.link("tcp").unwrap();
        Rig { hand_links: model.hand_links(tcp), extent: hand_extent(&model, tcp), kin, model, base: DAffine3::from_rotation_z(std::f64::consts::FRAC_PI_2) }
    }

    impl Rig {
        fn hand(&self) -> Hand<'_> {
            Hand { kin: &self.kin, model: &self.model, world_from_base: self.base, extent: &self.extent, hand_links: &self.hand_links, margin: 0.01 }
        }
    }

    /// G at a pose looking along +Y (world) from in front of its base, and that camera's pose.
    fn start(rig: &Rig) -> (Vec<f64>, DAffine3, DAffine3) {
        let camera_kin = ArmKinematics::new(&rig.model, "camera_link").unwrap();
        let camera_pose = look_pose(DVec3::new(0.0, 0.25, 0.5), DVec3::Y);
        let q = camera_kin.solve_nearest(&(rig.base.inverse() * camera_pose), &[0.0, -2.0, 2.0, 0.0, 1.0, -3.1]).unwrap();
        let tcp = rig.base * rig.kin.chain.forward(&q);
        let camera = rig.base * camera_kin.chain.forward(&q);
        (q, tcp, camera)
    }

    fn certificate() -> Certificate {
        Certificate { camera: "grasp".into(), frame: 1, tick: 0, world_from_camera: DAffine3::IDENTITY, also_grasp_frames: Vec::new() }
    }

    /// A synthetic depth image of a wall at `wall` metres, with a square post of `post_depth`
    /// at rows and columns `post`.
    fn image(k: &Intrinsics, wall: f32, post: Option<(std::ops::Range<u32>, f32)>) -> Vec<f32> {
        let mut depth = vec![wall; (k.width * k.height) as usize];
        if let Some((cols, z)) = post {
            for v in 0..k.height {
                for u in cols.clone() {
                    depth[(v * k.width + u) as usize] = z;
                }
            }
        }
        depth
    }

    /// Plans from the start pose towards the apple at `offset` from the camera, in a synthetic
    /// image `depth` (640 × 480); also returns the camera pose and the view's depth.
    fn plan(r: &Rig, depth: Vec<f32>, offset: DVec3, step: f64) -> (Result<Corridor, NoApproach>, DAffine3, Vec<f32>) {
        let hand = r.hand();
        let (q, tcp, camera) = start(r);
        let view = DepthView::plain(&depth, intrinsics(), camera.inverse(), 0.1, 10.0);
        let result = plan_approach(&view, step, camera.translation + offset, 0.04, &hand, &tcp, &q, certificate());
        (result, camera, depth)
    }

    fn intrinsics() -> Intrinsics {
        Intrinsics::from_fov(640, 480, 87.0, 70.9)
    }

    #[test]
    fn approaches_cover_the_side_facing_g_evenly_best_ranked_first() {
        let toward = DVec3::new(0.3, 1.0, -0.2).normalize();
        let frames = approach_frames(toward);
        assert_eq!(frames.len(), CAP_DIRECTIONS * ROLLS.len());
        assert!((frames[0].direction - toward).length() < 1e-12, "the straight way in first");
        assert!(frames.windows(2).all(|w| w[0].off_axis_rad <= w[1].off_axis_rad + 1e-12), "ranked by the angle from the line from G");
        for f in &frames {
            assert!((f.rotation.z_axis - f.direction).length() < 1e-12);
            assert!((f.rotation.transpose() * f.rotation - DMat3::IDENTITY).abs_diff_eq(DMat3::ZERO, 1e-12), "a rotation");
            assert!((f.rotation.determinant() - 1.0).abs() < 1e-12);
            assert!(f.direction.dot(toward) >= CAP_HALF_ANGLE_DEG.to_radians().cos() - 1e-12, "within the cap");
        }
        // Every direction of the cap lies within about 20° of one tried: from below, above and the
        // sides as well as straight in.
        let (u, v) = toward.any_orthonormal_pair();
        for i in 0..=30 {
            for j in 0..60 {
                let (theta, phi) = (CAP_HALF_ANGLE_DEG.to_radians() * i as f64 / 30.0, std::f64::consts::TAU * j as f64 / 60.0);
                let d = toward * theta.cos() + (u * phi.cos() + v * phi.sin()) * theta.sin();
                let nearest = frames.iter().map(|f| f.direction.angle_between(d)).fold(f64::INFINITY, f64::min);
                assert!(nearest < 20.5f64.to_radians(), "{d} is {:.1}° from every approach", nearest.to_degrees());
            }
        }
        assert!(frames.iter().any(|f| f.direction.z > 0.95), "from below");
        // A way in straight up or down still has a frame.
        for f in approach_frames(DVec3::Z) {
            assert!(f.rotation.is_finite() && (f.rotation.determinant() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn an_apple_in_the_open_gets_a_corridor_from_the_near_field_with_the_arm_behind() {
        let r = rig();
        let offset = DVec3::new(0.05, 0.45, -0.03);
        let (result, camera, depth) = plan(&r, image(&intrinsics(), 3.0, None), offset, 0.01);
        let a = result.unwrap();
        let apple = camera.translation + offset;
        assert!(a.start.distance(camera.translation) <= MAX_ENTRY_FROM_CAMERA_M + 0.01);
        assert!((a.end.distance(apple) - 0.04 - PREGRASP_STANDOFF_M).abs() < 1e-9);
        // Straight along the camera's ray, and the joints put the TCP where the plan says.
        assert!((a.rotation.z_axis - offset.normalize()).length() < 1e-12);
        let at_pregrasp = r.base * r.kin.chain.forward(&a.end_joints);
        assert!(at_pregrasp.translation.distance(a.end) < 1e-6);
        assert!((at_pregrasp.matrix3.z_axis - a.rotation.z_axis).length() < 1e-6);
        let hand = r.hand();
        arm_behind_hand(&hand, &a.end_joints, &at_pregrasp).unwrap();
        // The whole hand passes the check at every point of the corridor.
        let view = DepthView::plain(&depth, intrinsics(), camera.inverse(), 0.1, 10.0);
        for p in super::super::free_space::segment_points(a.start, a.end, 0.01) {
            check_balls(hand.profile_at(&DAffine3::from_mat3_translation(a.rotation, p)), &view).unwrap();
        }
    }

    #[test]
    fn a_post_across_the_ray_blocks_the_corridor() {
        let r = rig();
        let offset = DVec3::new(0.0, 0.5, 0.0);
        // A post 0.35 m in front of the camera over the image's middle columns.
        let (result, ..) = plan(&r, image(&intrinsics(), 3.0, Some((300..340, 0.35))), offset, 0.01);
        let err = result.unwrap_err();
        assert!(matches!(err, NoApproach::Blocked { why: Blocked::Occupied { .. }, .. }), "{err}");
        // Without the post the same apple is reachable.
        assert!(plan(&r, image(&intrinsics(), 3.0, None), offset, 0.01).0.is_ok());
    }

    #[test]
    fn only_what_the_image_shows_in_the_hands_way_counts_against_a_move() {
        let r = rig();
        let hand = r.hand();
        let (_, tcp, camera) = start(&r);
        let ahead = |d: f64| DAffine3 { translation: tcp.translation + camera.matrix3.z_axis * d, ..tcp };
        let tcps = || (0..=20).map(|i| ahead(0.2 + 0.02 * i as f64));
        let open = image(&intrinsics(), 3.0, None);
        let post = image(&intrinsics(), 3.0, Some((300..340, 0.45)));
        fn view(depth: &[f32], camera: DAffine3) -> DepthView<'_> {
            DepthView::plain(depth, intrinsics(), camera.inverse(), 0.1, 10.0)
        }
        assert_eq!(seen_in_the_way(&view(&open, camera), &hand, tcps()), None);
        // The post (0.054 m wide) passes between the open fingers: the gripper body, 0.07 m
        // behind the TCP, is what meets it.
        let hit = seen_in_the_way(&view(&post, camera), &hand, tcps()).expect("the post is in the way");
        let reach = hit.distance(camera.translation);
        assert!(reach > 0.45 && reach <= 0.45 + 0.07 + 0.02, "{reach}");
        // Behind the camera the image knows nothing: no evidence either way.
        assert_eq!(seen_in_the_way(&view(&post, camera), &hand, [ahead(-0.5)]), None);
    }

    #[test]
    fn a_grasp_is_free_in_several_views_where_each_ball_is_seen_free_in_one() {
        let r = rig();
        let hand = r.hand();
        let (_, _, camera) = start(&r);
        let apple = camera.translation + camera.matrix3.z_axis * 0.5;
        let rotation = look_pose(apple, camera.matrix3.z_axis).matrix3;
        let pregrasp = apple - camera.matrix3.z_axis * (0.04 + PREGRASP_STANDOFF_M);
        let (open, post) = (image(&intrinsics(), 3.0, None), image(&intrinsics(), 3.0, Some((300..340, 0.35))));
        let view = |depth| DepthView::plain(depth, intrinsics(), camera.inverse(), 0.1, 10.0);
        let (open, post) = (view(&open), view(&post));
        let alone = grasp_free(&post, 0.01, apple, pregrasp, rotation, &hand).unwrap_err();
        // One view: the same answer as grasp_free, the same blocked point included.
        assert_eq!(grasp_free_in(&[post], 0.01, apple, pregrasp, rotation, &hand).unwrap_err().to_string(), alone.to_string());
        assert_eq!(grasp_free_in(&[post, post], 0.01, apple, pregrasp, rotation, &hand).unwrap_err().to_string(), alone.to_string());
        // A second view that shows the post's space free vouches for it, and is named.
        assert_eq!(grasp_free_in(&[post, open], 0.01, apple, pregrasp, rotation, &hand).unwrap(), [1]);
        assert_eq!(grasp_free_in(&[post, post, open], 0.01, apple, pregrasp, rotation, &hand).unwrap(), [2]);
        // Where the first view shows it all free, no other is needed.
        assert_eq!(grasp_free_in(&[open, post], 0.01, apple, pregrasp, rotation, &hand).unwrap(), Vec::<usize>::new());
    }

    #[test]
    fn an_apple_beyond_reach_is_unreachable() {
        let r = rig();
        let (result, ..) = plan(&r, image(&intrinsics(), 5.0, None), DVec3::new(0.0, 1.6, 0.0), 0.02);
        let err = result.unwrap_err();
        assert!(matches!(err, NoApproach::Unreachable { .. }), "{err}");
    }
}
