//! Semantic checks of a parsed scene. Each failure names the field path it is about, which the
//! loader turns into a file:line:column.

use std::path::Path;

use glam::DVec3;

use super::locate::PathSeg::{self, Field, Index};
use crate::robot::model::RobotModel;
use super::spec::*;
use super::training::TRAINED_MIN_HEIGHT_M;
use super::tree::{GeometryError, MAX_APPLES, MAX_BRANCHES, MAX_LEAVES, SceneGeometry, distance_to_segment};

/// The least distance between two arm bases: a UR5 base is 0.15 m across, with room to move.
pub const MIN_BASE_SEPARATION_M: f64 = 0.3;


/// One thing wrong with a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Issue {
    pub path: Vec<PathSeg>,
    pub message: String,
}

type Check = Result<(), Issue>;

fn issue(path: &[PathSeg], message: impl Into<String>) -> Issue {
    Issue { path: path.to_vec(), message: message.into() }
}

fn path_with(base: &[PathSeg], more: &[PathSeg]) -> Vec<PathSeg> {
    base.iter().chain(more).cloned().collect()
}

/// A number as a person reads it: 1e308, not three hundred digits.
fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) { format!("{v:e}") } else { v.to_string() }
}

fn finite(path: &[PathSeg], v: f64) -> Check {
    if v.is_finite() { Ok(()) } else { Err(issue(path, format!("must be a finite number, got {v}"))) }
}

fn finite3(path: &[PathSeg], v: DVec3) -> Check {
    if v.is_finite() { Ok(()) } else { Err(issue(path, format!("must be finite, got ({}, {}, {})", v.x, v.y, v.z))) }
}

fn positive(path: &[PathSeg], v: f64) -> Check {
    finite(path, v)?;
    if v > 0.0 { Ok(()) } else { Err(issue(path, format!("must be > 0, got {v}"))) }
}

/// Scene coordinates lie within this many metres of the origin: a lab, a row of trees.
pub const WORLD_EXTENT_M: f64 = 50.0;

/// `v` is a finite number in `[lo, hi]`.
fn within(path: &[PathSeg], v: f64, lo: f64, hi: f64, unit: &str) -> Check {
    finite(path, v)?;
    if (lo..=hi).contains(&v) { Ok(()) } else { Err(issue(path, format!("must be between {lo} and {hi}{unit}, got {}", show(v)))) }
}

/// `v` is > 0 and at most `hi`.
fn positive_at_most(path: &[PathSeg], v: f64, hi: f64, unit: &str) -> Check {
    positive(path, v)?;
    if v <= hi { Ok(()) } else { Err(issue(path, format!("must be at most {hi}{unit}, got {}", show(v)))) }
}

/// Every coordinate of `v` is finite and within `extent` of zero.
fn within3(path: &[PathSeg], v: DVec3, extent: f64) -> Check {
    finite3(path, v)?;
    if v.abs().max_element() <= extent { Ok(()) } else { Err(issue(path, format!("must lie within {extent} m of the origin on every axis, got ({}, {}, {})", show(v.x), show(v.y), show(v.z)))) }
}

/// A count (of apples, leaves, scan steps) is at most `most`.
fn at_most(path: &[PathSeg], what: &str, v: usize, most: usize) -> Check {
    if v <= most { Ok(()) } else { Err(issue(path, format!("{what}: at most {most}, got {v}"))) }
}

fn at_least_one(path: &[PathSeg], name: &str, v: u32) -> Check {
    if v >= 1 { Ok(()) } else { Err(issue(path, format!("{name} must be at least 1, got 0"))) }
}

