//! Scene files: the data model, loading with precise errors, validation, and the tree generator.
//! Pure: no Bevy. Loading a scene also loads its arms' URDFs (`robot::model`, pure too), so that a
//! bad URDF is reported like any other scene error.

pub mod bend;
pub mod edit;
pub mod foliage;
pub mod layout;
mod locate;
mod material;
mod spec;
mod training;
pub mod tree;
mod validate;

pub use locate::{PathSeg, TextPos, locate, path_to_string};
pub use material::Material;
pub use spec::*;
pub use tree::SceneGeometry;

use std::path::{Path, PathBuf};

use crate::robot::model::RobotModel;

/// Everything that can be wrong with a scene file. Each message names the file, and where RON or
/// the locator can tell, the line and column.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read the scene file: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}:{line}:{col}: {message}")]
    Syntax { file: String, line: usize, col: usize, message: String },
    #[error("{}{}: {field}: {message}", .file, .pos.map(|p| format!(":{}:{}", p.line, p.col)).unwrap_or_default())]
    Invalid { file: String, pos: Option<TextPos>, field: String, message: String },
}

impl SceneError {
    /// The field path of a semantic error (`apples[1].radius`), for tests and tools.
    pub fn field(&self) -> Option<&str> {
        match self {
            SceneError::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }
}

/// A scene that parsed and validated, with its generated geometry.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The file it came from, as given.
    pub path: PathBuf,
    pub spec: SceneSpec,
    /// Branches, leaves and apples, generated or copied from the file.
    pub geometry: SceneGeometry,
    /// The `assets/` folder URDF paths are resolved against.
    pub assets_dir: PathBuf,
    /// The robot model of each arm, in the order of `spec.arms`.
    pub robots: Vec<RobotModel>,
}

impl LoadedScene {
    /// The grasp arm's index in `spec.arms` and `robots`.
    pub fn grasp_arm(&self) -> usize {
        self.spec.arms.iter().position(|a| a.role == ArmRole::Grasp).expect("a loaded scene has a grasp arm")
    }

    /// The same scene with a procedural tree's and procedural apples' seeds replaced by seeds
    /// derived from `seed` (`--tree-seed`), and its geometry generated anew. A scene with
    /// neither procedural is refused.
    pub fn with_tree_seed(&self, seed: u64) -> Result<LoadedScene, SceneError> {
        let mut spec = self.spec.clone();
        let mut any = false;
        if let TreeSpec::Procedural(tree) = &mut spec.tree {
            tree.seed = crate::rng::derive_seed(seed, "scene.tree");
            any = true;
        }
        if let ApplesSpec::Procedural(apples) = &mut spec.apples {
            apples.seed = crate::rng::derive_seed(seed, "scene.apples");
            any = true;
        }
        let file = self.path.display().to_string();
        let invalid = |message: String| SceneError::Invalid { file: file.clone(), pos: None, field: "tree".into(), message };
        if !any {
            return Err(invalid("--tree-seed needs a procedural tree or procedural apples; this scene has neither".into()));
        }
        let (geometry, robots) = validate::validate(&spec, &self.assets_dir).map_err(|issue| invalid(format!("with --tree-seed {seed}: {}: {}", path_to_string(&issue.path), issue.message)))?;
        Ok(LoadedScene { path: self.path.clone(), spec, geometry, assets_dir: self.assets_dir.clone(), robots })
    }
}

impl LoadedScene {
    /// The scene's first tree alone: a row without its other trees and platform (`pomona crop`
    /// measures a tree at a time; a row's trees are all of its one kind).
    pub fn first_tree(&self) -> Result<LoadedScene, SceneError> {
        if self.spec.row.is_none() {
            return Ok(self.clone());
        }
        let mut spec = self.spec.clone();
        spec.row = None;
        let file = self.path.display().to_string();
        let (geometry, robots) = validate::validate(&spec, &self.assets_dir).map_err(|issue| SceneError::Invalid { file, pos: None, field: path_to_string(&issue.path), message: issue.message })?;
        Ok(LoadedScene { path: self.path.clone(), spec, geometry, assets_dir: self.assets_dir.clone(), robots })
    }

