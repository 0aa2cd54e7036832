//! Scene edits as plain operations on a [`SceneSpec`], with undo and redo: what the editor does,
//! without a window. Every edit is checked by the loader's own validation, so an edit that
//! breaks the scene (an apple inside a branch, a base off the ground) is refused with the
//! loader's message and leaves the scene as it was. Pure: no Bevy.

use std::path::Path;

use glam::DVec3;

use super::spec::{AppleSpec, ApplesSpec, ArmRole, SceneSpec, TreeParams, TreeSpec};
use super::tree::{STEM_LENGTH, SceneGeometry};
use super::{SceneError, load_scene_str, scene_to_ron};

/// What an edit acts on: the scene's parts, by index in the scene's lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    Apple(usize),
    Branch(usize),
    Leaf(usize),
    ArmBase(ArmRole),
}

/// One edit.
#[derive(Clone, Debug, PartialEq)]
pub enum Edit {
    /// Moves a part by `by` (a branch moves whole, both ends).
    Translate { part: Part, by: DVec3 },
    /// Hangs a new apple of `radius` on a stem below `attach`, a point on a branch's underside.
    AddApple { attach: DVec3, radius: f64 },
    Delete(Part),
    /// Sets the procedural tree's parameters (the apples are hung again on the new tree if they
    /// are procedural).
    SetTree(TreeParams),
    /// Grows the procedural tree, and hangs procedural apples, from new seeds.
    Reseed { tree: u64, apples: Option<u64> },
    /// Turns a procedural tree and procedural apples into explicit branches, leaves and apples,
    /// the same ones, so they can be edited piece by piece.
    Bake,
}

/// Why an edit was refused.
#[derive(Debug)]
pub enum EditError {
    /// The edit does not apply to this scene (which part, and why).
    NotApplicable(String),
    /// The edited scene fails the loader's checks: its message, as for a file.
    Invalid(SceneError),
}

impl std::fmt::Display for EditError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EditError::NotApplicable(why) => f.write_str(why),
            EditError::Invalid(e) => write!(f, "{e}"),
        }
    }
}

/// A scene being edited: its spec, the undo and redo stacks, and where it came from.
pub struct SceneEditor {
    spec: SceneSpec,
    undo: Vec<SceneSpec>,
    redo: Vec<SceneSpec>,
    /// The file's name, for messages; and its leading comment lines, kept on save.
    file: String,
    header: String,
    assets_dir: std::path::PathBuf,
    /// Edited since it was opened or last saved.
    unsaved: bool,
}

impl SceneEditor {
    /// Opens scene text (`file` names it in messages); refuses a scene the loader refuses.
    pub fn open(text: &str, file: &str, assets_dir: &Path) -> Result<Self, SceneError> {
        let scene = load_scene_str(text, file, assets_dir)?;
        let header: String = text.lines().take_while(|l| l.trim_start().starts_with("//")).map(|l| format!("{l}\n")).collect();
        Ok(Self { spec: scene.spec, undo: Vec::new(), redo: Vec::new(), file: file.to_owned(), header, assets_dir: assets_dir.to_owned(), unsaved: false })
    }

    /// The scene as the loader makes it: geometry generated, URDFs read.
    pub fn load(&self) -> Result<super::LoadedScene, SceneError> {
        load_scene_str(&scene_to_ron(&self.spec), &self.file, &self.assets_dir)
    }

    /// Whether there are edits not yet saved.
    pub fn unsaved(&self) -> bool {
        self.unsaved
    }

