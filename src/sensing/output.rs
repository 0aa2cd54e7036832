//! Writing frames to disk: 16-bit depth PNG (millimetres), colour PNG, and the camera's JSON.
//! Pure: no Bevy.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use glam::DAffine3;
use serde_json::json;

use super::camera::Frame;

fn write_png(path: &Path, width: u32, height: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> std::io::Result<()> {
    let file = BufWriter::new(File::create(path)?);
    let mut encoder = png::Encoder::new(file, width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
    writer.write_image_data(data).map_err(std::io::Error::other)
}

/// `depth.png`: 16-bit grey, millimetres of optical-axis depth, 0 = no return.
pub fn write_depth_png(path: &Path, frame: &Frame) -> std::io::Result<()> {
    let data: Vec<u8> = frame.depth.iter().flat_map(|z| ((z * 1000.0).round().clamp(0.0, 65535.0) as u16).to_be_bytes()).collect();
    write_png(path, frame.intrinsics.width, frame.intrinsics.height, png::ColorType::Grayscale, png::BitDepth::Sixteen, &data)
}

/// `color.png`: 8-bit sRGB.
pub fn write_color_png(path: &Path, frame: &Frame) -> std::io::Result<()> {
    let data: Vec<u8> = frame.color.iter().flatten().copied().collect();
    write_png(path, frame.intrinsics.width, frame.intrinsics.height, png::ColorType::Rgb, png::BitDepth::Eight, &data)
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

/// `detections.png`: the colour image with each detection's circle drawn in yellow.
pub fn write_detections_png(path: &Path, frame: &Frame, detections: &[super::detect::Detection]) -> std::io::Result<()> {
    let (w, h) = (frame.intrinsics.width as i64, frame.intrinsics.height as i64);
    let mut color = frame.color.clone();
    for d in detections {
        let steps = (d.radius_px * 8.0).max(32.0) as usize;
        for k in 0..steps {
            let a = k as f64 / steps as f64 * std::f64::consts::TAU;
            for dr in [-0.5, 0.5] {
                let (u, v) = ((d.center_px.0 + (d.radius_px + dr) * a.cos()).round() as i64, (d.center_px.1 + (d.radius_px + dr) * a.sin()).round() as i64);
                if (0..w).contains(&u) && (0..h).contains(&v) {
                    color[(v * w + u) as usize] = [255, 230, 0];
                }
            }
        }
    }
    let data: Vec<u8> = color.iter().flatten().copied().collect();
    write_png(path, frame.intrinsics.width, frame.intrinsics.height, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}
