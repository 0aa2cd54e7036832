//! G's two-finger gripper as physics: closing on an apple cuts its stem and holds it at the TCP
//! (the apple becomes a kinematic body that follows the fingers); opening makes it dynamic again
//! and lets it fall. Which apple is between the fingers is a physical fact of the simulation
//! (the bodies' true positions), not a perception result.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use super::Arm;
use crate::scene::ArmRole;
use crate::world::hand::{ByHand, InHand, cut_stem};
use crate::world::{Apple, Fallen, Falling, Harvest, Held, InBin, groups};

pub(crate) fn plugin(app: &mut App) {
    app.add_message::<GripperCommand>().add_message::<GripperEvent>();
}

/// An apple's centre must be this close to the TCP for the fingers to close on it, metres.
pub const GRASP_TOLERANCE_M: f32 = 0.025;

/// Ask an arm's gripper to close (grasp whatever apple is between the fingers) or open.
#[derive(Message, Clone, Copy, Debug, PartialEq, Eq)]
pub struct GripperCommand {
    pub role: ArmRole,
    pub close: bool,
}

/// What a gripper command did.
#[derive(Message, Clone, Debug, PartialEq, Eq)]
pub enum GripperEvent {
    /// The fingers closed on this apple (index in the scene); its stem is cut.
    Grasped { role: ArmRole, apple: usize },
    /// The fingers closed on nothing.
    Missed { role: ArmRole },
    /// The fingers opened and let this apple go.
    Released { role: ArmRole, apple: usize },
    /// The arm has no gripper (no TCP link of a gripper).
    NoGripper { role: ArmRole },
}

/// What an arm's gripper holds: the apple's body and its index in the scene.
#[derive(Component, Debug, Default)]
pub struct Gripper {
    pub holding: Option<(Entity, usize)>,
}

/// Held apples follow the TCP.
pub(super) fn carry_held_apples(arms: Query<(&Arm, &Gripper)>, mut apples: Query<(&Held, &mut Transform)>) {
    for (arm, gripper) in &arms {
        if let Some((entity, _)) = gripper.holding
            && let Ok((held, mut transform)) = apples.get_mut(entity)
        {
            transform.translation = arm.world_from_tcp.transform_point3(held.offset).as_vec3();
        }
    }
}

pub(super) fn operate_grippers(
    mut commands: Commands,
    mut requests: MessageReader<GripperCommand>,
    mut events: MessageWriter<GripperEvent>,
    mut arms: Query<(&Arm, Option<&mut Gripper>)>,
    apples: Query<(Entity, &Apple, &Transform), (Without<Held>, Without<InBin>, Without<InHand>)>,
    fallen: Query<(), With<Fallen>>,
    joints: Query<&ImpulseJoint>,
    mut harvest: ResMut<Harvest>,
) {
    for request in requests.read() {
        let Some((arm, gripper)) = arms.iter_mut().find(|(a, _)| a.role == request.role) else { continue };
        let Some(mut gripper) = gripper else {
            events.write(GripperEvent::NoGripper { role: request.role });
            continue;
        };
        if request.close {
            if gripper.holding.is_some() {
                continue;
            }
            let tcp = arm.world_from_tcp.translation.as_vec3();
            let mut candidates: Vec<(Entity, usize, f32)> = apples.iter().map(|(e, a, t)| (e, a.index, t.translation.distance(tcp))).filter(|c| c.2 < GRASP_TOLERANCE_M).collect();
            candidates.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.1.cmp(&b.1)));
            match candidates.first() {
                Some(&(entity, index, _)) => {
                    let (_, _, transform) = apples.get(entity).expect("a candidate apple");
                    let offset = arm.world_from_tcp.inverse().transform_point3(transform.translation.as_dvec3());
                    let stem_parent = joints.get(entity).map(|j| j.parent).unwrap_or(entity);
                    // An apple taken up from where it fell (or where a hand put it) is the
                    // gripper's now.
                    if fallen.contains(entity) {
                        harvest.fallen.retain(|(i, _)| *i != index);
                    }
                    commands.entity(entity).remove::<(Fallen, Falling, ByHand)>().insert((
                        cut_stem(stem_parent),
                        RigidBody::KinematicPositionBased,
                        CollisionGroups::new(groups::APPLE, groups::APPLE | groups::BIN | groups::GROUND),
                        Held { offset },
                    ));
                    gripper.holding = Some((entity, index));
                    events.write(GripperEvent::Grasped { role: request.role, apple: index });
                }
                None => {
                    events.write(GripperEvent::Missed { role: request.role });
                }
            }
        } else if let Some((entity, apple)) = gripper.holding.take() {
            commands.entity(entity).remove::<Held>().insert((RigidBody::Dynamic, Velocity::zero(), Falling { still_ticks: 0 }));
            events.write(GripperEvent::Released { role: request.role, apple });
        }
    }
}