/// Checks everything and returns the scene's geometry and the arms' robot models.
pub fn validate(spec: &SceneSpec, assets_dir: &Path) -> Result<(SceneGeometry, Vec<RobotModel>), Issue> {
    check_simulation(&spec.simulation)?;
    let robots = check_arms(&spec.arms, assets_dir)?;
    check_tree(&spec.tree)?;
    check_apples(&spec.apples)?;
    check_bin(&spec.bin)?;
    check_motion(&spec.motion)?;
    check_detection(&spec.detection)?;
    check_planning(spec, &robots)?;
    check_hpirc(&spec.hpirc)?;
    if let Some(row) = &spec.row {
        check_row(spec, row)?;
    }
    let geometry = SceneGeometry::of_scene(spec).map_err(|e| match e {
        GeometryError::Tree(m) => issue(&[Field("tree")], m),
        GeometryError::Apples(m) => issue(&[Field("apples")], m),
    })?;
    if let ApplesSpec::Explicit(_) = spec.apples {
        check_apples_clear(&geometry)?;
    }
    if spec.row.is_some() {
        check_stops_reach(spec, &geometry, &robots)?;
    }
    Ok((geometry, robots))
}

/// Trees a row may hold: a long bay's worth, as many as the leaf and apple limits allow.
pub const MAX_ROW_TREES: usize = 20;

fn check_row(spec: &SceneSpec, row: &RowSpec) -> Check {
    let p = |f| [Field("row"), Field(f)];
    if row.trees == 0 || row.trees > MAX_ROW_TREES {
        return Err(issue(&p("trees"), format!("must be between 1 and {MAX_ROW_TREES}, got {}", row.trees)));
    }
    if row.trees > 1 {
        let TreeSpec::Procedural(tree) = &spec.tree else {
            return Err(issue(&p("trees"), "a row of more than one tree grows each from the scene's procedural tree: this scene's tree is explicit"));
        };
        if let ApplesSpec::Explicit(_) = spec.apples {
            return Err(issue(&p("trees"), "a row of more than one tree hangs each one's apples procedurally: this scene's apples are explicit"));
        }
        let spacing = tree.planting().tree_spacing_m;
        if spacing < tree.crown_width - 1e-9 {
            return Err(issue(
                &p("trees"),
                format!("the row's trees overlap: they stand {spacing} m apart (tree.planting's tree_spacing_m) but each crown is {} m wide along the row (tree.crown_width)", tree.crown_width),
            ));
        }
    }
    positive_at_most(&p("drive_speed_m_s"), row.drive_speed_m_s, 5.0, " m/s")?;
    at_most(&p("stops"), "stops", row.stops.len(), 50)?;
    for (i, &stop) in row.stops.iter().enumerate() {
        let at = [Field("row"), Field("stops"), Index(i)];
        within(&at, stop, -WORLD_EXTENT_M, WORLD_EXTENT_M, " m")?;
        if i == 0 && stop != 0.0 {
            return Err(issue(&at, format!("the first stop is where the run starts, 0: where the scene puts the arms and the bin (move those to start elsewhere), got {stop}")));
        }
        if i > 0 && stop <= row.stops[i - 1] {
            return Err(issue(&at, format!("the stops go along the row one after another: {stop} m is not past the stop before it, {} m", row.stops[i - 1])));
        }
    }
    Ok(())
}

/// Every stop of the platform has an apple within G's reach there (the shell its chain's
/// tip sweeps round the shoulder): a stop with none would only cost the drive.
fn check_stops_reach(spec: &SceneSpec, geometry: &SceneGeometry, robots: &[RobotModel]) -> Check {
    let g = spec.arms.iter().position(|a| a.role == ArmRole::Grasp).expect("checked: one Grasp arm");
    let (arm, model) = (&spec.arms[g], &robots[g]);
    let chain = crate::robot::kinematics::Chain::new(model, arm.tcp_link(model)).map_err(|e| issue(&[Field("arms"), Index(g), Field("tcp_link")], e.to_string()))?;
    let stops = spec.platform_stops();
    let at = |i: usize| if spec.row.as_ref().is_some_and(|r| !r.stops.is_empty()) { vec![Field("row"), Field("stops"), Index(i)] } else { vec![Field("row"), Field("trees")] };
    let at_zero = crate::planning::hpirc::GraspShell::of_chain(&chain, &arm.world_from_base());
    for (i, &stop) in stops.iter().enumerate() {
        let shell = crate::planning::hpirc::GraspShell { center: at_zero.center + DVec3::X * stop, ..at_zero };
        if !geometry.apples.iter().any(|a| shell.contains(a.position)) {
            return Err(issue(
                &at(i),
                format!("no apple lies within G's reach at the platform's stop {i} ({stop} m along the row): G's shoulder would stand at ({:.2}, {:.2}, {:.2}), {:.2}–{:.2} m from every apple it could pick", shell.center.x, shell.center.y, shell.center.z, shell.r_min, shell.r_max),
            ));
        }
    }
    Ok(())
}

