//! The scene file's data model, as written in `scenes/*.ron`.
//!
//! Every field is documented here and in the README's scene reference; fields with a
//! `#[serde(default)]` may be left out. Units: metres, radians, seconds; world frame Z up.
//! The only exceptions carry their unit in the name (`hfov_deg`, `vfov_deg`).

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A whole scene: simulation settings, two arms, a tree, apples, a bin and the HPIRC parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// Human-readable name, shown in the viewer and in reports.
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Exactly one `Grasp` and one `Search` arm.
    pub arms: Vec<ArmSpec>,
    pub tree: TreeSpec,
    pub apples: ApplesSpec,
    #[serde(default)]
    pub bin: BinSpec,
    #[serde(default)]
    pub motion: MotionSpec,
    #[serde(default)]
    pub detection: DetectionSpec,
    #[serde(default)]
    pub planning: PlanningSpec,
    #[serde(default)]
    pub hpirc: HpircSpec,
    /// A row of trees and the platform that carries both arms and the bin along it (README,
    /// "A row"). Absent: one tree, and the arms stand where the scene puts them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub row: Option<RowSpec>,
}

/// A row: copies of the scene's procedural tree along world +X, and the platform's stops.
/// The platform carries both arms' bases, their pedestals and the bin; at offset 0 they stand
/// where `arms` and `bin` put them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowSpec {
    /// Trees in the row: the scene's `tree` first, each next one the planting's
    /// `tree_spacing_m` further along +X, grown (with its apples) from seeds of its own.
    pub trees: usize,
    /// Where the platform stops, metres along +X; G scans and picks at each in turn, and the
    /// run starts at the first (default: one stop per tree, 0, s, 2s, … for spacing s).
    #[serde(default)]
    pub stops: Vec<f64>,
    /// The platform's speed between stops, m/s (default 0.5, a walking pace).
    #[serde(default = "default_drive_speed")]
    pub drive_speed_m_s: f64,
}

fn default_drive_speed() -> f64 {
    0.5
}

impl SceneSpec {
    /// The platform's stops, metres along +X: the row's, or its default; a scene without a row
    /// has the one stop 0.
    pub fn platform_stops(&self) -> Vec<f64> {
        let Some(row) = &self.row else { return vec![0.0] };
        if !row.stops.is_empty() {
            return row.stops.clone();
        }
        let spacing = self.tree_spacing_m();
        (0..row.trees.max(1)).map(|i| i as f64 * spacing).collect()
    }

    /// The distance between trees along the row, metres: the procedural tree's planting (an
    /// explicit tree's row holds one tree, so it has none: 0).
    pub fn tree_spacing_m(&self) -> f64 {
        match &self.tree {
            TreeSpec::Procedural(p) => p.planting().tree_spacing_m,
            TreeSpec::Explicit(_) => 0.0,
        }
    }

    /// The trees of the row (the scene's one tree without a row): each one's spec and apples,
    /// shifted along the row and with seeds of its own (the first keeps the scene's).
    pub fn row_trees(&self) -> Vec<(TreeSpec, ApplesSpec)> {
        let count = self.row.as_ref().map_or(1, |r| r.trees.max(1));
        let spacing = self.tree_spacing_m();
        (0..count)
            .map(|i| {
                let (mut tree, mut apples) = (self.tree.clone(), self.apples.clone());
                if i > 0 {
                    if let TreeSpec::Procedural(p) = &mut tree {
                        p.base.x += i as f64 * spacing;
                        p.seed = crate::rng::derive_seed(p.seed, &format!("row.tree.{i}"));
                    }
                    if let ApplesSpec::Procedural(a) = &mut apples {
                        a.seed = crate::rng::derive_seed(a.seed, &format!("row.apples.{i}"));
                    }
                }
                (tree, apples)
            })
            .collect()
    }
}

