//! What the arms make of a camera frame. Detections of the robot's own gripper and bin are
//! masked out (from the robot's known geometry, not the simulator's truth); G adds the position
//! it looked from and the apples it saw, each with the approach corridor its image certifies;
//! S adds blue apples. Only apples in G's configuration space count.

use std::sync::Arc;

use bevy::prelude::*;
use glam::{DAffine3, DQuat, DVec3};
use petgraph::graph::NodeIndex;

use super::{Harvester, arm, log, tick};
use crate::graph::{Certificate, Corridor, NodeOutcome, Provenance, Sighting};
use crate::motion::grasp::reachable_grasp;
use crate::planning::approach::{Hand, NoApproach, plan_approach, seen_in_the_way};
use crate::planning::free_space::DepthView;
use crate::robot::{Arm, GRASP_TOLERANCE_M};
use crate::robot::kinematics::hand_extent;
use crate::scene::{ArmRole, BinSpec, LeafRule};
use crate::sensing::camera::{Intrinsics, coverage};
use crate::sensing::classify::DROPOUT_REACH_PX;
use crate::sensing::detect::Detection;
use crate::sensing::link_shape;
use crate::sensing::{Capture, capture};
use crate::sim::{CurrentScene, Event, Graph};

/// Drops detections of what the robot knows is its own: an apple inside the bin (grown by the
/// apple's radius), or one held between G's fingers.
pub fn mask_own_geometry(detections: Vec<Detection>, bin: &BinSpec, grasp_tcp: DVec3) -> Vec<Detection> {
    detections
        .into_iter()
        .filter(|d| {
            let local = d.center - bin.position;
            let half = bin.half_extents + DVec3::splat(d.radius);
            let in_bin = local.x.abs() < half.x && local.y.abs() < half.y && local.z > -d.radius && local.z < 2.0 * bin.half_extents.z + d.radius;
            let held = d.center.distance(grasp_tcp) < 2.0 * GRASP_TOLERANCE_M as f64;
            !in_bin && !held
        })
        .collect()
}

/// `role`'s camera frame from where it stands, with the robot's own geometry masked out. The
/// frame is also kept in [`KeptFrames`] (and, with `--strategy map`, fused into the map).
pub(super) fn look(world: &mut World, role: ArmRole) -> Capture {
    let mut shot = capture(world, role, None);
    let bin = world.resource::<crate::world::platform::Platform>().bin(&world.resource::<CurrentScene>().0.spec.bin);
    let tcp = arm(world, ArmRole::Grasp).world_from_tcp.translation;
    shot.detections = mask_own_geometry(std::mem::take(&mut shot.detections), &bin, tcp);
    let detections = shot.detections.iter().map(|d| (d.center.to_array(), d.radius)).collect();
    log(world, Event::Frame { camera: role.name(), frame: shot.index, detections });
    super::map::fuse(world, role, &shot);
    let mut frames = world.resource_mut::<KeptFrames>();
    if frames.0.iter().filter(|f| f.role == role).count() == FRAMES_KEPT {
        let oldest = frames.0.iter().position(|f| f.role == role).expect("counted above");
        frames.0.remove(oldest);
    }
    frames.0.push(shot.clone());
    shot
}

/// The last frame `role`'s camera took (what the viewer's panels show), if any.
pub fn last_frame(world: &World, role: ArmRole) -> Option<&Capture> {
    world.get_resource::<KeptFrames>()?.0.iter().rev().find(|f| f.role == role)
}

/// How many of each arm's latest frames S keeps to certify its own moves.
const FRAMES_KEPT: usize = 12;

/// Both arms' latest frames, oldest first: the space they show free is where S may move. G's
/// frames see the alley in front of the tree, where S's trailing links go, which S's own camera,
/// ahead of them, never does.
#[derive(Resource, Debug, Default)]
pub(super) struct KeptFrames(pub Vec<Capture>);

/// The approach G could take from where it stands to a detection in `shot`, G's own frame,
/// certified in that frame (its own surface does not block it: [`own_surface`]).
pub(super) fn certify_approach(world: &mut World, shot: &Capture, d: &Detection) -> Result<Corridor, NoApproach> {
    let step = world.resource::<CurrentScene>().0.spec.planning.check_step_m;
    let certificate = Certificate { camera: shot.role.name().to_owned(), frame: shot.index, tick: tick(world), world_from_camera: shot.world_from_camera, also_grasp_frames: Vec::new() };
    let own = own_surface(shot, d);
    with_arm_view(world, ArmRole::Grasp, shot, &own, |view, hand, g| plan_approach(view, step, d.center, d.radius, hand, &g.world_from_tcp, &g.q, certificate))
}