fn check_simulation(sim: &SimulationSpec) -> Check {
    let p = |f| [Field("simulation"), Field(f)];
    positive(&p("timestep_s"), sim.timestep_s)?;
    if sim.timestep_s > 0.1 {
        return Err(issue(&p("timestep_s"), format!("must be at most 0.1 s for stable contacts, got {}", sim.timestep_s)));
    }
    if let Some(limit) = sim.max_sim_time_s {
        positive_at_most(&p("max_sim_time_s"), limit, 86_400.0, " s (a day)")?;
    }
    within(&p("gravity"), sim.gravity, -100.0, 100.0, " m/s²")
}

fn check_arms(arms: &[ArmSpec], assets_dir: &Path) -> Result<Vec<RobotModel>, Issue> {
    let roles: Vec<ArmRole> = arms.iter().map(|a| a.role).collect();
    for (i, arm) in arms.iter().enumerate() {
        if roles[..i].contains(&arm.role) {
            return Err(issue(&[Field("arms"), Index(i), Field("role")], format!("a second {:?} arm: a scene has exactly one Grasp and one Search arm", arm.role)));
        }
    }
    if arms.len() != 2 {
        return Err(issue(&[Field("arms")], format!("needs exactly one Grasp and one Search arm, found {} arm(s)", arms.len())));
    }
    let robots = arms.iter().enumerate().map(|(i, arm)| check_arm(arm, &[Field("arms"), Index(i)], assets_dir)).collect::<Result<Vec<_>, _>>()?;
    let gap = (arms[0].base.position - arms[1].base.position).length();
    if gap < MIN_BASE_SEPARATION_M {
        return Err(issue(
            &[Field("arms"), Index(1), Field("base"), Field("position")],
            format!("the arm bases overlap: they are {gap:.3} m apart, at least {MIN_BASE_SEPARATION_M} m is needed"),
        ));
    }
    Ok(robots)
}