    /// The scene with its free-space check's leaf rule replaced (`--leaves`): it travels with
    /// the scene, so recordings and bench rows carry it.
    pub fn with_leaves(&self, leaves: LeafRule) -> LoadedScene {
        let mut scene = self.clone();
        scene.spec.planning.leaves = leaves;
        scene
    }
}

/// The RON dialect scene files are read in: `Some(..)` may be left out, and so may the inner
/// brackets of an enum variant that wraps a struct (`Procedural(count: 20)`).
fn ron_options() -> ron::Options {
    ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .with_default_extension(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES)
}

/// Parses scene text without validating it.
pub fn parse_scene(text: &str, file: &str) -> Result<SceneSpec, SceneError> {
    ron_options().from_str(text).map_err(|e| {
        let (line, col) = (e.span.start.line, e.span.start.col);
        let message = match field_before(text, line, col) {
            Some(field) => format!("{field}: {}", e.code),
            None => e.code.to_string(),
        };
        SceneError::Syntax { file: file.to_owned(), line, col, message }
    })
}

/// The field name written just before a position (`radius:` in `radius: "big"`), if any: RON's
/// errors give the position of a bad value but not the field it belongs to.
fn field_before(text: &str, line: usize, col: usize) -> Option<&str> {
    let row = text.lines().nth(line.checked_sub(1)?)?;
    let before = row.get(..row.char_indices().nth(col.saturating_sub(1)).map_or(row.len(), |(i, _)| i))?;
    let key = before.trim_end().strip_suffix(':')?.trim_end();
    let start = key.rfind(|c: char| !(c.is_alphanumeric() || c == '_')).map_or(0, |i| i + 1);
    let name = &key[start..];
    (!name.is_empty() && !name.starts_with(|c: char| c.is_ascii_digit())).then_some(name)
}

/// Writes a scene as RON text that `parse_scene` reads back to the same value.
pub fn scene_to_ron(spec: &SceneSpec) -> String {
    let config = ron::ser::PrettyConfig::new().struct_names(false);
    ron_options().to_string_pretty(spec, config).expect("a SceneSpec always serialises")
}

/// Reads, parses and validates a scene file, and generates its geometry.
pub fn load_scene(path: &Path, assets_dir: &Path) -> Result<LoadedScene, SceneError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { file: file.clone(), source })?;
    load_scene_str(&text, &file, assets_dir).map(|mut scene| {
        scene.path = path.to_owned();
        scene
    })
}

/// As `load_scene`, for text already in memory; `file` names it in errors.
pub fn load_scene_str(text: &str, file: &str, assets_dir: &Path) -> Result<LoadedScene, SceneError> {
    let spec = parse_scene(text, file)?;
    let (geometry, robots) = validate::validate(&spec, assets_dir).map_err(|issue| SceneError::Invalid {
        file: file.to_owned(),
        pos: locate(text, &issue.path),
        field: path_to_string(&issue.path),
        message: issue.message,
    })?;
    Ok(LoadedScene { path: PathBuf::from(file), spec, geometry, assets_dir: assets_dir.to_owned(), robots })
}

/// The `assets/` folder: `$POMONA_ASSETS` if set, else `./assets` when the working directory has
/// one (a checkout, wherever the binary was built), else `assets/` beside the binary's `bin/`
/// (an installed tree, as `deploy/build-image.sh` lays it out), else the one next to the crate's
/// manifest.
pub fn default_assets_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("POMONA_ASSETS") {
        return PathBuf::from(dir);
    }
    let here = PathBuf::from("assets");
    let installed = std::env::current_exe().ok().and_then(|exe| Some(exe.parent()?.parent()?.join("assets")));
    [Some(here), installed].into_iter().flatten().find(|dir| dir.join("urdf").is_dir()).unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets"))
}
