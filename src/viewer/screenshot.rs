//! `--screenshot PATH --frames N`: render N frames, save the window as PNG, exit.

use std::path::PathBuf;

use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};

/// Gives up if no image arrived this many frames after asking for it.
const CAPTURE_TIMEOUT_FRAMES: u32 = 600;

#[derive(Resource, Debug)]
struct ScreenshotPlan {
    path: PathBuf,
    frames: u32,
    rendered: u32,
    requested_at: Option<u32>,
}

/// Set by the capture observer: Ok once saved, Err with the reason.
#[derive(Resource, Debug, Default)]
struct ScreenshotResult(Option<Result<(), String>>);

pub(super) fn plugin(path: PathBuf, frames: u32) -> impl Fn(&mut App) {
    move |app: &mut App| {
        app.insert_resource(ScreenshotPlan { path: path.clone(), frames: frames.max(1), rendered: 0, requested_at: None })
            .init_resource::<ScreenshotResult>()
            .add_systems(Last, drive_screenshot);
    }
}

fn drive_screenshot(
    mut commands: Commands,
    mut plan: ResMut<ScreenshotPlan>,
    result: Res<ScreenshotResult>,
    mut exit: MessageWriter<AppExit>,
) {
    plan.rendered += 1;
    match &result.0 {
        Some(Ok(())) => {
            info!("screenshot saved to {}", plan.path.display());
            exit.write(AppExit::Success);
            return;
        }
        Some(Err(e)) => {
            error!("screenshot failed: {e}");
            exit.write(AppExit::error());
            return;
        }
        None => {}
    }
    match plan.requested_at {
        None if plan.rendered >= plan.frames => {
            plan.requested_at = Some(plan.rendered);
            let path = plan.path.clone();
            commands.spawn(Screenshot::primary_window()).observe(
                move |captured: On<ScreenshotCaptured>, mut result: ResMut<ScreenshotResult>| {
                    let saved = captured
                        .image
                        .clone()
                        .try_into_dynamic()
                        .map_err(|e| format!("unreadable window format: {e}"))
                        .and_then(|img| img.to_rgb8().save(&path).map_err(|e| format!("{}: {e}", path.display())));
                    result.0 = Some(saved);
                },
            );
        }
        Some(at) if plan.rendered > at + CAPTURE_TIMEOUT_FRAMES => {
            error!("no screenshot image arrived within {CAPTURE_TIMEOUT_FRAMES} frames");
            exit.write(AppExit::error());
        }
        _ => {}
    }
}