fn check_arm(arm: &ArmSpec, at: &[PathSeg], assets_dir: &Path) -> Result<RobotModel, Issue> {
    within3(&path_with(at, &[Field("base"), Field("position")]), arm.base.position, WORLD_EXTENT_M)?;
    finite(&path_with(at, &[Field("base"), Field("yaw")]), arm.base.yaw)?;
    let urdf_path = assets_dir.join(&arm.urdf);
    let urdf_at = path_with(at, &[Field("urdf")]);
    if !urdf_path.is_file() {
        return Err(issue(&urdf_at, format!("URDF file not found: {}", urdf_path.display())));
    }
    let robot = RobotModel::load(&urdf_path, assets_dir).map_err(|e| issue(&urdf_at, e.to_string()))?;
    let actuated = robot.actuated_joints();
    let joints_at = path_with(at, &[Field("initial_joints")]);
    if !arm.initial_joints.is_empty() && arm.initial_joints.len() != actuated.len() {
        return Err(issue(
            &joints_at,
            format!("has {} values but {} has {} actuated joints", arm.initial_joints.len(), arm.urdf, actuated.len()),
        ));
    }
    for (j, (q, &joint)) in arm.initial_joints.iter().zip(&actuated).enumerate() {
        let joint = &robot.joints[joint];
        finite(&path_with(&joints_at, &[Index(j)]), *q)?;
        if *q < joint.lower || *q > joint.upper {
            return Err(issue(&path_with(&joints_at, &[Index(j)]), format!("{q} is outside the limits of {} [{}, {}]", joint.name, joint.lower, joint.upper)));
        }
    }
    let tcp = arm.tcp_link(&robot);
    if robot.link(tcp).is_err() {
        return Err(issue(&path_with(at, &[Field("tcp_link")]), format!("{} has no link named \"{tcp}\"", arm.urdf)));
    }
    if robot.link(&arm.camera.link).is_err() {
        return Err(issue(&path_with(at, &[Field("camera"), Field("link")]), format!("{} has no link named \"{}\"", arm.urdf, arm.camera.link)));
    }
    if let Some(scan) = &arm.scan {
        let f = |name| path_with(at, &[Field("scan"), Field(name)]);
        // In the arm's base frame: a UR5 reaches under a metre.
        within3(&f("start"), scan.start, 5.0)?;
        within3(&f("step"), scan.step, 5.0)?;
        within3(&f("look"), scan.look, 1e6)?;
        within3(&f("row_step"), scan.row_step, 5.0)?;
        at_least_one(&f("rows"), "rows", scan.rows)?;
        at_most(&f("rows"), "rows", scan.rows as usize, 50)?;
        at_most(&f("steps"), "steps", scan.steps as usize, 200)?;
        at_most(&f("pitches_deg"), "pitch angles", scan.pitches_deg.len(), 20)?;
        if scan.look.length() < 1e-9 {
            return Err(issue(&f("look"), "must not be the zero vector"));
        }
        at_least_one(&f("steps"), "steps", scan.steps)?;
        if scan.pitches_deg.is_empty() {
            return Err(issue(&f("pitches_deg"), "needs at least one pitch angle"));
        }
        for (i, p) in scan.pitches_deg.iter().enumerate() {
            within(&path_with(&f("pitches_deg"), &[Index(i)]), *p, -90.0, 90.0, "°")?;
        }
    }
    let cam = &arm.camera;
    let c = |f| path_with(at, &[Field("camera"), Field(f)]);
    within3(&c("mount_translation"), cam.mount_translation, 1.0)?;
    within3(&c("mount_rpy"), cam.mount_rpy, 100.0)?;
    // Every pixel is a ray cast each frame: 2048 × 2048 is already a slow camera.
    for (name, v) in [("width", cam.width), ("height", cam.height)] {
        if v == 0 || v > 2048 {
            return Err(issue(&c(name), format!("must be between 1 and 2048 pixels, got {v}")));
        }
    }
    for (name, v) in [("hfov_deg", cam.hfov_deg), ("vfov_deg", cam.vfov_deg())] {
        finite(&c(name), v)?;
        if !(v > 0.0 && v < 180.0) {
            return Err(issue(&c(name), format!("must be between 0 and 180 degrees, got {v}")));
        }
    }
    positive_at_most(&c("min_range_m"), cam.min_range_m, 100.0, " m")?;
    positive_at_most(&c("max_range_m"), cam.max_range_m, 100.0, " m")?;
    if cam.max_range_m <= cam.min_range_m {
        return Err(issue(&c("max_range_m"), format!("must exceed min_range_m ({}), got {}", cam.min_range_m, cam.max_range_m)));
    }
    Ok(robot)
}