/// How far short of an apple's surface the pre-grasp point is, metres: where G's straight final
/// approach starts. The planner, the audit's reach test and the tests all use this one value. It
/// is at least the corridor clearance (the scene validates that), so that the pre-grasp point
/// itself can pass the free-space check with the apple in front of it.
pub const PREGRASP_STANDOFF_M: f64 = 0.10;

/// The free-space check every corridor passes (README, "Clear paths").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanningSpec {
    /// Free space required beyond G's hand, metres. The hand (gripper, fingers, wrist camera)
    /// is checked as its profile from the URDF, one disc per collision shape; each disc's
    /// clearance is its radius plus this margin. The default, 5 mm, is twice the depth noise's
    /// σ at 0.5 m (σ = 0.01 · z²).
    pub margin_m: f64,
    /// Largest spacing of the points checked along a segment, metres.
    pub check_step_m: f64,
    /// How leaves count in the free-space check: `soft` (a leaf does not block at its own
    /// depth; what it hides needs another frame's evidence) or `walls` (the paper's literal
    /// check: every depth pixel is an obstacle).
    pub leaves: LeafRule,
}

impl Default for PlanningSpec {
    fn default() -> Self {
        Self { margin_m: 0.005, check_step_m: 0.01, leaves: LeafRule::Soft }
    }
}

/// How the free-space check counts leaf pixels (README, "Clear paths").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LeafRule {
    /// Leaves yield: a leaf pixel does not block at its own depth, and what it hides counts as
    /// free only where another kept frame shows it free.
    #[default]
    Soft,
    /// Every depth pixel is an obstacle, leaves included (the paper's check).
    Walls,
}

impl LeafRule {
    pub fn name(self) -> &'static str {
        match self {
            LeafRule::Soft => "soft",
            LeafRule::Walls => "walls",
        }
    }
}

/// Thresholds of the apple detector (colour segmentation in HSV, blob size, plausible radii).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionSpec {
    /// Red hues: within this many degrees of 0°.
    pub hue_tolerance_deg: f64,
    /// Least saturation (0–1) of an apple pixel.
    pub min_saturation: f64,
    /// Least value/brightness (0–1) of an apple pixel.
    pub min_value: f64,
    /// Smallest blob, pixels.
    pub min_area_px: usize,
    /// Apple radii outside this range (metres) are rejected as not apples.
    pub radius_range_m: (f64, f64),
}

impl Default for DetectionSpec {
    fn default() -> Self {
        Self { hue_tolerance_deg: 15.0, min_saturation: 0.6, min_value: 0.12, min_area_px: 12, radius_range_m: (0.02, 0.08) }
    }
}

/// Speed limits of the arms' moves (both arms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionSpec {
    /// Fraction of each joint's URDF speed limit (the UR5's π rad/s) moves may use, 0–1.
    pub speed_fraction: f64,
    /// Joint acceleration, rad/s².
    pub joint_acceleration: f64,
    /// TCP speed of straight-line moves, m/s.
    pub linear_speed: f64,
    /// TCP acceleration of straight-line moves, m/s².
    pub linear_acceleration: f64,
    /// TCP turning speed of straight-line moves, rad/s.
    pub angular_speed: f64,
}

impl Default for MotionSpec {
    fn default() -> Self {
        Self { speed_fraction: 0.5, joint_acceleration: 3.0, linear_speed: 0.2, linear_acceleration: 0.5, angular_speed: 1.0 }
    }
}

/// How the simulation is stepped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// Fixed timestep of simulated time, seconds (default 1/60).
    pub timestep_s: f64,
    /// Seed of the run's one RNG (`SimRng`); `--seed` overrides it.
    pub seed: u64,
    /// An episode ends after this much simulated time at the latest. By default the scene's
    /// budget: [`SETUP_BUDGET_S`] for the scans, and [`SECONDS_PER_APPLE`] for each apple.
    pub max_sim_time_s: Option<f64>,
    /// Gravity along world −Z, m/s² (default 9.81).
    pub gravity: f64,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        Self { timestep_s: 1.0 / 60.0, seed: 0, max_sim_time_s: None, gravity: 9.81 }
    }
}

