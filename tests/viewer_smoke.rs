//! The viewer opens a real window under Xvfb (Mesa's software Vulkan), renders the scene and saves
//! a screenshot that is not blank. Needs `xvfb-run` and a Vulkan driver (`.ci/run` installs both).
#![cfg(feature = "viewer")]

mod common;

use std::collections::HashSet;
use std::process::Command;

/// One Xvfb server at a time: `xvfb-run -a` picks a free display number, and two started at
/// once can pick the same one (the second then fails to open its display).
static XVFB: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs pomona under Xvfb with `args` and `--screenshot FILE` (`name` tells the file apart), and
/// returns the screenshot's RGB pixels, after checking it is 640×400 and not blank or flat.
fn screenshot(name: &str, args: &[&str]) -> Vec<[u8; 3]> {
    screenshot_sized(name, args, (640, 400))
}

/// As [`screenshot`], in a window of `size`.
fn screenshot_sized(name: &str, args: &[&str], size: (u32, u32)) -> Vec<[u8; 3]> {
    let has_xvfb = Command::new("sh").args(["-c", "command -v xvfb-run"]).output().is_ok_and(|o| o.status.success());
    assert!(has_xvfb, "xvfb-run is needed for the viewer test: apt-get install xvfb mesa-vulkan-drivers");
    let shot = std::env::temp_dir().join(format!("pomona-{name}-{}.png", std::process::id()));
    let _ = std::fs::remove_file(&shot);
    let _one_at_a_time = XVFB.lock().unwrap_or_else(|e| e.into_inner());
    let run = || {
        Command::new("xvfb-run")
            .args(["-a", "-s", "-screen 0 1280x1024x24"])
            .arg(env!("CARGO_BIN_EXE_pomona"))
            .args(args)
            .args(["--size", &format!("{}x{}", size.0, size.1), "--frames", "30", "--screenshot"])
            .arg(&shot)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("xvfb-run starts")
    };
    // Started right after the last one stopped, Xvfb now and then hands out a display that
    // cannot be opened yet: the viewer never got a window, so that try says nothing about it.
    let mut out = run();
    for _ in 0..2 {
        if out.status.success() || !String::from_utf8_lossy(&out.stderr).contains("XOpenDisplayFailed") {
            break;
        }
        eprintln!("{name}: Xvfb's display could not be opened; trying again");
        std::thread::sleep(std::time::Duration::from_secs(1));
        out = run();
    }
    assert!(out.status.success(), "viewer failed: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).expect("screenshot written")));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), size);
    let channels = info.line_size / info.width as usize;
    let pixels: Vec<[u8; 3]> = buf[..info.buffer_size()].chunks(channels).map(|p| [p[0], p[1], p[2]]).collect();
    let distinct: HashSet<[u8; 3]> = pixels.iter().copied().collect();
    assert!(distinct.len() > 200, "{name}: only {} distinct colours: blank or flat", distinct.len());
    let _ = std::fs::remove_file(&shot);
    pixels
}

/// Strongly red pixels: apples.
fn apple_red(pixels: &[[u8; 3]]) -> usize {
    pixels.iter().filter(|p| p[0] > 120 && (p[1] as u32) < p[0] as u32 / 2 && (p[2] as u32) < p[0] as u32 / 2).count()
}

#[test]
fn viewer_screenshot_shows_the_scene() {
    let pixels = screenshot("view", &["view", "scenes/lab.ron"]);
    let red = apple_red(&pixels);
    assert!(red > 20, "no apple-red pixels ({red})");
}

/// S's found path, drawn magenta.
fn path_magenta(pixels: &[[u8; 3]]) -> usize {
    pixels.iter().filter(|p| p[0] > 200 && p[1] < 90 && p[2] > 180).count()
}

#[test]
fn mid_harvest_the_viewer_draws_the_path_hpirc_found_and_the_control_panel() {
    // The lab at seed 7 with leaves as walls (with soft leaves G certifies all four apples
    // itself): S's trees join D, which G's images show no way to, at t = 39.5 s; at 45 s they
    // and the path are drawn.
    let size = (960, 600);
    let start = screenshot_sized("view-start", &["view", "scenes/lab.ron", "--seed", "7", "--leaves", "walls", "--quality", "low"], size);
    let middle = screenshot_sized("view-45s", &["view", "scenes/lab.ron", "--seed", "7", "--leaves", "walls", "--quality", "low", "--from", "45"], size);
    // D's path is short (a few way-points, a quarter of a metre near G's hand): some tens of pixels.
    assert!(path_magenta(&middle) > 30 + path_magenta(&start), "magenta: {} at the start, {} at 45 s", path_magenta(&start), path_magenta(&middle));
    // The control panel: egui's dark window, bottom left.
    let dark = |pixels: &[[u8; 3]]| pixels.iter().enumerate().filter(|(i, p)| i % 960 < 250 && i / 960 > 300 && p.iter().all(|&c| c < 40)).count();
    assert!(dark(&middle) > 10_000, "no control panel: {} dark pixels", dark(&middle));
}

#[test]
fn the_editor_draws_the_scene_and_the_selection_with_its_gizmo() {
    let size = (960, 600);
    let plain = screenshot_sized("edit", &["edit", "scenes/lab.ron", "--quality", "low"], size);
    let selected = screenshot_sized("edit-selected", &["edit", "scenes/lab.ron", "--quality", "low", "--select", "base:search"], size);
    assert!(apple_red(&plain) > 20, "no apple-red pixels ({})", apple_red(&plain));
    // The gizmo's arrows (bright red, green and blue) and the selection's yellow ring.
    let count = |pixels: &[[u8; 3]], f: fn(&[u8; 3]) -> bool| pixels.iter().filter(|p| f(p)).count();
    let green: fn(&[u8; 3]) -> bool = |p| p[1] > 200 && p[0] < 120 && p[2] < 120;
    let blue: fn(&[u8; 3]) -> bool = |p| p[2] > 200 && p[0] < 110 && p[1] < 160;
    let yellow: fn(&[u8; 3]) -> bool = |p| p[0] > 220 && p[1] > 200 && p[2] < 90;
    for (name, colour) in [("green", green), ("blue", blue), ("yellow", yellow)] {
        let (without, with) = (count(&plain, colour), count(&selected, colour));
        assert!(with > without + 30, "{name}: {without} pixels without a selection, {with} with one");
    }
    // The edit panel: egui's dark window, top left.
    let dark = selected.iter().enumerate().filter(|(i, p)| i % 960 < 300 && i / 960 < 200 && p.iter().all(|&c| c < 40)).count();
    assert!(dark > 10_000, "no edit panel: {dark} dark pixels");
}

#[test]
fn a_replay_shows_the_recorded_moment_it_is_scrubbed_to() {
    // Bright green in the 3D view (left of the camera panels, below the text): the graph's
    // position nodes and edges (leaves are darker).
    let node_green = |pixels: &[[u8; 3]]| pixels.iter().enumerate().filter(|(i, p)| i % 640 < 300 && i / 640 > 110 && p[1] > 170 && p[0] < 100 && p[2] < 110).count();
    let start = screenshot("replay-start", &["replay", "assets/replays/lab.replay", "--at", "0"]);
    let middle = screenshot("replay-middle", &["replay", "assets/replays/lab.replay", "--at", "9000"]);
    assert!(apple_red(&middle) > 20, "no apple-red pixels");
    // By tick 9000 G has scanned and picked twice: the graph has grown, and the arms have moved.
    assert!(node_green(&middle) > node_green(&start) + 50, "graph nodes: {} at the start, {} at tick 9000", node_green(&start), node_green(&middle));
    let differ = start.iter().zip(&middle).filter(|(a, b)| a != b).count();
    assert!(differ > start.len() / 20, "only {differ} pixels differ between tick 0 and tick 9000");
}

#[test]
fn a_run_recorded_in_the_viewer_verifies_headless() {
    let file = std::env::temp_dir().join(format!("pomona-viewer-{}.replay", std::process::id()));
    let one_at_a_time = XVFB.lock().unwrap_or_else(|e| e.into_inner());
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x1024x24"])
        .arg(env!("CARGO_BIN_EXE_pomona"))
        .args(["run", "scenes/lab.ron", "--max-sim-time", "1", "--record"])
        .arg(&file)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("xvfb-run starts");
    assert!(out.status.success(), "viewer failed: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    drop(one_at_a_time);
    assert!(String::from_utf8_lossy(&out.stderr).contains("recorded 60 ticks"), "{}", String::from_utf8_lossy(&out.stderr));
    // A fresh headless process re-simulates every tick the viewer stepped.
    let verify = Command::new(env!("CARGO_BIN_EXE_pomona")).arg("replay").arg(&file).arg("--verify").current_dir(env!("CARGO_MANIFEST_DIR")).env_remove("DISPLAY").output().unwrap();
    assert!(verify.status.success(), "{}", String::from_utf8_lossy(&verify.stderr));
    let _ = std::fs::remove_file(&file);
}
