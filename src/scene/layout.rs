//! The world a scene describes, as a flat list of primitive parts with world poses and materials.
//!
//! The world plugin spawns these as Rapier colliders, the viewer draws them, and the cameras (later)
//! ray-cast against the same primitives, so all three agree on the geometry by construction.

use glam::{DQuat, DVec3};

use super::Material;
use super::spec::{BinSpec, SceneSpec};
use super::tree::SceneGeometry;

/// A primitive shape in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    Sphere { radius: f64 },
    /// Capsule along the local Z axis: segment from −`half_length` to +`half_length`, swept by `radius`.
    Capsule { half_length: f64, radius: f64 },
    Cuboid { half_extents: DVec3 },
}

/// A rigid pose in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub translation: DVec3,
    pub rotation: DQuat,
}

impl Pose {
    pub fn from_translation(translation: DVec3) -> Self {
        Self { translation, rotation: DQuat::IDENTITY }
    }
}

/// What a part is, with its index in the scene's lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PartKind {
    Ground,
    Branch(usize),
    Leaf(usize),
    Apple(usize),
    BinWall(usize),
    /// The stand under arm `i` of the scene's `arms` list.
    Pedestal(usize),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    pub kind: PartKind,
    pub primitive: Primitive,
    pub pose: Pose,
    pub material: Material,
}

impl PartKind {
    /// A key unique to this part, for its colour variation.
    pub fn key(self) -> u64 {
        let (tag, index) = match self {
            PartKind::Ground => (0, 0),
            PartKind::Branch(i) => (1, i),
            PartKind::Leaf(i) => (2, i),
            PartKind::Apple(i) => (3, i),
            PartKind::BinWall(i) => (4, i),
            PartKind::Pedestal(i) => (5, i),
        };
        (tag << 32) | index as u64
    }

    /// The part as reports name it: its kind and its index in the scene's lists (a procedural
    /// tree's as `edit --bake` writes them).
    pub fn label(self) -> String {
        match self {
            PartKind::Ground => "ground".to_owned(),
            PartKind::Branch(i) => format!("branch {i}"),
            PartKind::Leaf(i) => format!("leaf {i}"),
            PartKind::Apple(i) => format!("apple {i}"),
            PartKind::BinWall(i) => format!("bin wall {i}"),
            PartKind::Pedestal(i) => format!("pedestal {i}"),
        }
    }
}

/// Leaves are plates this thick, metres.
pub const LEAF_THICKNESS: f64 = 0.002;
/// Leaves are this much narrower than long.
pub const LEAF_ASPECT: f64 = 0.6;
/// Arms standing above the ground stand on a square pedestal this wide (half width), metres.
pub const PEDESTAL_HALF_WIDTH: f64 = 0.1;
/// Bin walls are this thick, metres.
pub const BIN_WALL: f64 = 0.01;

/// A capsule from `a` to `b` as a primitive and a pose.
pub fn capsule_between(a: DVec3, b: DVec3, radius: f64) -> (Primitive, Pose) {
    let axis = b - a;
    let rotation = if axis.length_squared() > 1e-18 {
        DQuat::from_rotation_arc(DVec3::Z, axis.normalize())
    } else {
        DQuat::IDENTITY
    };
    (Primitive::Capsule { half_length: axis.length() / 2.0, radius }, Pose { translation: (a + b) / 2.0, rotation })
}

/// Every part of the scene but the arms themselves: ground, branches, leaves, apples, bin, pedestals.
pub fn world_parts(spec: &SceneSpec, geometry: &SceneGeometry) -> Vec<Part> {
    let mut parts = vec![Part {
        kind: PartKind::Ground,
        primitive: Primitive::Cuboid { half_extents: DVec3::new(6.0, 6.0, 0.01) },
        pose: Pose::from_translation(DVec3::new(0.0, 0.0, -0.01)),
        material: Material::Ground,
    }];
    for (i, b) in geometry.branches.iter().enumerate() {
        let (primitive, pose) = capsule_between(b.a, b.b, b.radius);
        parts.push(Part { kind: PartKind::Branch(i), primitive, pose, material: Material::Bark });
    }
    for (i, leaf) in geometry.leaves.iter().enumerate() {
        let rotation = DQuat::from_rotation_arc(DVec3::Z, leaf.normal.normalize());
        let half = DVec3::new(leaf.size / 2.0, leaf.size * LEAF_ASPECT / 2.0, LEAF_THICKNESS / 2.0);
        parts.push(Part {
            kind: PartKind::Leaf(i),
            primitive: Primitive::Cuboid { half_extents: half },
            pose: Pose { translation: leaf.center, rotation },
            material: Material::Leaf,
        });
    }
    for (i, apple) in geometry.apples.iter().enumerate() {
        parts.push(Part {
            kind: PartKind::Apple(i),
            primitive: Primitive::Sphere { radius: apple.radius },
            pose: Pose::from_translation(apple.position),
            material: Material::Apple,
        });
    }
    for (i, (primitive, pose)) in bin_walls(&spec.bin).into_iter().enumerate() {
        parts.push(Part { kind: PartKind::BinWall(i), primitive, pose, material: Material::Bin });
    }
    for (i, arm) in spec.arms.iter().enumerate() {
        if let Some((center, half_extents)) = pedestal_box(arm.base.position) {
            parts.push(Part { kind: PartKind::Pedestal(i), primitive: Primitive::Cuboid { half_extents }, pose: Pose::from_translation(center), material: Material::Arm });
        }
    }
    parts
}