/// The default time limit's allowance for G's and S's scans and the first look, simulated
/// seconds: the lab's scan takes about 20 s.
pub const SETUP_BUDGET_S: f64 = 60.0;

/// The default time limit's allowance per apple in the scene, simulated seconds: a pick cycle
/// here (to the apple through C, the grasp, back and to the bin) takes 30-45 s of the arm's
/// moves at the motion limits (the oracle's median on the leafless orchard; published robots
/// take 6-7 s), and HPIRC's search for an apple G cannot see (S's moves and looks) about as long.
pub const SECONDS_PER_APPLE: f64 = 45.0;

impl SimulationSpec {
    /// The time limit for a scene of `apples` apples: the scene's own, or the budget.
    pub fn time_limit_s(&self, apples: usize) -> f64 {
        self.max_sim_time_s.unwrap_or(SETUP_BUDGET_S + SECONDS_PER_APPLE * apples as f64)
    }
}

/// Which job an arm does (the paper's G and S).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum ArmRole {
    /// G: carries the gripper, picks apples, builds red and green nodes.
    Grasp,
    /// S: finds apples hidden from G (blue nodes) and plans clear paths to them (HPIRC).
    Search,
}

impl ArmRole {
    pub fn name(self) -> &'static str {
        match self {
            ArmRole::Grasp => "grasp",
            ArmRole::Search => "search",
        }
    }
}

/// One robot arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    pub role: ArmRole,
    /// Pose of the arm's base frame (the URDF's root link) in the world.
    pub base: BasePose,
    /// URDF file, relative to the `assets/` folder (default `urdf/ur5.urdf`).
    #[serde(default = "default_urdf")]
    pub urdf: String,
    /// Joint angles at the start, radians, one per actuated joint of the URDF (default: the camera
    /// at the first step of the arm's scan, looking level).
    #[serde(default)]
    pub initial_joints: Vec<f64>,
    /// The link whose pose IK targets and Cartesian moves refer to (default: `tcp` if the URDF has
    /// one, else `tool0`).
    #[serde(default)]
    pub tcp_link: Option<String>,
    /// The eye-in-hand RGB-D camera.
    #[serde(default)]
    pub camera: CameraSpec,
    /// The arm's predetermined scan (default: [`ScanSpec::default_for`] its role).
    #[serde(default)]
    pub scan: Option<ScanSpec>,
}

/// A predetermined scan: the camera steps along a line and, at each step, pitches up and down.
/// All vectors are in the arm's base frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanSpec {
    /// Camera position at the first step, metres.
    pub start: DVec3,
    /// Offset from one step to the next, metres.
    pub step: DVec3,
    /// Number of steps (≥ 1).
    pub steps: u32,
    /// Direction the camera looks at zero pitch.
    pub look: DVec3,
    /// Pitch angles visited at each step, degrees (positive looks up).
    pub pitches_deg: Vec<f64>,
    /// Number of rows of steps (≥ 1): the scan walks each row in turn, back and forth.
    #[serde(default = "one_row")]
    pub rows: u32,
    /// Offset from one row to the next, metres.
    #[serde(default)]
    pub row_step: DVec3,
}

fn one_row() -> u32 {
    1
}

