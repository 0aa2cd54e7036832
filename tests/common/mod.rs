//! Shared by the integration tests: paths, scene loading and the headless App.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use bevy::prelude::*;
use pomona::app::step_ticks;
use pomona::motion::MoveStatus;
use pomona::robot::Arm;
use pomona::scene::{ArmRole, LoadedScene, default_assets_dir, load_scene};

pub fn repo_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

pub fn scene(rel: &str) -> Arc<LoadedScene> {
    let path = repo_path(rel);
    Arc::new(load_scene(&path, &default_assets_dir()).unwrap_or_else(|e| panic!("{e}")))
}

/// The arm with this role, to command or inspect.
pub fn arm_mut(app: &mut App, role: ArmRole) -> Mut<'_, Arm> {
    let world = app.world_mut();
    let entity = world.query::<(Entity, &Arm)>().iter(world).find(|(_, a)| a.role == role).map(|(e, _)| e).unwrap();
    world.get_mut::<Arm>(entity).unwrap()
}

/// Steps until the arm's move ends (at most 60 s of simulated time) and returns how it ended.
pub fn finish_move(app: &mut App, role: ArmRole) -> MoveStatus {
    for _ in 0..3600 {
        step_ticks(app, 1);
        let status = arm_mut(app, role).status().clone();
        if status != MoveStatus::Moving {
            return status;
        }
    }
    panic!("{role:?} still moving after 60 s");
}
