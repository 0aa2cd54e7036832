//! The interactive viewer: a window onto the same simulation the headless runs step, plus drawing
//! and input. Nothing here changes the simulation.

mod camera;
mod controls;
mod editor;
mod feeds;
mod graph;
mod hud;
mod inspect;
mod overlays;
mod parts;
mod playback;
mod sandbox;
mod screenshot;

use std::path::PathBuf;
use std::sync::Arc;

use bevy::prelude::*;
use bevy::window::WindowResolution;

use crate::app::SimPlugin;
use crate::sim::RunOptions;
use crate::scene::LoadedScene;

/// What the viewer window shows and whether it takes a screenshot and exits.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    /// Save the window as this PNG after `frames` frames, then exit.
    pub screenshot: Option<PathBuf>,
    pub frames: u32,
    pub size: (u32, u32),
    /// Close the window when the episode ends and print its report (`pomona run` in a window):
    /// as JSON with `Some(true)`, as a summary with `Some(false)`.
    pub report_at_end: Option<bool>,
    /// Record the run and write the recording here when it ends (with `report_at_end`).
    pub record: Option<PathBuf>,
    pub quality: Quality,
    /// `grasp` or `search`: start looking through that arm's camera.
    pub look_through: Option<String>,
    /// The overlays shown at the start, by name (None: the default set).
    pub overlays: Option<Vec<String>>,
    /// Fast-forward through this many simulated seconds first.
    pub from_s: f64,
}

/// How the viewer renders. Never changes simulation results.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Quality {
    /// Shadows and 4× multisampling.
    #[default]
    High,
    /// For software rendering (lavapipe): no shadows, multisampling or tonemapping, coarser
    /// meshes, and the scene drawn at a reduced size and stretched to the window.
    Low,
}

/// A window showing a scene, as `view` asks: the scene's meshes, the orbit camera, the panels'
/// egui, and the screenshot when one is asked for. What runs in it is added on top.
fn scene_window(title: String, view: &ViewOptions) -> App {
    let window = Window { title, resolution: WindowResolution::new(view.size.0, view.size.1), ..default() };
    let mut app = App::new();
    // For a screenshot every pipeline is compiled before the frame that needs it: the frame
    // asked for shows the whole scene however slowly this machine translates shaders.
    let render = bevy::render::RenderPlugin { synchronous_pipeline_compilation: view.screenshot.is_some(), ..default() };
    app.add_plugins(DefaultPlugins.set(WindowPlugin { primary_window: Some(window), ..default() }).set(render))
        .insert_resource(ClearColor(Color::srgb(0.62, 0.75, 0.90)))
        .insert_resource(GlobalAmbientLight { brightness: 350.0, ..default() })
        .insert_resource(view.quality)
        .insert_resource(camera::ViewFrom::named(view.look_through.as_deref()))
        .add_plugins(bevy_egui::EguiPlugin::default())
        .add_plugins((parts::plugin, camera::plugin));
    if let Some(path) = &view.screenshot {
        app.add_plugins(screenshot::plugin(path.clone(), view.frames));
    }
    app
}

/// Drawing and input on top of `SimPlugin` and [`scene_window`].
pub struct ViewerPlugin {
    pub options: ViewOptions,
}

impl Plugin for ViewerPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins((hud::plugin, feeds::plugin, graph::plugin, controls::plugin(self.options.from_s, self.options.overlays.clone()), overlays::plugin))
            .add_plugins((sandbox::plugin, inspect::plugin));
        if let Some(json) = self.options.report_at_end {
            app.insert_resource(ReportAtEnd { json, record: self.options.record.clone(), started: std::time::Instant::now(), done: false }).add_systems(Last, report_at_end.after(bevy::window::ExitSystems));
        }
    }
}

#[derive(Resource)]
struct ReportAtEnd {
    json: bool,
    record: Option<PathBuf>,
    started: std::time::Instant,
    done: bool,
}