impl ScanSpec {
    /// The paper's scans for arms facing the tree along their base X axis, S to G's right:
    /// G steps towards S pitching its camera up and down; S looks across from its side.
    pub fn default_for(role: ArmRole) -> Self {
        match role {
            ArmRole::Grasp => ScanSpec {
                start: DVec3::new(0.3, 0.05, 0.45),
                step: DVec3::new(0.0, -0.12, 0.0),
                steps: 4,
                look: DVec3::new(1.0, -0.35, -0.1),
                pitches_deg: vec![-25.0, 0.0, 25.0],
                // A second row, lower and a little further back, sees low apples from their
                // level: seen from above, the branch an apple hangs from lies across its approach.
                rows: 2,
                row_step: DVec3::new(-0.08, 0.0, -0.3),
            },
            ArmRole::Search => ScanSpec {
                start: DVec3::new(0.3, 0.1, 0.5),
                step: DVec3::new(0.0, 0.1, 0.0),
                steps: 3,
                look: DVec3::new(0.8, 0.7, 0.0),
                pitches_deg: vec![-25.0, 0.0, 25.0],
                rows: 1,
                row_step: DVec3::ZERO,
            },
        }
    }
}

impl ArmSpec {
    /// The base frame in the world: at `base.position`, turned by `base.yaw` about the vertical.
    pub fn world_from_base(&self) -> glam::DAffine3 {
        glam::DAffine3::from_rotation_translation(glam::DQuat::from_rotation_z(self.base.yaw), self.base.position)
    }

    /// The scan, with the role's default applied.
    pub fn scan(&self) -> ScanSpec {
        self.scan.clone().unwrap_or_else(|| ScanSpec::default_for(self.role))
    }

    /// The TCP link's name, with the default applied for this arm's robot model.
    pub fn tcp_link(&self, model: &crate::robot::model::RobotModel) -> &str {
        self.tcp_link.as_deref().unwrap_or(if model.link("tcp").is_ok() { "tcp" } else { "tool0" })
    }
}

fn default_urdf() -> String {
    "urdf/ur5.urdf".to_owned()
}

/// A base pose: position plus a rotation about world Z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BasePose {
    /// Origin of the base frame, world metres.
    pub position: DVec3,
    /// Rotation about world Z, radians (default 0).
    #[serde(default)]
    pub yaw: f64,
}

/// Eye-in-hand RGB-D camera: where it sits on the camera link and its intrinsics.
/// Defaults follow the RealSense D435's depth stream: 87° horizontal field of view, 0.1–10 m, at
/// 640 × 480. (The D435's 87° × 58° is for its 16:9 modes; at 4:3 square pixels give 87° × 70.9°.)
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// The URDF link the camera is mounted on (default `camera_link`).
    pub link: String,
    /// Offset of the optical centre from the camera link origin, in the link frame, metres.
    pub mount_translation: DVec3,
    /// Roll, pitch, yaw of the optical frame relative to the camera link, radians.
    pub mount_rpy: DVec3,
    pub width: u32,
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Vertical field of view, degrees (default: what gives square pixels, 70.9° at 87° and 4:3).
    pub vfov_deg: Option<f64>,
    /// Nearest depth returned, metres; closer surfaces read 0 (no return).
    pub min_range_m: f64,
    /// Farthest depth returned, metres.
    pub max_range_m: f64,
    /// Depth, dropout and colour noise (seeded). Tests that need exact pixels turn it off.
    pub noise: bool,
}

impl CameraSpec {
    /// The optical frame in the camera link's frame.
    pub fn mount(&self) -> glam::DAffine3 {
        let r = self.mount_rpy;
        glam::DAffine3::from_rotation_translation(glam::DQuat::from_euler(glam::EulerRot::ZYX, r.z, r.y, r.x), self.mount_translation)
    }

    /// The vertical field of view, with the square-pixel default applied, degrees.
    pub fn vfov_deg(&self) -> f64 {
        self.vfov_deg.unwrap_or_else(|| {
            let half = (self.hfov_deg.to_radians() / 2.0).tan() * self.height as f64 / self.width as f64;
            2.0 * half.atan().to_degrees()
        })
    }
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            link: "camera_link".to_owned(),
            mount_translation: DVec3::ZERO,
            mount_rpy: DVec3::ZERO,
            width: 640,
            height: 480,
            hfov_deg: 87.0,
            vfov_deg: None,
            min_range_m: 0.1,
            max_range_m: 10.0,
            noise: true,
        }
    }
}