fn check_tree(tree: &TreeSpec) -> Check {
    match tree {
        TreeSpec::Procedural(p) => {
            let f = |name| [Field("tree"), Field(name)];
            within3(&f("base"), p.base, WORLD_EXTENT_M)?;
            positive_at_most(&f("height"), p.height, 10.0, " m")?;
            positive_at_most(&f("crown_width"), p.crown_width, 10.0, " m")?;
            positive_at_most(&f("crown_depth"), p.crown_depth, 10.0, " m")?;
            positive_at_most(&f("trunk_radius"), p.trunk_radius, 0.5, " m")?;
            positive_at_most(&f("leaf_size"), p.leaf_size, 0.5, " m")?;
            within(&f("leaf_density"), p.leaf_density, 0.0, 500.0, " leaves per metre")?;
            if !(1..=6).contains(&p.branching_depth) {
                return Err(issue(&f("branching_depth"), format!("must be between 1 and 6, got {}", p.branching_depth)));
            }
            if p.kind != TreeKind::Natural && p.height < TRAINED_MIN_HEIGHT_M {
                return Err(issue(&f("height"), format!("a {} must stand at least {TRAINED_MIN_HEIGHT_M} m tall (its laterals start at 0.5–0.6 m), got {}", p.kind.name(), p.height)));
            }
            if let Some(planting) = p.planting {
                let at = |name| [Field("tree"), Field("planting"), Field(name)];
                positive_at_most(&at("row_spacing_m"), planting.row_spacing_m, 20.0, " m")?;
                positive_at_most(&at("tree_spacing_m"), planting.tree_spacing_m, 20.0, " m")?;
                if planting.row_spacing_m <= p.crown_depth {
                    return Err(issue(&at("row_spacing_m"), format!("rows {} m apart leave no alley between canopies {} m deep (crown_depth)", planting.row_spacing_m, p.crown_depth)));
                }
            }
            Ok(())
        }
        TreeSpec::Explicit(t) => {
            at_most(&[Field("tree"), Field("branches")], "branches", t.branches.len(), MAX_BRANCHES)?;
            at_most(&[Field("tree"), Field("leaves")], "leaves", t.leaves.len(), MAX_LEAVES)?;
            for (i, b) in t.branches.iter().enumerate() {
                let at = [Field("tree"), Field("branches"), Index(i)];
                within3(&path_with(&at, &[Field("a")]), b.a, WORLD_EXTENT_M)?;
                within3(&path_with(&at, &[Field("b")]), b.b, WORLD_EXTENT_M)?;
                positive_at_most(&path_with(&at, &[Field("radius")]), b.radius, 1.0, " m")?;
            }
            for (i, l) in t.leaves.iter().enumerate() {
                let at = [Field("tree"), Field("leaves"), Index(i)];
                within3(&path_with(&at, &[Field("center")]), l.center, WORLD_EXTENT_M)?;
                within3(&path_with(&at, &[Field("normal")]), l.normal, 1e6)?;
                if l.normal.length() < 1e-9 {
                    return Err(issue(&path_with(&at, &[Field("normal")]), "must not be the zero vector"));
                }
                positive_at_most(&path_with(&at, &[Field("size")]), l.size, 0.5, " m")?;
            }
            Ok(())
        }
    }
}

fn check_apples(apples: &ApplesSpec) -> Check {
    match apples {
        ApplesSpec::Explicit(list) => {
            at_most(&[Field("apples")], "apples", list.len(), MAX_APPLES)?;
            for (i, a) in list.iter().enumerate() {
                let at = [Field("apples"), Index(i)];
                within3(&path_with(&at, &[Field("position")]), a.position, WORLD_EXTENT_M)?;
                let r_at = path_with(&at, &[Field("radius")]);
                positive(&r_at, a.radius)?;
                if a.radius > 0.2 {
                    return Err(issue(&r_at, format!("{} m is no apple: at most 0.2 m", a.radius)));
                }
                if let Some(label) = &a.label
                    && list[..i].iter().any(|o| o.label.as_ref() == Some(label))
                {
                    return Err(issue(&path_with(&at, &[Field("label")]), format!("label \"{label}\" is used twice")));
                }
            }
            Ok(())
        }
        ApplesSpec::Procedural(p) => {
            at_most(&[Field("apples"), Field("count")], "apples", p.count as usize, MAX_APPLES)?;
            let at = [Field("apples"), Field("radius_range")];
            let (lo, hi) = p.radius_range;
            positive(&at, lo)?;
            finite(&at, hi)?;
            if hi < lo || hi > 0.2 {
                return Err(issue(&at, format!("must be (min, max) with 0 < min ≤ max ≤ 0.2, got ({lo}, {hi})")));
            }
            Ok(())
        }
    }
}

