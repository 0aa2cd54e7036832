//! DROP: G backs out along its approach, carries the apple over the bin at the home location and
//! lets it go. The picked apple's node turns green; the bin position becomes a green node.

use bevy::prelude::*;
use glam::{DAffine3, DVec3};

use super::simple_scan::record_grasp_position;
use super::{HarvestState, Harvester, PREGRASP_STANDOFF_M, arm, go, on_enter_record};
use crate::app::{CurrentScene, SimSystems};
use crate::motion::MoveStatus;
use crate::motion::scan::look_pose;
use crate::robot::GripperCommand;
use crate::scene::ArmRole;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Drop);
    app.init_resource::<DropPhase>()
        .add_systems(OnEnter(HarvestState::Drop), |mut p: ResMut<DropPhase>| *p = DropPhase::BackOut)
        .add_systems(FixedUpdate, drop_apple.in_set(SimSystems::Decide).run_if(in_state(HarvestState::Drop)));
}

#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq)]
enum DropPhase {
    #[default]
    BackOut,
    ToBin,
    Release,
}

fn drop_apple(world: &mut World) {
    if arm(world, ArmRole::Grasp).status() == &MoveStatus::Moving {
        return;
    }
    let home = world.resource::<CurrentScene>().0.spec.bin.home;
    match *world.resource::<DropPhase>() {
        DropPhase::BackOut => {
            let mut g = arm(world, ArmRole::Grasp);
            let tcp = g.world_from_tcp;
            let back = tcp.translation - tcp.matrix3.z_axis * (PREGRASP_STANDOFF_M + 0.04);
            let _ = g.move_tcp_to(DAffine3 { translation: back, ..tcp });
            *world.resource_mut::<DropPhase>() = DropPhase::ToBin;
        }
        DropPhase::ToBin => {
            let mut g = arm(world, ArmRole::Grasp);
            let over_bin = look_pose(home, DVec3::NEG_Z);
            let pointing_down = g.move_joints_to_tcp(over_bin);
            if pointing_down.is_err() {
                // Any orientation will do to drop an apple.
                let current = g.world_from_tcp;
                let _ = g.move_joints_to_tcp(DAffine3 { translation: home, ..current });
            }
            *world.resource_mut::<DropPhase>() = DropPhase::Release;
        }
        DropPhase::Release => {
            world.write_message(GripperCommand { role: ArmRole::Grasp, close: false });
            let g = arm(world, ArmRole::Grasp);
            let (tcp, q) = (g.world_from_tcp.translation, g.q.clone());
            let mut harvester = world.resource_mut::<Harvester>();
            if let Some(target) = harvester.target.take() {
                harvester.graph.apple_gone(target);
            }
            record_grasp_position(&mut harvester, tcp, q);
            go(world, HarvestState::Continue);
        }
    }
}
