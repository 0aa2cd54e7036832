//! `pomona hpirc`: one HPIRC attempt written out as a planning problem an outside planner can
//! solve in the same free space (`problem.json`, each view's `depth.png` and `camera.json` in the
//! `sense` formats, `trees.json`, `result.json`), and our RRT-Connect re-solving one view of it.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use bevy::ecs::world::World;
use glam::{DAffine3, DMat3, DMat4, DVec3};
use petgraph::graph::NodeIndex;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::app::{headless_app, step_ticks};
use crate::fsm::SearchArm;
use crate::planning::free_space::DepthView;
use crate::planning::hpirc::{DrawnNode, GraspShell, HandBalls, HandRotation, InImage, TreesView, Volume, solve_view};
use crate::planning::rrt::Params;
use crate::scene::LoadedScene;
use crate::sensing::camera::Intrinsics;
use crate::scene::LeafRule;
use crate::sensing::classify::{PixelClass, readings};
use crate::sensing::output::{camera_json, write_classes_png, write_depth_png};
use crate::sim::{EpisodeStatus, Graph, RunOptions, Strategy};

/// `problem.json`'s format version.
pub const PROBLEM_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The arguments ask for what the export does not hold.
    #[error("{0}")]
    Argument(String),
    /// The run gave nothing to export.
    #[error("{0}")]
    Nothing(String),
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> ExportError {
    ExportError::File { path: path.to_owned(), message: e.to_string() }
}

/// What an export found, in a line.
#[derive(Debug)]
pub struct Exported {
    pub node: usize,
    pub found: bool,
    pub views: usize,
}

/// How near an apple node must lie to the named apple to be taken for it, metres.
const TARGET_RADIUS_M: f64 = 0.1;

/// Runs `scene` with HPIRC, as any run goes, until S is done with its first apple (or with the
/// apple hanging at `target`, when given), then writes that attempt into `out`.
pub fn export_hpirc(scene: Arc<LoadedScene>, options: RunOptions, target: Option<DVec3>, out: &Path) -> Result<Exported, ExportError> {
    let mut app = headless_app(scene, RunOptions { strategy: Some(Strategy::Hpirc), ..options });
    let is_wanted = |world: &World, node: usize| target.is_none_or(|p| node_at(world.resource::<Graph>(), p) == Some(NodeIndex::new(node)));
    // One tick at a time: S's views of an attempt are there until it takes its next apple, a
    // few ticks on.
    let mut checked = 0;
    let attempt = loop {
        let attempts = &app.world().resource::<SearchArm>().attempts;
        if let Some(a) = attempts[checked..].iter().find(|a| is_wanted(app.world(), a.node)) {
            break a.clone();
        }
        checked = attempts.len();
        if app.world().resource::<EpisodeStatus>().outcome.is_some() {
            return Err(ExportError::Nothing(match target {
                None => "the episode ended before S made an HPIRC attempt".into(),
                Some(p) => never_attempted(app.world(), p),
            }));
        }
        step_ticks(&mut app, 1);
    };
    let search = app.world().resource::<SearchArm>();
    let problem = search.problem.clone().ok_or_else(|| ExportError::Nothing(format!("S gave node {} up before it grew its trees in any view", attempt.node)))?;
    std::fs::create_dir_all(out).map_err(|e| file_error(out, e))?;
    let names: Vec<String> = (0..search.views.len()).map(|k| format!("view_{k}")).collect();
    let mut problem_json = serde_json::to_value(&problem).map_err(|e| file_error(out, e))?;
    problem_json["version"] = json!(PROBLEM_VERSION);
    problem_json["views"] = json!(names);
    write_json(&out.join("problem.json"), &problem_json)?;
    let mut trees = Vec::new();
    for (name, view) in names.iter().zip(&search.views) {
        let dir = out.join(name);
        std::fs::create_dir_all(&dir).map_err(|e| file_error(&dir, e))?;
        write_depth_png(&dir.join("depth.png"), &view.capture.frame).map_err(|e| file_error(&dir.join("depth.png"), e))?;
        let k = &view.capture.frame.intrinsics;
        write_classes_png(&dir.join("classes.png"), k.width, k.height, &view.capture.classes).map_err(|e| file_error(&dir.join("classes.png"), e))?;
        write_json(&dir.join("camera.json"), &camera_json(&view.capture.frame, &view.capture.world_from_camera, &view.joints))?;
        let edges = |tree: &[DrawnNode]| TreesView::edges(tree).map(|(a, b)| [a, b]).collect::<Vec<_>>();
        trees.push(json!({ "view": name, "start": edges(&view.trees.start), "goal": edges(&view.trees.goal), "result": view.result }));
    }
    write_json(&out.join("trees.json"), &json!(trees))?;
    let found_in = search.views.iter().position(|v| v.result == "found");
    let path: Vec<[f64; 3]> = found_in.map_or_else(Vec::new, |k| search.views[k].trees.path.clone());
    let result = json!({
        "node": attempt.node,
        "found": attempt.found,
        "view": found_in,
        "path": path,
        "iterations": attempt.iterations,
        "time_ms": attempt.planning_time_ms,
    });
    write_json(&out.join("result.json"), &result)?;
    Ok(Exported { node: attempt.node, found: attempt.found, views: names.len() })
}

