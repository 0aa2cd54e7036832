//! Heads-up text: scene, simulated time, strategy, both arms' states, and the mouse controls.
//! Drawn with egui, the viewer's one UI stack (no `bevy_ui` and its second text stack).

use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPrimaryContextPass, egui};

use crate::sim::{CurrentScene, EpisodeStatus, SimClock, SimSettings};

pub(super) fn plugin(app: &mut App) {
    app.add_systems(EguiPrimaryContextPass, update_hud);
}

/// The heads-up text's look and place, top left: the run's HUD and the replay's timeline.
pub(super) fn show_hud(ctx: &egui::Context, id: &str, text: &str) {
    egui::Area::new(egui::Id::new(id)).anchor(egui::Align2::LEFT_TOP, [12.0, 10.0]).interactable(false).show(ctx, |ui| {
        ui.label(egui::RichText::new(text).size(15.0).color(egui::Color32::from_rgb(13, 13, 20)));
    });
}

fn update_hud(
    mut contexts: EguiContexts,
    scene: Res<CurrentScene>,
    clock: Res<SimClock>,
    settings: Res<SimSettings>,
    status: Res<EpisodeStatus>,
    states: (Res<State<crate::fsm::HarvestState>>, Res<State<crate::fsm::SearchState>>),
    graph: Res<crate::sim::Graph>,
    harvest: Res<crate::world::Harvest>,
    platform: Option<Res<crate::world::platform::Platform>>,
) -> Result {
    let scene = &scene.0;
    let name = if scene.spec.name.is_empty() { scene.path.display().to_string() } else { scene.spec.name.clone() };
    let outcome = status.outcome.map_or("running", |o| o.name());
    let row = match (&scene.spec.row, platform) {
        (Some(_), Some(p)) => format!(" | bay {} of {}, platform at {:.2} m", p.stop + 1, p.stops.len(), p.at_m),
        _ => String::new(),
    };
    let line = format!(
        "{name}\n{} apples | strategy {} | seed {}{row}\nt = {:.2} s (tick {}) | G {} | S {} | {outcome}\ngraph: {} red, {} blue apple nodes | {} picked\nleft-drag orbit | right-drag pan | wheel zoom | 1/2 G's/S's camera, R reset",
        scene.geometry.apples.len(),
        settings.strategy.name(),
        settings.seed,
        clock.seconds(&settings),
        clock.tick,
        states.0.get().name(),
        states.1.get().name(),
        graph.apples(crate::graph::AppleNode::Red).len(),
        graph.apples(crate::graph::AppleNode::Blue).len(),
        harvest.picked.len(),
    );
    show_hud(contexts.ctx_mut()?, "hud", &line);
    Ok(())
}