    /// Writes the scene to `path` (see [`to_ron`](Self::to_ron)).
    pub fn save(&mut self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_ron())?;
        self.unsaved = false;
        Ok(())
    }

    pub fn spec(&self) -> &SceneSpec {
        &self.spec
    }

    /// Applies `edit` if the scene still loads after it; else leaves it as it was.
    pub fn apply(&mut self, edit: &Edit) -> Result<(), EditError> {
        let mut next = self.spec.clone();
        edited(&mut next, edit)?;
        self.check(&next).map_err(EditError::Invalid)?;
        self.undo.push(std::mem::replace(&mut self.spec, next));
        self.redo.clear();
        self.unsaved = true;
        Ok(())
    }

    /// Undoes the last edit; false if there is none.
    pub fn undo(&mut self) -> bool {
        let Some(previous) = self.undo.pop() else { return false };
        self.redo.push(std::mem::replace(&mut self.spec, previous));
        self.unsaved = true;
        true
    }

    /// Redoes the last undone edit; false if there is none.
    pub fn redo(&mut self) -> bool {
        let Some(next) = self.redo.pop() else { return false };
        self.undo.push(std::mem::replace(&mut self.spec, next));
        self.unsaved = true;
        true
    }

    /// The scene as RON, as it would be saved: the file's leading comment lines and a line
    /// saying it was edited, then the scene. Comments inside the scene are not kept.
    pub fn to_ron(&self) -> String {
        format!("{}// Saved by `pomona edit` (comments inside the scene are not kept).\n{}\n", self.header, scene_to_ron(&self.spec))
    }

    fn check(&self, spec: &SceneSpec) -> Result<(), SceneError> {
        // Validated as the text it would be saved as, so a message's line and column point
        // into the file the user would get.
        load_scene_str(&scene_to_ron(spec), &self.file, &self.assets_dir).map(|_| ())
    }
}

/// `spec` with `edit` made (not yet validated).
fn edited(spec: &mut SceneSpec, edit: &Edit) -> Result<(), EditError> {
    let refuse = |why: &str| Err(EditError::NotApplicable(why.to_owned()));
    match edit {
        Edit::Translate { part: Part::ArmBase(role), by } => {
            let Some(arm) = spec.arms.iter_mut().find(|a| a.role == *role) else { return refuse("the scene has no such arm") };
            arm.base.position += *by;
        }
        Edit::Translate { part, by } => match part_mut(spec, *part)? {
            PartMut::Apple(a) => a.position += *by,
            PartMut::Branch(b) => {
                b.a += *by;
                b.b += *by;
            }
            PartMut::Leaf(l) => l.center += *by,
        },
        Edit::AddApple { attach, radius } => {
            let ApplesSpec::Explicit(apples) = &mut spec.apples else { return refuse("the apples are procedural: bake them first") };
            apples.push(AppleSpec { label: None, position: *attach - DVec3::Z * (STEM_LENGTH + radius), radius: *radius });
        }
        Edit::Delete(Part::ArmBase(_)) => return refuse("a scene needs both arms"),
        Edit::Delete(part) => {
            let (list_len, index) = match (part, &mut spec.apples, &mut spec.tree) {
                (Part::Apple(i), ApplesSpec::Explicit(apples), _) => (apples.len(), *i),
                (Part::Branch(i), _, TreeSpec::Explicit(tree)) => (tree.branches.len(), *i),
                (Part::Leaf(i), _, TreeSpec::Explicit(tree)) => (tree.leaves.len(), *i),
                _ => return refuse("that part is procedural: bake the scene first"),
            };
            if index >= list_len {
                return refuse(&format!("no such part: {part:?} (the scene has {list_len})"));
            }
            match (part, &mut spec.apples, &mut spec.tree) {
                (Part::Apple(i), ApplesSpec::Explicit(apples), _) => drop(apples.remove(*i)),
                (Part::Branch(i), _, TreeSpec::Explicit(tree)) => drop(tree.branches.remove(*i)),
                (Part::Leaf(i), _, TreeSpec::Explicit(tree)) => drop(tree.leaves.remove(*i)),
                _ => unreachable!("checked above"),
            }
        }
        Edit::SetTree(params) => {
            let TreeSpec::Procedural(p) = &mut spec.tree else { return refuse("the tree is explicit: it has no parameters") };
            *p = params.clone();
        }
        Edit::Reseed { tree, apples } => {
            let TreeSpec::Procedural(p) = &mut spec.tree else { return refuse("the tree is explicit: it has no seed") };
            p.seed = *tree;
            if let (Some(seed), ApplesSpec::Procedural(a)) = (apples, &mut spec.apples) {
                a.seed = *seed;
            }
        }
        Edit::Bake => {
            if spec.row.as_ref().is_some_and(|r| r.trees > 1) {
                return refuse("a row's trees grow from the one procedural tree: baked, they would all be one explicit tree");
            }
            let geometry = SceneGeometry::build(&spec.tree, &spec.apples).map_err(|e| EditError::NotApplicable(format!("{e:?}")))?;
            spec.tree = TreeSpec::Explicit(super::spec::ExplicitTree { branches: geometry.branches, leaves: geometry.leaves });
            spec.apples = ApplesSpec::Explicit(geometry.apples);
        }
    }
    Ok(())
}

