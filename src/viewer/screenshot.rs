//! `--screenshot PATH --frames N`: render N frames, save the window as PNG, exit; and log the
//! frame rate after the first frames.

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
    /// When the frame after the warm-up began, to report the frame rate.
    warm_since: Option<std::time::Instant>,
}

/// Frames left out of the frame rate: the first ones compile shaders and load assets.
const WARM_UP_FRAMES: u32 = 10;

/// Set by the capture observer: Ok once saved, Err with the reason.
#[derive(Resource, Debug, Default)]
struct ScreenshotResult(Option<Result<(), String>>);

pub(super) fn plugin(path: PathBuf, frames: u32) -> impl Fn(&mut App) {
    move |app: &mut App| {
        app.insert_resource(ScreenshotPlan { path: path.clone(), frames: frames.max(1), rendered: 0, requested_at: None, warm_since: None })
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
    if plan.rendered == WARM_UP_FRAMES {
        plan.warm_since = Some(std::time::Instant::now());
    }
    match plan.requested_at {
        None if plan.rendered >= plan.frames => {
            plan.requested_at = Some(plan.rendered);
            if let Some(since) = plan.warm_since {
                let frames = plan.rendered - WARM_UP_FRAMES;
                info!("{:.1} frames per second over frames {WARM_UP_FRAMES}..{}", frames as f64 / since.elapsed().as_secs_f64(), plan.rendered);
            }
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
