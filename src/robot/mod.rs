//! The arms: URDF models, kinematics (pure), and the Bevy plugin that drives link bodies.

pub mod kinematics;
pub mod model;
