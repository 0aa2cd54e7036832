//! Robot models loaded from URDF: links with their primitive geometry, joints with limits, and the
//! serial chains forward kinematics runs along. Pure: no Bevy, no ROS (`package://` resolves
//! against the assets folder).

use std::path::{Path, PathBuf};

use glam::{DAffine3, DQuat, DVec3, EulerRot};

/// What can be wrong with a URDF; each names the file and the element.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("{file}: cannot read the URDF: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: joint \"{joint}\": its {role} link \"{link}\" is not defined")]
    UnknownLink { file: String, joint: String, role: &'static str, link: String },
    #[error("{file}: link \"{link}\" is the child of two joints (\"{first}\" and \"{second}\")")]
    TwoParents { file: String, link: String, first: String, second: String },
    #[error("{file}: expected one root link, found {found}: {links}")]
    Roots { file: String, found: usize, links: String },
    #[error("{file}: joint \"{joint}\": {message}")]
    BadJoint { file: String, joint: String, message: String },
    #[error("{file}: link \"{link}\": {message}")]
    BadLink { file: String, link: String, message: String },
    #[error("{file}: joint \"{joint}\" is {kind}; only revolute, continuous, prismatic and fixed joints are supported")]
    UnsupportedJoint { file: String, joint: String, kind: String },
    #[error("{file}: no link named \"{link}\"")]
    NoSuchLink { file: String, link: String },
}

/// Primitive geometry of a link, in the link's frame.
#[derive(Clone, Debug, PartialEq)]
pub enum LinkGeometry {
    /// Full edge lengths.
    Box { size: DVec3 },
    /// Along the local Z axis, centred.
    Cylinder { radius: f64, length: f64 },
    /// Along the local Z axis: `length` between the centres of the end spheres.
    Capsule { radius: f64, length: f64 },
    Sphere { radius: f64 },
    /// A mesh file, resolved to a path on disk.
    Mesh { path: PathBuf, scale: DVec3 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct LinkShape {
    pub origin: DAffine3,
    pub geometry: LinkGeometry,
}

#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    /// The joint whose child this link is (`None` for the root).
    pub parent_joint: Option<usize>,
    pub visuals: Vec<LinkShape>,
    pub collisions: Vec<LinkShape>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    /// A revolute joint without position limits.
    Continuous,
    Prismatic,
    Fixed,
}

#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent_link: usize,
    pub child_link: usize,
    /// Child joint frame in the parent link frame, at zero joint position.
    pub origin: DAffine3,
    /// Unit axis in the joint frame.
    pub axis: DVec3,
    pub lower: f64,
    pub upper: f64,
    /// Speed limit, rad/s or m/s.
    pub velocity: f64,
}

impl Joint {
    pub fn is_actuated(&self) -> bool {
        self.kind != JointKind::Fixed
    }

    /// The child link frame in the parent link frame at joint position `q`.
    pub fn transform(&self, q: f64) -> DAffine3 {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => self.origin * DAffine3::from_axis_angle(self.axis, q),
            JointKind::Prismatic => self.origin * DAffine3::from_translation(self.axis * q),
            JointKind::Fixed => self.origin,
        }
    }
}

/// A robot: links and joints forming a tree.
#[derive(Clone, Debug)]
pub struct RobotModel {
    pub name: String,
    /// The file it came from, for messages.
    pub file: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    pub root: usize,
}

fn pose_to_affine(pose: &urdf_rs::Pose) -> DAffine3 {
    let [x, y, z] = pose.xyz.0;
    let [roll, pitch, yaw] = pose.rpy.0;
    // URDF: fixed-axis roll about X, then pitch about Y, then yaw about Z, i.e. Rz·Ry·Rx.
    DAffine3::from_rotation_translation(
        DQuat::from_euler(EulerRot::ZYX, yaw, pitch, roll),
        DVec3::new(x, y, z),
    )
}

fn finite_pose(pose: &urdf_rs::Pose) -> bool {
    pose.xyz.0.iter().chain(pose.rpy.0.iter()).all(|v| v.is_finite())
}

