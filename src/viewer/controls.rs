//! The control panel (egui): pause, one tick, speed ×¼ … ×16, restart (with a new seed or
//! strategy), a live readout, and the overlays' switches. Keys: Space pause, `.` one tick,
//! `+`/`-` speed, and G, T, F, K, W for the overlays.
//!
//! Speed only changes how many fixed ticks run per rendered frame: the ticks themselves are the
//! headless ones, so results do not depend on it.

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_egui::{EguiContexts, EguiPrimaryContextPass, egui};

use crate::sim::{EpisodeStatus, SimClock, SimSettings, Strategy};

/// `from_s`: simulated seconds to fast-forward through first; `overlays`: the ones shown at the
/// start, by name (None: the default set).
pub(super) fn plugin(from_s: f64, overlays: Option<Vec<String>>) -> impl Fn(&mut App) {
    move |app: &mut App| {
        let fast_forward_to = (from_s * app.world().resource::<SimSettings>().timestep_s.recip()).round() as u64;
        let shown = overlays.as_ref().map_or_else(Overlays::default, |names| {
            let on = |n: &str| names.iter().any(|m| m == n);
            Overlays { graph: on("graph"), trees: on("trees"), frusta: on("frusta"), contacts: on("contacts"), workspace: on("workspace") }
        });
        app.insert_resource(Controls { fast_forward_to, ..Controls::default() })
        .insert_resource(shown)
        .init_resource::<RateMeter>()
        .add_systems(Startup, let_fast_speeds_through)
        .add_systems(Update, (keys.run_if(not(bevy_egui::input::egui_wants_any_keyboard_input)), pace).chain())
        .add_systems(EguiPrimaryContextPass, panel);
    }
}

/// How the run is paced.
#[derive(Resource, Debug)]
pub(super) struct Controls {
    pub paused: bool,
    /// Run one tick, then pause.
    pub step: bool,
    /// Simulated seconds per real second.
    pub speed: f32,
    /// Seed and strategy to restart with.
    restart_seed: u64,
    restart_strategy: Strategy,
    restart_asked: bool,
    /// Run up to this tick as fast as the simulation goes, then at `speed` (`--from`).
    pub fast_forward_to: u64,
}

impl Default for Controls {
    fn default() -> Self {
        Self { paused: false, step: false, speed: 1.0, restart_seed: 0, restart_strategy: Strategy::Hpirc, restart_asked: false, fast_forward_to: 0 }
    }
}

/// Ticks one frame may carry while fast-forwarding (the window stays responsive).
const FAST_FORWARD_TICKS_PER_FRAME: u64 = 600;

/// Which overlays are drawn.
#[derive(Resource, Debug)]
pub struct Overlays {
    /// The graph (nodes, edges, C, the planned path).
    pub graph: bool,
    /// S's RRT trees and the path found.
    pub trees: bool,
    /// Both cameras' view frusta.
    pub frusta: bool,
    /// Ground-truth contacts, flashed where they happen.
    pub contacts: bool,
    /// G's workspace shell and HPIRC's sampling volume H.
    pub workspace: bool,
}

impl Default for Overlays {
    fn default() -> Self {
        Self { graph: true, trees: true, frusta: false, contacts: true, workspace: false }
    }
}

const SPEEDS: [f32; 7] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0];

/// Simulated time per real second, and frames per second, over the last second of wall time
/// (not `Time<Real>`, which the manual time update paces).
#[derive(Resource, Debug, Default)]
struct RateMeter {
    since: Option<(std::time::Instant, u64, u32)>,
    frames: u32,
    real_time_factor: f32,
    fps: f32,
}

/// A fast-forwarding frame carries [`FAST_FORWARD_TICKS_PER_FRAME`] ticks: far more than Bevy's
/// default cap on one frame's time.
fn let_fast_speeds_through(mut time: ResMut<Time<Virtual>>, mut controls: ResMut<Controls>, settings: Res<SimSettings>) {
    time.set_max_delta(settings.timestep() * (FAST_FORWARD_TICKS_PER_FRAME as u32 + 1));
    controls.restart_seed = settings.seed;
    controls.restart_strategy = settings.strategy;
}