enum PartMut<'a> {
    Apple(&'a mut AppleSpec),
    Branch(&'a mut super::spec::BranchSpec),
    Leaf(&'a mut super::spec::LeafSpec),
}

fn part_mut(spec: &mut SceneSpec, part: Part) -> Result<PartMut<'_>, EditError> {
    let found = match (part, &mut spec.apples, &mut spec.tree) {
        (Part::Apple(i), ApplesSpec::Explicit(apples), _) => apples.get_mut(i).map(PartMut::Apple),
        (Part::Branch(i), _, TreeSpec::Explicit(tree)) => tree.branches.get_mut(i).map(PartMut::Branch),
        (Part::Leaf(i), _, TreeSpec::Explicit(tree)) => tree.leaves.get_mut(i).map(PartMut::Leaf),
        (Part::ArmBase(_), _, _) => None,
        _ => return Err(EditError::NotApplicable("that part is procedural: bake the scene first".to_owned())),
    };
    found.ok_or_else(|| EditError::NotApplicable(format!("no such part: {part:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::default_assets_dir;

    fn open(name: &str) -> SceneEditor {
        let path = format!("{}/scenes/{name}", env!("CARGO_MANIFEST_DIR"));
        SceneEditor::open(&std::fs::read_to_string(&path).unwrap(), &path, &default_assets_dir()).unwrap()
    }

    fn reloaded(editor: &SceneEditor) -> SceneSpec {
        load_scene_str(&editor.to_ron(), "saved.ron", &default_assets_dir()).expect("a saved scene loads").spec
    }

    #[test]
    fn moving_an_apple_and_a_base_saves_and_loads_back_the_same() {
        let mut e = open("lab.ron");
        let before = e.spec().clone();
        e.apply(&Edit::Translate { part: Part::Apple(0), by: DVec3::new(0.0, 0.0, -0.02) }).unwrap();
        e.apply(&Edit::Translate { part: Part::ArmBase(ArmRole::Search), by: DVec3::new(0.05, 0.0, 0.0) }).unwrap();
        let ApplesSpec::Explicit(apples) = &e.spec().apples else { panic!("lab apples are explicit") };
        let ApplesSpec::Explicit(old) = &before.apples else { unreachable!() };
        assert!((apples[0].position - old[0].position - DVec3::new(0.0, 0.0, -0.02)).length() < 1e-12);
        assert_eq!(reloaded(&e), *e.spec());
        assert!(e.to_ron().starts_with("//"), "the file's leading comment is kept");
    }

    #[test]
    fn undo_and_redo_walk_the_edits_back_and_forth() {
        let mut e = open("lab.ron");
        let start = e.spec().clone();
        e.apply(&Edit::Delete(Part::Leaf(0))).unwrap();
        let one = e.spec().clone();
        e.apply(&Edit::Delete(Part::Leaf(0))).unwrap();
        let two = e.spec().clone();
        assert!(one != start && two != one);
        assert!(e.undo());
        assert_eq!(*e.spec(), one);
        assert!(e.undo());
        assert_eq!(*e.spec(), start);
        assert!(!e.undo());
        assert!(e.redo() && e.redo());
        assert_eq!(*e.spec(), two);
        assert!(!e.redo());
        // A new edit drops what could be redone.
        assert!(e.undo());
        e.apply(&Edit::Translate { part: Part::Leaf(0), by: DVec3::X * 0.01 }).unwrap();
        assert!(!e.redo());
    }

    #[test]
    fn an_added_apple_hangs_on_its_stem_and_one_inside_another_is_refused() {
        let mut e = open("lab.ron");
        let ApplesSpec::Explicit(apples) = e.spec().apples.clone() else { panic!("lab apples are explicit") };
        let n = apples.len();
        let top = crate::scene::tree::stem_top(&apples[0]);
        let err = e.apply(&Edit::AddApple { attach: top, radius: apples[0].radius }).unwrap_err();
        assert!(err.to_string().contains("overlaps"), "{err}");
        // 12 cm along the row from it (clear of wood), the new apple hangs its stem's length below
        // the point.
        let attach = top + DVec3::X * 0.12;
        e.apply(&Edit::AddApple { attach, radius: 0.04 }).unwrap();
        let ApplesSpec::Explicit(now) = &e.spec().apples else { unreachable!() };
        assert_eq!(now.len(), n + 1);
        assert!((crate::scene::tree::stem_top(&now[n]) - attach).length() < 1e-12);
        assert_eq!(reloaded(&e), *e.spec());
    }

    #[test]
    fn an_edit_that_breaks_the_scene_is_refused_with_the_loaders_message_and_changes_nothing() {
        let mut e = open("lab.ron");
        let start = e.spec().clone();
        // An apple sunk into the ground.
        let err = e.apply(&Edit::Translate { part: Part::Apple(0), by: DVec3::new(0.0, 0.0, -5.0) }).unwrap_err();
        let EditError::Invalid(SceneError::Invalid { field, .. }) = &err else { panic!("{err}") };
        assert!(field.starts_with("apples"), "{field}");
        assert!(err.to_string().contains("lab.ron:"), "located in the file: {err}");
        assert_eq!(*e.spec(), start);
        assert!(!e.undo(), "a refused edit is not on the undo stack");
        assert!(matches!(e.apply(&Edit::Delete(Part::Apple(99))), Err(EditError::NotApplicable(_))));
        assert!(matches!(e.apply(&Edit::Delete(Part::ArmBase(ArmRole::Grasp))), Err(EditError::NotApplicable(_))));
    }

    #[test]
    fn a_baked_orchard_is_the_same_tree_and_apples_and_can_then_be_edited_piece_by_piece() {
        let mut e = open("orchard.ron");
        let procedural = SceneGeometry::build(&e.spec().tree, &e.spec().apples).unwrap();
        assert!(matches!(e.apply(&Edit::Delete(Part::Apple(0))), Err(EditError::NotApplicable(_))), "procedural apples are not edited one by one");
        e.apply(&Edit::Bake).unwrap();
        let baked = SceneGeometry::build(&e.spec().tree, &e.spec().apples).unwrap();
        assert_eq!(baked, procedural);
        e.apply(&Edit::Delete(Part::Apple(0))).unwrap();
        e.apply(&Edit::Translate { part: Part::Branch(5), by: DVec3::new(0.0, 0.01, 0.0) }).unwrap();
        assert_eq!(reloaded(&e), *e.spec());
    }

    #[test]
    fn reseeding_grows_another_tree_and_undo_brings_the_first_back() {
        let mut e = open("orchard.ron");
        let first = SceneGeometry::build(&e.spec().tree, &e.spec().apples).unwrap();
        e.apply(&Edit::Reseed { tree: 12, apples: Some(6) }).unwrap();
        let second = SceneGeometry::build(&e.spec().tree, &e.spec().apples).unwrap();
        assert_ne!(first.branches, second.branches);
        let TreeSpec::Procedural(p) = e.spec().tree.clone() else { unreachable!() };
        e.apply(&Edit::SetTree(TreeParams { crown_width: 1.2, ..p })).unwrap();
        assert!(e.undo() && e.undo());
        assert_eq!(SceneGeometry::build(&e.spec().tree, &e.spec().apples).unwrap(), first);
    }
}
