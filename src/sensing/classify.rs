//! Pixels by class, from the image alone: sky, leaf, wood, apple or other, as a segmentation
//! network's output would give them, here from colour (hue, saturation, value) and whether the
//! pixel has a depth return. Pure: the frame's `hit` channel is read only by [`Confusion`], which
//! measures the classifier against the renderer's truth.
//!
//! The classes are not symmetric in what an error costs. Leaves are soft to the planners and
//! everything else hard, so a hard surface called a leaf is the one error that could let a plan
//! through wood. The leaf class is therefore narrow (clearly green, bright enough for its hue to
//! stand above the colour noise) and anything the rules do not recognise is `Other`, which is
//! hard. Sky needs both its colour and no return: a surface with a depth is never sky.

use serde::Serialize;

use super::camera::{Frame, NO_HIT};
use super::detect::is_apple_colour;
use super::surfaces::{Surface, Surfaces};
use crate::scene::layout::PartKind;
use crate::scene::DetectionSpec;

/// What a pixel shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
#[repr(u8)]
pub enum PixelClass {
    /// Nothing: the ray met no surface.
    Sky,
    Leaf,
    Wood,
    Apple,
    /// Anything else: the ground, the bin, posts, pedestals, the arms, and whatever the rules do
    /// not recognise.
    Other,
}

impl PixelClass {
    pub const ALL: [PixelClass; 5] = [PixelClass::Sky, PixelClass::Leaf, PixelClass::Wood, PixelClass::Apple, PixelClass::Other];

    pub fn name(self) -> &'static str {
        match self {
            PixelClass::Sky => "sky",
            PixelClass::Leaf => "leaf",
            PixelClass::Wood => "wood",
            PixelClass::Apple => "apple",
            PixelClass::Other => "other",
        }
    }

    /// A colour to draw the class in (`classes.png`).
    pub fn color(self) -> [u8; 3] {
        match self {
            PixelClass::Sky => [158, 192, 230],
            PixelClass::Leaf => [40, 170, 40],
            PixelClass::Wood => [120, 70, 30],
            PixelClass::Apple => [220, 20, 20],
            PixelClass::Other => [128, 128, 128],
        }
    }
}