/// A pixel belongs to the target apple when its point lies within the detected sphere grown by
/// this much (the detection's error): its rim, which colour segmentation leaves out of the blob,
/// then does not block its own grasp.
pub(super) const OWN_SURFACE_TOLERANCE_M: f64 = 0.01;

/// The pixels of `shot` that are detection `d`'s own apple, which do not block its grasp
/// ([`own_pixels`](crate::planning::free_space::own_pixels)); its face may read nearer than
/// its front by the depth noise of the sensor model every frame is rendered with.
pub(super) fn own_surface(shot: &Capture, d: &Detection) -> Vec<u32> {
    let view = depth_view(shot);
    let z = view.camera_from_world.transform_point3(d.center).z;
    let blob_tolerance = OWN_SURFACE_TOLERANCE_M + OWN_FACE_NOISE_SIGMAS * crate::sensing::camera::Noise::default().depth_sigma(z);
    crate::planning::free_space::own_pixels(&view, d.center, d.radius, OWN_SURFACE_TOLERANCE_M, blob_tolerance, &d.blob)
}

/// How many of the depth noise's σ at the apple's depth its own face may read in front of it:
/// the nearest of a window's hundred or so pixels lies about 2.5 σ in front.
const OWN_FACE_NOISE_SIGMAS: f64 = 3.0;

/// [`own_surface`] as a mask over `shot`'s pixels, for a [`DepthView`]'s `ignore`.
pub(super) fn own_surface_mask(shot: &Capture, d: &Detection) -> Vec<bool> {
    let mut mask = vec![false; shot.frame.depth.len()];
    for i in own_surface(shot, d) {
        mask[i as usize] = true;
    }
    mask
}

/// `shot` as a depth view, nothing ignored, leaves as walls, no witnesses.
pub(super) fn depth_view(shot: &Capture) -> DepthView<'_> {
    DepthView {
        depth: &shot.frame.depth,
        classes: Some(&shot.classes),
        readings: Some(&shot.readings),
        intrinsics: shot.frame.intrinsics,
        camera_from_world: shot.world_from_camera.inverse(),
        min_range: shot.range.min as f64,
        max_range: shot.range.max as f64,
        ignore: None,
        nearest: Some(&shot.nearest),
        leaves: LeafRule::Walls,
        witnesses: &[],
    }
}

/// Runs `f` with `role`'s hand, the arm itself, and `shot` (that arm's own frame) as a depth
/// view in which the arm's own hand and the pixels `also_ignore` do not block, with the scene's
/// leaf rule and the other kept frames as witnesses ([`ruled`]).
pub(super) fn with_arm_view<R>(world: &mut World, role: ArmRole, shot: &Capture, also_ignore: &[u32], f: impl FnOnce(&DepthView, &Hand, &Arm) -> R) -> R {
    let own = own_hand_pixels(world, role, shot);
    // The kept mask as it is when nothing else is ignored, a copy otherwise.
    let mut ignore = std::borrow::Cow::Borrowed(own.as_slice());
    if !also_ignore.is_empty() {
        let merged = ignore.to_mut();
        for &i in also_ignore {
            merged[i as usize] = true;
        }
    }
    let rule = world.resource::<CurrentScene>().0.spec.planning.leaves;
    let kept = std::mem::take(&mut world.resource_mut::<KeptFrames>().0);
    let witnesses = witnesses(&kept, shot);
    let answer = with_hand(world, role, |hand, a| {
        let view = ruled(DepthView { ignore: Some(&ignore), ..depth_view(shot) }, rule, &witnesses);
        f(&view, hand, a)
    });
    drop(witnesses);
    world.resource_mut::<KeptFrames>().0 = kept;
    answer
}

/// Every kept frame but `shot` itself, as it shows itself (nothing ignored, no witnesses): the
/// frames that may show free what `shot`'s leaves hide.
pub(super) fn witnesses<'a>(kept: &'a [Capture], shot: &Capture) -> Vec<DepthView<'a>> {
    kept.iter().filter(|f| (f.role, f.index) != (shot.role, shot.index)).map(depth_view).collect()
}

/// `view` with the leaf rule `rule`, and `witnesses` that may show free what its pixels without
/// return (and with soft leaves, its leaves) hide.
pub(super) fn ruled<'a>(view: DepthView<'a>, rule: LeafRule, witnesses: &'a [DepthView<'a>]) -> DepthView<'a> {
    DepthView { leaves: rule, witnesses, ..view }
}

