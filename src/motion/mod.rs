//! Arm motion: joint-space moves with a synchronised trapezoidal speed profile, and straight-line
//! Cartesian moves of the TCP interpolated through IK, executed step by step. Pure: no Bevy; the
//! robot plugin calls [`Motion::step`] once per fixed tick.

pub mod grasp;
pub mod scan;

use glam::{DAffine3, DQuat};

use crate::robot::kinematics::{ArmKinematics, IkError};

/// Speed and acceleration limits of one arm's moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionLimits {
    /// Fraction of each joint's URDF speed limit a move may use (0..=1).
    pub speed_fraction: f64,
    /// Joint acceleration, rad/s².
    pub joint_acceleration: f64,
    /// TCP speed of Cartesian moves, m/s.
    pub linear_speed: f64,
    /// TCP acceleration of Cartesian moves, m/s².
    pub linear_acceleration: f64,
    /// TCP turning speed of Cartesian moves, rad/s.
    pub angular_speed: f64,
}

impl From<&crate::scene::MotionSpec> for MotionLimits {
    fn from(m: &crate::scene::MotionSpec) -> Self {
        Self {
            speed_fraction: m.speed_fraction,
            joint_acceleration: m.joint_acceleration,
            linear_speed: m.linear_speed,
            linear_acceleration: m.linear_acceleration,
            angular_speed: m.angular_speed,
        }
    }
}

/// Why a move stopped short.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MoveError {
    #[error("the target has {got} joint values, the arm has {expected} joints")]
    WrongJointCount { expected: usize, got: usize },
    #[error("joint {joint} target {value:.4} is outside its limits [{lower:.4}, {upper:.4}]")]
    JointLimit { joint: String, value: f64, lower: f64, upper: f64 },
    #[error("IK failed {progress:.0}% along the Cartesian path: {source}")]
    Ik { progress: f64, source: IkError },
    #[error("the Cartesian path needs joint {joint} to move at {required:.2} rad/s, over its limit {limit:.2} rad/s")]
    JointSpeed { joint: String, required: f64, limit: f64 },
}

/// A normalised trapezoidal profile: s goes from 0 to 1 with |ṡ| ≤ v and |s̈| ≤ a.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    accel: f64,
    t_accel: f64,
    t_total: f64,
}

impl Profile {
    pub fn new(v: f64, a: f64) -> Self {
        if !(v.is_finite() && a.is_finite()) || v <= 0.0 || a <= 0.0 {
            return Self { accel: 0.0, t_accel: 0.0, t_total: 0.0 };
        }
        if v * v / a >= 1.0 {
            let t_accel = (1.0 / a).sqrt();
            Self { accel: a, t_accel, t_total: 2.0 * t_accel }
        } else {
            Self { accel: a, t_accel: v / a, t_total: 1.0 / v + v / a }
        }
    }

    pub fn duration(&self) -> f64 {
        self.t_total
    }

    /// Progress at time `t`, in [0, 1].
    pub fn at(&self, t: f64) -> f64 {
        if t >= self.t_total || self.t_total == 0.0 {
            return 1.0;
        }
        let (a, ta, tt) = (self.accel, self.t_accel, self.t_total);
        let peak = a * ta;
        let s = if t < ta {
            0.5 * a * t * t
        } else if t < tt - ta {
            0.5 * a * ta * ta + peak * (t - ta)
        } else {
            let r = tt - t;
            1.0 - 0.5 * a * r * r
        };
        s.clamp(0.0, 1.0)
    }
}

#[derive(Clone, Debug)]
enum Active {
    Joints { start: Vec<f64>, goal: Vec<f64>, profile: Profile, t: f64 },
    Cartesian { start: DAffine3, goal: DAffine3, profile: Profile, t: f64 },
}

/// What a move is doing.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum MoveStatus {
    #[default]
    Idle,
    Moving,
    Done,
    Failed(MoveError),
}

/// One arm's move in progress.
#[derive(Clone, Debug, Default)]
pub struct Motion {
    active: Option<Active>,
    pub status: MoveStatus,
}