/// Hue in degrees (0–360), saturation and value (0–1) of an sRGB colour.
fn hsv(rgb: [u8; 3]) -> (f64, f64, f64) {
    let [r, g, b] = rgb.map(|c| c as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let chroma = max - min;
    let saturation = if max > 0.0 { chroma / max } else { 0.0 };
    let hue = if chroma <= 0.0 {
        0.0
    } else if max == r {
        (60.0 * (g - b) / chroma).rem_euclid(360.0)
    } else if max == g {
        60.0 * (2.0 + (b - r) / chroma)
    } else {
        60.0 * (4.0 + (r - g) / chroma)
    };
    (hue, saturation, max)
}

/// Leaf: green hues, saturated, and a chroma of at least this many levels (so that the colour
/// noise of a dark pixel cannot make it green).
const LEAF_HUES_DEG: (f64, f64) = (75.0, 150.0);
const LEAF_MIN_SATURATION: f64 = 0.4;
const LEAF_MIN_CHROMA: f64 = 24.0 / 255.0;
/// Wood: orange-brown hues, moderately saturated (bark; the bin's wood falls in too).
const WOOD_HUES_DEG: (f64, f64) = (10.0, 45.0);
const WOOD_MIN_SATURATION: f64 = 0.38;
/// Sky: blue hues, pale and bright.
const SKY_HUES_DEG: (f64, f64) = (180.0, 245.0);
const SKY_SATURATION: (f64, f64) = (0.12, 0.55);
const SKY_MIN_VALUE: f64 = 0.65;

/// The class of one pixel from its colour and whether it has a depth return.
pub fn classify_pixel(rgb: [u8; 3], has_return: bool, apples: &DetectionSpec) -> PixelClass {
    let (hue, saturation, value) = hsv(rgb);
    let within = |h: (f64, f64)| hue >= h.0 && hue <= h.1;
    if !has_return && within(SKY_HUES_DEG) && (SKY_SATURATION.0..=SKY_SATURATION.1).contains(&saturation) && value >= SKY_MIN_VALUE {
        PixelClass::Sky
    } else if is_apple_colour(rgb, apples) {
        PixelClass::Apple
    } else if within(LEAF_HUES_DEG) && saturation >= LEAF_MIN_SATURATION && saturation * value >= LEAF_MIN_CHROMA {
        PixelClass::Leaf
    } else if within(WOOD_HUES_DEG) && saturation >= WOOD_MIN_SATURATION {
        PixelClass::Wood
    } else {
        PixelClass::Other
    }
}

/// How far (pixels, in each direction) a pixel without return looks for its neighbours'
/// returns. The sensor drops returns at depth edges and at grazing angles, where the surface it
/// failed to range is one of its neighbours'; a surface nearer than the least range covers far
/// more than this (anything 1.5 mm thick spans 5 pixels at 0.1 m), so the middle of it finds
/// no return.
pub const DROPOUT_REACH_PX: usize = 2;

/// The depth up to which each pixel shows its ray free, row-major: its depth where it has a
/// return; the whole range (`max_range`) where it shows sky; for a surface without return, the
/// least of what the pixels within [`DROPOUT_REACH_PX`] of it show by themselves (a return, or
/// sky), or nothing (0) where none of them shows anything. Reading no
/// return as the greatest range would make the space behind a twig 5 cm from the lens look
/// free.
pub fn readings(depth: &[f32], classes: &[PixelClass], width: usize, max_range: f32) -> Vec<f32> {
    let height = depth.len() / width.max(1);
    // What a pixel shows by itself: its return, the whole range for sky, or nothing (None).
    let own = |i: usize| match (depth[i] > 0.0, classes[i]) {
        (true, _) => Some(depth[i]),
        (false, PixelClass::Sky) => Some(max_range),
        (false, _) => None,
    };
    (0..depth.len())
        .map(|i| {
            own(i).unwrap_or_else(|| {
                let (u, v) = (i % width, i / width);
                let rows = v.saturating_sub(DROPOUT_REACH_PX)..(v + DROPOUT_REACH_PX + 1).min(height);
                let cols = u.saturating_sub(DROPOUT_REACH_PX)..(u + DROPOUT_REACH_PX + 1).min(width);
                rows.flat_map(|r| cols.clone().map(move |c| r * width + c)).filter_map(own).reduce(f32::min).unwrap_or(0.0)
            })
        })
        .collect()
}

/// Every pixel's class, row-major.
pub fn classify(frame: &Frame, apples: &DetectionSpec) -> Vec<PixelClass> {
    frame.color.iter().zip(&frame.depth).map(|(&rgb, &d)| classify_pixel(rgb, d > 0.0, apples)).collect()
}

/// The class a surface truly is (for measuring the classifier only).
pub fn true_class(owner: Option<Surface>) -> PixelClass {
    match owner {
        None => PixelClass::Sky,
        Some(Surface::Part(PartKind::Leaf(_))) => PixelClass::Leaf,
        Some(Surface::Part(PartKind::Branch(_))) => PixelClass::Wood,
        Some(Surface::Part(PartKind::Apple(_))) => PixelClass::Apple,
        Some(_) => PixelClass::Other,
    }
}

/// Pixel counts by true class (rows) and classified class (columns), in [`PixelClass::ALL`]
/// order.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Confusion {
    pub counts: [[u64; 5]; 5],
}

impl Confusion {
    /// Adds one frame: its classes against the surfaces its `hit` channel names.
    pub fn add(&mut self, frame: &Frame, classes: &[PixelClass], surfaces: &Surfaces) {
        for (&hit, &class) in frame.hit.iter().zip(classes) {
            let truth = if hit == NO_HIT { PixelClass::Sky } else { true_class(surfaces.owner(hit)) };
            self.counts[truth as usize][class as usize] += 1;
        }
    }

    pub fn total(&self, truth: PixelClass) -> u64 {
        self.counts[truth as usize].iter().sum()
    }

    /// Of the pixels truly `truth`, the share classified `as_class`.
    pub fn rate(&self, truth: PixelClass, as_class: PixelClass) -> f64 {
        self.counts[truth as usize][as_class as usize] as f64 / self.total(truth).max(1) as f64
    }