/// Runs `f` with `role`'s hand (from its URDF, with the scene's margin) and the arm itself.
pub(super) fn with_hand<R>(world: &mut World, role: ArmRole, f: impl FnOnce(&Hand, &Arm) -> R) -> R {
    let margin = world.resource::<CurrentScene>().0.spec.planning.margin_m;
    let a = arm(world, role);
    let tip = a.model.link(&a.tcp.chain.tip).expect("the TCP link exists");
    let hand_links = a.model.hand_links(tip);
    let extent = hand_extent(&a.model, tip);
    let hand = Hand { kin: &a.tcp, model: &a.model, world_from_base: a.world_from_base, extent: &extent, hand_links: &hand_links, margin };
    f(&hand, &a)
}

/// Each arm's own-hand mask, for arms whose camera is fixed to the hand: its hand then shows in
/// the same pixels of every frame, so it is drawn once.
#[derive(Resource, Debug, Default)]
pub(super) struct OwnHandMasks(Vec<(ArmRole, Intrinsics, Arc<Vec<bool>>)>);

/// The pixels of `role`'s own frame `shot` that show its own hand (G's fingers reach into the
/// view): the robot's known geometry, drawn from its kinematics, not read from the simulator.
/// The hand moves with the camera, so it never blocks a corridor. Where the camera is fixed to the
/// hand (no moving joint between them) the mask is drawn once, at the arm's zero joint state, and
/// kept; otherwise it is drawn for the arm's joints now.
pub(super) fn own_hand_pixels(world: &mut World, role: ArmRole, shot: &Capture) -> Arc<Vec<bool>> {
    let intrinsics = shot.frame.intrinsics;
    if let Some((_, _, mask)) = world.resource::<OwnHandMasks>().0.iter().find(|(r, k, _)| *r == role && *k == intrinsics) {
        return mask.clone();
    }
    let (mask, rigid) = with_hand(world, role, |hand, a| {
        let camera_link = a.model.link(&a.camera.chain.tip).expect("the camera link exists");
        if hand.hand_links.contains(&camera_link) {
            let zero = vec![0.0; a.q.len()];
            (hand_mask(hand, &zero, &DAffine3::IDENTITY, &a.base_from_camera(&zero), &intrinsics), true)
        } else {
            (hand_mask(hand, &a.q, &hand.world_from_base, &shot.world_from_camera, &intrinsics), false)
        }
    });
    let mask = Arc::new(mask);
    if rigid {
        world.resource_mut::<OwnHandMasks>().0.push((role, intrinsics, mask.clone()));
    }
    mask
}

/// The pixels in which a camera at `frame_from_camera` sees `hand` at joints `q`, its base at
/// `frame_from_base`, grown by [`DROPOUT_REACH_PX`]: where the sensor drops the return at the
/// hand's outline, the pixel reads its neighbours' nearest return, which is the hand's.
fn hand_mask(hand: &Hand, q: &[f64], frame_from_base: &DAffine3, frame_from_camera: &DAffine3, intrinsics: &Intrinsics) -> Vec<bool> {
    grown(&hand_coverage(hand, q, frame_from_base, frame_from_camera, intrinsics), intrinsics.width as usize, DROPOUT_REACH_PX)
}

/// `mask` with every pixel within `reach` pixels (in each direction) of a set one set.
fn grown(mask: &[bool], width: usize, reach: usize) -> Vec<bool> {
    let height = mask.len() / width.max(1);
    (0..mask.len())
        .map(|i| {
            let (u, v) = (i % width, i / width);
            (v.saturating_sub(reach)..(v + reach + 1).min(height)).any(|r| (u.saturating_sub(reach)..(u + reach + 1).min(width)).any(|c| mask[r * width + c]))
        })
        .collect()
}

/// The pixels in which a camera at `frame_from_camera` sees `hand` at joints `q`.
fn hand_coverage(hand: &Hand, q: &[f64], frame_from_base: &DAffine3, frame_from_camera: &DAffine3, intrinsics: &Intrinsics) -> Vec<bool> {
    let poses = crate::robot::kinematics::link_poses(hand.model, q);
    let shapes: Vec<_> = hand
        .hand_links
        .iter()
        .flat_map(|&l| {
            let frame_from_link = *frame_from_base * poses[l];
            hand.model.links[l].collisions.iter().filter_map(move |c| link_shape(c, &frame_from_link))
        })
        .collect();
    let scene = crate::sensing::raycast::RayScene::new(&shapes);
    let pose = frame_from_camera.as_affine3a();
    coverage(&scene, &pose, intrinsics)
}

