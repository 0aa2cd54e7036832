//! Heads-up text: scene, simulated time, strategy, both arms' states, and the mouse controls.

use bevy::prelude::*;

use crate::sim::{CurrentScene, EpisodeStatus, SimClock, SimSettings};

pub(super) fn plugin(app: &mut App) {
    app.add_systems(Startup, spawn_hud).add_systems(Update, update_hud);
}

#[derive(Component)]
struct HudText;

fn spawn_hud(mut commands: Commands) {
    commands.spawn((HudText, hud_text()));
}

/// The heads-up text's look and place, top left: the run's HUD and the replay's timeline.
pub(super) fn hud_text() -> impl Bundle {
    (
        Text::new(""),
        TextFont { font_size: FontSize::Px(16.0), ..default() },
        TextColor(Color::srgb(0.05, 0.05, 0.08)),
        Node { position_type: PositionType::Absolute, top: px(10), left: px(12), ..default() },
    )
}

fn update_hud(
    scene: Res<CurrentScene>,
    clock: Res<SimClock>,
    settings: Res<SimSettings>,
    status: Res<EpisodeStatus>,
    states: (Res<State<crate::fsm::HarvestState>>, Res<State<crate::fsm::SearchState>>),
    graph: Res<crate::sim::Graph>,
    harvest: Res<crate::world::Harvest>,
    mut text: Query<&mut Text, With<HudText>>,
) {
    let scene = &scene.0;
    let name = if scene.spec.name.is_empty() { scene.path.display().to_string() } else { scene.spec.name.clone() };
    let outcome = status.outcome.map_or("running", |o| o.name());
    let line = format!(
        "{name}\n{} apples | strategy {} | seed {}\nt = {:.2} s (tick {}) | G {} | S {} | {outcome}\ngraph: {} red, {} blue apple nodes | {} picked\nleft-drag orbit | right-drag pan | wheel zoom | 1/2 G's/S's camera, R reset",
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
    for mut t in &mut text {
        if t.0 != line {
            t.0.clone_from(&line);
        }
    }
}
