//! The arms: URDF models, kinematics (pure), and the Bevy plugin that drives link bodies.

mod gripper;
pub mod kinematics;
pub mod model;
mod plugin;

pub use gripper::{GRASP_TOLERANCE_M, Gripper, GripperCommand, GripperEvent};
pub use plugin::{Arm, ArmContact, ArmContacts, ArmLink, Touched, affine_to_transform, start_joints};
pub(crate) use plugin::{plugin, step_arm_motion};