fn apple_name(apple: &AppleSpec, index: usize) -> String {
    match &apple.label {
        Some(label) => format!("apple \"{label}\""),
        None => format!("apple {index}"),
    }
}

/// Hand-placed apples must not sit below the ground, inside wood or inside each other (5 mm of
/// touching is allowed).
fn check_apples_clear(geometry: &SceneGeometry) -> Check {
    const TOLERANCE: f64 = 0.005;
    for (i, apple) in geometry.apples.iter().enumerate() {
        let at = [Field("apples"), Index(i), Field("position")];
        if apple.position.z - apple.radius < -TOLERANCE {
            return Err(issue(&at, format!("{} is below the ground: its lowest point is at z = {:.3} m", apple_name(apple, i), apple.position.z - apple.radius)));
        }
        for (j, b) in geometry.branches.iter().enumerate() {
            let d = distance_to_segment(apple.position, b.a, b.b);
            if d < b.radius + apple.radius - TOLERANCE {
                let what = if j == 0 { "the trunk (branch 0)".to_owned() } else { format!("branch {j}") };
                return Err(issue(&at, format!("{} is inside {what}: its centre is {d:.3} m from the branch axis, radii add up to {:.3} m", apple_name(apple, i), b.radius + apple.radius)));
            }
        }
        for (j, other) in geometry.apples[..i].iter().enumerate() {
            let d = apple.position.distance(other.position);
            if d < apple.radius + other.radius - TOLERANCE {
                return Err(issue(&at, format!("{} overlaps {}: centres {d:.3} m apart", apple_name(apple, i), apple_name(other, j))));
            }
        }
    }
    Ok(())
}

fn check_bin(bin: &BinSpec) -> Check {
    within3(&[Field("bin"), Field("position")], bin.position, WORLD_EXTENT_M)?;
    within3(&[Field("bin"), Field("home")], bin.home, WORLD_EXTENT_M)?;
    let he = bin.half_extents;
    if !(he.is_finite() && he.min_element() > 0.0 && he.max_element() <= 5.0) {
        return Err(issue(&[Field("bin"), Field("half_extents")], format!("must all be > 0 and at most 5 m, got ({}, {}, {})", he.x, he.y, he.z)));
    }
    Ok(())
}

fn check_motion(m: &MotionSpec) -> Check {
    let f = |name| [Field("motion"), Field(name)];
    positive(&f("speed_fraction"), m.speed_fraction)?;
    if m.speed_fraction > 1.0 {
        return Err(issue(&f("speed_fraction"), format!("must be at most 1 (the joints' full speed), got {}", m.speed_fraction)));
    }
    positive_at_most(&f("joint_acceleration"), m.joint_acceleration, 100.0, " rad/s²")?;
    positive_at_most(&f("linear_speed"), m.linear_speed, 10.0, " m/s")?;
    positive_at_most(&f("linear_acceleration"), m.linear_acceleration, 100.0, " m/s²")?;
    positive_at_most(&f("angular_speed"), m.angular_speed, 50.0, " rad/s")
}

