//! The platform a row's scene drives along: it carries both arms' bases, their pedestals and
//! the bin (with the apples in it). Where it stands is the [`Platform`] resource; the state
//! machine's DRIVE moves it, and [`carry`] puts what it carries there in the same tick.
//! A scene without a row has a platform too, with the one stop 0, that never moves.

use bevy::prelude::*;
use glam::{DAffine3, DVec3};

use super::InBin;
use crate::robot::Arm;
use crate::scene::{BinSpec, SceneSpec};
use crate::sim::{CurrentScene, SimSystems};

pub(crate) fn plugin(app: &mut App) {
    app.add_systems(FixedUpdate, carry.in_set(SimSystems::Act).before(crate::robot::step_arm_motion));
}

/// Where the platform is and where it goes.
#[derive(Resource, Clone, Debug)]
pub struct Platform {
    /// Its stops, metres along +X (the first is 0: where the scene puts the arms and the bin).
    pub stops: Vec<f64>,
    /// The stop it is at, or driving to.
    pub stop: usize,
    /// Where it is now, metres along +X.
    pub at_m: f64,
    /// Where what it carries was last put.
    placed_m: f64,
    pub speed_m_s: f64,
    /// The tick G began work at each stop it reached, in order (the first at tick 0).
    pub arrivals: Vec<u64>,
    /// How the harvest at each stop it left (and at the last) ended, in order.
    pub outcomes: Vec<crate::metrics::Outcome>,
}

impl Platform {
    pub fn of_scene(spec: &SceneSpec) -> Self {
        let stops = spec.platform_stops();
        let speed_m_s = spec.row.as_ref().map_or(0.0, |r| r.drive_speed_m_s);
        Platform { at_m: stops[0], placed_m: stops[0], stops, stop: 0, speed_m_s, arrivals: vec![0], outcomes: Vec::new() }
    }

    /// The platform's move from where the scene puts what it carries.
    pub fn offset(&self) -> DVec3 {
        DVec3::X * self.at_m
    }

    /// An arm's base frame in the world, carried: `written` is the scene's (at offset 0).
    pub fn carried(&self, written: &DAffine3) -> DAffine3 {
        crate::scene::layout::carried_base(self.at_m, written)
    }

    /// The bin where the platform has carried it.
    pub fn bin(&self, bin: &BinSpec) -> BinSpec {
        BinSpec { position: bin.position + self.offset(), home: bin.home + self.offset(), ..bin.clone() }
    }

    /// The stop after the current one, if any.
    pub fn next_stop(&self) -> Option<f64> {
        self.stops.get(self.stop + 1).copied()
    }

    /// Sets off for the next stop. Returns its index.
    pub fn depart(&mut self) -> Option<usize> {
        self.next_stop()?;
        self.stop += 1;
        Some(self.stop)
    }

    /// One tick of driving towards the current stop at the platform's speed; true once there.
    pub fn drive(&mut self, dt: f64) -> bool {
        let goal = self.stops[self.stop];
        let step = self.speed_m_s * dt;
        self.at_m = if (goal - self.at_m).abs() <= step { goal } else { self.at_m + step * (goal - self.at_m).signum() };
        self.at_m == goal
    }

    /// Whether what the platform carries must be put where it is now.
    fn moved(&self) -> bool {
        self.at_m != self.placed_m
    }
}

/// Where a carried part stands at platform offset 0 (as the scene puts it).
#[derive(Component, Debug)]
pub struct OnPlatform {
    pub rest: Vec3,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_platform_drives_at_its_speed_and_stops_exactly_at_each_stop() {
        let mut p = Platform { stops: vec![0.0, 1.0], stop: 0, at_m: 0.0, placed_m: 0.0, speed_m_s: 0.5, arrivals: vec![0], outcomes: Vec::new() };
        assert_eq!(p.next_stop(), Some(1.0));
        assert_eq!(p.depart(), Some(1));
        let ticks = (1..).find(|_| p.drive(0.125)).unwrap();
        assert_eq!((ticks, p.at_m), (16, 1.0));
        assert_eq!((p.next_stop(), p.depart()), (None, None));
        let bin = p.bin(&BinSpec::default());
        assert_eq!(bin.position - BinSpec::default().position, DVec3::X);
        assert_eq!(p.carried(&DAffine3::IDENTITY).translation, DVec3::X);
    }
}

/// Puts the arms' bases, the pedestals, the bin and the apples in it where the platform is,
/// in the tick it moved (the apples by the same shift as the bin, so they lie still in it).
fn carry(
    mut platform: ResMut<Platform>,
    scene: Res<CurrentScene>,
    mut arms: Query<&mut Arm>,
    mut parts: Query<(&OnPlatform, &mut Transform), Without<InBin>>,
    mut in_bin: Query<&mut Transform, (With<InBin>, Without<OnPlatform>)>,
) {
    if !platform.moved() {
        return;
    }
    let shift = (platform.at_m - platform.placed_m) as f32;
    platform.placed_m = platform.at_m;
    for mut arm in &mut arms {
        let written = scene.0.spec.arms[arm.index].world_from_base();
        arm.world_from_base = platform.carried(&written);
        arm.update_poses();
    }
    for (on, mut transform) in &mut parts {
        transform.translation = on.rest + Vec3::X * platform.at_m as f32;
    }
    for mut transform in &mut in_bin {
        transform.translation.x += shift;
    }
}
