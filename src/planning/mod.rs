//! Planning from images: the one free-space check (`free_space::check_visible`, read only from a
//! depth image and its camera pose) and the approach corridors G travels. Pure: no Bevy.

pub mod approach;
pub mod free_space;
