//! Scene files: the shipped scenes load, round-trip through RON, and broken scenes are reported
//! with file, line, column, field and reason.

mod common;

use pomona::scene::{ApplesSpec, SceneError, default_assets_dir, load_scene_str, parse_scene, scene_to_ron};

#[test]
fn every_shipped_scene_loads_and_validates() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(common::repo_path("scenes")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            let scene = pomona::scene::load_scene(&path, &default_assets_dir()).unwrap_or_else(|e| panic!("{e}"));
            assert!(!scene.geometry.apples.is_empty(), "{} has no apples", path.display());
            assert!(!scene.geometry.branches.is_empty(), "{} has no branches", path.display());
            names.push(path.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    names.sort();
    assert_eq!(names, ["fruiting_wall.ron", "lab.ron", "orchard.ron", "paper_sim.ron", "row.ron", "tall_spindle.ron"]);
}

#[test]
fn the_paper_scenes_have_their_labelled_apples() {
    let labels = |rel: &str| -> Vec<String> {
        common::scene(rel).geometry.apples.iter().filter_map(|a| a.label.clone()).collect()
    };
    assert_eq!(labels("scenes/paper_sim.ron"), ["A", "B"]);
    assert_eq!(labels("scenes/lab.ron"), ["A", "B", "C", "D"]);
    let orchard = common::scene("scenes/orchard.ron");
    assert!(matches!(orchard.spec.apples, ApplesSpec::Procedural(_)));
    assert!(orchard.geometry.apples.len() >= 20);
}

#[test]
fn every_tree_kind_grows_and_bears_for_the_first_hundred_tree_seeds() {
    // `pomona bench` runs seed N with `--tree-seed N`: every one of them must load.
    for rel in ["scenes/orchard.ron", "scenes/fruiting_wall.ron", "scenes/tall_spindle.ron"] {
        let scene = common::scene(rel);
        let failed: Vec<String> = (0..100).filter_map(|seed| scene.with_tree_seed(seed).err().map(|e| format!("{seed}: {e}"))).collect();
        assert!(failed.is_empty(), "{rel}: {} failed:\n{}", failed.len(), failed.join("\n"));
    }
}

#[test]
fn scenes_round_trip_through_ron() {
    for rel in ["scenes/paper_sim.ron", "scenes/lab.ron", "scenes/orchard.ron", "scenes/fruiting_wall.ron", "scenes/tall_spindle.ron", "scenes/row.ron"] {
        let spec = common::scene(rel).spec.clone();
        let text = scene_to_ron(&spec);
        let back = parse_scene(&text, "round-trip").unwrap_or_else(|e| panic!("{rel}: {e}\n{text}"));
        assert_eq!(back, spec, "{rel} changed in a round trip");
    }
}

const GOOD: &str = r#"(
    arms: [
        (role: Grasp, base: (position: (0.0, 0.0, 0.5))),
        (role: Search, base: (position: (1.2, 0.0, 0.5))),
    ],
    tree: Explicit(branches: [(a: (0.6, 0.9, 0.0), b: (0.6, 0.9, 1.0), radius: 0.05)]),
    apples: Explicit([(label: "A", position: (0.4, 0.6, 0.8), radius: 0.04)]),
)
"#;