fn check_detection(d: &DetectionSpec) -> Check {
    let f = |name| [Field("detection"), Field(name)];
    finite(&f("hue_tolerance_deg"), d.hue_tolerance_deg)?;
    if !(0.0..=60.0).contains(&d.hue_tolerance_deg) {
        return Err(issue(&f("hue_tolerance_deg"), format!("must be between 0 and 60 degrees, got {}", d.hue_tolerance_deg)));
    }
    for (name, v) in [("min_saturation", d.min_saturation), ("min_value", d.min_value)] {
        finite(&f(name), v)?;
        if !(0.0..=1.0).contains(&v) {
            return Err(issue(&f(name), format!("must be between 0 and 1, got {v}")));
        }
    }
    let (lo, hi) = d.radius_range_m;
    positive(&f("radius_range_m"), lo)?;
    finite(&f("radius_range_m"), hi)?;
    if hi < lo || hi > 1.0 {
        return Err(issue(&f("radius_range_m"), format!("must be (min, max) with min ≤ max ≤ 1 m, got ({lo}, {hi})")));
    }
    Ok(())
}

/// The hand's profile, grown by the margin, must fit inside the pre-grasp standoff, so that the
/// pre-grasp point can pass the free-space check.
fn check_planning(spec: &SceneSpec, robots: &[RobotModel]) -> Check {
    let f = |name| [Field("planning"), Field(name)];
    let p = &spec.planning;
    positive(&f("check_step_m"), p.check_step_m)?;
    if p.check_step_m > 0.05 {
        return Err(issue(&f("check_step_m"), format!("must be at most 0.05 m, or corridors are checked too sparsely, got {}", p.check_step_m)));
    }
    finite(&f("margin_m"), p.margin_m)?;
    if !(0.0..=0.05).contains(&p.margin_m) {
        return Err(issue(&f("margin_m"), format!("must be between 0 and 0.05 m, got {}", p.margin_m)));
    }
    let standoff = PREGRASP_STANDOFF_M;
    let g = spec.arms.iter().position(|a| a.role == ArmRole::Grasp).expect("arms were checked");
    let model = &robots[g];
    if let Ok(tip) = model.link(spec.arms[g].tcp_link(model)) {
        let widest = crate::robot::kinematics::hand_extent(model, tip).profile.iter().map(|d| d.radius).fold(0.0, f64::max);
        if widest + p.margin_m > standoff {
            return Err(issue(
                &f("margin_m"),
                format!("the hand's widest profile disc is {widest:.3} m; with the margin of {} m that is more than the pre-grasp standoff of {standoff} m", p.margin_m),
            ));
        }
    }
    Ok(())
}

fn check_hpirc(h: &HpircSpec) -> Check {
    let f = |name| [Field("hpirc"), Field(name)];
    let counted = |name: &'static str, what: &str, v: u32, most: u32| -> Check {
        at_least_one(&f(name), what, v)?;
        if v <= most { Ok(()) } else { Err(issue(&f(name), format!("{what} must be at most {most}, got {v}"))) }
    };
    counted("j", "J (search-arm poses per blue apple)", h.j, 100)?;
    counted("k", "K (RRT-Connect iterations per pose)", h.k, 100_000)?;
    counted("pose_samples", "N (pose samples)", h.pose_samples, 1000)?;
    counted("goals", "goals (approaches tried in turn per apple)", h.goals, 1000)?;
    counted("views_per_goal", "views per goal", h.views_per_goal, 100)?;
    if h.m > 1000 {
        return Err(issue(&f("m"), format!("m must be at most 1000, got {}", h.m)));
    }
    positive(&f("epsilon_m"), h.epsilon_m)?;
    if h.epsilon_m > 1.0 {
        return Err(issue(&f("epsilon_m"), format!("must be at most 1 m, got {}", h.epsilon_m)));
    }
    if let Some(vol) = h.sampling_volume {
        within3(&[Field("hpirc"), Field("sampling_volume"), Field("min")], vol.min, WORLD_EXTENT_M)?;
        within3(&[Field("hpirc"), Field("sampling_volume"), Field("max")], vol.max, WORLD_EXTENT_M)?;
        if !(vol.max - vol.min).cmpgt(DVec3::ZERO).all() {
            return Err(issue(&[Field("hpirc"), Field("sampling_volume")], "max must exceed min on every axis"));
        }
    }
    Ok(())
}
