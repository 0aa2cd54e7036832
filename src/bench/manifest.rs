//! What a bench output folder was made from: the inputs, the build, and the slice of episodes it
//! holds, so that shards run on many machines can be joined, and shards of different inputs or
//! builds refused. Pure: no Bevy.

use serde::{Deserialize, Serialize};

/// The manifest's format; a newer one is refused rather than misread.
pub const FORMAT: u32 = 1;

/// This build: the crate version and the git revision it was built from.
pub fn build_version() -> String {
    format!("{} ({})", env!("CARGO_PKG_VERSION"), env!("POMONA_GIT_REV"))
}

/// One deterministic slice of the episodes: those whose index in the full list is `index`
/// modulo `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// `I/N`, or `auto/N`: I from a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`) or a Slurm
    /// array job (`SLURM_ARRAY_TASK_ID`, counted from `SLURM_ARRAY_TASK_MIN`), read with `env`.
    pub fn parse(text: &str, env: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        let (index, count) = text.split_once('/').ok_or_else(|| format!("--shard {text}: expected I/N or auto/N"))?;
        let count: usize = count.parse().ok().filter(|n| *n > 0).ok_or_else(|| format!("--shard {text}: N must be a whole number ≥ 1"))?;
        let number = |name: &str, value: String| value.trim().parse::<usize>().map_err(|_| format!("--shard {text}: {name}={value} is not a whole number"));
        let index = if index == "auto" {
            if let Some(v) = env("JOB_COMPLETION_INDEX") {
                number("JOB_COMPLETION_INDEX", v)?
            } else if let Some(v) = env("SLURM_ARRAY_TASK_ID") {
                let id = number("SLURM_ARRAY_TASK_ID", v)?;
                let min = env("SLURM_ARRAY_TASK_MIN").map(|m| number("SLURM_ARRAY_TASK_MIN", m)).transpose()?.unwrap_or(0);
                id.checked_sub(min).ok_or_else(|| format!("--shard {text}: SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}"))?
            } else {
                return Err(format!("--shard {text}: neither JOB_COMPLETION_INDEX (Kubernetes) nor SLURM_ARRAY_TASK_ID (Slurm) is set"));
            }
        } else {
            index.parse().map_err(|_| format!("--shard {text}: I must be a whole number or `auto`"))?
        };
        if index >= count {
            return Err(format!("--shard {text}: shard index {index} is not below the shard count {count}"));
        }
        Ok(Shard { index, count })
    }

    /// The indices, out of `total`, this shard runs.
    pub fn indices(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count).collect()
    }
}

/// A scene the bench ran, with a digest of its file, so shards made from edited scenes differ.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneInput {
    pub path: String,
    pub digest: String,
}

/// Everything the episode list and their results depend on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    pub scenes: Vec<SceneInput>,
    pub seeds: [u64; 2],
    pub strategies: Vec<String>,
    /// The free-space check's leaf rules run (empty in manifests written before there was a
    /// choice: the scenes' own).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub leaves: Vec<String>,
    pub max_sim_time_s: Option<f64>,
    /// Episodes over all shards.
    pub episodes: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub version: String,
    pub inputs: Inputs,
    pub shard: Shard,
    /// The indices, in the full episode list, of this folder's rows, in row order.
    pub episodes: Vec<usize>,
}

/// FNV-1a, 64 bits, in hex: a stable digest of a scene file's bytes (not for security).
pub fn digest(bytes: &[u8]) -> String {
    format!("{:016x}", crate::rng::fnv1a_from(crate::rng::FNV_START, bytes))
}