    /// Hard pixels (wood, apple, other) classified as leaf or sky: the errors that could let a
    /// plan through something hard, as a share of all hard pixels.
    pub fn hard_called_soft(&self) -> f64 {
        let hard = [PixelClass::Wood, PixelClass::Apple, PixelClass::Other];
        let wrong: u64 = hard.iter().map(|&t| self.counts[t as usize][PixelClass::Leaf as usize] + self.counts[t as usize][PixelClass::Sky as usize]).sum();
        wrong as f64 / hard.iter().map(|&t| self.total(t)).sum::<u64>().max(1) as f64
    }

    /// The matrix as a Markdown table of row shares (percent), with each row's pixel count.
    pub fn to_markdown(&self) -> String {
        let mut out = String::from("| true \\ classified |");
        for c in PixelClass::ALL {
            out += &format!(" {} |", c.name());
        }
        out += " pixels |\n|---|";
        out += &"---|".repeat(PixelClass::ALL.len() + 1);
        out.push('\n');
        for t in PixelClass::ALL {
            out += &format!("| {} |", t.name());
            for c in PixelClass::ALL {
                out += &format!(" {:.2} % |", 100.0 * self.rate(t, c));
            }
            out += &format!(" {} |\n", self.total(t));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Material;

    /// Each material's own colour, lit and in shade (the renderer's shading runs from 0.35 to
    /// 1 of the base colour), falls in its class; sky only without a return.
    #[test]
    fn each_material_falls_in_its_class_lit_or_shaded() {
        let spec = DetectionSpec::default();
        for shade in [0.35f32, 0.6, 1.0] {
            let rgb = |m: Material| {
                let c = m.base_color().map(|c| crate::sensing::srgb_to_linear(c) * shade);
                c.map(|l| ((if l <= 0.003_130_8 { 12.92 * l } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 }) * 255.0 + 0.5) as u8)
            };
            assert_eq!(classify_pixel(rgb(Material::Leaf), true, &spec), PixelClass::Leaf, "shade {shade}");
            assert_eq!(classify_pixel(rgb(Material::Bark), true, &spec), PixelClass::Wood, "shade {shade}");
            assert_eq!(classify_pixel(rgb(Material::Apple), true, &spec), PixelClass::Apple, "shade {shade}");
            for m in [Material::Arm, Material::Ground] {
                assert_eq!(classify_pixel(rgb(m), true, &spec), PixelClass::Other, "{m:?} at shade {shade}");
            }
        }
        let sky = crate::sensing::camera::SKY;
        assert_eq!(classify_pixel(sky, false, &spec), PixelClass::Sky);
        assert_eq!(classify_pixel(sky, true, &spec), PixelClass::Other, "a surface with a return is never sky");
        // A dark pixel whose noise leans green is not a leaf.
        assert_eq!(classify_pixel([10, 22, 9], true, &spec), PixelClass::Other);
    }

    /// A dropout reads as the nearest return within reach; sky as the greatest range; the middle
    /// of a surface without any return (nearer than the least range) as nothing.
    #[test]
    fn readings_fill_dropouts_and_never_the_middle_of_a_near_surface() {
        let w = 9;
        let mut depth = vec![2.0f32; w * w];
        let mut classes = vec![PixelClass::Wood; w * w];
        depth[4 * w + 1] = 0.0;
        depth[4 * w + 2] = 1.5;
        // A near surface 5 pixels wide without returns, at the right.
        for v in 0..w {
            for u in 4..w {
                depth[v * w + u] = 0.0;
            }
        }
        classes[0] = PixelClass::Sky;
        depth[0] = 0.0;
        let r = readings(&depth, &classes, w, 10.0);
        assert_eq!(r[4 * w + 1], 1.5, "the dropout takes its nearest neighbour's return");
        assert_eq!(r[0], 10.0);
        assert_eq!(r[4 * w + 4], 1.5, "two pixels from returns, the outline reads them");
        assert_eq!(r[4 * w + 6], 0.0, "the middle finds no return");
        assert_eq!(r[4 * w + 8], 0.0);
        // A pixel without return amid sky, its colour noise having pushed it out of the sky's
        // class, reads as the sky round it.
        let mut classes = vec![PixelClass::Sky; 25];
        classes[12] = PixelClass::Other;
        assert_eq!(readings(&[0.0; 25], &classes, 5, 10.0)[12], 10.0);
    }
}
