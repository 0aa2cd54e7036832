//! Recordings: `run --record` then `replay --verify` reproduces every tick; a changed scene is
//! named at the first tick that differs; damaged files get one-line errors; the shipped demos
//! still reproduce.

mod common;

use std::process::Command;

use pomona::replay::Recording;
use pomona::scene::{ApplesSpec, parse_scene, scene_to_ron};

fn pomona(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_pomona")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).env_remove("DISPLAY").output().expect("pomona runs");
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn a_recording_verifies_and_a_changed_scene_is_named_at_its_first_differing_tick() {
    let dir = std::env::temp_dir().join(format!("pomona-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("paper.replay");
    let f = file.to_str().unwrap();
    let (code, _, err) = pomona(&["run", "scenes/paper_sim.ron", "--headless", "--max-sim-time", "15", "--record", f]);
    assert_eq!(code, Some(0), "{err}");
    let (code, out, err) = pomona(&["replay", f, "--verify"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("verified: all 900 ticks"), "15 s of 1/60 s ticks: {out}");

    // Apple A a centimetre away: the re-run differs from the first tick, at apple A.
    let mut recording = Recording::decode(&std::fs::read(&file).unwrap(), f).unwrap();
    let mut spec = parse_scene(&recording.header.scene_ron, "header").unwrap();
    let ApplesSpec::Explicit(apples) = &mut spec.apples else { panic!("paper_sim lists its apples") };
    apples[0].position.x += 0.01;
    recording.header.scene_ron = scene_to_ron(&spec);
    let moved = dir.join("moved.replay");
    std::fs::write(&moved, recording.encode()).unwrap();
    let (code, _, err) = pomona(&["replay", moved.to_str().unwrap(), "--verify"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("differs from tick 1: apple 0: recorded at"), "{err}");

    // Damage: one flipped byte, a cut, a newer format, not a recording at all.
    let bytes = std::fs::read(&file).unwrap();
    let write = |name: &str, b: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, b).unwrap();
        p.to_str().unwrap().to_owned()
    };
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 1;
    let mut newer = bytes.clone();
    newer[8] = 99;
    for (name, b, says) in [
        ("flipped", flipped, "corrupted: its contents do not match their digest"),
        ("cut", bytes[..bytes.len() - 100].to_vec(), "truncated:"),
        ("newer", newer, "recording format 99 is newer than this build reads"),
        ("text", b"(name: \"a scene\")".to_vec(), "not a Pomona recording"),
    ] {
        let p = write(name, &b);
        let (code, _, err) = pomona(&["replay", &p, "--verify"]);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: one line: {err}");
        assert!(err.starts_with(&format!("error: {p}: ")) && err.contains(says), "{name}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn recording_a_run_does_not_change_it() {
    let scene = common::scene("scenes/paper_sim.ron");
    let options = || pomona::sim::RunOptions { max_sim_time_s: Some(20.0), ..Default::default() };
    let plain = pomona::app::run_episode_logged(scene.clone(), options(), false, |_| {});
    let recorded = pomona::app::run_episode_logged(scene, options(), true, |_| {});
    let strip = |r: &pomona::metrics::RunReport| {
        let mut v = serde_json::to_value(r).unwrap();
        v["wall_time_s"] = serde_json::Value::Null;
        v["time_split_s"] = serde_json::Value::Null;
        v["planning_time_ms"] = serde_json::Value::Null;
        v
    };
    assert_eq!(strip(&plain.report), strip(&recorded.report));
    assert!(plain.recording.is_none());
    let ticks = recorded.recording.unwrap().ticks;
    assert_eq!(ticks.len() as u64, recorded.report.ticks, "every tick, up to the time limit");
    assert!(ticks.iter().any(|t| !t.events.is_empty()) && ticks.windows(2).all(|w| w[1].tick == w[0].tick + 1));
}

#[test]
fn several_ticks_per_frame_give_the_ticks_of_one_per_frame() {
    // A viewer at high speed runs several fixed ticks in one frame; headless runs one per update.
    use pomona::replay::record::Recorder;
    let run = |per_update: u32| {
        let scene = common::scene("scenes/paper_sim.ron");
        let options = pomona::sim::RunOptions::default();
        let header = pomona::app::recording_header(&scene, &options);
        let timestep = pomona::sim::SimSettings::new(&scene, &options).timestep();
        let mut app = pomona::app::headless_app(scene, options);
        app.insert_resource(Recorder::new(header));
        app.insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(timestep * per_update));
        while app.world().resource::<pomona::sim::EpisodeStatus>().outcome.is_none() {
            app.update();
        }
        // Frames after the end simulate nothing.
        for _ in 0..3 {
            app.update();
        }
        app.world().resource::<Recorder>().recording().ticks
    };
    let (one, four) = (run(1), run(4));
    // paper_sim runs about 130 simulated seconds to pick A and B: the whole episode was compared.
    assert!(one.len() > 3000, "the whole episode: {} ticks", one.len());
    assert_eq!(pomona::replay::first_divergence(&one, &four), None);
}

#[test]
fn the_shipped_demos_still_reproduce() {
    // Any change to the simulation shows up here: re-record the demos on purpose, in the same
    // commit, and say why (README, "Recordings").
    for demo in ["assets/replays/lab.replay", "assets/replays/paper_sim.replay"] {
        let (code, out, err) = pomona(&["replay", demo, "--verify"]);
        assert_eq!(code, Some(0), "{demo}: {err}");
        assert!(out.contains("verified"), "{out}");
        // The arms push leaves aside in both, and the recordings carry the swings (which the
        // verification compares).
        let bytes = std::fs::read(common::repo_path(demo)).unwrap();
        let recording = pomona::replay::Recording::decode(&bytes, demo).unwrap();
        let swings = recording.ticks.iter().map(|t| t.leaves.len()).sum::<usize>();
        assert!(swings > 100, "{demo}: {swings} changes of a leaf's swing recorded");
    }
}

#[test]
fn the_mcap_export_reads_back_in_time_order_with_the_frames_the_arms_sensed() {
    use pomona::replay::mcap::{Playback, export, frame_event};
    use std::collections::BTreeMap;
    let scene = common::scene("scenes/lab.ron");
    let options = pomona::sim::RunOptions { max_sim_time_s: Some(8.0), ..Default::default() };
    let recording = pomona::app::run_episode_logged(scene.clone(), options, true, |_| {}).recording.expect("recorded");
    let frames: Vec<(u64, pomona::scene::ArmRole, u64, Vec<([f64; 3], f64)>)> = recording
        .ticks
        .iter()
        .flat_map(|t| t.events.iter().filter_map(move |e| frame_event(e).map(|(role, n)| (t.tick, role, n, serde_json::from_value(e["detections"].clone()).unwrap()))))
        .collect();
    assert!(frames.len() >= 4, "both arms scan in the first seconds: {} frames", frames.len());

    // Rendered again from the records alone, each frame shows the apples the arm detected then,
    // to the last bit: the same image, noise and all.
    let mut playback = Playback::new(&recording, &scene).unwrap();
    let mut checked = 0;
    let mut first_grasp_frame = None;
    for tick in &recording.ticks {
        for (_, role, n, recorded) in frames.iter().filter(|f| f.0 == tick.tick) {
            let (pose, image) = playback.sensed(*role, *n);
            if *role == pomona::scene::ArmRole::Grasp && first_grasp_frame.is_none() {
                first_grasp_frame = Some(image.clone());
            }
            let found: Vec<([f64; 3], f64)> = pomona::sensing::detect::detect(&image, &pose, &scene.spec.detection).iter().map(|d| (d.center.to_array(), d.radius)).collect();
            for d in recorded {
                assert!(found.contains(d), "tick {}, {role:?} frame {n}: {d:?} not in {found:?}", tick.tick);
                checked += 1;
            }
        }
        playback.advance(tick).unwrap();
    }
    assert!(checked > 0, "some frame saw an apple");

    let mut bytes = std::io::Cursor::new(Vec::new());
    let written = export(&recording, &scene, &mut bytes, "test.mcap").unwrap();
    let bytes = bytes.into_inner();
    let mut read: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_time = 0;
    // The first frame's images, to compare with the frame rendered again.
    let mut first_images: BTreeMap<String, serde_json::Value> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        assert!(message.log_time >= last_time, "{} at {} after {last_time}", message.channel.topic, message.log_time);
        last_time = message.log_time;
        let schema = message.channel.schema.as_ref().unwrap();
        assert!(schema.name.starts_with("foxglove.") && schema.encoding == "jsonschema");
        let value = serde_json::from_slice::<serde_json::Value>(&message.data).unwrap();
        if message.channel.topic.starts_with("/grasp/") {
            first_images.entry(message.channel.topic.clone()).or_insert(value);
        }
        *read.entry(message.channel.topic.clone()).or_default() += 1;
    }
    // Depth goes out lossless (16-bit PNG, millimetres), colour as a JPEG within a few levels.
    let frame = first_grasp_frame.expect("G took a frame");
    let data = |topic: &str, format: &str| {
        let image = &first_images[topic];
        assert_eq!(image["format"], format, "{topic}");
        base64_decode(image["data"].as_str().unwrap())
    };
    let depth = png::Decoder::new(std::io::Cursor::new(data("/grasp/depth", "png"))).read_info().unwrap();
    let mut reader = depth;
    let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
    reader.next_frame(&mut pixels).unwrap();
    let millimetres: Vec<u16> = pixels.chunks(2).map(|b| u16::from_be_bytes([b[0], b[1]])).collect();
    let expected: Vec<u16> = frame.depth.iter().map(|z| (z * 1000.0).round().clamp(0.0, 65535.0) as u16).collect();
    assert_eq!(millimetres, expected, "the depth image is the frame's depth to the millimetre");
    let colour = jpeg_decoder::Decoder::new(std::io::Cursor::new(data("/grasp/color", "jpeg"))).decode().unwrap();
    let truth: Vec<u8> = frame.color.iter().flatten().copied().collect();
    assert_eq!(colour.len(), truth.len());
    let mean_error = colour.iter().zip(&truth).map(|(a, b)| a.abs_diff(*b) as f64).sum::<f64>() / truth.len() as f64;
    assert!(mean_error < 4.0, "the JPEG is {mean_error:.2} levels a channel from the frame's colour on average");
    assert_eq!(read, written);
    let events: usize = recording.ticks.iter().map(|t| t.events.len()).sum();
    let per = |role| frames.iter().filter(|f| f.1 == role).count() as u64;
    use pomona::scene::ArmRole::{Grasp, Search};
    assert_eq!(read["/log"], events as u64);
    assert_eq!((read["/grasp/color"], read["/grasp/depth"], read["/search/color"], read["/search/depth"]), (per(Grasp), per(Grasp), per(Search), per(Search)));
    assert_eq!(read["/scene"], 1);
    // 10 Hz of simulated time: 8 s, and the first and last ticks.
    assert!((80..=82).contains(&read["/tf"]), "{read:?}");
    assert!(read["/graph"] >= 1);
}

/// Standard base64 (RFC 4648, with padding), as the export writes image data.
fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("{c} is not base64"),
    };
    let bytes: Vec<u8> = text.bytes().filter(|&c| c != b'=').map(value).collect();
    bytes.chunks(4).flat_map(|q| {
        let n = q.iter().enumerate().fold(0u32, |n, (i, &v)| n | (v as u32) << (18 - 6 * i));
        n.to_be_bytes()[1..q.len()].to_vec()
    }).collect()
}

#[test]
fn the_paper_sim_demo_exports_in_a_tenth_of_its_first_size() {
    // Issue 30: 84.5 MB as JSON RawImages, uncompressed. Now JPEG colour, PNG depth, zstd chunks.
    let file = common::repo_path("assets/replays/paper_sim.replay");
    let recording = pomona::replay::Recording::decode(&std::fs::read(&file).unwrap(), "paper_sim.replay").unwrap();
    let scene = pomona::app::recorded_scene(&recording, "paper_sim.replay", &pomona::scene::default_assets_dir()).unwrap();
    let mut bytes = std::io::Cursor::new(Vec::new());
    let written = pomona::replay::mcap::export(&recording, &scene, &mut bytes, "paper_sim.mcap").unwrap();
    let size = bytes.get_ref().len();
    assert!(size <= 8_450_000, "{size} bytes");
    let mut read: std::collections::BTreeMap<String, u64> = Default::default();
    for message in mcap::MessageStream::new(bytes.get_ref()).unwrap() {
        *read.entry(message.unwrap().channel.topic.clone()).or_default() += 1;
    }
    assert_eq!(read, written);
}

#[test]
fn a_recording_stopped_before_the_end_verifies_to_its_last_tick_and_no_further() {
    // As a viewer's window closed early writes it: the ticks so far, and the tick it stopped after.
    let scene = common::scene("scenes/lab.ron");
    let hand = pomona::app::HandInputs::new();
    let run = pomona::app::run_episode_with_hand(scene, pomona::sim::RunOptions::default(), true, &hand, Some(500), |_| {});
    assert_eq!(run.report.outcome, pomona::metrics::Outcome::Stopped);
    assert_eq!(run.report.ticks, 500);
    let mut recording = run.recording.unwrap();
    assert_eq!(recording.ticks.len(), 500);
    let assets = pomona::scene::default_assets_dir();
    // Without the mark, the re-run goes on past the recording's end, and that is a difference.
    assert!(pomona::app::verify_recording(&recording, "early.replay", &assets).unwrap().is_some());
    recording.header.stopped_after_tick = Some(500);
    let read = pomona::replay::Recording::decode(&recording.encode(), "early.replay").unwrap();
    assert_eq!(read.header.stopped_after_tick, Some(500));
    assert_eq!(pomona::app::verify_recording(&read, "early.replay", &assets).unwrap(), None);
}