/// The full episode list's rows joined from shards, each given as its manifest and its rows.
/// Refuses shards of other inputs or builds, repeated or missing shards, and rows that do not
/// match their manifest.
pub fn merge<R: Clone>(shards: Vec<(String, Manifest, Vec<R>)>) -> Result<(Manifest, Vec<R>), String> {
    let Some((first_name, first, _)) = shards.first() else { return Err("bench merge: no folders given".into()) };
    let (first_name, first) = (first_name.clone(), first.clone());
    let mut slots: Vec<Option<R>> = vec![None; first.inputs.episodes];
    let mut seen = vec![false; first.shard.count];
    for (name, manifest, rows) in shards {
        if manifest.format > FORMAT {
            return Err(format!("{name}: manifest format {} is newer than this build reads ({FORMAT})", manifest.format));
        }
        if manifest.version != first.version {
            return Err(format!("{name}: made by pomona {}, but {first_name} by {}", manifest.version, first.version));
        }
        if manifest.inputs != first.inputs {
            return Err(format!("{name}: made from other inputs (scenes, seeds, strategies, leaf rules or time limit) than {first_name}"));
        }
        if manifest.shard.count != first.shard.count {
            return Err(format!("{name}: shard {}/{} of a split other than {first_name}'s ({} shards)", manifest.shard.index, manifest.shard.count, first.shard.count));
        }
        if std::mem::replace(&mut seen[manifest.shard.index], true) {
            return Err(format!("{name}: shard {}/{} is given twice", manifest.shard.index, manifest.shard.count));
        }
        if manifest.episodes != manifest.shard.indices(manifest.inputs.episodes) || rows.len() != manifest.episodes.len() {
            return Err(format!("{name}: its {} rows do not match the episodes its manifest lists for shard {}/{}", rows.len(), manifest.shard.index, manifest.shard.count));
        }
        for (i, row) in manifest.episodes.iter().zip(rows) {
            slots[*i] = Some(row);
        }
    }
    let missing: Vec<String> = seen.iter().enumerate().filter(|(_, s)| !**s).map(|(i, _)| format!("{i}/{}", first.shard.count)).collect();
    if !missing.is_empty() {
        return Err(format!("bench merge: shards {} are missing", missing.join(", ")));
    }
    let rows = slots.into_iter().map(|r| r.expect("every shard's rows placed")).collect();
    let whole = Manifest { shard: Shard::WHOLE, episodes: (0..first.inputs.episodes).collect(), ..first };
    Ok((whole, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| (*v).to_owned())
    }

    #[test]
    fn shards_parse_from_the_command_line_kubernetes_and_slurm() {
        assert_eq!(Shard::parse("1/4", env(&[])), Ok(Shard { index: 1, count: 4 }));
        assert_eq!(Shard::parse("auto/3", env(&[("JOB_COMPLETION_INDEX", "2")])), Ok(Shard { index: 2, count: 3 }));
        assert_eq!(Shard::parse("auto/3", env(&[("SLURM_ARRAY_TASK_ID", "5"), ("SLURM_ARRAY_TASK_MIN", "4")])), Ok(Shard { index: 1, count: 3 }));
        for bad in ["4/4", "1", "x/2", "1/0"] {
            assert!(Shard::parse(bad, env(&[])).is_err(), "{bad}");
        }
        assert!(Shard::parse("auto/2", env(&[])).unwrap_err().contains("neither"));
    }

    #[test]
    fn shards_partition_the_episodes() {
        let all: Vec<usize> = (0..3).flat_map(|i| Shard { index: i, count: 3 }.indices(10)).collect();
        let mut sorted = all.clone();
        sorted.sort();
        assert_eq!(sorted, (0..10).collect::<Vec<_>>());
    }

    fn manifest(index: usize, count: usize) -> Manifest {
        let inputs = Inputs { scenes: vec![SceneInput { path: "a.ron".into(), digest: digest(b"a") }], seeds: [0, 5], strategies: vec!["hpirc".into()], leaves: vec!["soft".into()], max_sim_time_s: None, episodes: 5 };
        let shard = Shard { index, count };
        Manifest { format: FORMAT, version: "v".into(), episodes: shard.indices(5), inputs, shard }
    }

    #[test]
    fn merging_puts_rows_back_in_order_and_refuses_what_does_not_belong() {
        let part = |i: usize| (format!("s{i}"), manifest(i, 2), manifest(i, 2).episodes);
        let (whole, rows) = merge(vec![part(1), part(0)]).unwrap();
        assert_eq!(rows, vec![0, 1, 2, 3, 4]);
        assert_eq!(whole.shard, Shard::WHOLE);
        assert!(merge(vec![part(0)]).unwrap_err().contains("1/2 are missing"));
        assert!(merge(vec![part(0), part(0)]).unwrap_err().contains("twice"));
        let mut other = part(1);
        other.1.version = "w".into();
        assert!(merge(vec![part(0), other]).unwrap_err().contains("made by pomona w"));
        let mut edited = part(1);
        edited.1.inputs.scenes[0].digest = digest(b"b");
        assert!(merge(vec![part(0), edited]).unwrap_err().contains("other inputs"));
        let mut short = part(1);
        short.2.pop();
        assert!(merge(vec![part(0), short]).unwrap_err().contains("do not match"));
    }
}
