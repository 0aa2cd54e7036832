//! EXTEND: hands the blue apples to the search arm (HPIRC, the paper's Algorithm 1). HPIRC lands
//! with its own issue; until then only `--strategy grasp-only` runs, and EXTEND ends the run with
//! the blue apples left.

use bevy::prelude::*;

use super::{HarvestState, conclude, on_enter_record};
use crate::graph::AppleNode;
use crate::metrics::Outcome;
use crate::sim::{Graph, SimSystems};

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Extend);
    app.add_systems(FixedUpdate, extend.in_set(SimSystems::Decide).run_if(in_state(HarvestState::Extend)));
}

fn extend(world: &mut World) {
    let blue = world.resource::<Graph>().apples(AppleNode::Blue).len();
    let outcome = if blue > 0 { Outcome::BlueApplesLeft } else { Outcome::Harvested };
    conclude(world, outcome);
}