/// The apple node nearest `target`, within [`TARGET_RADIUS_M`]: the one the user named. (Not
/// the graph's `find_apple`: its gate of 1.5 radii is for tracking from frame to frame, and at
/// the episode's end it no longer finds the lab's A, picked, at where A hung.)
fn node_at(graph: &Graph, target: DVec3) -> Option<NodeIndex> {
    let distance = |n: &crate::graph::Node| n.position.distance(target);
    graph.nodes().filter(|(_, n)| n.apple.is_some() && distance(n) < TARGET_RADIUS_M).min_by(|a, b| distance(a.1).total_cmp(&distance(b.1))).map(|(n, _)| n)
}

/// Why S made no attempt for the apple at `target` in a whole episode.
fn never_attempted(world: &World, target: DVec3) -> String {
    let graph = world.resource::<Graph>();
    match node_at(graph, target) {
        None => "no camera detected that apple in the episode, so S never searched for it".into(),
        Some(n) if graph.node(n).apple.as_ref().is_some_and(|r| r.certified) => {
            format!("G joined that apple (node {}) to C from its own images, so S never searched for it", n.index())
        }
        Some(n) => format!("the episode ended before S searched for that apple (node {})", n.index()),
    }
}

fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), ExportError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| file_error(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| file_error(path, e))
}

/// `problem.json`, as read back.
#[derive(Debug, Deserialize)]
struct Problem {
    version: u32,
    starts: Vec<[f64; 3]>,
    goal: Option<[f64; 3]>,
    bounds_h: Option<Volume>,
    epsilon_m: f64,
    check_step_m: f64,
    min_range_m: f64,
    max_range_m: f64,
    grasp_shell: GraspShell,
    iterations_per_view: usize,
    hand_rotation: [[f64; 3]; 3],
    /// Absent where the hand keeps `hand_rotation` all along (exports before the wrist turned).
    #[serde(default)]
    hand_rotation_far: Option<[[f64; 3]; 3]>,
    hand_balls: Vec<([f64; 3], f64)>,
    views: Vec<String>,
    /// Absent in exports made before leaves had a rule: every pixel then blocked.
    #[serde(default = "walls")]
    leaves: LeafRule,
}

fn walls() -> LeafRule {
    LeafRule::Walls
}

#[derive(Debug, Deserialize)]
struct Camera {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    world_from_camera: [[f64; 4]; 4],
}

/// One seed's re-solve.
#[derive(Clone, Debug, Serialize)]
pub struct Replanned {
    pub seed: u64,
    pub found: bool,
    pub time_ms: f64,
    pub path_length_m: Option<f64>,
    pub iterations: Option<usize>,
}

/// Every seed's re-solve, the success rate and the median time.
#[derive(Clone, Debug, Serialize)]
pub struct Replan {
    pub view: String,
    pub runs: Vec<Replanned>,
    pub success_rate: f64,
    pub median_time_ms: f64,
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ExportError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_error(path, e))?;
    serde_json::from_str(&text).map_err(|e| file_error(path, e))
}

