//! Records the git revision the crate is built from (`POMONA_GIT_REV`), for bench manifests:
//! shards of different builds are not merged. `$POMONA_GIT_REV` when set (the Containerfile
//! passes it in), else from git: "unknown" outside a git checkout; the revision
//! with `-modified` when the sources differ from it, so that no number is credited to a commit
//! that did not produce it.

use std::path::Path;
use std::process::Command;

fn main() {
    // A build without the repository (the Containerfile's) is told its revision.
    println!("cargo:rerun-if-env-changed=POMONA_GIT_REV");
    if let Some(rev) = std::env::var("POMONA_GIT_REV").ok().filter(|r| !r.is_empty()) {
        println!("cargo:rustc-env=POMONA_GIT_REV={rev}");
        return;
    }
    let git = Path::new(".git");
    // Rebuild when HEAD moves: a new commit changes the branch's ref file (or packed-refs).
    for file in ["HEAD", "packed-refs"] {
        if git.join(file).exists() {
            println!("cargo:rerun-if-changed=.git/{file}");
        }
    }
    let reference = std::fs::read_to_string(git.join("HEAD")).ok().and_then(|h| h.strip_prefix("ref: ").map(|r| r.trim().to_owned()));
    if let Some(reference) = reference.filter(|r| git.join(r).exists()) {
        println!("cargo:rerun-if-changed=.git/{reference}");
    }
    // And when the sources change or are staged, which can make the tree modified or clean.
    for path in ["src", "Cargo.toml", "Cargo.lock", "build.rs", ".git/index"] {
        println!("cargo:rerun-if-changed={path}");
    }
    let rev = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_owned());
    let modified = Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no", "--", "src", "Cargo.toml", "Cargo.lock", "build.rs"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .is_some_and(|o| !o.stdout.is_empty());
    let rev = if modified && rev != "unknown" { format!("{rev}-modified") } else { rev };
    println!("cargo:rustc-env=POMONA_GIT_REV={rev}");
}