impl Motion {
    /// Starts a joint-space move from `q` to `goal`.
    pub fn move_joints(&mut self, kin: &ArmKinematics, limits: &MotionLimits, q: &[f64], goal: &[f64]) -> Result<(), MoveError> {
        let chain = &kin.chain;
        if goal.len() != chain.dof() {
            return self.fail(MoveError::WrongJointCount { expected: chain.dof(), got: goal.len() });
        }
        for (i, (v, (lo, hi))) in goal.iter().zip(&chain.limits).enumerate() {
            if !v.is_finite() || v < lo || v > hi {
                return self.fail(MoveError::JointLimit { joint: chain.joint_names[i].clone(), value: *v, lower: *lo, upper: *hi });
            }
        }
        // Synchronised: every joint follows s(t), so the slowest joint sets the pace.
        let (mut v, mut a) = (f64::INFINITY, f64::INFINITY);
        for i in 0..goal.len() {
            let d = (goal[i] - q[i]).abs();
            if d > 1e-12 {
                v = v.min(chain.velocities[i] * limits.speed_fraction / d);
                a = a.min(limits.joint_acceleration / d);
            }
        }
        self.active = Some(Active::Joints { start: q.to_vec(), goal: goal.to_vec(), profile: Profile::new(v, a), t: 0.0 });
        self.status = MoveStatus::Moving;
        Ok(())
    }

    /// Starts a straight-line move of the TCP from its pose at `q` to `goal` (arm base frame).
    pub fn move_cartesian(&mut self, kin: &ArmKinematics, limits: &MotionLimits, q: &[f64], goal: DAffine3) -> Result<(), MoveError> {
        if let Err(source) = kin.solve_nearest(&goal, q) {
            return self.fail(MoveError::Ik { progress: 100.0, source });
        }
        let start = kin.chain.forward(q);
        let distance = (goal.translation - start.translation).length();
        let angle = crate::robot::kinematics::pose_error(&start, &goal).1;
        let (mut v, mut a) = (f64::INFINITY, f64::INFINITY);
        if distance > 1e-12 {
            v = v.min(limits.linear_speed / distance);
            a = a.min(limits.linear_acceleration / distance);
        }
        if angle > 1e-12 {
            v = v.min(limits.angular_speed / angle);
            a = a.min(limits.linear_acceleration / 0.1 / angle);
        }
        self.active = Some(Active::Cartesian { start, goal, profile: Profile::new(v, a), t: 0.0 });
        self.status = MoveStatus::Moving;
        Ok(())
    }

    fn fail(&mut self, e: MoveError) -> Result<(), MoveError> {
        self.active = None;
        self.status = MoveStatus::Failed(e.clone());
        Err(e)
    }

    /// Advances the move by `dt` seconds, writing the new joint positions into `q`.
    pub fn step(&mut self, kin: &ArmKinematics, dt: f64, q: &mut [f64]) -> &MoveStatus {
        let Some(active) = &mut self.active else { return &self.status };
        match active {
            Active::Joints { start, goal, profile, t } => {
                *t += dt;
                let s = profile.at(*t);
                for i in 0..q.len() {
                    q[i] = start[i] + (goal[i] - start[i]) * s;
                }
                if *t >= profile.duration() {
                    q.copy_from_slice(goal);
                    self.finish(MoveStatus::Done);
                }
            }
            Active::Cartesian { start, goal, profile, t } => {
                *t += dt;
                let s = profile.at(*t);
                let rotation = DQuat::from_mat3(&start.matrix3).slerp(DQuat::from_mat3(&goal.matrix3), s);
                let pose = DAffine3::from_rotation_translation(rotation, start.translation.lerp(goal.translation, s));
                let done = *t >= profile.duration();
                match kin.solve_nearest(&pose, q) {
                    Err(source) => self.finish(MoveStatus::Failed(MoveError::Ik { progress: s * 100.0, source })),
                    Ok(next) => {
                        let chain = &kin.chain;
                        let fast = (0..q.len()).find(|&i| (next[i] - q[i]).abs() / dt > chain.velocities[i] * 1.0001);
                        if let Some(i) = fast {
                            let required = (next[i] - q[i]).abs() / dt;
                            let joint = chain.joint_names[i].clone();
                            self.finish(MoveStatus::Failed(MoveError::JointSpeed { joint, required, limit: chain.velocities[i] }));
                        } else {
                            q.copy_from_slice(&next);
                            if done {
                                self.finish(MoveStatus::Done);
                            }
                        }
                    }
                }
            }
        }
        &self.status
    }