/// The error `GOOD` with `from` replaced by `to` gives.
fn error_of(from: &str, to: &str) -> SceneError {
    assert!(GOOD.contains(from), "{from:?} is not in the base scene");
    let text = GOOD.replacen(from, to, 1);
    match load_scene_str(&text, "bad.ron", &default_assets_dir()) {
        Ok(_) => panic!("accepted a broken scene:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn the_base_scene_of_the_malformed_cases_is_valid() {
    load_scene_str(GOOD, "good.ron", &default_assets_dir()).unwrap();
}

#[test]
fn unknown_field() {
    let e = error_of("    arms: [", "    colour: 3,\n    arms: [");
    assert_eq!(e.to_string(), "bad.ron:2:5: Unexpected field named `colour` in `SceneSpec`, expected one of `name`, `simulation`, `arms`, `tree`, `apples`, `bin`, `motion`, `detection`, `planning`, `hpirc`, or `row` instead");
}

#[test]
fn syntax_error_names_line_and_column() {
    let e = error_of("radius: 0.04)]),", "radius: 0.04]),");
    let msg = e.to_string();
    assert!(msg.starts_with("bad.ron:7:"), "{msg}");
    assert!(matches!(e, SceneError::Syntax { line: 7, .. }), "{msg}");
}

#[test]
fn nan_coordinate() {
    let e = error_of("position: (0.4, 0.6, 0.8)", "position: (0.4, NaN, 0.8)");
    assert_eq!(e.to_string(), "bad.ron:7:46: apples[0].position: must be finite, got (0.4, NaN, 0.8)");
}

#[test]
fn non_positive_radius() {
    let e = error_of("radius: 0.04", "radius: -0.04");
    assert_eq!(e.to_string(), "bad.ron:7:71: apples[0].radius: must be > 0, got -0.04");
    assert_eq!(e.field(), Some("apples[0].radius"));
}

#[test]
fn apple_inside_the_trunk() {
    let e = error_of("position: (0.4, 0.6, 0.8)", "position: (0.6, 0.92, 0.8)");
    assert_eq!(
        e.to_string(),
        "bad.ron:7:46: apples[0].position: apple \"A\" is inside the trunk (branch 0): its centre is 0.020 m from the branch axis, radii add up to 0.090 m"
    );
}

#[test]
fn overlapping_arm_bases() {
    let e = error_of("position: (1.2, 0.0, 0.5)", "position: (0.1, 0.0, 0.5)");
    assert_eq!(e.to_string(), "bad.ron:4:41: arms[1].base.position: the arm bases overlap: they are 0.100 m apart, at least 0.3 m is needed");
}

#[test]
fn missing_urdf() {
    let e = error_of("(role: Search, base:", "(role: Search, urdf: \"urdf/nope.urdf\", base:");
    let msg = e.to_string();
    assert!(msg.starts_with("bad.ron:4:30: arms[1].urdf: URDF file not found: "), "{msg}");
    assert!(msg.ends_with("urdf/nope.urdf"), "{msg}");
}

#[test]
fn hpirc_j_zero() {
    let e = error_of("    arms: [", "    hpirc: (j: 0),\n    arms: [");
    assert_eq!(e.to_string(), "bad.ron:2:16: hpirc.j: J (search-arm poses per blue apple) must be at least 1, got 0");
}

#[test]
fn wrong_type_names_the_field() {
    let e = error_of("radius: 0.04", "radius: \"big\"");
    assert_eq!(e.to_string(), "bad.ron:7:70: radius: Expected float");
}

#[test]
fn two_grasp_arms() {
    let e = error_of("(role: Search,", "(role: Grasp,");
    assert_eq!(e.to_string(), "bad.ron:4:16: arms[1].role: a second Grasp arm: a scene has exactly one Grasp and one Search arm");
}

#[test]
fn unknown_role() {
    let e = error_of("(role: Search,", "(role: Picker,");
    let msg = e.to_string();
    assert!(msg.starts_with("bad.ron:4:"), "{msg}");
    assert!(msg.contains("Picker") && msg.contains("Grasp") && msg.contains("Search"), "{msg}");
}

#[test]
fn unknown_tree_kind_names_the_kinds() {
    let e = error_of("tree: Explicit(branches: [(a: (0.6, 0.9, 0.0), b: (0.6, 0.9, 1.0), radius: 0.05)]),", "tree: Procedural(kind: espalier),");
    let msg = e.to_string();
    assert!(msg.starts_with("bad.ron:6:"), "{msg}");
    assert!(msg.contains("espalier") && msg.contains("fruiting_wall") && msg.contains("tall_spindle") && msg.contains("natural"), "{msg}");
}

#[test]
fn a_trained_tree_too_short_and_rows_closer_than_the_canopy_is_deep() {
    let tree = "tree: Explicit(branches: [(a: (0.6, 0.9, 0.0), b: (0.6, 0.9, 1.0), radius: 0.05)]),";
    let e = error_of(tree, "tree: Procedural(kind: tall_spindle, height: 0.8),");
    assert_eq!(e.to_string(), "bad.ron:6:50: tree.height: a tall_spindle must stand at least 1 m tall (its laterals start at 0.5–0.6 m), got 0.8");
    let e = error_of(tree, "tree: Procedural(kind: fruiting_wall, crown_depth: 0.6, planting: (row_spacing_m: 0.5, tree_spacing_m: 1.0)),");
    assert!(e.to_string().contains("tree.planting.row_spacing_m: rows 0.5 m apart leave no alley between canopies 0.6 m deep"), "{e}");
}

#[test]
fn a_row_grows_its_trees_along_the_row_each_from_seeds_of_its_own() {
    let row = common::scene("scenes/row.ron");
    let wall = common::scene("scenes/fruiting_wall.ron");
    assert_eq!(row.spec.platform_stops(), [0.0, 1.2, 2.4]);
    // Tree 0 is the single wall's tree; the others stand 1.2 m and 2.4 m along +X.
    let n = wall.geometry.branches.len();
    assert_eq!(row.geometry.branches[..n], wall.geometry.branches[..]);
    assert_eq!(row.geometry.apples.len(), 150);
    let trees = row.spec.row_trees();
    assert_eq!(trees.len(), 3);
    let bases: Vec<f64> = trees.iter().map(|(t, _)| match t {
        pomona::scene::TreeSpec::Procedural(p) => p.base.x,
        _ => panic!("a row's trees are procedural"),
    }).collect();
    assert_eq!(bases, [0.65, 0.65 + 1.2, 0.65 + 2.4]);
    // Other seeds: the second tree is not the first one moved.
    let first = &row.geometry.apples[..50];
    let second = &row.geometry.apples[50..100];
    assert!(first.iter().zip(second).any(|(a, b)| (b.position - a.position - glam::DVec3::X * 1.2).length() > 0.05));
    // Each tree's apples hang over its own stretch of row.
    for (i, chunk) in row.geometry.apples.chunks(50).enumerate() {
        let mid = 0.65 + 1.2 * i as f64;
        assert!(chunk.iter().all(|a| (a.position.x - mid).abs() < 0.75), "tree {i}'s apples stray from its stretch of row");
    }
}

const ROW: &str = r#"(
    arms: [
        (role: Grasp, base: (position: (0.45, 0.0, 0.6), yaw: 1.5707963267948966), urdf: "urdf/ur5_gripper.urdf"),
        (role: Search, base: (position: (1.65, 0.0, 0.6), yaw: 1.5707963267948966)),
    ],
    tree: Procedural(kind: fruiting_wall, base: (0.65, 0.75, 0.0), height: 3.0, crown_width: 1.2, crown_depth: 0.6, seed: 11),
    apples: Procedural(count: 20, seed: 5),
    row: (trees: 3),
)
"#;

fn row_error(from: &str, to: &str) -> String {
    assert!(ROW.contains(from), "{from:?} is not in the row scene");
    match load_scene_str(&ROW.replacen(from, to, 1), "row.ron", &default_assets_dir()) {
        Ok(_) => panic!("accepted a broken row: {to}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_bad_row_is_refused_with_its_place() {
    load_scene_str(ROW, "row.ron", &default_assets_dir()).unwrap();
    assert_eq!(
        row_error("crown_width: 1.2,", "crown_width: 1.5,"),
        "row.ron:8:18: row.trees: the row's trees overlap: they stand 1.2 m apart (tree.planting's tree_spacing_m) but each crown is 1.5 m wide along the row (tree.crown_width)"
    );
    assert_eq!(row_error("row: (trees: 3)", "row: (trees: 3, stops: [0.0, 1.2, 1.2])"), "row.ron:8:39: row.stops[2]: the stops go along the row one after another: 1.2 m is not past the stop before it, 1.2 m");
    assert!(row_error("row: (trees: 3)", "row: (trees: 3, stops: [0.5, 1.2])").contains("row.stops[0]: the first stop is where the run starts, 0"));
    let far = row_error("row: (trees: 3)", "row: (trees: 3, stops: [0.0, 1.2, 9.0])");
    assert!(far.starts_with("row.ron:8:39: row.stops[2]: no apple lies within G's reach at the platform's stop 2 (9 m along the row)"), "{far}");
    assert!(row_error("row: (trees: 3)", "row: (trees: 0)").contains("row.trees: must be between 1 and 20, got 0"));
    assert!(row_error("row: (trees: 3)", "row: (trees: 3, drive_speed_m_s: 0.0)").contains("row.drive_speed_m_s: must be > 0"));
    let explicit = row_error("apples: Procedural(count: 20, seed: 5),", "apples: Explicit([(position: (0.5, 0.6, 1.0), radius: 0.04)]),");
    assert!(explicit.contains("row.trees: a row of more than one tree hangs each one's apples procedurally"), "{explicit}");
    let unknown = row_error("row: (trees: 3)", "row: (trees: 3, bays: 2)");
    assert!(unknown.starts_with("row.ron:8:") && unknown.contains("bays"), "{unknown}");
}

#[test]
fn zero_timestep() {
    let e = error_of("    arms: [", "    simulation: (timestep_s: 0.0),\n    arms: [");
    assert_eq!(e.to_string(), "bad.ron:2:30: simulation.timestep_s: must be > 0, got 0");
}

#[test]
fn joint_count_must_match_the_urdf() {
    let e = error_of("(role: Grasp, base: (position: (0.0, 0.0, 0.5)))", "(role: Grasp, base: (position: (0.0, 0.0, 0.5)), initial_joints: [0.0, 1.0, 2.0])");
    assert_eq!(e.to_string(), "bad.ron:3:74: arms[0].initial_joints: has 3 values but urdf/ur5.urdf has 6 actuated joints");
}

#[test]
fn missing_tree() {
    let e = error_of("    tree: Explicit(branches: [(a: (0.6, 0.9, 0.0), b: (0.6, 0.9, 1.0), radius: 0.05)]),\n", "");
    let msg = e.to_string();
    assert!(msg.starts_with("bad.ron:") && msg.contains("tree"), "{msg}");
}

#[test]
fn camera_field_of_view_out_of_range() {
    let e = error_of("(role: Search, base:", "(role: Search, camera: (hfov_deg: 200.0), base:");
    assert_eq!(e.to_string(), "bad.ron:4:43: arms[1].camera.hfov_deg: must be between 0 and 180 degrees, got 200");
}

#[test]
fn procedural_apples_need_thin_branches() {
    let e = error_of(
        r#"apples: Explicit([(label: "A", position: (0.4, 0.6, 0.8), radius: 0.04)]),"#,
        "apples: Procedural(count: 5),",
    );
    assert_eq!(e.to_string(), "bad.ron:7:13: apples: the tree has no branch thin enough to hang apples on");
}

#[test]
fn too_many_procedural_apples() {
    let e = error_of(
        r#"apples: Explicit([(label: "A", position: (0.4, 0.6, 0.8), radius: 0.04)]),"#,
        "apples: Procedural(count: 500),",
    );
    let text_with_twig = GOOD.replacen("radius: 0.05)]", "radius: 0.05), (a: (0.6, 0.9, 1.0), b: (0.9, 0.9, 1.0), radius: 0.01)]", 1);
    let text = text_with_twig.replacen(r#"apples: Explicit([(label: "A", position: (0.4, 0.6, 0.8), radius: 0.04)]),"#, "apples: Procedural(count: 500),", 1);
    let e2 = load_scene_str(&text, "bad.ron", &default_assets_dir()).unwrap_err();
    assert!(e.to_string().contains("no branch thin enough"));
    let msg = e2.to_string();
    assert!(msg.starts_with("bad.ron:7:13: apples: only "), "{msg}");
    assert!(msg.ends_with(" of 500 apples fit on the tree without touching wood or each other"), "{msg}");
}