/// Whether G can reach a pre-grasp pose in front of an apple and the grasp there at all: its
/// configuration space.
fn in_grasp_space(world: &mut World, center: DVec3, radius: f64) -> bool {
    let g = arm(world, ArmRole::Grasp);
    reachable_grasp(&g.tcp, &g.world_from_base, center, radius, &g.q).is_some()
}

/// How an approach that could not be certified is filed.
pub(super) fn why_not(e: &NoApproach) -> NodeOutcome {
    match e {
        NoApproach::Blocked { .. } => NodeOutcome::NoCertifiedApproach { reason: e.to_string() },
        NoApproach::Unreachable { .. } | NoApproach::ForearmAhead { .. } => NodeOutcome::Unreachable { reason: e.to_string() },
    }
}

/// G looks from where it stands (a novel position, reached by `arrived_by` from its last node):
/// a green node, and a visibility edge to each apple it sees, certified where the image allows.
/// Returns the node, the frame, and the apples (centres) it could not certify an approach to.
pub(super) fn grasp_looks(world: &mut World, arrived_by: Provenance) -> (NodeIndex, Capture, Vec<DVec3>) {
    let shot = look(world, ArmRole::Grasp);
    let (tcp, q) = {
        let g = arm(world, ArmRole::Grasp);
        (g.world_from_tcp.translation, g.q.clone())
    };
    let from = world.resource::<Harvester>().grasp_node;
    let here = world.resource_mut::<Graph>().add_position(tcp, Some(q));
    log(world, Event::Node { node: here.index(), kind: "position", position: tcp.to_array() });
    if let Some(from) = from {
        let provenance = arrived_by.name().to_owned();
        world.resource_mut::<Graph>().connect_positions(from, here, arrived_by);
        log(world, Event::Edge { a: from.index(), b: here.index(), kind: "connectivity", provenance });
    }
    world.resource_mut::<Harvester>().grasp_node = Some(here);
    let mut uncertified = Vec::new();
    let tick = tick(world);
    for d in &shot.detections {
        if !in_grasp_space(world, d.center, d.radius) {
            continue;
        }
        let approach = certify_approach(world, &shot, d);
        let certified = approach.is_ok();
        let mut graph = world.resource_mut::<Graph>();
        let known = graph.find_apple(d.center, d.radius);
        let n = graph.grasp_sees_apple(here, d.center, d.radius, approach.as_ref().ok().cloned());
        let seen = sighting(tick, &shot, d);
        graph.note_sighting(n, seen);
        if let Err(e) = &approach
            && let Some(record) = graph.apple_record_mut(n)
        {
            record.blocked.get_or_insert(why_not(e));
        }
        if known.is_none() {
            log(world, Event::Node { node: n.index(), kind: "red_apple", position: d.center.to_array() });
        }
        let provenance = if certified { "approach certified".to_owned() } else { "approach not certified".to_owned() };
        log(world, Event::Edge { a: here.index(), b: n.index(), kind: "visibility", provenance });
        if world.resource::<Graph>().node(n).apple.as_ref().is_some_and(|r| !r.certified) {
            uncertified.push(d.center);
        }
        if let Err(e) = approach {
            log(world, Event::NoApproach { node: n.index(), from: here.index(), reason: e.to_string() });
        }
    }
    (here, shot, uncertified)
}

/// How far from an apple G's camera takes a vantage look: its pre-grasp point is then about
/// 0.28 m from the camera, where the image holds the hand's whole profile.
const VANTAGE_DISTANCE_M: f64 = 0.42;

/// Directions a vantage look is taken from, as (rise, turn) in degrees from level, towards the
/// apple from G's base: level first, then from below (away from the branch an apple hangs
/// from), turned to either side, and from a little above.
const VANTAGE_DIRECTIONS_DEG: [(f64, f64); 5] = [(0.0, 0.0), (20.0, 0.0), (0.0, 20.0), (0.0, -20.0), (-15.0, 0.0)];

/// How much deeper towards the tree than the scan node's camera a vantage camera may stand.
const VANTAGE_DEPTH_ALLOWANCE_M: f64 = 0.02;

/// Joint states sampled along a move, to look for obstacles in its way.
const MOVE_SAMPLES: usize = 16;

/// Room a link of G keeps from its own pedestal's footprint below the base, metres.
const PEDESTAL_CLEARANCE_M: f64 = 0.1;

