//! Shared by the integration tests: paths, scene loading and the headless App.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use pomona::scene::{LoadedScene, default_assets_dir, load_scene};

pub fn repo_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

pub fn scene(rel: &str) -> Arc<LoadedScene> {
    let path = repo_path(rel);
    Arc::new(load_scene(&path, &default_assets_dir()).unwrap_or_else(|e| panic!("{e}")))
}