/// The tree: generated from parameters, or listed branch by branch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum TreeSpec {
    Procedural(TreeParams),
    Explicit(ExplicitTree),
}

impl TreeSpec {
    /// The procedural tree's kind, or `explicit`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            TreeSpec::Procedural(p) => p.kind.name(),
            TreeSpec::Explicit(_) => "explicit",
        }
    }
}

/// Parameters of the procedural tree generator (see `scene::tree`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TreeParams {
    /// How the tree is trained (default `natural`): README, "Tree kinds".
    pub kind: TreeKind,
    /// Where the trunk meets the ground, world metres.
    pub base: DVec3,
    /// Overall height from the base to the top of the crown, metres.
    pub height: f64,
    /// Extent of the crown along world X (the row direction), metres.
    pub crown_width: f64,
    /// Extent of the crown along world Y (towards and away from the arms), metres.
    pub crown_depth: f64,
    /// Radius of the trunk at its base, metres.
    pub trunk_radius: f64,
    /// Levels of branching below each scaffold branch (1 = scaffolds only); the `natural` kind
    /// only (the trained kinds' wood is laterals, spurs and shoots).
    pub branching_depth: u32,
    /// Leaves per metre of outer (twig-level) branch, or of one-year shoot in the trained kinds.
    pub leaf_density: f64,
    /// Edge length of one leaf, metres.
    pub leaf_size: f64,
    /// Seed of this tree's shape, independent of the run's seed.
    pub seed: u64,
    /// The ground each tree of the orchard has: the space between rows and between trees along
    /// a row, metres (default: the kind's, [`TreeKind::planting`]). The leaf area index is the
    /// tree's leaf area over it.
    pub planting: Option<Planting>,
}

/// How an orchard tree is trained: its wood's architecture and where its fruit hang.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TreeKind {
    /// A free-standing, open-centre tree: trunk, scaffolds, recursive branches, fruit on spurs
    /// along its thinner wood (the paper's "natural, unstructured" orchard).
    #[default]
    Natural,
    /// A two-dimensional fruiting wall: a leader with horizontal laterals along the row,
    /// fruit on spurs, the canopy hedged thin.
    FruitingWall,
    /// A tall spindle: a leader with short, weak laterals all round it, longest at the bottom
    /// (a cone), fruit on spurs.
    TallSpindle,
}

impl TreeKind {
    pub const ALL: [TreeKind; 3] = [TreeKind::Natural, TreeKind::FruitingWall, TreeKind::TallSpindle];

    pub fn name(self) -> &'static str {
        match self {
            TreeKind::Natural => "natural",
            TreeKind::FruitingWall => "fruiting_wall",
            TreeKind::TallSpindle => "tall_spindle",
        }
    }

    /// The kind's usual planting (README, "Tree kinds", with sources).
    pub fn planting(self) -> Planting {
        match self {
            // No published planting of a free-standing tree this small was found: the spindle's
            // rows, and trees as far apart as `orchard.ron`'s crown is wide.
            TreeKind::Natural => Planting { row_spacing_m: 3.35, tree_spacing_m: 1.5 },
            TreeKind::FruitingWall => Planting { row_spacing_m: 3.0, tree_spacing_m: 1.2 },
            TreeKind::TallSpindle => Planting { row_spacing_m: 3.35, tree_spacing_m: 0.9 },
        }
    }
}

/// An orchard's spacing: between rows, and between trees in a row, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Planting {
    pub row_spacing_m: f64,
    pub tree_spacing_m: f64,
}

impl TreeParams {
    /// The planting, with the kind's default applied.
    pub fn planting(&self) -> Planting {
        self.planting.unwrap_or_else(|| self.kind.planting())
    }
}