/// G's joints for a vantage look at the apple at `target`: the camera [`VANTAGE_DISTANCE_M`]
/// from it, looking at it along one of [`VANTAGE_DIRECTIONS_DEG`], from where an approach along
/// the camera's ray fits the image. A vantage is taken only if it is no deeper towards the tree
/// than where G stands, G reaches it, and the joint move there is [`move_looks_clear`] in `shot`.
pub(super) fn vantage_joints(world: &mut World, shot: &Capture, target: DVec3) -> Option<Vec<f64>> {
    let (base, camera, q, here) = {
        let g = arm(world, ArmRole::Grasp);
        (g.world_from_base, g.camera.clone(), g.q.clone(), g.world_from_camera.translation)
    };
    let level = (target - base.translation).with_z(0.0).try_normalize()?;
    let side = level.cross(DVec3::Z);
    let depth = |p: DVec3| (p - base.translation).dot(level);
    VANTAGE_DIRECTIONS_DEG.iter().find_map(|&(rise, turn)| {
        let u = DQuat::from_axis_angle(DVec3::Z, turn.to_radians()) * (DQuat::from_axis_angle(side, rise.to_radians()) * level);
        let at = target - u * VANTAGE_DISTANCE_M;
        // Never deeper towards the tree than the scan took the camera.
        if depth(at) > depth(here) + VANTAGE_DEPTH_ALLOWANCE_M {
            return None;
        }
        let pose = crate::motion::scan::look_pose(at, u);
        let goal = camera.solve_nearest(&(base.inverse() * pose), &q).ok()?;
        move_looks_clear(world, ArmRole::Grasp, shot, &goal).then_some(goal)
    })
}

/// Whether `role`'s joint move from where it stands to `goal` looks clear: the arm keeps off
/// its own pedestal, and `shot` (its own frame where it stands) shows nothing in the hand's way at
/// [`MOVE_SAMPLES`] joint states along it. This is no certificate (the image does not see
/// everywhere the arm goes); it keeps exploring moves out of what the image does show.
pub(super) fn move_looks_clear(world: &mut World, role: ArmRole, shot: &Capture, goal: &[f64]) -> bool {
    use crate::robot::kinematics::link_poses;
    use crate::scene::layout::PEDESTAL_HALF_WIDTH;
    with_arm_view(world, role, shot, &[], |view, hand, g| {
        let base = g.world_from_base.translation;
        let clear_of_pedestal = |q: &[f64]| {
            link_poses(&g.model, q).iter().map(|p| g.world_from_base.transform_point3(p.translation)).all(|o| {
                let horizontal = (o - base).with_z(0.0).length();
                o.distance(base) < 0.15 || o.z > base.z || horizontal > PEDESTAL_HALF_WIDTH + PEDESTAL_CLEARANCE_M
            })
        };
        let path: Vec<Vec<f64>> = (1..=MOVE_SAMPLES).map(|i| g.q.iter().zip(goal).map(|(a, b)| a + (b - a) * i as f64 / MOVE_SAMPLES as f64).collect()).collect();
        path.iter().all(|q| clear_of_pedestal(q)) && seen_in_the_way(view, hand, path.iter().map(|q| g.world_from_base * g.tcp.chain.forward(q))).is_none()
    })
}

/// What the graph keeps of frame `shot`, taken at `tick`, showing `d`: for the viewer's inspector
/// and the reports.
pub(super) fn sighting(tick: u64, shot: &Capture, d: &Detection) -> Sighting {
    Sighting { camera: shot.role.name().to_owned(), frame: shot.index, tick, from: shot.world_from_camera.translation, center: d.center }
}

/// S looks: blue nodes for apples in G's space that nobody has seen yet.
pub(super) fn search_looks(world: &mut World) -> Capture {
    let shot = look(world, ArmRole::Search);
    search_saw(world, &shot);
    shot
}

/// What S makes of its frame `shot`: blue nodes for apples in G's space nobody has seen yet;
/// known apples are refined.
pub(super) fn search_saw(world: &mut World, shot: &Capture) {
    let tick = tick(world);
    for d in &shot.detections {
        if !in_grasp_space(world, d.center, d.radius) {
            continue;
        }
        let mut graph = world.resource_mut::<Graph>();
        let known = graph.find_apple(d.center, d.radius);
        let n = graph.search_sees_apple(d.center, d.radius);
        graph.note_sighting(n, sighting(tick, shot, d));
        if known.is_none() {
            log(world, Event::Node { node: n.index(), kind: "blue_apple", position: d.center.to_array() });
        }
    }
}
