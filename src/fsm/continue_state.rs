//! CONTINUE: apples left in the graph mean PLAN; none means the harvest is over.

use bevy::prelude::*;

use super::{HarvestState, Harvester, conclude, go, on_enter_record};
use crate::app::SimSystems;
use crate::graph::AppleNode;
use crate::metrics::Outcome;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Continue);
    app.add_systems(FixedUpdate, decide.in_set(SimSystems::Decide).run_if(in_state(HarvestState::Continue)));
}

fn decide(world: &mut World) {
    let harvester = world.resource::<Harvester>();
    let left = harvester.graph.apples(AppleNode::Red).len() + harvester.graph.apples(AppleNode::Blue).len();
    if left > 0 {
        go(world, HarvestState::Plan);
    } else {
        conclude(world, Outcome::Harvested);
    }
}
