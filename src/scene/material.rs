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

    /// The colour of one instance: the base colour with a slight variation (±8 % brightness,
    /// ±4 % per channel) that depends only on `key`, so every run and every view agree.
    pub fn instance_color(self, key: u64) -> [f32; 3] {
        // SplitMix64 of the key: three independent uniform numbers in [-1, 1).
        let mut z = key.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((x ^ (x >> 31)) >> 11) as f32 / (1u64 << 52) as f32 - 1.0
        };
        let brightness = 1.0 + 0.08 * next();
        let base = self.base_color();
        [0, 1, 2].map(|c| (base[c] * brightness * (1.0 + 0.04 * next())).clamp(0.0, 1.0))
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