impl Default for TreeParams {
    fn default() -> Self {
        Self {
            kind: TreeKind::Natural,
            base: DVec3::new(0.6, 0.75, 0.0),
            height: 2.2,
            crown_width: 1.6,
            crown_depth: 0.9,
            trunk_radius: 0.06,
            branching_depth: 3,
            leaf_density: 40.0,
            leaf_size: 0.06,
            seed: 1,
            planting: None,
        }
    }
}

/// A hand-made tree.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitTree {
    pub branches: Vec<BranchSpec>,
    #[serde(default)]
    pub leaves: Vec<LeafSpec>,
}

/// A branch segment: a capsule from `a` to `b`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BranchSpec {
    pub a: DVec3,
    pub b: DVec3,
    pub radius: f64,
}

/// A leaf: a thin square plate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeafSpec {
    pub center: DVec3,
    /// Normal of the leaf's blade (need not be unit length).
    pub normal: DVec3,
    /// Edge length, metres.
    pub size: f64,
}

/// The apples: listed one by one, or hung procedurally on the tree's branches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ApplesSpec {
    Explicit(Vec<AppleSpec>),
    Procedural(ProceduralApples),
}

/// One hand-placed apple.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AppleSpec {
    /// Optional label, as in the paper's figures ("A", "B", ...).
    #[serde(default)]
    pub label: Option<String>,
    /// Centre of the apple, world metres.
    pub position: DVec3,
    /// Radius, metres.
    pub radius: f64,
}

/// Apples hung from random branch points of the tree.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProceduralApples {
    pub count: u32,
    /// Smallest and largest radius, metres (default 35–45 mm).
    pub radius_range: (f64, f64),
    pub seed: u64,
}

impl Default for ProceduralApples {
    fn default() -> Self {
        Self { count: 20, radius_range: (0.035, 0.045), seed: 1 }
    }
}

/// The bin G drops apples into, and G's home location above it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BinSpec {
    /// Centre of the bin's floor, world metres.
    pub position: DVec3,
    /// Inner half sizes of the bin (x, y, and half the wall height), metres.
    pub half_extents: DVec3,
    /// Where G's TCP goes to drop an apple, world metres.
    pub home: DVec3,
}

impl Default for BinSpec {
    fn default() -> Self {
        Self {
            position: DVec3::new(-0.45, -0.1, 0.0),
            half_extents: DVec3::new(0.18, 0.18, 0.12),
            home: DVec3::new(-0.45, -0.1, 0.6),
        }
    }
}

/// Parameters of HPIRC, the paper's Algorithm 1 (names as in the paper).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HpircSpec {
    /// J: search-arm poses tried per blue apple.
    pub j: u32,
    /// K: RRT-Connect iterations per pose.
    pub k: u32,
    /// m: least number of graph nodes S must see from a pose before planning there.
    pub m: u32,
    /// ε: RRT step length, metres.
    pub epsilon_m: f64,
    /// N: perturbed poses sampled per positioning (Algorithm 3).
    pub pose_samples: u32,
    /// Goals (approaches into the apple, τb's roots) tried in turn per apple, best ranked
    /// first: the next is taken up when G cannot follow a goal's path, or its trees have not
    /// met in `views_per_goal` views. The oracle gives each goal the whole budget, J × K.
    pub goals: u32,
    /// Views of S a goal's trees are grown in before the next goal is taken up.
    pub views_per_goal: u32,
    /// H: the box RRT samples are drawn from, world metres. By default, the box around C's
    /// position nodes and the target's pre-grasp point, grown by 0.15 m.
    pub sampling_volume: Option<Aabb>,
}

impl Default for HpircSpec {
    fn default() -> Self {
        Self {
            j: 5,
            k: 300,
            m: 1,
            epsilon_m: 0.05,
            pose_samples: 30,
            goals: 8,
            views_per_goal: 2,
            sampling_volume: None,
        }
    }
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aabb {
    pub min: DVec3,
    pub max: DVec3,
}