/// The pedestal under an arm's base (centre, half extents; world, axis-aligned): a column
/// from the ground up to the base, none for a base on the ground.
pub fn pedestal_box(base: DVec3) -> Option<(DVec3, DVec3)> {
    (base.z > 0.01).then(|| (DVec3::new(base.x, base.y, base.z / 2.0), DVec3::new(PEDESTAL_HALF_WIDTH, PEDESTAL_HALF_WIDTH, base.z / 2.0)))
}

/// Whether every ball (world: centre, radius) keeps `margin` from the pedestal under `base`:
/// the arm's own mount, which it knows as it knows its links.
pub fn clear_of_pedestal(base: DVec3, balls: impl IntoIterator<Item = (DVec3, f64)>, margin: f64) -> bool {
    let Some((center, half)) = pedestal_box(base) else { return true };
    balls.into_iter().all(|(c, r)| ((c - center).abs() - half).max(DVec3::ZERO).length() > r + margin)
}

/// What rides on a row's platform with the arms: their pedestals and the bin's walls.
pub fn rides_platform(kind: PartKind) -> bool {
    matches!(kind, PartKind::Pedestal(_) | PartKind::BinWall(_))
}

/// An arm's base frame `written` (as the scene puts it) with a row's platform `at_m` metres
/// along the row.
pub fn carried_base(at_m: f64, written: &glam::DAffine3) -> glam::DAffine3 {
    glam::DAffine3::from_translation(DVec3::X * at_m) * *written
}

/// The parts the platform carries, where it has carried them: the platform `at_m` metres along
/// the row from where the scene puts them.
pub fn carried_parts(parts: &[Part], at_m: f64) -> impl Iterator<Item = (PartKind, Pose)> + '_ {
    let offset = DVec3::X * at_m;
    parts.iter().filter(move |p| at_m != 0.0 && rides_platform(p.kind)).map(move |p| (p.kind, Pose { translation: p.pose.translation + offset, rotation: p.pose.rotation }))
}

/// The bin's floor and four walls.
fn bin_walls(bin: &BinSpec) -> Vec<(Primitive, Pose)> {
    let he = bin.half_extents;
    let t = BIN_WALL / 2.0;
    let c = bin.position;
    let cuboid = |half: DVec3, at: DVec3| (Primitive::Cuboid { half_extents: half }, Pose::from_translation(at));
    vec![
        cuboid(DVec3::new(he.x + BIN_WALL, he.y + BIN_WALL, t), c + DVec3::new(0.0, 0.0, t)),
        cuboid(DVec3::new(t, he.y + BIN_WALL, he.z), c + DVec3::new(he.x + t, 0.0, he.z)),
        cuboid(DVec3::new(t, he.y + BIN_WALL, he.z), c + DVec3::new(-he.x - t, 0.0, he.z)),
        cuboid(DVec3::new(he.x, t, he.z), c + DVec3::new(0.0, he.y + t, he.z)),
        cuboid(DVec3::new(he.x, t, he.z), c + DVec3::new(0.0, -he.y - t, he.z)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ball_is_clear_of_the_pedestal_by_its_distance_to_the_column() {
        let base = DVec3::new(1.0, 0.0, 0.6);
        // The column spans x, y in 0.9..1.1 and z in 0..0.6.
        let clear = |c: DVec3, r: f64| clear_of_pedestal(base, [(c, r)], 0.01);
        assert!(!clear(DVec3::new(1.0, 0.0, 0.3), 0.01), "inside");
        assert!(!clear(DVec3::new(0.86, 0.0, 0.5), 0.05), "4 cm beside a face, 5 cm ball");
        assert!(clear(DVec3::new(0.8, 0.0, 0.5), 0.05), "10 cm beside it");
        assert!(!clear(DVec3::new(0.88, 0.05, 0.64), 0.05), "over the top edge, 4.5 cm away");
        assert!(clear(DVec3::new(0.84, 0.0, 0.7), 0.05), "above and beside the top edge, 11.7 cm from it");
        assert!(clear_of_pedestal(base.with_z(0.0), [(DVec3::ZERO, 1.0)], 0.0), "a base on the ground has none");
    }

    #[test]
    fn capsule_between_points_spans_them() {
        let (a, b) = (DVec3::new(1.0, 2.0, 3.0), DVec3::new(1.0, 2.6, 3.8));
        let (prim, pose) = capsule_between(a, b, 0.05);
        let Primitive::Capsule { half_length, .. } = prim else { panic!("not a capsule") };
        let tip = pose.translation + pose.rotation * DVec3::Z * half_length;
        assert!((tip - b).length() < 1e-12);
        assert!((half_length - 0.5).abs() < 1e-12);
    }
}