fn keys(keys: Res<ButtonInput<KeyCode>>, mut controls: ResMut<Controls>, mut overlays: ResMut<Overlays>) {
    if keys.just_pressed(KeyCode::Space) {
        controls.paused = !controls.paused;
    }
    if keys.just_pressed(KeyCode::Period) {
        controls.paused = true;
        controls.step = true;
    }
    let at = SPEEDS.iter().position(|&s| s >= controls.speed).unwrap_or(2);
    if keys.just_pressed(KeyCode::Equal) || keys.just_pressed(KeyCode::NumpadAdd) {
        controls.speed = SPEEDS[(at + 1).min(SPEEDS.len() - 1)];
    }
    if keys.just_pressed(KeyCode::Minus) || keys.just_pressed(KeyCode::NumpadSubtract) {
        controls.speed = SPEEDS[at.saturating_sub(1)];
    }
    let o = &mut *overlays;
    for (key, flag) in [(KeyCode::KeyG, &mut o.graph), (KeyCode::KeyT, &mut o.trees), (KeyCode::KeyF, &mut o.frusta), (KeyCode::KeyK, &mut o.contacts), (KeyCode::KeyW, &mut o.workspace)] {
        if keys.just_pressed(key) {
            *flag = !*flag;
        }
    }
}

/// Sets how much simulated time the next frame carries: while fast-forwarding, many ticks; none
/// when paused, one tick for a step, else the speed's share of a 60 Hz frame.
fn pace(mut controls: ResMut<Controls>, settings: Res<SimSettings>, mut strategy: ResMut<TimeUpdateStrategy>, clock: Res<SimClock>, mut meter: ResMut<RateMeter>) {
    let tick = settings.timestep();
    let per_frame = if clock.tick < controls.fast_forward_to {
        tick * (controls.fast_forward_to - clock.tick).min(FAST_FORWARD_TICKS_PER_FRAME) as u32
    } else if controls.step {
        controls.step = false;
        tick
    } else if controls.paused {
        Duration::ZERO
    } else if controls.speed >= 1.0 {
        // Whole ticks, so a frame at ×1 carries exactly one.
        tick * controls.speed as u32
    } else {
        tick / (1.0 / controls.speed) as u32
    };
    *strategy = TimeUpdateStrategy::ManualDuration(per_frame);
    meter.frames += 1;
    match meter.since {
        Some((at, tick_then, frames_then)) if at.elapsed().as_secs_f32() >= 1.0 => {
            let dt = at.elapsed().as_secs_f32();
            meter.real_time_factor = (clock.tick - tick_then) as f32 * settings.timestep_s as f32 / dt;
            meter.fps = (meter.frames - frames_then) as f32 / dt;
            meter.since = Some((std::time::Instant::now(), clock.tick, meter.frames));
        }
        Some(_) => {}
        None => meter.since = Some((std::time::Instant::now(), clock.tick, meter.frames)),
    }
}