/// Prints the episode's report once it ends, and closes the window; or, if the window is closed
/// first, writes the recording of the ticks so far (a recording verifies however far it goes) and
/// reports the episode as far as it went.
fn report_at_end(world: &mut World) {
    let ended = world.resource::<crate::sim::EpisodeStatus>().outcome.is_some();
    let closing = !world.resource::<Messages<AppExit>>().is_empty();
    if world.resource::<ReportAtEnd>().done || !(ended || closing) {
        return;
    }
    world.resource_mut::<ReportAtEnd>().done = true;
    if !ended {
        eprintln!("the window was closed before the episode ended: reporting it as far as it went");
        let tick = world.resource::<crate::sim::SimClock>().tick;
        world.resource_mut::<crate::sim::EpisodeStatus>().finish(crate::metrics::Outcome::Stopped, tick);
    }
    let (json, record, elapsed) = {
        let settings = world.resource::<ReportAtEnd>();
        (settings.json, settings.record.clone(), settings.started.elapsed().as_secs_f64())
    };
    if let (Some(path), Some(recorder)) = (record, world.get_resource::<crate::replay::record::Recorder>()) {
        let mut recording = recorder.recording();
        if !ended {
            recording.header.stopped_after_tick = recording.ticks.last().map(|t| t.tick);
        }
        match std::fs::write(&path, recording.encode()) {
            Ok(()) => eprintln!("recorded {} ticks in {}", recording.ticks.len(), path.display()),
            Err(e) => eprintln!("error: {}: cannot write the recording: {e}", path.display()),
        }
    }
    let report = crate::app::report(world, elapsed);
    if json {
        println!("{}", serde_json::to_string_pretty(&report).expect("reports serialise"));
    } else {
        println!("{report}");
    }
    if ended {
        world.write_message(AppExit::Success);
    }
}

/// Opens the viewer and runs until the window closes (or the screenshot is saved).
/// Returns false if the screenshot could not be taken.
pub fn run_viewer(scene: Arc<LoadedScene>, options: RunOptions, view: ViewOptions) -> bool {
    let title = format!("Pomona — {}", if scene.spec.name.is_empty() { scene.path.display().to_string() } else { scene.spec.name.clone() });
    // One fixed tick per rendered frame (real time at 60 frames per second), as headless runs
    // step. Several ticks per frame give the same ticks too (tests/replay.rs checks it), for
    // faster speeds to come.
    let timestep = crate::sim::SimSettings::new(&scene, &options).timestep();
    let mut app = scene_window(title, &view);
    if view.record.is_some() {
        app.insert_resource(crate::replay::record::Recorder::new(crate::app::recording_header(&scene, &options)));
    }
    app.insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(timestep))
        .add_plugins(SimPlugin { scene, options })
        .add_plugins(ViewerPlugin { options: view });
    app.run().is_success()
}

/// Plays `timeline` (a recording of `scene`) from tick index `at`, paused, until the window
/// closes (or the screenshot is saved). Returns false if the screenshot could not be taken.
pub fn run_playback(scene: Arc<LoadedScene>, options: RunOptions, timeline: Arc<crate::replay::timeline::Timeline>, at: usize, view: ViewOptions) -> bool {
    let mut app = scene_window(format!("Pomona replay — {}", timeline.recording.header.scene_path), &view);
    // No fixed tick runs: the scene is spawned, then the timeline moves it.
    app.insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(std::time::Duration::ZERO))
        .add_plugins(SimPlugin { scene, options })
        .insert_resource(playback::Player::new(timeline, at))
        .add_plugins((feeds::plugin, playback::plugin));
    app.run().is_success()
}

/// Opens the scene editor on `editor`'s scene (Save writes to `save_to`), with `selected`
/// selected, until the window closes (or the screenshot is saved). Returns false if the
/// screenshot could not be taken.
pub fn run_editor(editor: crate::scene::edit::SceneEditor, save_to: PathBuf, selected: Option<crate::scene::edit::Part>, view: ViewOptions) -> Result<bool, crate::scene::SceneError> {
    let scene = Arc::new(editor.load()?);
    let quality = if view.quality == Quality::Low { "low" } else { "high" };
    let viewer_args = ["--size".to_owned(), format!("{}x{}", view.size.0, view.size.1), "--quality".to_owned(), quality.to_owned()].to_vec();
    let mut app = scene_window(format!("Pomona editor — {}", save_to.display()), &view);
    app.insert_resource(crate::sim::CurrentScene(scene))
        .add_systems(Startup, graph::draw_on_top)
        .add_plugins(editor::plugin(editor, save_to, selected, viewer_args));
    Ok(app.run().is_success())
}

/// Why no window can be opened here, if that can be told beforehand (no X display to connect to).
pub fn display_problem() -> Option<String> {
    let Some(display) = std::env::var_os("DISPLAY").filter(|d| !d.is_empty()) else {
        return Some("no display (DISPLAY is not set)".to_owned());
    };
    let display = display.to_string_lossy().into_owned();
    // Local displays ":N" or ":N.S" are served on /tmp/.X11-unix/XN.
    if let Some(rest) = display.strip_prefix(':') {
        let number = rest.split('.').next().unwrap_or("");
        let socket = format!("/tmp/.X11-unix/X{number}");
        if std::os::unix::net::UnixStream::connect(&socket).is_err() {
            return Some(format!("cannot connect to X display {display} ({socket})"));
        }
    }
    None
}
