//! Planning from images: the one free-space check (`free_space::check_visible`, read only from a
//! depth image and its camera pose), the approach corridors G travels, and RRT-Connect, which
//! HPIRC grows in the search arm's images; and the oracle's free space, the true colliders, on
//! which the same search gives an upper bound. Pure: no Bevy.

pub mod approach;
pub mod free_space;
pub mod hpirc;
pub mod occupancy;
pub mod oracle;
pub mod rrt;
