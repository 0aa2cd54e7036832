//! DRIVE (a row's, beyond the paper's eight states): the harvest at a stop is over and the
//! platform has another. Both arms stow in the poses they started the run in, the platform
//! drives there at its speed, and G begins the next stop as it began the first (INITIALIZE):
//! a green node where it stands, then the scan. The graph goes on: its nodes are in the world
//! frame, so every apple and clear path found so far stays; only what was bound to the old
//! stop goes (the joints stored at green nodes, the bin's node, the apples given up on there).

use bevy::prelude::*;

use super::{HarvestState, Harvester, arm, log, on_enter_record};
use crate::scene::ArmRole;
use crate::sim::{Event, GraspActivity, Graph, SimSettings};
use crate::world::platform::Platform;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Drive);
    app.init_resource::<DrivePhase>()
        .add_systems(OnEnter(HarvestState::Drive), set_off.after(super::EntryRecorded))
        .add_systems(FixedUpdate, drive.in_set(super::StateSystems).run_if(in_state(HarvestState::Drive)));
}

#[derive(Resource, Debug, Default, PartialEq, Eq, Clone, Copy)]
enum DrivePhase {
    /// The arms are going to their stowed poses.
    #[default]
    Stowing,
    /// The platform is on its way.
    Driving,
    /// There, and what it carries put there (in the tick it arrived): G begins the stop.
    Arrived,
}

/// Leaves the stop: S drops its work, the old stop's bindings go, both arms stow.
fn set_off(world: &mut World) {
    let Some(stop) = world.resource_mut::<Platform>().depart() else { return };
    let to_m = world.resource::<Platform>().stops[stop];
    log(world, Event::Platform { stop, at_m: to_m, arrived: false });
    super::search::park_for_drive(world);
    world.resource_mut::<Graph>().platform_moved();
    {
        let mut harvester = world.resource_mut::<Harvester>();
        harvester.bin_node = None;
        harvester.scan_done_tick = None;
        harvester.path = None;
        harvester.target = None;
    }
    world.remove_resource::<super::simple_scan::ScanPlan>();
    let scene = world.resource::<crate::sim::CurrentScene>().0.clone();
    for role in [ArmRole::Grasp, ArmRole::Search] {
        let mut a = arm(world, role);
        let stowed = crate::robot::start_joints(&scene.spec.arms[a.index], &a.model.clone());
        // Start joints lie within the limits, so the move starts.
        let _ = a.move_joints(&stowed);
    }
    *world.resource_mut::<GraspActivity>() = GraspActivity::Stow;
    *world.resource_mut::<DrivePhase>() = DrivePhase::Stowing;
}

fn drive(world: &mut World) {
    let moving = |world: &mut World, role| *arm(world, role).status() == crate::motion::MoveStatus::Moving;
    match *world.resource::<DrivePhase>() {
        DrivePhase::Stowing => {
            if !moving(world, ArmRole::Grasp) && !moving(world, ArmRole::Search) {
                *world.resource_mut::<DrivePhase>() = DrivePhase::Driving;
            }
        }
        DrivePhase::Driving => {
            let dt = world.resource::<SimSettings>().timestep_s;
            if world.resource_mut::<Platform>().drive(dt) {
                let now = super::tick(world);
                let (stop, at_m) = {
                    let mut platform = world.resource_mut::<Platform>();
                    platform.arrivals.push(now);
                    (platform.stop, platform.at_m)
                };
                log(world, Event::Platform { stop, at_m, arrived: true });
                *world.resource_mut::<DrivePhase>() = DrivePhase::Arrived;
            }
        }
        DrivePhase::Arrived => {
            *world.resource_mut::<GraspActivity>() = GraspActivity::Idle;
            super::initialize::begin_at_stop(world);
        }
    }
}