/// Re-solves view `view` of the export in `dir` with our RRT-Connect, once per seed of `seeds`.
pub fn replan(dir: &Path, view: usize, seeds: std::ops::Range<u64>) -> Result<Replan, ExportError> {
    let problem: Problem = read_json(&dir.join("problem.json"))?;
    if problem.version > PROBLEM_VERSION {
        return Err(file_error(&dir.join("problem.json"), format!("format version {} is newer than this build's {PROBLEM_VERSION}", problem.version)));
    }
    let name = problem.views.get(view).ok_or_else(|| ExportError::Argument(format!("--view {view}: the export has {} views", problem.views.len())))?;
    let goal = problem.goal.ok_or_else(|| ExportError::Argument("the export has no goal: no approach was free in any view".into()))?;
    let volume = problem.bounds_h.ok_or_else(|| ExportError::Argument("the export has no sampling volume H".into()))?;
    let camera: Camera = read_json(&dir.join(name).join("camera.json"))?;
    let depth = read_depth_png(&dir.join(name).join("depth.png"), camera.width, camera.height)?;
    let m = DMat4::from_cols_array_2d(&camera.world_from_camera).transpose();
    let world_from_camera = DAffine3::from_mat4(m);
    if !world_from_camera.is_finite() || m.row(3) != glam::DVec4::W {
        return Err(file_error(&dir.join(name).join("camera.json"), "world_from_camera is not a rigid 4 × 4 transform"));
    }
    let intrinsics = Intrinsics { width: camera.width, height: camera.height, fx: camera.fx, fy: camera.fy, cx: camera.cx, cy: camera.cy };
    let classes_path = dir.join(name).join("classes.png");
    let classes = if classes_path.is_file() { Some(read_classes_png(&classes_path, camera.width, camera.height)?) } else { None };
    let vouched = classes.as_ref().map(|c| readings(&depth, c, camera.width as usize, problem.max_range_m as f32));
    let view_data = DepthView {
        classes: classes.as_deref(),
        readings: vouched.as_deref(),
        leaves: problem.leaves,
        ..DepthView::plain(&depth, intrinsics, world_from_camera.inverse(), problem.min_range_m, problem.max_range_m)
    };
    let hand = HandBalls { balls: problem.hand_balls.iter().map(|(c, r)| (DVec3::from_array(*c), *r)).collect() };
    let rotation = DMat3::from_cols_array_2d(&problem.hand_rotation).transpose();
    let rotation = match problem.hand_rotation_far {
        Some(far) => HandRotation { goal: rotation, pregrasp: DVec3::from_array(goal), far: DMat3::from_cols_array_2d(&far).transpose() },
        None => HandRotation::fixed(rotation),
    };
    let space = InImage { view: view_data, shell: problem.grasp_shell, volume, hand: &hand, rotation, step: problem.check_step_m };
    let starts: Vec<DVec3> = problem.starts.iter().map(|s| DVec3::from_array(*s)).collect();
    let params = Params { epsilon: problem.epsilon_m, max_iterations: problem.iterations_per_view };
    let runs: Vec<Replanned> = seeds
        .map(|seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let started = Instant::now();
            let solved = solve_view(&space, &starts, DVec3::from_array(goal), params, &mut rng);
            let time_ms = started.elapsed().as_secs_f64() * 1e3;
            Replanned {
                seed,
                found: solved.is_some(),
                time_ms,
                path_length_m: solved.as_ref().map(|(p, _)| p.windows(2).map(|w| w[0].distance(w[1])).sum()),
                iterations: solved.map(|(_, i)| i),
            }
        })
        .collect();
    let mut times: Vec<f64> = runs.iter().map(|r| r.time_ms).collect();
    times.sort_by(f64::total_cmp);
    let median_time_ms = times.get(times.len() / 2).copied().unwrap_or(0.0);
    let success_rate = if runs.is_empty() { 0.0 } else { runs.iter().filter(|r| r.found).count() as f64 / runs.len() as f64 };
    Ok(Replan { view: name.clone(), runs, success_rate, median_time_ms })
}

/// A `classes.png` (8-bit grey, the class numbers of `sense`) as classes.
fn read_classes_png(path: &Path, width: u32, height: u32) -> Result<Vec<PixelClass>, ExportError> {
    let data = read_grey_png(path, width, height, png::BitDepth::Eight)?;
    data.iter()
        .enumerate()
        .map(|(i, &c)| PixelClass::ALL.get(c as usize).copied().ok_or_else(|| file_error(path, format!("pixel {i} holds class {c}; classes are 0 to {}", PixelClass::ALL.len() - 1))))
        .collect()
}

/// A `depth.png` (16-bit grey, millimetres, 0 = no return) as metres.
fn read_depth_png(path: &Path, width: u32, height: u32) -> Result<Vec<f32>, ExportError> {
    let data = read_grey_png(path, width, height, png::BitDepth::Sixteen)?;
    Ok(data.chunks_exact(2).map(|b| u16::from_be_bytes([b[0], b[1]]) as f32 / 1000.0).collect())
}

/// The bytes of a `width` × `height` grey PNG of `bit_depth`, refusing any other.
fn read_grey_png(path: &Path, width: u32, height: u32, bit_depth: png::BitDepth) -> Result<Vec<u8>, ExportError> {
    let file = std::fs::File::open(path).map_err(|e| file_error(path, e))?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().map_err(|e| file_error(path, e))?;
    let info = reader.info();
    if (info.width, info.height) != (width, height) || info.color_type != png::ColorType::Grayscale || info.bit_depth != bit_depth {
        let bits = if bit_depth == png::BitDepth::Eight { 8 } else { 16 };
        return Err(file_error(path, format!("expected a {width} × {height} {bits}-bit grey image, got {} × {} {:?} {:?}", info.width, info.height, info.color_type, info.bit_depth)));
    }
    let mut data = vec![0; reader.output_buffer_size().ok_or_else(|| file_error(path, "image too large"))?];
    reader.next_frame(&mut data).map_err(|e| file_error(path, e))?;
    Ok(data)
}
