//! `pomona`: the command line. Library errors become one-line messages here; bad input exits 2.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use clap::{Parser, Subcommand};
use pomona::app::{headless_app, run_episode_logged, step_ticks};
use pomona::sim::{RunOptions, Strategy};
use pomona::robot::Arm;
use pomona::scene::{ArmRole, LeafRule};
use pomona::scene::{LoadedScene, SceneError, default_assets_dir, load_scene};

/// Two UR5 arms harvest apples from a tree, cooperating through a graph of apples and clear paths
/// (Sarabu, Ahlin, Hu: Graph-Based Cooperative Robot Path Planning in Agricultural Environments).
#[derive(Parser, Debug)]
#[command(name = "pomona", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

/// Options shared by the commands that simulate an episode.
/// The viewer window, and a screenshot to take of it.
#[derive(clap::Args, Debug, Clone)]
struct WindowArgs {
        /// Render N frames, save the window as this PNG, and exit.
        #[arg(long, value_name = "PATH")]
        screenshot: Option<PathBuf>,
        /// Frames to render before the screenshot.
        #[arg(long, default_value_t = 60, value_name = "N")]
        frames: u32,
        /// Window size in pixels.
        #[arg(long, default_value = "1280x800", value_name = "WxH", value_parser = parse_size)]
        size: (u32, u32),
        /// Rendering quality: `low` is for software rendering (no shadows or multisampling,
        /// coarser meshes, the scene drawn small and stretched). It never changes simulation
        /// results.
        #[arg(long, value_enum, default_value = "high")]
        quality: Quality,
        /// Start looking through this arm's camera instead of the orbit view (keys 1, 2, R).
        #[arg(long, value_name = "ARM", value_parser = ["grasp", "search"])]
        look_through: Option<String>,
        /// The overlays shown at the start, comma separated (default graph,trees,contacts).
        #[arg(long, value_name = "LIST", value_delimiter = ',', value_parser = ["graph", "trees", "frusta", "contacts", "workspace"])]
        overlays: Option<Vec<String>>,
}

/// `--quality`: how the viewer renders.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
enum Quality {
    High,
    Low,
}

#[cfg(feature = "viewer")]
impl From<Quality> for pomona::viewer::Quality {
    fn from(q: Quality) -> Self {
        match q {
            Quality::High => pomona::viewer::Quality::High,
            Quality::Low => pomona::viewer::Quality::Low,
        }
    }
}

#[derive(clap::Args, Debug, Clone)]
struct EpisodeArgs {
    /// Seed of the run's random number generator (default: the scene's `simulation.seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// How G reaches apples.
    #[arg(long, value_enum, default_value = "hpirc")]
    strategy: Strategy,
    /// Replace a procedural scene's tree and apple seeds by seeds derived from N.
    #[arg(long, value_name = "N")]
    tree_seed: Option<u64>,
    /// End the episode after this many simulated seconds (default: the scene's `max_sim_time_s`).
    #[arg(long, value_name = "SECONDS")]
    max_sim_time: Option<f64>,
    /// How the free-space check counts leaves (default: the scene's `planning.leaves`, `soft`).
    #[arg(long, value_enum)]
    leaves: Option<LeafRule>,
}