/// Resolves a mesh file name: `package://pkg/path` → `assets/pkg/path` or `assets/path`;
/// a relative path → next to the URDF, else under `assets/`.
pub fn resolve_mesh_path(filename: &str, urdf_dir: &Path, assets_dir: &Path) -> Option<PathBuf> {
    let candidates: Vec<PathBuf> = if let Some(rest) = filename.strip_prefix("package://") {
        let without_pkg = rest.split_once('/').map(|(_, p)| p).unwrap_or(rest);
        vec![assets_dir.join(rest), assets_dir.join(without_pkg)]
    } else if let Some(abs) = filename.strip_prefix("file://") {
        vec![PathBuf::from(abs)]
    } else {
        vec![urdf_dir.join(filename), assets_dir.join(filename)]
    };
    candidates.into_iter().find(|p| p.is_file())
}

impl RobotModel {
    /// Loads a URDF file; mesh paths resolve against `assets_dir`.
    pub fn load(path: &Path, assets_dir: &Path) -> Result<Self, RobotError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| RobotError::Parse { file: file.clone(), message: e.to_string() })?;
        Self::from_urdf_str(&text, &file, path.parent().unwrap_or(Path::new(".")), assets_dir)
    }

    /// Parses URDF text; `file` names it in errors.
    pub fn from_urdf_str(text: &str, file: &str, urdf_dir: &Path, assets_dir: &Path) -> Result<Self, RobotError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse { file: file.to_owned(), message: e.to_string() })?;
        let link_index = |name: &str| robot.links.iter().position(|l| l.name == name);
        let mut links = Vec::with_capacity(robot.links.len());
        for l in &robot.links {
            let convert = |origin: &urdf_rs::Pose, geometry: &urdf_rs::Geometry| -> Result<LinkShape, RobotError> {
                let bad = |message: String| RobotError::BadLink { file: file.to_owned(), link: l.name.clone(), message };
                if !finite_pose(origin) {
                    return Err(bad("a geometry origin has a non-finite number".into()));
                }
                let positive = |what: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(v) } else { Err(bad(format!("{what} must be > 0, got {v}"))) };
                let geometry = match geometry {
                    urdf_rs::Geometry::Box { size } => {
                        let [x, y, z] = size.0;
                        LinkGeometry::Box { size: DVec3::new(positive("box size", x)?, positive("box size", y)?, positive("box size", z)?) }
                    }
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        LinkGeometry::Cylinder { radius: positive("cylinder radius", *radius)?, length: positive("cylinder length", *length)? }
                    }
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        LinkGeometry::Capsule { radius: positive("capsule radius", *radius)?, length: positive("capsule length", *length)? }
                    }
                    urdf_rs::Geometry::Sphere { radius } => LinkGeometry::Sphere { radius: positive("sphere radius", *radius)? },
                    urdf_rs::Geometry::Mesh { filename, scale } => {
                        let path = resolve_mesh_path(filename, urdf_dir, assets_dir)
                            .ok_or_else(|| bad(format!("mesh file \"{filename}\" not found (looked next to the URDF and in {})", assets_dir.display())))?;
                        let scale = scale.as_ref().map_or(DVec3::ONE, |s| DVec3::from_array(s.0));
                        LinkGeometry::Mesh { path, scale }
                    }
                };
                Ok(LinkShape { origin: pose_to_affine(origin), geometry })
            };
            links.push(Link {
                name: l.name.clone(),
                parent_joint: None,
                visuals: l.visual.iter().map(|v| convert(&v.origin, &v.geometry)).collect::<Result<_, _>>()?,
                collisions: l.collision.iter().map(|c| convert(&c.origin, &c.geometry)).collect::<Result<_, _>>()?,
            });
        }
        let mut joints = Vec::with_capacity(robot.joints.len());
        for (ji, j) in robot.joints.iter().enumerate() {
            let bad = |message: String| RobotError::BadJoint { file: file.to_owned(), joint: j.name.clone(), message };
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(RobotError::UnsupportedJoint { file: file.to_owned(), joint: j.name.clone(), kind: format!("{other:?}").to_lowercase() });
                }
            };
            let find = |role: &'static str, name: &str| {
                link_index(name).ok_or_else(|| RobotError::UnknownLink { file: file.to_owned(), joint: j.name.clone(), role, link: name.to_owned() })
            };
            let parent_link = find("parent", &j.parent.link)?;
            let child_link = find("child", &j.child.link)?;
            if let Some(first) = links[child_link].parent_joint {
                return Err(RobotError::TwoParents {
                    file: file.to_owned(),
                    link: j.child.link.clone(),
                    first: robot.joints[first].name.clone(),
                    second: j.name.clone(),
                });
            }
            links[child_link].parent_joint = Some(ji);
            if !finite_pose(&j.origin) {
                return Err(bad("origin has a non-finite number".into()));
            }
            let axis = DVec3::from_array(j.axis.xyz.0);
            if kind != JointKind::Fixed && !(axis.is_finite() && axis.length() > 1e-9) {
                return Err(bad(format!("axis must be a non-zero vector, got ({}, {}, {})", axis.x, axis.y, axis.z)));
            }
            let (lower, upper) = match kind {
                JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                JointKind::Fixed => (0.0, 0.0),
                _ => (j.limit.lower, j.limit.upper),
            };
            if kind != JointKind::Continuous && !(lower.is_finite() && upper.is_finite() && lower <= upper) {
                return Err(bad(format!("limit lower {lower} must not exceed upper {upper}")));
            }
            let velocity = j.limit.velocity;
            if kind != JointKind::Fixed && !(velocity.is_finite() && velocity > 0.0) {
                return Err(bad(format!("limit velocity must be > 0, got {velocity}")));
            }
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent_link,
                child_link,
                origin: pose_to_affine(&j.origin),
                axis: if kind == JointKind::Fixed { DVec3::Z } else { axis.normalize() },
                lower,
                upper,
                velocity,
            });
        }
        let roots: Vec<usize> = (0..links.len()).filter(|&i| links[i].parent_joint.is_none()).collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|&i| links[i].name.as_str()).collect();
            return Err(RobotError::Roots { file: file.to_owned(), found: roots.len(), links: names.join(", ") });
        }
        let model = Self { name: robot.name.clone(), file: file.to_owned(), links, joints, root: roots[0] };
        // A cycle leaves some link unreachable from the root.
        for (i, link) in model.links.iter().enumerate() {
            let mut at = i;
            let mut steps = 0;
            while let Some(j) = model.links[at].parent_joint {
                at = model.joints[j].parent_link;
                steps += 1;
                if steps > model.links.len() {
                    return Err(RobotError::BadLink { file: file.to_owned(), link: link.name.clone(), message: "is part of a joint cycle".into() });
                }
            }
        }
        Ok(model)
    }

    pub fn link(&self, name: &str) -> Result<usize, RobotError> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| RobotError::NoSuchLink { file: self.file.clone(), link: name.to_owned() })
    }

    /// Actuated joints in tree order (parents first): the order of a joint vector `q`.
    pub fn actuated_joints(&self) -> Vec<usize> {
        let mut order = Vec::new();
        let mut stack = vec![self.root];
        while let Some(link) = stack.pop() {
            let mut children: Vec<usize> = (0..self.joints.len()).filter(|&j| self.joints[j].parent_link == link).collect();
            children.reverse();
            for j in children {
                if self.joints[j].is_actuated() {
                    order.push(j);
                }
                stack.push(self.joints[j].child_link);
            }
        }
        order
    }

    /// The links that move rigidly with `tip`: the child of the last moving joint on the way to
    /// it, and every link fixed below that one (for G: wrist 3, flange, gripper, fingers, camera).
    pub fn hand_links(&self, tip: usize) -> Vec<usize> {
        let mut hand_root = tip;
        while let Some(j) = self.links[hand_root].parent_joint {
            if self.joints[j].is_actuated() {
                break;
            }
            hand_root = self.joints[j].parent_link;
        }
        let mut hand = vec![hand_root];
        let mut i = 0;
        while i < hand.len() {
            let link = hand[i];
            hand.extend(self.joints.iter().filter(|j| j.parent_link == link && !j.is_actuated()).map(|j| j.child_link));
            i += 1;
        }
        hand.sort();
        hand
    }

    /// The links that sit on the arm's mount: those reached from the root through at most one
    /// moving joint (for a UR5: the base and the shoulder, which turns on it). Their shapes
    /// rest on the pedestal; every other link must keep off it.
    pub fn mount_links(&self) -> Vec<usize> {
        (0..self.links.len()).filter(|&l| self.path_to(l).iter().filter(|&&j| self.joints[j].is_actuated()).count() <= 1).collect()
    }

    /// The joints from the root to `link`, root first.
    pub fn path_to(&self, link: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut at = link;
        while let Some(j) = self.links[at].parent_joint {
            path.push(j);
            at = self.joints[j].parent_link;
        }
        path.reverse();
        path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINKS: &str = r#"<robot name="r">
  <link name="base"/>
  <link name="arm"><collision><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision></link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>"#;

    fn load(text: &str) -> Result<RobotModel, RobotError> {
        RobotModel::from_urdf_str(text, "r.urdf", Path::new("."), Path::new("assets"))
    }

    #[test]
    fn loads_a_small_chain() {
        let m = load(TWO_LINKS).unwrap();
        assert_eq!(m.links[m.root].name, "base");
        assert_eq!(m.actuated_joints(), vec![0]);
        assert_eq!(m.links[1].collisions[0].geometry, LinkGeometry::Cylinder { radius: 0.05, length: 0.3 });
    }

    #[test]
    fn unknown_link_names_the_joint_and_link() {
        let e = load(&TWO_LINKS.replace(r#"<parent link="base"/>"#, r#"<parent link="bsae"/>"#)).unwrap_err();
        assert_eq!(e.to_string(), "r.urdf: joint \"j1\": its parent link \"bsae\" is not defined");
    }

    #[test]
    fn missing_joint_parent_is_an_error() {
        let e = load(&TWO_LINKS.replace(r#"<parent link="base"/>"#, "")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("r.urdf: cannot read the URDF: ") && msg.contains("parent"), "{msg}");
    }

    #[test]
    fn bad_number_is_an_error() {
        let e = load(&TWO_LINKS.replace(r#"xyz="0 0 0.1""#, r#"xyz="0 0 zero""#)).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("r.urdf: cannot read the URDF: "), "{msg}");
        let e = load(&TWO_LINKS.replace(r#"radius="0.05""#, r#"radius="-0.05""#)).unwrap_err();
        assert_eq!(e.to_string(), "r.urdf: link \"arm\": cylinder radius must be > 0, got -0.05");
        let e = load(&TWO_LINKS.replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#)).unwrap_err();
        assert_eq!(e.to_string(), "r.urdf: joint \"j1\": axis must be a non-zero vector, got (0, 0, 0)");
    }

    #[test]
    fn a_second_root_is_an_error() {
        let e = load(&TWO_LINKS.replace(r#"<link name="base"/>"#, r#"<link name="base"/><link name="stray"/>"#)).unwrap_err();
        assert_eq!(e.to_string(), "r.urdf: expected one root link, found 2: base, stray");
    }

    #[test]
    fn the_mount_links_are_those_before_the_second_moving_joint() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let ur5 = RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let names: Vec<&str> = ur5.mount_links().into_iter().map(|l| ur5.links[l].name.as_str()).collect();
        assert!(names.contains(&"base_link") && names.contains(&"shoulder_link"), "{names:?}");
        assert!(!names.contains(&"upper_arm_link") && !names.contains(&"wrist_3_link"), "{names:?}");
    }

    #[test]
    fn package_paths_resolve_against_assets() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let found = resolve_mesh_path("package://ur_description/urdf/ur5.urdf", Path::new("/nowhere"), &assets);
        assert_eq!(found, Some(assets.join("urdf/ur5.urdf")));
        assert_eq!(resolve_mesh_path("package://x/missing.stl", Path::new("/nowhere"), &assets), None);
    }
}
