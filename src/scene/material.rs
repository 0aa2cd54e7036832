//! Surface materials: what a collider is made of, which gives its colour to the viewer and,
//! later, to the ray-cast cameras.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Material {
    Bark,
    Leaf,
    Apple,
    Bin,
    Arm,
    Ground,
}

impl Material {
    /// Base colour as sRGB components in 0..=1.
    pub fn base_color(self) -> [f32; 3] {
        match self {
            Material::Bark => [0.42, 0.30, 0.20],
            Material::Leaf => [0.22, 0.52, 0.18],
            Material::Apple => [0.80, 0.08, 0.07],
            Material::Bin => [0.55, 0.42, 0.25],
            Material::Arm => [0.70, 0.72, 0.75],
            Material::Ground => [0.45, 0.40, 0.33],
        }
    }

    /// The name used in files (`colliders.json`, reports).
    pub fn name(self) -> &'static str {
        match self {
            Material::Bark => "bark",
            Material::Leaf => "leaf",
            Material::Apple => "apple",
            Material::Bin => "bin",
            Material::Arm => "arm",
            Material::Ground => "ground",
        }
    }
}
