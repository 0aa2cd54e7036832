//! PLAN: Dijkstra within C from G's node to the nearest red apple; none in C means EXTEND.

use bevy::prelude::*;

use super::{HarvestState, Harvester, go, on_enter_record};
use crate::sim::{Graph, SimSystems};

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Plan);
    app.add_systems(FixedUpdate, plan.in_set(SimSystems::Plan).run_if(in_state(HarvestState::Plan)));
}

fn plan(world: &mut World) {
    let Some(from) = world.resource::<Harvester>().grasp_node else { return };
    let path = world.resource::<Graph>().plan(from);
    let mut harvester = world.resource_mut::<Harvester>();
    harvester.target = path.as_ref().map(|p| p.target());
    let next = if path.is_some() { HarvestState::ToApple } else { HarvestState::Extend };
    harvester.path = path;
    go(world, next);
}
