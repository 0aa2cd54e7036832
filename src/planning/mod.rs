//! Planning from images: the one free-space check (`free_space::check_visible`, read only from a
//! depth image and its camera pose), the approach corridors G travels, and RRT-Connect, which
//! HPIRC grows in the search arm's images. Pure: no Bevy.

pub mod approach;
pub mod free_space;
pub mod hpirc;
pub mod rrt;
