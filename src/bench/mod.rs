//! `pomona bench`: many seeded episodes, headless and in parallel, into `results.csv` (one row
//! per episode) and `summary.json` (per strategy and scene). The same inputs give the same rows,
//! whatever the number of jobs: each episode is deterministic and the rows are sorted.

pub mod manifest;
pub mod plots;
pub mod report;
pub mod summary;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::app::run_episode;
use crate::metrics::RunReport;
use crate::scene::{ApplesSpec, LeafRule, TreeSpec};
use crate::scene::{LoadedScene, SceneError, default_assets_dir, load_scene};
use crate::sim::{RunOptions, Strategy};

pub use manifest::{Manifest, Shard};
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
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{0}")]
    Merge(String),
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

/// Every (scene, seed, leaf rule, strategy) episode, in that order, and the manifest of
/// `shard`'s slice of them, which is the list returned. Seed N is run as `--seed N --tree-seed
/// N`: it varies the sensor noise, and the tree and its apples where the scene is procedural.
/// Each leaf rule is run as `--leaves`.
pub fn episodes(patterns: &[String], seeds: std::ops::Range<u64>, strategies: &[Strategy], leaves: &[LeafRule], max_sim_time_s: Option<f64>, shard: Shard) -> Result<(Manifest, Vec<Episode>), BenchError> {
    let mut all = Vec::new();
    let mut scenes = Vec::new();
    for pattern in patterns {
        for path in scene_paths(pattern)? {
            let bytes = std::fs::read(&path).map_err(|e| BenchError::File { path: path.clone(), message: e.to_string() })?;
            scenes.push(manifest::SceneInput { path: path.display().to_string(), digest: manifest::digest(&bytes) });
            let scene = Arc::new(load_scene(&path, &default_assets_dir())?);
            let procedural = matches!(scene.spec.tree, TreeSpec::Procedural(_)) || matches!(scene.spec.apples, ApplesSpec::Procedural(_));
            for seed in seeds.clone() {
                let seeded = if procedural { Arc::new(scene.with_tree_seed(seed)?) } else { scene.clone() };
                for &rule in leaves {
                    let ruled = Arc::new(seeded.with_leaves(rule));
                    for &strategy in strategies {
                        all.push(Episode { scene: ruled.clone(), seed, strategy });
                    }
                }
            }
        }
    }
    let inputs = manifest::Inputs {
        scenes,
        seeds: [seeds.start, seeds.end],
        strategies: strategies.iter().map(|s| s.name().to_owned()).collect(),
        leaves: leaves.iter().map(|l| l.name().to_owned()).collect(),
        max_sim_time_s,
        episodes: all.len(),
    };
    let indices = shard.indices(all.len());
    let mine = indices.iter().map(|&i| all[i].clone()).collect();
    Ok((Manifest { format: manifest::FORMAT, version: manifest::build_version(), inputs, shard, episodes: indices }, mine))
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

/// Writes a bench folder: `results.csv`, `summary.json`, `manifest.json`, and, for a whole run
/// (not a shard), the plots and `report.md`. Returns the files written.
pub fn write_outputs(out: &Path, manifest: &Manifest, rows: &[Row]) -> Result<Vec<PathBuf>, BenchError> {
    let fail = |path: &Path, message: String| BenchError::File { path: path.to_owned(), message };
    std::fs::create_dir_all(out).map_err(|e| fail(out, e.to_string()))?;
    let mut written = Vec::new();
    let mut write = |name: &str, bytes: &[u8]| -> Result<(), BenchError> {
        let path = out.join(name);
        std::fs::write(&path, bytes).map_err(|e| fail(&path, e.to_string()))?;
        written.push(path);
        Ok(())
    };
    write("results.csv", write_csv(rows).map_err(|e| fail(&out.join("results.csv"), e.to_string()))?.as_bytes())?;
    let summaries = summarize(rows);
    let pretty = |v: serde_json::Result<String>| v.map(|s| s + "\n").map_err(|e| fail(out, e.to_string()));
    write("summary.json", pretty(serde_json::to_string_pretty(&summaries))?.as_bytes())?;
    write("manifest.json", pretty(serde_json::to_string_pretty(manifest))?.as_bytes())?;
    if manifest.shard == Shard::WHOLE {
        let plots = plots::plots(&summaries, rows).map_err(|e| fail(out, format!("plotting: {e}")))?;
        for p in &plots {
            write(&format!("{}.svg", p.name), p.svg.as_bytes())?;
            write(&format!("{}.png", p.name), &p.png)?;
        }
        let embedded: Vec<(&str, &str)> = plots.iter().map(|p| (p.name, p.title)).collect();
        write("report.md", report::report(manifest, &summaries, &embedded).as_bytes())?;
    }
    Ok(written)
}

/// A bench folder read back: its manifest and its rows.
pub fn read_folder(dir: &Path) -> Result<(Manifest, Vec<Row>), BenchError> {
    let read = |name: &str| {
        let path = dir.join(name);
        std::fs::read_to_string(&path).map_err(|e| BenchError::File { path, message: e.to_string() })
    };
    let manifest: Manifest = serde_json::from_str(&read("manifest.json")?).map_err(|e| BenchError::File { path: dir.join("manifest.json"), message: e.to_string() })?;
    let rows = rows_from_csv(&read("results.csv")?).map_err(|e| BenchError::File { path: dir.join("results.csv"), message: e.to_string() })?;
    Ok((manifest, rows))
}

/// `pomona bench merge`: the shards' folders joined into one whole run's rows.
pub fn merge_folders(dirs: &[PathBuf]) -> Result<(Manifest, Vec<Row>), BenchError> {
    let mut shards = Vec::new();
    for dir in dirs {
        let (manifest, rows) = read_folder(dir)?;
        shards.push((dir.display().to_string(), manifest, rows));
    }
    manifest::merge(shards).map_err(BenchError::Merge)
}
