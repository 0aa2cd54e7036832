//! Writing frames to disk: 16-bit depth PNG (millimetres), colour PNG, and the camera's JSON.
//! Pure: no Bevy.

use std::io::Write;
use std::path::Path;

use glam::DAffine3;
use serde_json::json;

use super::camera::Frame;

/// A PNG of `data` (rows top first, 16-bit samples big-endian) into `out`.
pub fn encode_png(out: impl Write, width: u32, height: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> std::io::Result<()> {
    let mut encoder = png::Encoder::new(out, width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    // The export's depth images are most of its size; High takes another 1 % off them.
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
    writer.write_image_data(data).map_err(std::io::Error::other)?;
    writer.finish().map_err(std::io::Error::other)
}

fn write_png(path: &Path, width: u32, height: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> std::io::Result<()> {
    encode_png(std::io::BufWriter::new(std::fs::File::create(path)?), width, height, color, depth, data)
}

/// A frame's depth as a PNG: 16-bit grey, millimetres of optical-axis depth, 0 = no return.
pub fn depth_png(frame: &Frame) -> Vec<u8> {
    let data: Vec<u8> = frame.depth.iter().flat_map(|z| ((z * 1000.0).round().clamp(0.0, 65535.0) as u16).to_be_bytes()).collect();
    let mut png = Vec::new();
    encode_png(&mut png, frame.intrinsics.width, frame.intrinsics.height, png::ColorType::Grayscale, png::BitDepth::Sixteen, &data).expect("a frame's depth fits its size");
    png
}

/// A frame's colour as a PNG: 8-bit sRGB.
pub fn color_png(frame: &Frame) -> Vec<u8> {
    let data: Vec<u8> = frame.color.iter().flatten().copied().collect();
    let mut png = Vec::new();
    encode_png(&mut png, frame.intrinsics.width, frame.intrinsics.height, png::ColorType::Rgb, png::BitDepth::Eight, &data).expect("a frame's colour fits its size");
    png
}

/// JPEG quality of exported colour images: 30 kB a 640×480 frame, against 580 kB as PNG (the
/// sensor noise defeats PNG's prediction).
pub const EXPORT_JPEG_QUALITY: u8 = 80;

/// A frame's colour as a baseline JPEG of `quality` (1–100), 8-bit sRGB.
pub fn color_jpeg(frame: &Frame, quality: u8) -> Vec<u8> {
    let data: Vec<u8> = frame.color.iter().flatten().copied().collect();
    let mut jpeg = Vec::new();
    let side = |n: u32| u16::try_from(n).expect("scenes hold cameras to 2048 pixels a side");
    let (width, height) = (side(frame.intrinsics.width), side(frame.intrinsics.height));
    jpeg_encoder::Encoder::new(&mut jpeg, quality).encode(&data, width, height, jpeg_encoder::ColorType::Rgb).expect("a frame's colour fits its size");
    jpeg
}

/// `depth.png` ([`depth_png`]).
pub fn write_depth_png(path: &Path, frame: &Frame) -> std::io::Result<()> {
    std::fs::write(path, depth_png(frame))
}

/// `color.png` ([`color_png`]).
pub fn write_color_png(path: &Path, frame: &Frame) -> std::io::Result<()> {
    std::fs::write(path, color_png(frame))
}

/// `classes.png`: each pixel's class ([`PixelClass`](super::classify::PixelClass)) as 8-bit
/// grey, its number in `PixelClass::ALL` order (0 sky, 1 leaf, 2 wood, 3 apple, 4 other).
pub fn write_classes_png(path: &Path, width: u32, height: u32, classes: &[super::classify::PixelClass]) -> std::io::Result<()> {
    let data: Vec<u8> = classes.iter().map(|&c| c as u8).collect();
    write_png(path, width, height, png::ColorType::Grayscale, png::BitDepth::Eight, &data)
}

/// `classes_color.png`: each pixel's class in its colour, for people to look at.
pub fn write_classes_color_png(path: &Path, width: u32, height: u32, classes: &[super::classify::PixelClass]) -> std::io::Result<()> {
    let data: Vec<u8> = classes.iter().flat_map(|c| c.color()).collect();
    write_png(path, width, height, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}

/// `camera.json`: intrinsics, `world_from_camera` (row-major 4×4, OpenCV optical frame: x right,
/// y down, z forward) and the arm's joints.
pub fn camera_json(frame: &Frame, world_from_camera: &DAffine3, joints: &[f64]) -> serde_json::Value {
    let k = &frame.intrinsics;
    let m = glam::DMat4::from(*world_from_camera).transpose().to_cols_array_2d();
    json!({
        "width": k.width,
        "height": k.height,
        "fx": k.fx,
        "fy": k.fy,
        "cx": k.cx,
        "cy": k.cy,
        "world_from_camera": m,
        "joints": joints,
    })
}

/// `detections.png`: the colour image with each detected apple's outline (the exact image of the
/// detected sphere) drawn in yellow.
pub fn write_detections_png(path: &Path, frame: &Frame, world_from_camera: &DAffine3, detections: &[super::detect::Detection]) -> std::io::Result<()> {
    let color = outline_detections(frame, world_from_camera, detections);
    let data: Vec<u8> = color.iter().flatten().copied().collect();
    write_png(path, frame.intrinsics.width, frame.intrinsics.height, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}

/// The frame's colour image with each detection's outline drawn in yellow.
pub fn outline_detections(frame: &Frame, world_from_camera: &DAffine3, detections: &[super::detect::Detection]) -> Vec<[u8; 3]> {
    let k = &frame.intrinsics;
    let (w, h) = (k.width as i64, k.height as i64);
    let camera_from_world = world_from_camera.inverse();
    let mut color = frame.color.clone();
    for d in detections {
        let c = camera_from_world.transform_point3(d.center);
        let distance = c.length();
        if distance <= d.radius {
            continue;
        }
        let Some(outline) = k.cone_outline(c / distance, (d.radius / distance).asin(), 720) else { continue };
        for (u, v) in outline {
            for (du, dv) in [(0, 0), (1, 0), (0, 1)] {
                let (u, v) = (u.round() as i64 + du, v.round() as i64 + dv);
                if (0..w).contains(&u) && (0..h).contains(&v) {
                    color[(v * w + u) as usize] = [255, 230, 0];
                }
            }
        }
    }
    color
}

/// A false-colour picture of a depth image: near is warm, far is cool, no return is black.
pub fn depth_colormap(frame: &Frame, near: f32, far: f32) -> Vec<[u8; 3]> {
    frame
        .depth
        .iter()
        .map(|&z| {
            if z <= 0.0 {
                return [0, 0, 0];
            }
            let t = ((z - near) / (far - near)).clamp(0.0, 1.0);
            // Red → yellow → green → cyan → blue.
            let ramp = |x: f32| (x.clamp(0.0, 1.0) * 255.0) as u8;
            [ramp(2.0 - 4.0 * t), ramp(if t < 0.5 { 4.0 * t } else { 4.0 - 4.0 * t }), ramp(4.0 * t - 2.0)]
        })
        .collect()
}
