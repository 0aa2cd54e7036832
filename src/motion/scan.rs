//! The predetermined scan poses of an arm's camera (the paper's SIMPLESCAN), and the joint
//! configurations that reach them. Pure: no Bevy.

use glam::{DAffine3, DMat3, DQuat, DVec3};

use crate::robot::kinematics::{ArmKinematics, IkError};
use crate::scene::ScanSpec;

/// An optical frame at `position` looking along `forward`, image "down" as close to world −Z as
/// the view allows (x right, y down, z forward).
pub fn look_pose(position: DVec3, forward: DVec3) -> DAffine3 {
    let z = forward.normalize();
    let down = DVec3::NEG_Z;
    let y = (down - z * z.dot(down)).try_normalize().unwrap_or_else(|| z.any_orthonormal_vector());
    let x = y.cross(z);
    DAffine3::from_mat3_translation(DMat3::from_cols(x, y, z), position)
}

/// The scan's camera poses in the world, row by row (back and forth, so that consecutive poses
/// stay near), step by step, each step's pitches in order.
pub fn camera_poses(scan: &ScanSpec, world_from_base: &DAffine3) -> Vec<DAffine3> {
    let look = world_from_base.transform_vector3(scan.look).normalize();
    let side = look.cross(DVec3::Z).try_normalize().unwrap_or(DVec3::X);
    let mut poses = Vec::new();
    let steps = (0..scan.rows).flat_map(|row| (0..scan.steps).map(move |i| (row, if row % 2 == 0 { i } else { scan.steps - 1 - i })));
    for (row, i) in steps {
        let position = world_from_base.transform_point3(scan.start + scan.step * i as f64 + scan.row_step * row as f64);
        for pitch in &scan.pitches_deg {
            // Turning about the look direction's right-hand side by +pitch raises the view.
            let forward = DQuat::from_axis_angle(side, pitch.to_radians()) * look;
            poses.push(look_pose(position, forward));
        }
    }
    poses
}

/// Joint configurations putting the camera at each pose, each solved nearest the previous one
/// (starting from `q0`), so that consecutive scan moves stay short.
pub fn joint_targets(camera: &ArmKinematics, world_from_base: &DAffine3, poses: &[DAffine3], q0: &[f64]) -> Vec<Result<Vec<f64>, IkError>> {
    let base_from_world = world_from_base.inverse();
    let mut q = q0.to_vec();
    poses
        .iter()
        .map(|pose| {
            let solved = camera.solve_nearest(&(base_from_world * *pose), &q);
            if let Ok(next) = &solved {
                q.clone_from(next);
            }
            solved
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_pose_is_a_right_handed_optical_frame() {
        let pose = look_pose(DVec3::new(1.0, 2.0, 3.0), DVec3::new(0.0, 1.0, -0.2));
        let m = pose.matrix3;
        assert!((m.determinant() - 1.0).abs() < 1e-12);
        assert!(m.y_axis.z < 0.0, "image down is world down");
        assert!((m.z_axis - DVec3::new(0.0, 1.0, -0.2).normalize()).length() < 1e-12);
    }

    #[test]
    fn pitches_raise_and_lower_the_view() {
        let scan = ScanSpec::default_for(crate::scene::ArmRole::Grasp);
        let poses = camera_poses(&scan, &DAffine3::IDENTITY);
        assert_eq!(poses.len(), (scan.rows * scan.steps) as usize * scan.pitches_deg.len());
        let (down, level, up) = (poses[0].matrix3.z_axis.z, poses[1].matrix3.z_axis.z, poses[2].matrix3.z_axis.z);
        assert!(down < level && level < up, "{down} {level} {up}");
        assert!((poses[3].translation - poses[0].translation - scan.step).length() < 1e-12);
    }
}
