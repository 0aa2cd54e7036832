//! Overlays beyond the graph: both cameras' view frusta, ground-truth contacts flashed where
//! they happen, and G's workspace shell with HPIRC's sampling volume H. Each is switched in the
//! control panel ([`Overlays`]).

use bevy::prelude::*;
use glam::DVec3;

use super::controls::Overlays;
use crate::fsm::SearchArm;
use crate::planning::hpirc::GraspShell;
use crate::robot::{Arm, ArmLink};
use crate::scene::ArmRole;
use crate::sensing::camera::Intrinsics;
use crate::sim::{CurrentScene, Event, EventLog, SimClock, SimSettings};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<Flashes>().add_systems(
        Update,
        (
            draw_frusta.run_if(|o: Res<Overlays>| o.frusta),
            (collect_contacts, draw_contacts.run_if(|o: Res<Overlays>| o.contacts)).chain(),
            draw_workspace.run_if(|o: Res<Overlays>| o.workspace),
        ),
    );
}

/// How far the frusta are drawn, metres.
const FRUSTUM_DEPTH_M: f32 = 0.6;
/// How long a contact stays lit, simulated seconds.
pub(super) const FLASH_S: f64 = 1.0;

fn draw_frusta(arms: Query<&Arm>, scene: Res<CurrentScene>, mut gizmos: Gizmos) {
    for arm in &arms {
        let Some(spec) = scene.0.spec.arms.iter().find(|a| a.role == arm.role) else { continue };
        let k = Intrinsics::from_spec(&spec.camera);
        // The image corners' rays at the drawn depth (optical frame: x right, y down, z ahead).
        let corner = |u: f64, v: f64| {
            let ray = DVec3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0) * FRUSTUM_DEPTH_M as f64;
            arm.world_from_camera.transform_point3(ray).as_vec3()
        };
        let (w, h) = (k.width as f64, k.height as f64);
        let corners = [corner(0.0, 0.0), corner(w, 0.0), corner(w, h), corner(0.0, h)];
        let eye = arm.world_from_camera.translation.as_vec3();
        let colour = if arm.role == ArmRole::Grasp { Color::srgb(1.0, 0.3, 0.3) } else { Color::srgb(0.3, 0.5, 1.0) };
        for (i, c) in corners.iter().enumerate() {
            gizmos.line(eye, *c, colour);
            gizmos.line(*c, corners[(i + 1) % 4], colour);
        }
    }
}

/// Contacts that began lately: where (the contact point; against the other arm, the link's
/// position then) and when.
#[derive(Resource, Default)]
struct Flashes {
    seen: usize,
    lit: Vec<(Vec3, f64, bool)>,
}

fn collect_contacts(log: Res<EventLog>, mut flashes: ResMut<Flashes>, clock: Res<SimClock>, settings: Res<SimSettings>, arms: Query<&Arm>, links: Query<(&ArmLink, &Transform)>) {
    let now = clock.seconds(&settings);
    let start = flashes.seen.min(log.0.len());
    for e in &log.0[start..] {
        let Event::Contact { arm, link, with, point, .. } = &e.event else { continue };
        if *with == "pedestal" {
            continue;
        }
        // Where it touched; against the other arm, at the link.
        let at = point.map(Vec3::from_array).or_else(|| links.iter().find(|(l, _)| arms.get(l.arm).is_ok_and(|a| a.role.name() == *arm && a.model.links[l.link].name == *link)).map(|(_, t)| t.translation));
        if let Some(at) = at {
            flashes.lit.push((at, e.tick as f64 * settings.timestep_s, *with == "wood"));
        }
    }
    flashes.seen = log.0.len();
    flashes.lit.retain(|(_, t, _)| now - t < FLASH_S);
}

/// Wood contacts red, others (leaves, apples, the other arm) orange, fading out.
fn draw_contacts(flashes: Res<Flashes>, clock: Res<SimClock>, settings: Res<SimSettings>, mut gizmos: Gizmos) {
    let now = clock.seconds(&settings);
    for (at, t, wood) in &flashes.lit {
        flash(&mut gizmos, *at, ((now - t) / FLASH_S) as f32, *wood);
    }
}

/// One contact's flash at `at`, `age` of the way through its [`FLASH_S`]: a sphere growing as it
/// fades, red for wood, orange for the rest.
pub(super) fn flash(gizmos: &mut Gizmos, at: Vec3, age: f32, wood: bool) {
    let fade = (1.0 - age).clamp(0.0, 1.0);
    let colour = if wood { Color::srgba(1.0, 0.0, 0.0, fade) } else { Color::srgba(1.0, 0.6, 0.0, fade) };
    gizmos.sphere(Isometry3d::from_translation(at), 0.06 + 0.04 * (1.0 - fade), colour);
}

/// G's workspace shell (two spheres about its shoulder) and, while S works on an apple, the box
/// H its trees sample.
fn draw_workspace(arms: Query<&Arm>, search: Res<SearchArm>, mut shell: Local<Option<GraspShell>>, mut gizmos: Gizmos) {
    if shell.is_none() {
        *shell = arms.iter().find(|a| a.role == ArmRole::Grasp).map(|g| GraspShell::of_chain(&g.tcp.chain, &g.world_from_base));
    }
    if let Some(s) = *shell {
        let center = Isometry3d::from_translation(s.center.as_vec3());
        gizmos.sphere(center, s.r_min as f32, Color::srgba(1.0, 0.9, 0.2, 0.35));
        gizmos.sphere(center, s.r_max as f32, Color::srgba(1.0, 0.9, 0.2, 0.6));
    }
    if let Some(h) = search.problem.as_ref().and_then(|p| p.bounds_h) {
        let (min, max) = (h.min.as_vec3(), h.max.as_vec3());
        gizmos.cube(Transform::from_translation((min + max) / 2.0).with_scale(max - min), Color::srgb(0.8, 0.3, 1.0));
    }
}