    fn finish(&mut self, status: MoveStatus) {
        self.active = None;
        self.status = status;
    }

    pub fn is_moving(&self) -> bool {
        self.active.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::model::RobotModel;
    use glam::DVec3;
    use std::path::Path;

    fn ur5() -> ArmKinematics {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        ArmKinematics::new(&model, "tcp").unwrap()
    }

    const LIMITS: MotionLimits = MotionLimits {
        speed_fraction: 0.5,
        joint_acceleration: 3.0,
        linear_speed: 0.2,
        linear_acceleration: 0.5,
        angular_speed: 1.0,
    };

    #[test]
    fn profile_respects_speed_and_acceleration() {
        for (v, a) in [(0.5, 1.0), (3.0, 1.0), (0.1, 10.0)] {
            let p = Profile::new(v, a);
            let dt = 1e-3;
            let mut prev_s = 0.0;
            let mut prev_v = 0.0;
            let mut t = 0.0;
            while t < p.duration() + 0.01 {
                t += dt;
                let s = p.at(t);
                let vel = (s - prev_s) / dt;
                assert!(vel <= v * 1.001 + 1e-9, "speed {vel} > {v}");
                assert!((vel - prev_v).abs() / dt <= a * 1.01 + 1e-6 || t < 2.0 * dt, "accel at {t}");
                prev_s = s;
                prev_v = vel;
            }
            assert_eq!(p.at(p.duration()), 1.0);
        }
    }

    #[test]
    fn joint_move_arrives_within_speed_limits() {
        let kin = ur5();
        let mut motion = Motion::default();
        let mut q = vec![0.0, -1.5, 1.2, -1.0, -1.57, 0.0];
        let goal = vec![0.8, -1.2, 1.6, -1.5, -1.2, 0.5];
        motion.move_joints(&kin, &LIMITS, &q.clone(), &goal).unwrap();
        let dt = 1.0 / 60.0;
        for _ in 0..2000 {
            let before = q.clone();
            if motion.step(&kin, dt, &mut q) != &MoveStatus::Moving {
                break;
            }
            for i in 0..6 {
                assert!((q[i] - before[i]).abs() / dt <= std::f64::consts::PI * 0.5 * 1.001);
            }
        }
        assert_eq!(motion.status, MoveStatus::Done);
        assert_eq!(q, goal);
    }

    #[test]
    fn cartesian_move_goes_straight() {
        let kin = ur5();
        let mut motion = Motion::default();
        let mut q = vec![0.0, -1.5, 1.2, -1.0, -1.57, 0.0];
        let start = kin.chain.forward(&q);
        let goal = DAffine3 { translation: start.translation + DVec3::new(0.05, 0.1, -0.05), ..start };
        motion.move_cartesian(&kin, &LIMITS, &q.clone(), goal).unwrap();
        let line = goal.translation - start.translation;
        while motion.step(&kin, 1.0 / 60.0, &mut q) == &MoveStatus::Moving {
            let p = kin.chain.forward(&q).translation - start.translation;
            let off_line = (p - line * (p.dot(line) / line.length_squared())).length();
            assert!(off_line < 1e-9, "{off_line} m off the line");
        }
        assert_eq!(motion.status, MoveStatus::Done);
        let (dp, dr) = crate::robot::kinematics::pose_error(&kin.chain.forward(&q), &goal);
        assert!(dp < 1e-9 && dr < 1e-9);
    }

    #[test]
    fn unreachable_and_out_of_limit_targets_fail_with_a_reason() {
        let kin = ur5();
        let mut motion = Motion::default();
        let q = vec![0.0; 6];
        let far = DAffine3::from_translation(DVec3::new(2.0, 0.0, 0.5));
        let err = motion.move_cartesian(&kin, &LIMITS, &q, far).unwrap_err();
        assert!(matches!(err, MoveError::Ik { .. }), "{err}");
        assert!(matches!(motion.status, MoveStatus::Failed(_)));
        let err = motion.move_joints(&kin, &LIMITS, &q, &[0.0, 0.0, 4.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert_eq!(err.to_string(), "joint elbow_joint target 4.0000 is outside its limits [-3.1416, 3.1416]");
    }
}