#[allow(clippy::too_many_arguments)]
fn panel(
    mut contexts: EguiContexts,
    mut controls: ResMut<Controls>,
    mut overlays: ResMut<Overlays>,
    meter: Res<RateMeter>,
    readout: (Res<SimClock>, Res<SimSettings>, Res<EpisodeStatus>, Res<crate::audit::GroundTruth>),
    states: (Res<State<crate::fsm::HarvestState>>, Res<State<crate::fsm::SearchState>>),
    graph: Res<crate::sim::Graph>,
    harvest: Res<crate::world::Harvest>,
    hand: Res<super::sandbox::Hand>,
    mut exit: MessageWriter<AppExit>,
) -> Result {
    let (clock, settings, status, truth) = readout;
    let ctx = contexts.ctx_mut()?;
    egui::Window::new("Run").anchor(egui::Align2::LEFT_BOTTOM, [8.0, -8.0]).resizable(false).show(ctx, |ui| {
        ui.horizontal(|ui| {
            if ui.button(if controls.paused { "▶ play" } else { "⏸ pause" }).clicked() {
                controls.paused = !controls.paused;
            }
            if ui.button("one tick").clicked() {
                controls.paused = true;
                controls.step = true;
            }
        });
        ui.horizontal(|ui| {
            ui.label("speed");
            for s in SPEEDS {
                let label = if s < 1.0 { format!("×{}", if s == 0.25 { "¼" } else { "½" }) } else { format!("×{s}") };
                if ui.selectable_label(controls.speed == s, label).clicked() {
                    controls.speed = s;
                }
            }
        });
        ui.horizontal(|ui| {
            ui.label("restart with seed");
            ui.add(egui::DragValue::new(&mut controls.restart_seed));
            egui::ComboBox::from_id_salt("strategy").selected_text(controls.restart_strategy.name()).show_ui(ui, |ui| {
                for s in Strategy::ALL {
                    ui.selectable_value(&mut controls.restart_strategy, s, s.name());
                }
            });
            if ui.button("restart").clicked() {
                controls.restart_asked = true;
            }
        });
        ui.separator();
        // The truth, shown to the person watching; nothing plans on it.
        let in_reach = truth.apples.iter().filter(|a| a.in_reach).count();
        ui.label(format!("G {}   S {}   {}", states.0.get().name(), states.1.get().name(), status.outcome.map_or("running", |o| o.name())));
        ui.label(format!(
            "picked {} of {} in reach | detected {} red, {} blue",
            harvest.picked.len(),
            in_reach,
            graph.apples(crate::graph::AppleNode::Red).len(),
            graph.apples(crate::graph::AppleNode::Blue).len()
        ));
        ui.label(format!("t = {:.2} s (tick {}) | {:.1}× real time | {:.1} fps", clock.seconds(&settings), clock.tick, meter.real_time_factor, meter.fps));
        ui.separator();
        ui.checkbox(&mut overlays.graph, "graph (G)");
        ui.checkbox(&mut overlays.trees, "S's RRT trees (T)");
        ui.checkbox(&mut overlays.frusta, "camera frusta (F)");
        ui.checkbox(&mut overlays.contacts, "contacts (K)");
        ui.checkbox(&mut overlays.workspace, "G's workspace and H (W)");
        ui.separator();
        ui.small("Click an apple or a node to inspect it. Ctrl + drag an apple to carry and throw it; Ctrl + right-click knocks it off. Ctrl + drag a branch to push it aside.");
        if let Some(message) = &hand.message {
            ui.colored_label(egui::Color32::from_rgb(255, 140, 60), message);
        }
    });
    if std::mem::take(&mut controls.restart_asked) {
        match restart(controls.restart_seed, controls.restart_strategy) {
            Ok(()) => {
                exit.write(AppExit::Success);
            }
            Err(e) => error!("cannot restart: {e}"),
        }
    }
    Ok(())
}

/// A fresh run is a fresh process: this one's command line with the seed and strategy replaced.
fn restart(seed: u64, strategy: Strategy) -> std::io::Result<()> {
    let mut args: Vec<String> = Vec::new();
    let mut given = std::env::args().skip(1);
    while let Some(arg) = given.next() {
        match arg.as_str() {
            "--seed" | "--strategy" => {
                given.next();
            }
            _ if arg.starts_with("--seed=") || arg.starts_with("--strategy=") => {}
            _ => args.push(arg),
        }
    }
    if !matches!(args.first().map(String::as_str), Some("view" | "run")) {
        args.insert(0, "view".to_owned());
    }
    args.extend(["--seed".to_owned(), seed.to_string(), "--strategy".to_owned(), strategy.name().to_owned()]);
    std::process::Command::new(std::env::current_exe()?).args(args).spawn().map(|_| ())
}
