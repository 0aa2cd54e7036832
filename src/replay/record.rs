//! The recorder: after every fixed tick, both arms, the apples that moved, the leaves whose
//! swing changed, the tick's events and
//! a checksum of the state, appended to the run's [`Recorder`]. It runs only where a `Recorder`
//! resource was inserted, and only reads, so a recorded run is the run it records.

use std::collections::HashMap;

use bevy::prelude::*;

use super::{ArmRecord, BodyRecord, FNV_START, Header, LeafRecord, Recording, TickRecord, fnv1a};
use crate::world::foliage::LeafSwings;
use crate::robot::{Arm, Gripper};
use crate::sim::{EventLog, SimClock};
use crate::world::Apple;

/// The ticks recorded so far, and what the next tick is compared against.
#[derive(Resource, Debug)]
pub struct Recorder {
    header: Header,
    ticks: Vec<TickRecord>,
    /// Each apple's last recorded pose, as bits, to record only those that moved.
    last_pose: HashMap<usize, [u32; 7]>,
    /// Events of the log already recorded.
    events_seen: usize,
    /// A digest of every event so far (measured times left out), part of each tick's checksum.
    events_digest: u64,
    /// Where the platform was last recorded, metres along the row.
    platform_m: f64,
}

impl Recorder {
    pub fn new(header: Header) -> Self {
        Recorder { header, ticks: Vec::new(), last_pose: HashMap::new(), events_seen: 0, events_digest: FNV_START, platform_m: 0.0 }
    }

    pub fn recording(&self) -> Recording {
        Recording { header: self.header.clone(), ticks: self.ticks.clone() }
    }
}

/// Appends this tick's record. Runs last in the tick, after the clock has counted it.
pub fn record_tick(
    mut recorder: ResMut<Recorder>,
    clock: Res<SimClock>,
    log: Res<EventLog>,
    swings: Option<Res<LeafSwings>>,
    platform: Res<crate::world::platform::Platform>,
    arms: Query<(&Arm, Option<&Gripper>)>,
    apples: Query<(&Apple, &Transform)>,
) {
    let recorder = &mut *recorder;
    let mut hash = fnv1a(FNV_START, &clock.tick.to_le_bytes());
    let mut arm_records: Vec<ArmRecord> = arms
        .iter()
        .map(|(arm, gripper)| ArmRecord { role: arm.role.name().to_owned(), q: arm.q.clone(), holding: gripper.and_then(|g| g.holding.map(|(_, i)| i)) })
        .collect();
    arm_records.sort_by(|a, b| a.role.cmp(&b.role));
    for a in &arm_records {
        hash = fnv1a(hash, a.role.as_bytes());
        for q in &a.q {
            hash = fnv1a(hash, &q.to_bits().to_le_bytes());
        }
        hash = fnv1a(hash, &a.holding.map_or(u64::MAX, |i| i as u64).to_le_bytes());
    }
    let mut poses: Vec<(usize, [u32; 7], &Transform)> = apples
        .iter()
        .map(|(apple, t)| {
            let (p, r) = (t.translation, t.rotation);
            (apple.index, [p.x, p.y, p.z, r.x, r.y, r.z, r.w].map(f32::to_bits), t)
        })
        .collect();
    poses.sort_by_key(|(i, _, _)| *i);
    let mut bodies = Vec::new();
    for (index, bits, t) in poses {
        for b in bits {
            hash = fnv1a(hash, &b.to_le_bytes());
        }
        if recorder.last_pose.insert(index, bits) != Some(bits) {
            bodies.push(BodyRecord { apple: index, translation: t.translation.to_array(), rotation: t.rotation.to_array() });
        }
    }
    let mut leaves = Vec::new();
    if let Some(swings) = &swings {
        for &leaf in &swings.changed {
            let swing = swings.foliage.swing(leaf);
            for c in swing.to_array() {
                hash = fnv1a(hash, &c.to_bits().to_le_bytes());
            }
            leaves.push(LeafRecord { leaf, swing: swing.as_quat().to_array() });
        }
    }
    // Only a row's platform moves: a recording without one keeps its checksums.
    let platform_m = (platform.at_m != recorder.platform_m).then_some(platform.at_m);
    if let Some(at) = platform_m {
        recorder.platform_m = at;
        hash = fnv1a(hash, &at.to_bits().to_le_bytes());
    }
    let events: Vec<serde_json::Value> = log.0[recorder.events_seen..].iter().map(|e| serde_json::to_value(e).expect("events serialise")).collect();
    recorder.events_seen = log.0.len();
    for e in &events {
        recorder.events_digest = fnv1a(recorder.events_digest, super::comparable(e).to_string().as_bytes());
    }
    hash = fnv1a(hash, &recorder.events_digest.to_le_bytes());
    recorder.ticks.push(TickRecord { tick: clock.tick, arms: arm_records, bodies, leaves, platform_m, events, checksum: hash });
}
