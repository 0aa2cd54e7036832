//! Grasp geometry: the pre-grasp pose in front of an apple, from which G moves straight in.
//! Pure: no Bevy. Used by planning (on detected apples) and by the ground truth (on real ones).

use glam::{DAffine3, DMat3, DVec3};

use super::scan::look_pose;
use crate::robot::kinematics::ArmKinematics;
use crate::scene::PREGRASP_STANDOFF_M;


/// The TCP pose [`PREGRASP_STANDOFF_M`] short of an apple's surface on the horizontal line from
/// the arm's base, gripper pointing at the apple, rolled by `roll_quarters` × 90° about its axis.
pub fn pregrasp_pose(world_from_base: &DAffine3, center: DVec3, radius: f64, roll_quarters: u32) -> Option<DAffine3> {
    let approach = (center - world_from_base.translation).with_z(0.0).try_normalize()?;
    let position = center - approach * (radius + PREGRASP_STANDOFF_M);
    let frame = look_pose(position, approach);
    let roll = DMat3::from_rotation_z(roll_quarters as f64 * std::f64::consts::FRAC_PI_2);
    Some(DAffine3::from_mat3_translation(frame.matrix3 * roll, position))
}

/// The first roll (0, 90°, 180°, 270°) at which IK reaches both the pre-grasp pose and the grasp
/// (the TCP at the apple's centre, turned the same way), with the joints at the pre-grasp pose
/// (nearest `near`); `None` if no roll does. An apple is in G's reach when this finds one.
pub fn reachable_grasp(tcp: &ArmKinematics, world_from_base: &DAffine3, center: DVec3, radius: f64, near: &[f64]) -> Option<(DAffine3, Vec<f64>)> {
    let base_from_world = world_from_base.inverse();
    (0..4).find_map(|k| {
        let pose = pregrasp_pose(world_from_base, center, radius, k)?;
        let q = tcp.solve_nearest(&(base_from_world * pose), near).ok()?;
        let grasp = DAffine3 { translation: center, ..pose };
        tcp.solve_nearest(&(base_from_world * grasp), &q).ok().map(|_| (pose, q))
    })
}