impl EpisodeArgs {
    fn options(&self) -> RunOptions {
        RunOptions { seed: self.seed, strategy: Some(self.strategy), max_sim_time_s: self.max_sim_time }
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Open the interactive viewer on a scene (the default command).
    View {
        /// Scene file.
        #[arg(default_value = "scenes/lab.ron")]
        scene: PathBuf,
        /// Fast-forward through this many simulated seconds first (the same ticks, unrendered).
        #[arg(long, default_value_t = 0.0, value_name = "SECONDS")]
        from: f64,
        #[command(flatten)]
        window: WindowArgs,
        #[command(flatten)]
        episode: EpisodeArgs,
    },
    /// Run one harvest episode and report it.
    Run {
        /// Scene file.
        scene: PathBuf,
        /// Run without a window (the viewer is used otherwise).
        #[arg(long)]
        headless: bool,
        /// Print the report as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Record the episode to this file for `pomona replay`.
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        /// Write the episode's events to this file, one JSON object a line (with --headless).
        #[arg(long, value_name = "FILE")]
        events: Option<PathBuf>,
        /// Print where the wall time went: ray casting, detection, planning, physics, the leaves' swings, the rest
        /// (with --headless; the JSON report always has it as `time_split_s`).
        #[arg(long)]
        profile: bool,
        /// The window's size in pixels (without --headless).
        #[arg(long, default_value = "1280x800", value_name = "WxH", value_parser = parse_size)]
        size: (u32, u32),
        /// The window's rendering quality (without --headless); see `view --quality`.
        #[arg(long, value_enum, default_value = "high")]
        quality: Quality,
        #[command(flatten)]
        episode: EpisodeArgs,
    },
    /// Edit a scene in the editor's window. With --save and --tree-seed or --bake (and no
    /// --screenshot), make those edits from the command line instead, without a window. Every
    /// edit is checked as the loader checks a file.
    Edit {
        /// Scene file.
        scene: PathBuf,
        /// Grow the procedural tree and hang procedural apples from seeds derived from N, as
        /// `run --tree-seed N` does (bench seed N's tree).
        #[arg(long, value_name = "N")]
        tree_seed: Option<u64>,
        /// Turn the procedural tree and apples into explicit branches, leaves and apples (the
        /// same ones), to edit piece by piece.
        #[arg(long)]
        bake: bool,
        /// Write the edited scene here (the file's leading comment is kept); in the window,
        /// where Save writes (default: the scene file itself).
        #[arg(long)]
        save: Option<PathBuf>,
        /// Start with this part selected: apple:N, branch:N, leaf:N, or base:grasp|search.
        #[arg(long, value_name = "PART", value_parser = parse_part)]
        select: Option<pomona::scene::edit::Part>,
        #[command(flatten)]
        window: WindowArgs,
    },
    /// Play a recording in the viewer, or re-simulate and check it with --verify.
    Replay {
        /// Recording file.
        file: PathBuf,
        /// Re-simulate headless and compare tick by tick.
        #[arg(long, conflicts_with = "export")]
        verify: bool,
        /// Write the recording as MCAP (Foxglove, Rerun): transforms, scene, graph, both
        /// cameras' images as sensed, and the events as a log.
        #[arg(long, value_name = "OUT.mcap")]
        export: Option<PathBuf>,
        /// Playback: start at this tick (paused).
        #[arg(long, value_name = "TICK", default_value_t = 0)]
        at: u64,
        #[command(flatten)]
        window: WindowArgs,
    },
    /// Run many seeded episodes in parallel and write results.csv, summary.json, plots and
    /// report.md (`bench --scenes ... --out DIR`), or join shards (`bench merge DIR... --out DIR`).
    #[command(args_conflicts_with_subcommands = true)]
    Bench {
        #[command(subcommand)]
        merge: Option<BenchCommand>,
        /// Scene files, or patterns with a `*` in the file name (scenes/*.ron), comma separated.
        #[arg(long, value_delimiter = ',')]
        scenes: Vec<String>,
        /// Seeds, as A..B (B excluded): seed N runs as --seed N --tree-seed N.
        #[arg(long, default_value = "0..10", value_parser = parse_range)]
        seeds: std::ops::Range<u64>,
        /// Strategies, comma separated.
        #[arg(long, value_delimiter = ',', value_enum, default_value = "hpirc,grasp-only")]
        strategies: Vec<Strategy>,
        /// Leaf rules of the free-space check, comma separated: each strategy runs with each.
        #[arg(long, value_delimiter = ',', value_enum, default_value = "soft")]
        leaves: Vec<LeafRule>,
        /// Episodes run at once (default: the machine's cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// End each episode after this many simulated seconds (default: the scene's).
        #[arg(long, value_name = "SECONDS")]
        max_sim_time: Option<f64>,
        /// Run only shard I of N (every N-th episode from the I-th); `auto/N` takes I from
        /// JOB_COMPLETION_INDEX (Kubernetes Indexed Job) or SLURM_ARRAY_TASK_ID (Slurm array).
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Output folder.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Export one HPIRC attempt as a planning problem (`hpirc SCENE --out DIR`), or re-solve one
    /// of its views with our RRT-Connect (`hpirc replan DIR --view K`).
    #[command(args_conflicts_with_subcommands = true)]
    Hpirc {
        #[command(subcommand)]
        replan: Option<HpircCommand>,
        /// Scene file.
        scene: Option<PathBuf>,
        /// The label of the apple whose attempt to export (default: S's first attempt in the run).
        #[arg(long)]
        target: Option<String>,
        /// Output folder.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        episode: EpisodeArgs,
    },
    /// Measure the crop from the scene's true geometry, tree by tree, as orchard figures: apples
    /// per tree and in G's reach, how deep they hang behind the canopy face, leaf area index and
    /// density, the shares seen from G's side of the row and in G's start view, and the share
    /// accessible.
    Crop {
        /// Scene files: one column each.
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// Trees, as A..B (B excluded): tree N is `run --tree-seed N`'s (a procedural scene only;
        /// without it the scene's own tree).
        #[arg(long, value_name = "A..B", value_parser = parse_range)]
        tree_seeds: Option<std::ops::Range<u64>>,
        /// Print one JSON object a line per scene, with a row per tree, instead of the table.
        #[arg(long)]
        json: bool,
        /// Also draw the apples' depths behind the canopy face, a curve per scene, as
        /// `crop_depth.svg` and `crop_depth.png` in this folder.
        #[arg(long, value_name = "DIR")]
        plot: Option<PathBuf>,
    },
    /// Render one RGB-D frame from an arm's camera and write it with its detections.
    Sense {
        /// Scene file.
        scene: PathBuf,
        /// Which arm's camera.
        #[arg(long, value_enum)]
        arm: ArmChoice,
        /// Joint angles (radians), comma separated.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        joints: Option<Vec<f64>>,
        /// Sensor noise (default: the scene's camera setting).
        #[arg(long, value_enum)]
        noise: Option<OnOff>,
        /// Render the frame N times and print the time per frame.
        #[arg(long, default_value_t = 1)]
        repeat: u32,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    /// Join the folders of `bench --shard I/N` runs into one whole run's folder.
    Merge {
        /// The shards' output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
enum HpircCommand {
    /// Re-solve view K of an export with our RRT-Connect, once per seed.
    Replan {
        /// A folder written by `pomona hpirc SCENE --out DIR`.
        dir: PathBuf,
        /// Which view (its index in problem.json's `views`).
        #[arg(long, default_value_t = 0)]
        view: usize,
        /// Seeds, as A..B (B excluded).
        #[arg(long, default_value = "0..10", value_parser = parse_range)]
        seeds: std::ops::Range<u64>,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn parse_range(s: &str) -> Result<std::ops::Range<u64>, String> {
    let (a, b) = s.split_once("..").ok_or_else(|| format!("expected A..B such as 0..50, got {s:?}"))?;
    match (a.trim().parse::<u64>(), b.trim().parse::<u64>()) {
        (Ok(a), Ok(b)) if a < b && b - a <= 100_000 => Ok(a..b),
        _ => Err(format!("expected A..B with whole numbers A < B, at most 100000 apart, got {s:?}")),
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ArmChoice {
    Grasp,
    Search,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum OnOff {
    On,
    Off,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("expected WxH such as 1280x800, got {s:?}"))?;
    let parse = |v: &str| v.trim().parse::<u32>().ok().filter(|n| (16..=8192).contains(n));
    match (parse(w), parse(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("width and height must be whole numbers from 16 to 8192, got {s:?}")),
    }
}

/// A failure to report on one line, with the exit status that goes with it.
struct Failure {
    message: String,
    status: u8,
}

impl From<SceneError> for Failure {
    fn from(e: SceneError) -> Self {
        Failure { message: e.to_string(), status: 2 }
    }
}

/// `pomona edit`: the edits asked for, in order (reseed, then bake), then the save.
/// `--select`: a part of the scene, as `apple:N`, `branch:N`, `leaf:N` or `base:ROLE`.
fn parse_part(text: &str) -> Result<pomona::scene::edit::Part, String> {
    use pomona::scene::edit::Part;
    let (kind, index) = text.split_once(':').ok_or_else(|| format!("{text:?}: expected apple:N, branch:N, leaf:N or base:grasp|search"))?;
    let number = || index.parse::<usize>().map_err(|_| format!("{text:?}: {index:?} is not a part number"));
    match kind {
        "apple" => Ok(Part::Apple(number()?)),
        "branch" => Ok(Part::Branch(number()?)),
        "leaf" => Ok(Part::Leaf(number()?)),
        "base" => match index {
            "grasp" => Ok(Part::ArmBase(pomona::scene::ArmRole::Grasp)),
            "search" => Ok(Part::ArmBase(pomona::scene::ArmRole::Search)),
            _ => Err(format!("{text:?}: the arms are grasp and search")),
        },
        _ => Err(format!("{text:?}: expected apple:N, branch:N, leaf:N or base:grasp|search")),
    }
}

fn edit_scene(path: &Path, tree_seed: Option<u64>, bake: bool, save: Option<&Path>, select: Option<pomona::scene::edit::Part>, window: WindowArgs) -> Result<ExitCode, Failure> {
    use pomona::scene::edit::{Edit, SceneEditor};
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| Failure::from(SceneError::Io { file: file.clone(), source }))?;
    let mut editor = SceneEditor::open(&text, &file, &default_assets_dir())?;
    let mut edits = Vec::new();
    if let Some(seed) = tree_seed {
        edits.push(Edit::Reseed { tree: pomona::rng::derive_seed(seed, "scene.tree"), apples: Some(pomona::rng::derive_seed(seed, "scene.apples")) });
    }
    if bake {
        edits.push(Edit::Bake);
    }
    for edit in &edits {
        editor.apply(edit).map_err(|e| Failure { message: e.to_string(), status: 2 })?;
    }
    match save {
        // Edits from the command line: no window.
        Some(out) if !edits.is_empty() && window.screenshot.is_none() => {
            editor.save(out).map_err(|e| Failure { message: format!("{}: cannot write the scene: {e}", out.display()), status: 1 })?;
            eprintln!("wrote {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        _ => open_editor(editor, save.unwrap_or(path).to_owned(), select, ViewRequest::window(window)),
    }
}

#[cfg(feature = "viewer")]
fn open_editor(editor: pomona::scene::edit::SceneEditor, save_to: PathBuf, select: Option<pomona::scene::edit::Part>, view: ViewRequest) -> Result<ExitCode, Failure> {
    use pomona::viewer::{ViewOptions, display_problem, run_editor};
    if let Some(problem) = display_problem() {
        return Err(Failure { message: format!("pomona edit: cannot open the editor's window: {problem} (edit from the command line with --tree-seed N and/or --bake, and --save OUT.ron)"), status: 1 });
    }
    let options = ViewOptions { screenshot: view.screenshot, frames: view.frames, size: view.size, quality: view.quality.into(), look_through: None, overlays: None, from_s: 0.0, report_at_end: None, record: None };
    let ok = run_editor(editor, save_to, select, options)?;
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

#[cfg(not(feature = "viewer"))]
fn open_editor(_: pomona::scene::edit::SceneEditor, _: PathBuf, _: Option<pomona::scene::edit::Part>, _: ViewRequest) -> Result<ExitCode, Failure> {
    Err(Failure { message: "pomona edit: this build has no window (built without the `viewer` feature); edit from the command line with --tree-seed N and/or --bake, and --save OUT.ron".into(), status: 2 })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let command = cli.command.unwrap_or(Command::View {
        scene: PathBuf::from("scenes/lab.ron"),
        from: 0.0,
        window: WindowArgs { screenshot: None, frames: 60, size: (1280, 800), quality: Quality::High, look_through: None, overlays: None },
        episode: EpisodeArgs { seed: None, strategy: Strategy::Hpirc, tree_seed: None, max_sim_time: None, leaves: None },
    });
    match execute(command) {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("error: {}", failure.message);
            ExitCode::from(failure.status)
        }
    }
}

fn load(path: &Path) -> Result<Arc<LoadedScene>, Failure> {
    Ok(Arc::new(load_scene(path, &default_assets_dir())?))
}

/// The scene an episode runs: the file, with `--tree-seed` and `--leaves` applied.
fn load_episode(path: &Path, episode: &EpisodeArgs) -> Result<Arc<LoadedScene>, Failure> {
    let mut scene = load(path)?;
    if let Some(seed) = episode.tree_seed {
        scene = Arc::new(scene.with_tree_seed(seed)?);
    }
    if let Some(leaves) = episode.leaves {
        scene = Arc::new(scene.with_leaves(leaves));
    }
    Ok(scene)
}

fn execute(command: Command) -> Result<ExitCode, Failure> {
    match command {
        Command::View { scene, from, window, episode } => {
            if !(0.0..=86_400.0).contains(&from) {
                return Err(Failure { message: format!("--from {from}: must be between 0 and 86400 simulated seconds"), status: 2 });
            }
            let scene = load_episode(&scene, &episode)?;
            let view = ViewRequest { from_s: from, ..ViewRequest::window(window) };
            open_viewer(scene, episode.options(), view)
        }
        Command::Run { scene, headless, json, record, events, profile, size, quality, episode } => {
            if (events.is_some() || profile) && !headless {
                return Err(Failure { message: "--events and --profile need --headless in this build".into(), status: 2 });
            }
            let scene = load_episode(&scene, &episode)?;
            if !headless {
                let view = ViewRequest { screenshot: None, frames: 0, size, quality, look_through: None, overlays: None, from_s: 0.0, report_at_end: Some(json), record };
                return open_viewer(scene, episode.options(), view);
            }
            run_headless(scene, episode.options(), HeadlessOutputs { json, events: events.as_deref(), record: record.as_deref(), profile })
        }
        Command::Edit { scene, tree_seed, bake, save, select, window } => edit_scene(&scene, tree_seed, bake, save.as_deref(), select, window),
        Command::Replay { file, export: Some(out), .. } => export_replay(&file, &out),
        Command::Replay { file, verify: true, .. } => verify_replay(&file),
        Command::Replay { file, at, window, .. } => play_replay(&file, at, ViewRequest::window(window)),
        Command::Bench { merge: Some(BenchCommand::Merge { dirs, out }), .. } => bench_merge(&dirs, &out),
        Command::Bench { merge: None, scenes, seeds, strategies, leaves, jobs, max_sim_time, shard, out } => {
            let Some(out) = out.filter(|_| !scenes.is_empty()) else {
                return Err(Failure { message: "pomona bench needs --scenes LIST and --out DIR (or: pomona bench merge DIR... --out DIR)".into(), status: 2 });
            };
            let shard = match shard {
                None => pomona::bench::Shard::WHOLE,
                Some(text) => pomona::bench::Shard::parse(&text, |k| std::env::var(k).ok()).map_err(|message| Failure { message, status: 2 })?,
            };
            bench(&scenes, seeds, &strategies, &leaves, jobs, max_sim_time, shard, &out)
        }
        Command::Hpirc { replan: Some(HpircCommand::Replan { dir, view, seeds, json }), .. } => hpirc_replan(&dir, view, seeds, json),
        Command::Hpirc { replan: None, scene, target, out, episode } => {
            let (Some(scene), Some(out)) = (scene, out) else {
                return Err(Failure { message: "pomona hpirc needs a SCENE and --out DIR (or: pomona hpirc replan DIR)".into(), status: 2 });
            };
            let scene = load_episode(&scene, &episode)?;
            let at = match &target {
                None => None,
                Some(label) => Some(
                    scene
                        .geometry
                        .apples
                        .iter()
                        .find(|a| a.label.as_deref() == Some(label.as_str()))
                        .map(|a| a.position)
                        .ok_or_else(|| Failure { message: format!("--target {label}: the scene has no apple labelled so"), status: 2 })?,
                ),
            };
            let exported = pomona::export::export_hpirc(scene, episode.options(), at, &out).map_err(|e| match &target {
                Some(label) => Failure { message: format!("--target {label}: {e}"), ..export_failure(e) },
                None => export_failure(e),
            })?;
            let found = if exported.found { "joined to C" } else { "not joined" };
            println!("node {} {found} after {} views; written to {}", exported.node, exported.views, out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Crop { scenes, tree_seeds, json, plot } => crop(&scenes, tree_seeds, json, plot.as_deref()),
        Command::Sense { scene, arm, joints, noise, repeat, out } => {
            let role = match arm {
                ArmChoice::Grasp => ArmRole::Grasp,
                ArmChoice::Search => ArmRole::Search,
            };
            sense(load(&scene)?, role, joints, noise.map(|n| matches!(n, OnOff::On)), repeat, &out)
        }
    }
}

/// One scene's trees as `pomona crop` measured them.
struct SceneCrop {
    path: PathBuf,
    /// The tree kind (`natural`, `fruiting_wall`, ...), or `explicit`.
    kind: &'static str,
    /// The orchard's planting, for a procedural tree.
    planting: Option<pomona::scene::Planting>,
    seeds: Vec<Option<u64>>,
    trees: Vec<pomona::metrics::crop::TreeCrop>,
}

/// `pomona crop`: each scene's trees measured ([`measure_crop`]), then a table with a column per
/// scene (its medians and ranges over the trees), or a JSON line per scene.
fn crop(paths: &[PathBuf], tree_seeds: Option<std::ops::Range<u64>>, json: bool, plot: Option<&Path>) -> Result<ExitCode, Failure> {
    let scenes = paths.iter().map(|p| load(p)).collect::<Result<Vec<_>, _>>()?;
    // `--tree-seeds` grows the procedural scenes' trees; an explicit scene beside them is
    // measured as it is, and alone it is refused (the seeds would mean nothing).
    let any_procedural = scenes.iter().any(|s| matches!(s.spec.tree, pomona::scene::TreeSpec::Procedural(_)));
    if let (Some(_), false) = (&tree_seeds, any_procedural) {
        let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        let which = if names.len() == 1 { "this scene's tree is explicit" } else { "these scenes' trees are all explicit" };
        return Err(Failure { message: format!("pomona crop: {}: --tree-seeds needs a procedural tree; {which} (measure without --tree-seeds)", names.join(", ")), status: 2 });
    }
    let crops = paths.iter().zip(scenes).map(|(p, s)| measure_crop(p, s, tree_seeds.clone())).collect::<Result<Vec<_>, _>>()?;
    if let Some(dir) = plot {
        let series: Vec<(String, Vec<f64>)> = crops.iter().map(|c| (format!("{} ({})", c.path.display(), c.kind), c.trees.iter().flat_map(|t| t.depths_behind_face_m.iter().copied()).collect())).collect();
        let drawn = pomona::bench::plots::crop_depth_plot(&series).map_err(|m| Failure { message: format!("pomona crop: plotting: {m}"), status: 1 })?;
        let write = |ext: &str, bytes: &[u8]| {
            let path = dir.join(format!("{}.{ext}", drawn.name));
            std::fs::create_dir_all(dir).and_then(|_| std::fs::write(&path, bytes)).map_err(|e| Failure { message: format!("pomona crop: {}: {e}", path.display()), status: 1 })
        };
        write("svg", drawn.svg.as_bytes())?;
        write("png", &drawn.png)?;
    }
    if json {
        for c in &crops {
            println!("{}", serde_json::json!({ "scene": c.path.display().to_string(), "kind": c.kind, "planting": c.planting, "trees": c.trees }));
        }
        return Ok(ExitCode::SUCCESS);
    }
    print_crops(&crops);
    Ok(ExitCode::SUCCESS)
}

/// Each tree's record (from the truth at the start of a run: `audit`'s ground truth,
/// `metrics::crop`'s canopy and side view) of one scene.
fn measure_crop(path: &Path, base: Arc<LoadedScene>, tree_seeds: Option<std::ops::Range<u64>>) -> Result<SceneCrop, Failure> {
    use pomona::metrics::crop::{AppleFacts, TreeCrop, canopy, seen_from_side};
    // A row is measured by its first tree: its trees are all of the one kind.
    let base = Arc::new(base.first_tree()?);
    let params = match &base.spec.tree {
        pomona::scene::TreeSpec::Procedural(p) => Some(p.clone()),
        pomona::scene::TreeSpec::Explicit(_) => None,
    };
    let seeds: Vec<Option<u64>> = match (tree_seeds, &params) {
        (Some(r), Some(_)) => r.map(Some).collect(),
        _ => vec![None],
    };
    let planting = params.as_ref().map(|p| p.planting());
    let bar = progress_bar(seeds.len(), "trees");
    let mut trees = Vec::with_capacity(seeds.len());
    for seed in &seeds {
        let scene = match seed {
            Some(s) => Arc::new(base.with_tree_seed(*s)?),
            None => base.clone(),
        };
        let mut app = headless_app(scene.clone(), RunOptions::default());
        step_ticks(&mut app, 1);
        let truth = &app.world().resource::<pomona::audit::GroundTruth>().apples;
        let g = scene.spec.arms.iter().find(|a| a.role == ArmRole::Grasp).expect("a scene has a grasp arm").base.position;
        let leaves = &scene.geometry.leaves;
        let toward = leaves.iter().map(|l| l.center).sum::<glam::DVec3>() / leaves.len().max(1) as f64 - g;
        let Some(c) = canopy(&scene.geometry, toward, planting.map(|p| p.row_spacing_m * p.tree_spacing_m)) else {
            return Err(Failure { message: format!("pomona crop: {}{}: the tree has too few leaves for a canopy", path.display(), seed.map_or(String::new(), |s| format!(", tree {s}"))), status: 1 });
        };
        let from_side = seen_from_side(&scene.spec, &scene.geometry, toward);
        let facts: Vec<AppleFacts> = truth.iter().map(|a| AppleFacts { in_reach: a.in_reach, accessible: a.accessible, start_view: a.visible_from_grasp_start, from_side: from_side[a.index] }).collect();
        trees.push(TreeCrop::new(*seed, &c, &facts));
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(SceneCrop { path: path.to_owned(), kind: base.spec.tree.kind_name(), planting, seeds, trees })
}

/// The crop table: a row per figure, a column per scene.
fn print_crops(crops: &[SceneCrop]) {
    use pomona::metrics::crop::{TreeCrop, quantile};
    let spread = |trees: &[TreeCrop], per_tree: &dyn Fn(&TreeCrop) -> Vec<f64>, scale: f64, digits: usize| {
        let mut v: Vec<f64> = trees.iter().flat_map(per_tree).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return "—".to_owned();
        }
        let (lo, mid, hi) = (v[0] * scale, quantile(&v, 0.5) * scale, v[v.len() - 1] * scale);
        if v.len() == 1 { format!("{mid:.digits$}") } else { format!("{mid:.digits$} ({lo:.digits$}–{hi:.digits$})") }
    };
    let share = |trees: &[TreeCrop], count: &dyn Fn(&TreeCrop) -> usize| {
        let reach: usize = trees.iter().map(|t| t.in_reach).sum();
        let n: usize = trees.iter().map(count).sum();
        if reach == 0 { "—".to_owned() } else { format!("{:.0} % ({n}/{reach})", 100.0 * n as f64 / reach as f64) }
    };
    for c in crops {
        let planting = c.planting.map_or(String::new(), |p| format!(", planted {} m × {} m", p.row_spacing_m, p.tree_spacing_m));
        println!("{}: {} tree(s) of kind {}{}{planting}", c.path.display(), c.seeds.len(), c.kind, tree_seeds_note(&c.seeds));
    }
    let row = |figure: &str, cell: &dyn Fn(&SceneCrop) -> String| {
        let cells: Vec<String> = crops.iter().map(cell).collect();
        println!("| {figure} | {} |", cells.join(" | "));
    };
    let header: Vec<String> = crops.iter().map(|c| format!("{} ({})", c.path.display(), c.kind)).collect();
    println!("| figure, median (least–most over the trees) | {} |", header.join(" | "));
    println!("|---|{}", "---|".repeat(crops.len()));
    row("apples per tree", &|c| spread(&c.trees, &|t| vec![t.apples as f64], 1.0, 0));
    row("apples per metre of row", &|c| c.planting.map_or("—".to_owned(), |p| spread(&c.trees, &|t| vec![t.apples as f64 / p.tree_spacing_m], 1.0, 0)));
    row("apples in G's reach per tree", &|c| spread(&c.trees, &|t| vec![t.in_reach as f64], 1.0, 0));
    row("depth behind the canopy face, apples in reach (cm)", &|c| spread(&c.trees, &|t| t.depths_behind_face_m.clone(), 100.0, 0));
    row("apples in reach more than 15 cm behind the face", &|c| share(&c.trees, &|t| t.depths_behind_face_m.iter().filter(|&&d| d > 0.15).count()));
    row("leaf area per tree (m²)", &|c| spread(&c.trees, &|t| vec![t.leaf_area_m2], 1.0, 2));
    row("leaf area index (leaf area / the tree's ground; the footprint for an explicit tree)", &|c| spread(&c.trees, &|t| vec![t.leaf_area_index], 1.0, 2));
    row("leaf area density (m² / m³ of canopy)", &|c| spread(&c.trees, &|t| vec![t.leaf_area_density], 1.0, 2));
    row("apples in reach seen from G's side of the row, some of the disc", &|c| share(&c.trees, &|t| t.seen_from_side));
    row("apples in reach seen from G's side of the row, half the disc or more", &|c| share(&c.trees, &|t| t.seen_from_side_half));
    row("apples in reach G's start view sees (half the disc or more)", &|c| share(&c.trees, &|t| t.start_view_half));
    row("apples in reach accessible (a hard-free approach with IK)", &|c| share(&c.trees, &|t| t.accessible));
}

/// A progress bar of `len` `unit` on stderr with an ETA, hidden where stderr is no terminal.
fn progress_bar(len: usize, unit: &str) -> indicatif::ProgressBar {
    let bar = if std::io::stderr().is_terminal() { indicatif::ProgressBar::new(len as u64) } else { indicatif::ProgressBar::hidden() };
    bar.set_style(indicatif::ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, about {{eta}} to go")).expect("a valid template"));
    bar
}

/// ", tree seeds A..B" for measured procedural trees.
fn tree_seeds_note(seeds: &[Option<u64>]) -> String {
    match (seeds.first().copied().flatten(), seeds.last().copied().flatten()) {
        (Some(a), Some(b)) => format!(", tree seeds {a}..{}", b + 1),
        _ => String::new(),
    }
}

/// `pomona bench`: every episode (of the shard), in parallel, with a progress bar and an ETA on
/// stderr, into the output folder.
#[allow(clippy::too_many_arguments)]
fn bench(scenes: &[String], seeds: std::ops::Range<u64>, strategies: &[Strategy], leaves: &[LeafRule], jobs: Option<usize>, max_sim_time: Option<f64>, shard: pomona::bench::Shard, out: &Path) -> Result<ExitCode, Failure> {
    use pomona::bench::{Row, episodes, run, write_outputs};
    let (manifest, list) = episodes(scenes, seeds, strategies, leaves, max_sim_time, shard).map_err(bench_failure)?;
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let started = std::time::Instant::now();
    let bar = progress_bar(list.len(), "episodes");
    let reports = run(&list, jobs, max_sim_time, |done, _| bar.set_position(done as u64));
    bar.finish();
    let rows: Vec<Row> = reports.iter().map(Row::from_report).collect();
    let written = write_outputs(out, &manifest, &rows).map_err(bench_failure)?;
    let part = if shard == pomona::bench::Shard::WHOLE { String::new() } else { format!(" (shard {}/{} of {})", shard.index, shard.count, manifest.inputs.episodes) };
    println!("{} episodes{part} on {jobs} jobs in {:.1} s: {} files in {}", rows.len(), started.elapsed().as_secs_f64(), written.len(), out.display());
    Ok(ExitCode::SUCCESS)
}

/// `pomona bench merge`: the shards joined, then written as one whole run.
fn bench_merge(dirs: &[PathBuf], out: &Path) -> Result<ExitCode, Failure> {
    let (manifest, rows) = pomona::bench::merge_folders(dirs).map_err(bench_failure)?;
    let written = pomona::bench::write_outputs(out, &manifest, &rows).map_err(bench_failure)?;
    println!("{} shards, {} episodes: {} files in {}", dirs.len(), rows.len(), written.len(), out.display());
    Ok(ExitCode::SUCCESS)
}

fn bench_failure(e: pomona::bench::BenchError) -> Failure {
    Failure { message: e.to_string(), status: 2 }
}

fn export_failure(e: pomona::export::ExportError) -> Failure {
    let status = match e {
        pomona::export::ExportError::Nothing(_) => 1,
        pomona::export::ExportError::Argument(_) | pomona::export::ExportError::File { .. } => 2,
    };
    Failure { message: e.to_string(), status }
}

/// `pomona hpirc replan`: per seed, whether our RRT-Connect solved the view, how fast, how long
/// the path; then the success rate and the median time.
fn hpirc_replan(dir: &Path, view: usize, seeds: std::ops::Range<u64>, json: bool) -> Result<ExitCode, Failure> {
    let replan = pomona::export::replan(dir, view, seeds).map_err(export_failure)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&replan).map_err(|e| Failure { message: e.to_string(), status: 1 })?);
    } else {
        println!("seed  found  time_ms  path_length_m  iterations");
        for r in &replan.runs {
            let length = r.path_length_m.map_or("—".to_owned(), |l| format!("{l:.3}"));
            let iterations = r.iterations.map_or("—".to_owned(), |i| i.to_string());
            println!("{:>4}  {:>5}  {:>7.2}  {length:>13}  {iterations:>10}", r.seed, r.found, r.time_ms);
        }
        println!("{}: success rate {:.0} %, median {:.2} ms", replan.view, replan.success_rate * 100.0, replan.median_time_ms);
    }
    Ok(ExitCode::SUCCESS)
}

fn io_failure(path: &Path, e: impl std::fmt::Display) -> Failure {
    Failure { message: format!("{}: {e}", path.display()), status: 1 }
}

/// `pomona sense`: one RGB-D frame of an arm's camera, written with its detections.
fn sense(scene: Arc<LoadedScene>, role: ArmRole, joints: Option<Vec<f64>>, noise: Option<bool>, repeat: u32, out: &Path) -> Result<ExitCode, Failure> {
    use pomona::sensing::{capture_timed, output, surfaces};
    let mut app = headless_app(scene, RunOptions::default());
    step_ticks(&mut app, 1);
    if let Some(q) = joints {
        let world = app.world_mut();
        let mut arms = world.query::<&mut Arm>();
        let mut arm = arms.iter_mut(world).find(|a| a.role == role).expect("both arms are spawned");
        arm.set_joints(&q).map_err(|e| Failure { message: format!("--joints: {e}"), status: 2 })?;
        step_ticks(&mut app, 1);
    }
    let repeat = repeat.max(1);
    let (mut render_s, mut detect_s) = (0.0, 0.0);
    let mut last = None;
    for _ in 0..repeat {
        let (capture, timing) = capture_timed(app.world_mut(), role, noise);
        render_s += timing.render_s;
        detect_s += timing.detect_s;
        last = Some(capture);
    }
    let capture = last.expect("at least one frame");
    std::fs::create_dir_all(out).map_err(|e| io_failure(out, e))?;
    let joints = {
        let world = app.world_mut();
        let mut arms = world.query::<&Arm>();
        arms.iter(world).find(|a| a.role == role).expect("both arms are spawned").q.clone()
    };
    let write_json = |name: &str, value: &serde_json::Value| {
        let path = out.join(name);
        std::fs::write(&path, serde_json::to_string_pretty(value).expect("JSON values serialise")).map_err(|e| io_failure(&path, e))
    };
    output::write_depth_png(&out.join("depth.png"), &capture.frame).map_err(|e| io_failure(&out.join("depth.png"), e))?;
    output::write_color_png(&out.join("color.png"), &capture.frame).map_err(|e| io_failure(&out.join("color.png"), e))?;
    output::write_detections_png(&out.join("detections.png"), &capture.frame, &capture.world_from_camera, &capture.detections).map_err(|e| io_failure(&out.join("detections.png"), e))?;
    let k = &capture.frame.intrinsics;
    output::write_classes_png(&out.join("classes.png"), k.width, k.height, &capture.classes).map_err(|e| io_failure(&out.join("classes.png"), e))?;
    output::write_classes_color_png(&out.join("classes_color.png"), k.width, k.height, &capture.classes).map_err(|e| io_failure(&out.join("classes_color.png"), e))?;
    write_json("camera.json", &output::camera_json(&capture.frame, &capture.world_from_camera, &joints))?;
    write_json("colliders.json", &surfaces(app.world_mut()).to_json())?;
    write_json("detections.json", &serde_json::to_value(&capture.detections).expect("detections serialise"))?;
    println!("wrote depth.png, color.png, classes.png, classes_color.png, camera.json, colliders.json, detections.json and detections.png to {}", out.display());
    println!("{} apple(s) detected by the {} camera ({}x{})", capture.detections.len(), role.name(), k.width, k.height);
    if repeat > 1 {
        let per_frame = render_s / repeat as f64;
        let rays = (k.width * k.height) as f64 / per_frame;
        println!(
            "{repeat} frames: render {:.2} ms per frame ({:.2} Mrays/s), detection {:.2} ms per frame",
            per_frame * 1e3,
            rays / 1e6,
            detect_s / repeat as f64 * 1e3
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// What a headless run writes besides its report.
#[derive(Default)]
struct HeadlessOutputs<'a> {
    /// The report as JSON rather than a summary.
    json: bool,
    events: Option<&'a Path>,
    record: Option<&'a Path>,
    /// Print the wall-time split.
    profile: bool,
}

fn run_headless(scene: Arc<LoadedScene>, options: RunOptions, outputs: HeadlessOutputs) -> Result<ExitCode, Failure> {
    let HeadlessOutputs { json, events, record, profile } = outputs;
    let show_progress = std::io::stderr().is_terminal();
    let run = run_episode_logged(scene, options, record.is_some(), |fraction| {
        if show_progress {
            let filled = (fraction.clamp(0.0, 1.0) * 30.0) as usize;
            eprint!("\r[{}{}] {:>3.0}%", "#".repeat(filled), ".".repeat(30 - filled), fraction * 100.0);
            let _ = std::io::stderr().flush();
        }
    });
    if show_progress {
        eprintln!();
    }
    let (report, log) = (run.report, run.events);
    if let (Some(path), Some(recording)) = (record, run.recording) {
        let bytes = recording.encode();
        std::fs::write(path, &bytes).map_err(|e| io_failure(path, e))?;
        eprintln!("recorded {} ticks in {} ({:.0} kB)", recording.ticks.len(), path.display(), bytes.len() as f64 / 1e3);
    }
    if let Some(path) = events {
        let mut text = String::new();
        for event in &log {
            text.push_str(&serde_json::to_string(event).map_err(|e| io_failure(path, e))?);
            text.push('\n');
        }
        std::fs::write(path, text).map_err(|e| io_failure(path, e))?;
    }
    if json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| Failure { message: e.to_string(), status: 1 })?;
        println!("{text}");
    } else {
        println!("{report}");
    }
    if profile {
        // To stderr beside a JSON report, so stdout stays one JSON object.
        let mut text = format!("wall time {:.2} s ({:.1}× real time):\n", report.wall_time_s, report.sim_time_s / report.wall_time_s.max(1e-9));
        for (part, s) in report.time_split_s.parts() {
            text.push_str(&format!("  {part:<17} {s:>8.2} s  {:>5.1} %\n", 100.0 * s / report.wall_time_s.max(1e-9)));
        }
        if json { eprint!("{text}") } else { print!("{text}") }
    }
    Ok(ExitCode::SUCCESS)
}

/// `pomona replay FILE --verify`: re-simulates the recording and compares every tick. Exit 0 when
/// all match, 1 at the first tick that differs, 2 when the file or its scene cannot be read.
/// A recording from its file, or the one-line error (exit status 2).
fn read_recording(file: &Path) -> Result<pomona::replay::Recording, Failure> {
    use pomona::replay::{Recording, ReplayError};
    let name = file.display().to_string();
    let unreadable = |message: String| Failure { message, status: 2 };
    let bytes = std::fs::read(file).map_err(|e| unreadable(ReplayError::Io { file: name.clone(), message: e.to_string() }.to_string()))?;
    Recording::decode(&bytes, &name).map_err(|e| unreadable(e.to_string()))
}

fn export_replay(file: &Path, out: &Path) -> Result<ExitCode, Failure> {
    let recording = read_recording(file)?;
    let name = file.display().to_string();
    let failed = |message: String| Failure { message, status: 2 };
    let scene = pomona::app::recorded_scene(&recording, &name, &pomona::scene::default_assets_dir()).map_err(|e| failed(e.to_string()))?;
    let output = std::fs::File::create(out).map_err(|e| failed(format!("{}: cannot create: {e}", out.display())))?;
    let counts = pomona::replay::mcap::export(&recording, &scene, std::io::BufWriter::new(output), &out.display().to_string()).map_err(|e| failed(e.to_string()))?;
    let size = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    let topics: Vec<String> = counts.iter().map(|(t, n)| format!("{t} {n}")).collect();
    println!("wrote {} ({:.1} MB): {}", out.display(), size as f64 / 1e6, topics.join(", "));
    Ok(ExitCode::SUCCESS)
}

/// `replay FILE`: the recording in the viewer, from its records.
fn play_replay(file: &Path, at: u64, view: ViewRequest) -> Result<ExitCode, Failure> {
    let started = std::time::Instant::now();
    let recording = read_recording(file)?;
    let name = file.display().to_string();
    let failed = |message: String| Failure { message, status: 2 };
    let scene = pomona::app::recorded_scene(&recording, &name, &pomona::scene::default_assets_dir()).map_err(|e| failed(e.to_string()))?;
    let strategy = Strategy::ALL.into_iter().find(|s| s.name() == recording.header.strategy).ok_or_else(|| failed(format!("{name}: unknown strategy {:?}", recording.header.strategy)))?;
    let options = RunOptions { seed: Some(recording.header.seed), strategy: Some(strategy), max_sim_time_s: Some(recording.header.max_sim_time_s) };
    let apples = pomona::scene::layout::world_parts(&scene.spec, &scene.geometry)
        .into_iter()
        .filter(|p| matches!(p.kind, pomona::scene::layout::PartKind::Apple(_)))
        .map(|p| (p.pose.translation.as_vec3().to_array(), p.pose.rotation.as_quat().to_array()))
        .collect();
    let index = recording.ticks.iter().position(|t| t.tick >= at).unwrap_or(recording.ticks.len().saturating_sub(1));
    let timeline = pomona::replay::timeline::Timeline::new(recording, apples);
    let read = started.elapsed().as_secs_f64();
    // The slowest moments to scrub to: the last ticks before a keyframe, where the graph is largest.
    let key = pomona::replay::timeline::KEYFRAME_TICKS;
    let scrub_ms = [timeline.len().saturating_sub(1), (timeline.len() / key * key).saturating_sub(1)]
        .iter()
        .map(|&k| {
            let scrub = std::time::Instant::now();
            let _ = timeline.moment(k);
            scrub.elapsed().as_secs_f64() * 1e3
        })
        .fold(0.0, f64::max);
    eprintln!("{name}: {} ticks, {} keyframes, read in {read:.2} s; a scrub takes at most {scrub_ms:.2} ms", timeline.len(), timeline.len().div_ceil(pomona::replay::timeline::KEYFRAME_TICKS));
    open_playback(Arc::new(scene), options, Arc::new(timeline), index, view)
}

#[cfg(feature = "viewer")]
fn open_playback(scene: Arc<LoadedScene>, options: RunOptions, timeline: Arc<pomona::replay::timeline::Timeline>, at: usize, view: ViewRequest) -> Result<ExitCode, Failure> {
    use pomona::viewer::{ViewOptions, display_problem, run_playback};
    if let Some(problem) = display_problem() {
        return Err(Failure { message: format!("cannot play the recording: {problem} (pomona replay FILE --verify needs no window)"), status: 1 });
    }
    let ok = run_playback(scene, options, timeline, at, ViewOptions { screenshot: view.screenshot, frames: view.frames, size: view.size, quality: view.quality.into(), look_through: view.look_through, overlays: view.overlays, from_s: 0.0, report_at_end: None, record: None });
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

#[cfg(not(feature = "viewer"))]
fn open_playback(_: Arc<LoadedScene>, _: RunOptions, _: Arc<pomona::replay::timeline::Timeline>, _: usize, _: ViewRequest) -> Result<ExitCode, Failure> {
    Err(Failure { message: "this build has no viewer (built without the `viewer` feature)".into(), status: 2 })
}

fn verify_replay(file: &Path) -> Result<ExitCode, Failure> {
    let recording = read_recording(file)?;
    let name = file.display().to_string();
    let unreadable = |message: String| Failure { message, status: 2 };
    match pomona::app::verify_recording(&recording, &name, &pomona::scene::default_assets_dir()).map_err(|e| unreadable(e.to_string()))? {
        None => {
            println!("{name}: verified: all {} ticks re-simulate to the recorded state", recording.ticks.len());
            Ok(ExitCode::SUCCESS)
        }
        Some(d) => Err(Failure { message: format!("{name}: differs from tick {}: {}", d.tick, d.what), status: 1 }),
    }
}

/// What the viewer is asked to show (a build without the viewer reads only some of it).
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
struct ViewRequest {
    screenshot: Option<PathBuf>,
    frames: u32,
    size: (u32, u32),
    quality: Quality,
    /// `grasp` or `search`: start looking through that arm's camera.
    look_through: Option<String>,
    /// The overlays shown at the start, by name (None: the default set).
    overlays: Option<Vec<String>>,
    /// Simulated seconds to fast-forward through first.
    from_s: f64,
    /// `pomona run` in a window: report at the end (JSON or summary) and close.
    report_at_end: Option<bool>,
    /// `pomona run --record` in a window.
    record: Option<PathBuf>,
}

impl ViewRequest {
    /// A window as the command line asks for it, with no report or recording.
    fn window(w: WindowArgs) -> Self {
        Self { screenshot: w.screenshot, frames: w.frames, size: w.size, quality: w.quality, look_through: w.look_through, overlays: w.overlays, from_s: 0.0, report_at_end: None, record: None }
    }
}

#[cfg(feature = "viewer")]
fn open_viewer(scene: Arc<LoadedScene>, options: RunOptions, view: ViewRequest) -> Result<ExitCode, Failure> {
    use pomona::viewer::{ViewOptions, display_problem, run_viewer};
    if let Some(problem) = display_problem() {
        if view.screenshot.is_some() {
            return Err(Failure { message: format!("cannot take a screenshot: {problem}"), status: 1 });
        }
        eprintln!("no window: {problem}; running the episode headless instead");
        return run_headless(scene, options, HeadlessOutputs { json: view.report_at_end.unwrap_or(false), record: view.record.as_deref(), ..Default::default() });
    }
    let ok = run_viewer(scene, options, ViewOptions { screenshot: view.screenshot, frames: view.frames, size: view.size, quality: view.quality.into(), look_through: view.look_through, overlays: view.overlays, from_s: view.from_s, report_at_end: view.report_at_end, record: view.record });
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

#[cfg(not(feature = "viewer"))]
fn open_viewer(scene: Arc<LoadedScene>, options: RunOptions, view: ViewRequest) -> Result<ExitCode, Failure> {
    if view.screenshot.is_some() {
        return Err(Failure { message: "this build has no viewer (built without the `viewer` feature)".into(), status: 2 });
    }
    eprintln!("no window: this build has no viewer (built without the `viewer` feature); running the episode headless instead");
    run_headless(scene, options, HeadlessOutputs { json: view.report_at_end.unwrap_or(false), record: view.record.as_deref(), ..Default::default() })
}
