//! The `map` strategy, the baseline a robotics user would reach for (MoveIt's way): every frame
//! either arm takes goes into one occupancy map in the world frame
//! ([`OccupancyMap`], as MoveIt fuses depth images into an OctoMap), and G plans each apple the
//! images found with RRT-Connect in it ([`plan_from_c`]): the hand where the map shows the
//! space free, the rest of the arm where it shows nothing occupied. The scans, G's own
//! certified approaches, REACHGRAB, DROP and the bin are every strategy's.
//!
//! A pass plans for every apple node outside C; it runs in EXTEND whenever the map took a frame
//! or an apple was picked since the last one.

use std::sync::Arc;

use bevy::prelude::*;
use petgraph::graph::NodeIndex;
use rand_chacha::ChaCha8Rng;

use super::from_c::{Evidence, plan_from_c, settle};
use super::search::{apple_estimate, thread_cpu_seconds, unconnected_apples};
use super::log;
use crate::planning::occupancy::{Insertion, MapPolicy, MapSpace, OccupancyMap};
use crate::robot::Arm;
use crate::robot::kinematics::link_balls;
use crate::scene::{ArmRole, LeafRule};
use crate::sensing::Capture;
use crate::sim::{Attempt, CurrentScene, Event, SimRng, SimSettings, Strategy};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<MapRun>();
}

/// The map's cell side, metres: MoveIt's default OctoMap resolution. G's hand balls are 1.7–5 cm
/// across their radius with the margin, so a cell is about the smallest of them; finer cells
/// would need denser rays than the frames' (below).
pub const MAP_RESOLUTION_M: f64 = 0.025;

/// How a frame goes in: every fourth pixel each way (rays at most 2 cm apart out to 1.7 m with
/// the D435's 640 pixels across 87°, under a cell's side, so no cell the frame shows is missed
/// at the ranges the arms look from), cut at 2.5 m (beyond G's reach from any camera pose).
pub const MAP_INSERTION: Insertion = Insertion { stride: 4, max_range_m: 2.5 };

/// What the certificate of a map edge names: the map, at the number of frames it held.
pub const MAP_EVIDENCE: &str = "map";

/// The map and the planning done in it.
#[derive(Resource)]
pub struct MapRun {
    pub map: OccupancyMap,
    /// The map's memory after each frame it took, bytes.
    pub bytes: Vec<usize>,
    /// (frames taken, apples picked) when the last pass ran.
    last_pass: Option<(usize, usize)>,
    /// The run's "map" stream, taken up by the first pass.
    rng: Option<ChaCha8Rng>,
    /// One entry per apple and pass, in order.
    pub attempts: Vec<Attempt>,
}

impl Default for MapRun {
    fn default() -> Self {
        MapRun { map: OccupancyMap::new(MAP_RESOLUTION_M), bytes: Vec::new(), last_pass: None, rng: None, attempts: Vec::new() }
    }
}

/// Puts `shot` (`role`'s frame) into the map, with the robot's own pixels (the arms where the
/// frame shows them, and the camera's own hand) carving and marking nothing: the arms move, and
/// MoveIt filters the robot out of its sensor data the same way.
pub(super) fn fuse(world: &mut World, role: ArmRole, shot: &Capture) {
    if world.resource::<SimSettings>().strategy != Strategy::Map {
        return;
    }
    let started = std::time::Instant::now();
    let own: Arc<Vec<bool>> = super::look::own_hand_pixels(world, role, shot);
    let readings: Vec<f32> = shot.readings.iter().zip(shot.robot.iter().zip(own.iter())).map(|(&r, (&robot, &hand))| if robot || hand { 0.0 } else { r }).collect();
    let mut run = world.resource_mut::<MapRun>();
    run.map.insert_frame(&shot.frame.intrinsics, &shot.world_from_camera, &shot.frame.depth, &readings, &shot.classes, MAP_INSERTION);
    let bytes = run.map.bytes();
    run.bytes.push(bytes);
    world.resource_mut::<crate::sim::TimeSplit>().mapping_s += started.elapsed().as_secs_f64();
}

/// Whether a pass could find something new: the map took a frame, or an apple was picked,
/// since the last one.
pub(super) fn pass_due(world: &World) -> bool {
    world.resource::<MapRun>().last_pass != Some(now(world))
}

fn now(world: &World) -> (usize, usize) {
    (world.resource::<MapRun>().bytes.len(), world.resource::<crate::world::Harvest>().picked.len())
}

/// One pass over the apple nodes outside C. Returns how many joined C.
pub(super) fn pass(world: &mut World) -> usize {
    let at = now(world);
    world.resource_mut::<MapRun>().last_pass = Some(at);
    let map = std::mem::take(&mut world.resource_mut::<MapRun>().map);
    let joined = unconnected_apples(world).into_iter().filter(|&n| connect(world, &map, n)).count();
    world.resource_mut::<MapRun>().map = map;
    joined
}

/// Plans for one apple node in the map.
fn connect(world: &mut World, map: &OccupancyMap, node: NodeIndex) -> bool {
    let started = thread_cpu_seconds();
    let (center, radius) = apple_estimate(world, node);
    let spec = world.resource::<CurrentScene>().0.spec.clone();
    let leaves_yield = spec.planning.leaves == LeafRule::Soft;
    // The hand goes into the canopy: only what the map shows free (leaves, if soft) is free.
    let hand = MapSpace { map, policy: MapPolicy { unknown_blocks: true, leaves_yield }, own_apple: None };
    let grasp = MapSpace { own_apple: Some((center, radius + super::look::OWN_SURFACE_TOLERANCE_M)), ..hand };
    // The rest of the arm, as MoveIt checks a robot against its map: occupied cells only
    // (leaves aside, which every strategy lets the arm behind the hand brush).
    let behind = MapSpace { map, policy: MapPolicy { unknown_blocks: false, leaves_yield: true }, own_apple: None };
    let margin = spec.planning.margin_m;
    let left_out = {
        let g = super::arm(world, ArmRole::Grasp);
        let mut links = g.model.hand_links(g.model.link(&g.tcp.chain.tip).expect("the TCP link exists"));
        links.extend(g.model.mount_links());
        links
    };
    let arm_free = |g: &Arm, q: &[f64]| -> Result<(), String> {
        match link_balls(&g.model, q, &left_out).into_iter().find_map(|(c, r)| behind.blocking(g.world_from_base.transform_point3(c), r + margin)) {
            Some((key, state)) => Err(format!("G's arm would meet map cell {key} ({state:?})")),
            None => Ok(()),
        }
    };
    let evidence = Evidence { hand, grasp, arm: &arm_free, described: "free in the map" };
    let stream = world.resource::<SimRng>().stream("map");
    let mut rng = world.resource_mut::<MapRun>().rng.take().unwrap_or(stream);
    let planned = plan_from_c(world, (center, radius), &evidence, &mut rng);
    world.resource_mut::<MapRun>().rng = Some(rng);
    let frames = world.resource::<MapRun>().bytes.len() as u64;
    let attempt = settle(world, node, planned, (MAP_EVIDENCE, frames), &format!("free in the map ({frames} frames)"), started);
    let ok = attempt.found;
    log(world, Event::MapPlan { attempt: attempt.clone() });
    world.resource_mut::<MapRun>().attempts.push(attempt);
    ok
}
