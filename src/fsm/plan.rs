//! PLAN: Dijkstra within C from G's node to the nearest red apple; none in C means EXTEND.

use bevy::prelude::*;

use super::{HarvestState, Harvester, go, on_enter_record};
use crate::app::SimSystems;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Plan);
    app.add_systems(FixedUpdate, plan.in_set(SimSystems::Plan).run_if(in_state(HarvestState::Plan)));
}

fn plan(world: &mut World) {
    let mut harvester = world.resource_mut::<Harvester>();
    let Some(from) = harvester.grasp_node else { return };
    let path = harvester.graph.plan(from);
    harvester.target = path.as_ref().map(|p| p.target());
    let next = if path.is_some() { HarvestState::ToApple } else { HarvestState::Extend };
    harvester.path = path;
    go(world, next);
}
