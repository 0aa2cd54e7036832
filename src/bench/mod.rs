//! `pomona bench`: many seeded episodes, headless and in parallel, into `results.csv` (one row
//! per episode) and `summary.json` (per strategy and scene). The same inputs give the same rows,
//! whatever the number of jobs: each episode is deterministic and the rows are sorted.

pub mod summary;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::app::run_episode;
use crate::metrics::RunReport;
use crate::scene::{ApplesSpec, TreeSpec};
use crate::scene::{LoadedScene, SceneError, default_assets_dir, load_scene};
use crate::sim::{RunOptions, Strategy};

pub use summary::{Row, Summary, rows_from_csv, summarize, write_csv};

/// One episode to run.
#[derive(Clone, Debug)]
pub struct Episode {
    pub scene: Arc<LoadedScene>,
    pub seed: u64,
    pub strategy: Strategy,
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{0}")]
    Scene(#[from] SceneError),
    #[error("--scenes {0}: no scene file matches")]
    NoScenes(String),
    #[error("--strategies: {0} is not built yet")]
    NotBuilt(&'static str),
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
}

/// The scene files `pattern` names: a path, or a `*` in its file name (`scenes/*.ron`).
pub fn scene_paths(pattern: &str) -> Result<Vec<PathBuf>, BenchError> {
    let path = Path::new(pattern);
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if !name.contains('*') {
        return Ok(vec![path.to_owned()]);
    }
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let (head, tail) = name.split_once('*').expect("a star");
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| BenchError::File { path: dir.to_owned(), message: e.to_string() })?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.len() >= head.len() + tail.len() && n.starts_with(head) && n.ends_with(tail)))
        .collect();
    found.sort();
    if found.is_empty() {
        return Err(BenchError::NoScenes(pattern.to_owned()));
    }
    Ok(found)
}

/// Every (scene, seed, strategy) episode, in that order. Seed N is run as `--seed N
/// --tree-seed N`: it varies the sensor noise, and the tree and its apples where the scene is
/// procedural.
pub fn episodes(patterns: &[String], seeds: std::ops::Range<u64>, strategies: &[Strategy]) -> Result<Vec<Episode>, BenchError> {
    if let Some(s) = strategies.iter().find(|s| **s == Strategy::Oracle) {
        return Err(BenchError::NotBuilt(s.name()));
    }
    let mut out = Vec::new();
    for pattern in patterns {
        for path in scene_paths(pattern)? {
            let scene = Arc::new(load_scene(&path, &default_assets_dir())?);
            let procedural = matches!(scene.spec.tree, TreeSpec::Procedural(_)) || matches!(scene.spec.apples, ApplesSpec::Procedural(_));
            for seed in seeds.clone() {
                let seeded = if procedural { Arc::new(scene.with_tree_seed(seed)?) } else { scene.clone() };
                for &strategy in strategies {
                    out.push(Episode { scene: seeded.clone(), seed, strategy });
                }
            }
        }
    }
    Ok(out)
}

/// Runs the episodes on `jobs` threads; `progress` hears (done, total) after each. The reports
/// come back in the episodes' order.
pub fn run(episodes: &[Episode], jobs: usize, max_sim_time_s: Option<f64>, progress: impl Fn(usize, usize) + Sync) -> Vec<RunReport> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.max(1)).build().expect("a thread pool");
    let done = AtomicUsize::new(0);
    pool.install(|| {
        episodes
            .par_iter()
            .map(|e| {
                let options = RunOptions { seed: Some(e.seed), strategy: Some(e.strategy), max_sim_time_s };
                let report = run_episode(e.scene.clone(), options, |_| {});
                progress(done.fetch_add(1, Ordering::SeqCst) + 1, episodes.len());
                report
            })
            .collect()
    })
}
