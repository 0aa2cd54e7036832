//! Fuzz-style robustness of everything a user hands Pomona: mutated scene files, URDFs and
//! recordings each either run or get a clear error (exit 2, one line naming the file), with no
//! panic, no hang (10 s each) and at most 1 GB of address space. The mutations are drawn from a
//! seeded ChaCha stream, so a failure reproduces.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const NASTY: &[&str] = &[
    "0", "-1", "1e308", "-1e308", "1e20", "99999999999999999999", "1e-300", "4294967296", "-0.0", "1e6", "0.0000001", "NaN", "inf", "-5", "3.5", "1000000000", "18446744073709551616",
];

/// The byte spans of the numbers in `text`.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e' || (b[j] == b'-' && b[j - 1] == b'e')) {
                j += 1;
            }
            spans.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

/// One mutation of a text file: a number replaced by a nasty one or scaled, a character
/// deleted, a line repeated, or the file cut.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let spans = numbers(text);
    match rng.random_range(0..10) {
        0..=5 if !spans.is_empty() => {
            let (a, b) = spans[rng.random_range(0..spans.len())];
            let with = if rng.random_bool(0.7) { NASTY[rng.random_range(0..NASTY.len())].to_owned() } else { format!("{}000", &text[a..b]) };
            format!("{}{with}{}", &text[..a], &text[b..])
        }
        6 => {
            let at = rng.random_range(0..text.len());
            let at = (0..=at).rev().find(|i| text.is_char_boundary(*i)).unwrap_or(0);
            let next = (at + 1..=text.len()).find(|i| text.is_char_boundary(*i)).unwrap_or(text.len());
            format!("{}{}", &text[..at], &text[next..])
        }
        7 => {
            let lines: Vec<&str> = text.lines().collect();
            let k = rng.random_range(0..lines.len());
            let mut out: Vec<&str> = lines.clone();
            out.insert(k, lines[k]);
            out.join("\n")
        }
        _ => {
            let at = rng.random_range(0..text.len());
            let at = (0..=at).rev().find(|i| text.is_char_boundary(*i)).unwrap_or(0);
            text[..at].to_owned()
        }
    }
}

/// Runs pomona with `args` under a 1 GB address-space limit and a 10 s timeout; returns the exit
/// code (`None`: killed by a signal) and stderr, or fails the test on a hang.
fn run_limited(args: &[&str], assets: Option<&Path>, what: &str) -> (Option<i32>, String) {
    let mut cmd = Command::new("sh");
    cmd.arg("-c").arg("ulimit -v 1048576 && exec \"$0\" \"$@\"").arg(env!("CARGO_BIN_EXE_pomona")).args(args);
    cmd.current_dir(env!("CARGO_MANIFEST_DIR")).env_remove("DISPLAY").stdout(Stdio::null()).stderr(Stdio::piped());
    if let Some(dir) = assets {
        cmd.env("POMONA_ASSETS", dir);
    }
    let mut child = cmd.spawn().expect("pomona starts");
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().expect("piped"), &mut err).expect("stderr");
            return (status.code(), err);
        }
        if started.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("{what}: still running after 10 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A run either ends (0) or is refused with one line naming the file (2); never a panic or a
/// signal (an allocation past the limit aborts).
fn assert_clean(what: &str, file: &str, (code, err): (Option<i32>, String)) -> bool {
    assert!(!err.contains("panicked"), "{what}: panic\n{err}");
    match code {
        Some(0) => true,
        Some(2) => {
            assert_eq!(err.trim_end().lines().count(), 1, "{what}: the error is one line\n{err}");
            assert!(err.starts_with(&format!("error: {file}")), "{what}: the error names the file\n{err}");
            false
        }
        other => panic!("{what}: exit {other:?}\n{err}"),
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pomona-fuzz-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `cases` on two threads (the machine's cores), keeping the order of their results.
fn on_two_threads<T: Sync>(cases: Vec<T>, f: impl Fn(&T) -> bool + Sync) -> Vec<bool> {
    let half = cases.len().div_ceil(2);
    let (a, b) = cases.split_at(half);
    std::thread::scope(|s| {
        let first = s.spawn(|| a.iter().map(&f).collect::<Vec<_>>());
        let mut out: Vec<bool> = b.iter().map(&f).collect();
        let mut all = first.join().expect("no panic");
        all.append(&mut out);
        all
    })
}

#[test]
fn mutated_scenes_run_or_are_refused_cleanly() {
    let dir = scratch("scenes");
    let mut rng = ChaCha8Rng::seed_from_u64(20261214);
    let mut cases = Vec::new();
    // The trained kinds' scenes share the natural one's fields but their own generator.
    for (rel, count) in [("scenes/lab.ron", 80), ("scenes/paper_sim.ron", 80), ("scenes/orchard.ron", 80), ("scenes/fruiting_wall.ron", 40), ("scenes/tall_spindle.ron", 40)] {
        let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap();
        for k in 0..count {
            let path = dir.join(format!("{}-{k}.ron", Path::new(rel).file_stem().unwrap().to_str().unwrap()));
            std::fs::write(&path, mutate(&text, &mut rng)).unwrap();
            cases.push(path);
        }
    }
    // The two inputs that once failed: a tree 1e308 m tall (allocated until memory ran out) and
    // a leaf of size 1e20 (a panic inside parry).
    let orchard = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/orchard.ron")).unwrap();
    let tall = orchard.replace("height: 2.1,", "height: 1e308,");
    let lab = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/lab.ron")).unwrap();
    let huge_leaf = lab.replacen("size: 0.09)", "size: 99999999999999999999)", 1);
    assert!(tall != orchard && huge_leaf != lab, "the scenes changed: the cases no longer mutate them");
    for (name, text, says) in [("tall.ron", tall, "tree.height: must be at most 10 m, got 1e308"), ("leaf.ron", huge_leaf, "tree.leaves[0].size: must be at most 0.5 m, got 1e20")] {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let f = p.to_str().unwrap();
        let (code, err) = run_limited(&["run", f, "--headless"], None, f);
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains(says), "{err}");
    }
    let ran = on_two_threads(cases, |p| {
        let f = p.to_str().unwrap();
        assert_clean(f, f, run_limited(&["run", f, "--headless", "--max-sim-time", "0.3"], None, f))
    });
    eprintln!("{} of {} mutated scenes ran, the others were refused", ran.iter().filter(|r| **r).count(), ran.len());
    let n = ran.iter().filter(|r| **r).count();
    // Both outcomes must occur, or the mutations test nothing.
    assert!(n > 0 && n < ran.len(), "{n} of {} ran", ran.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mutated_urdfs_load_or_are_refused_cleanly() {
    let dir = scratch("urdfs");
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let urdf = std::fs::read_to_string(assets.join("urdf/ur5_gripper.urdf")).unwrap();
    std::fs::create_dir_all(dir.join("urdf")).unwrap();
    std::fs::copy(assets.join("urdf/ur5.urdf"), dir.join("urdf/ur5.urdf")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cases: Vec<(PathBuf, String)> = (0..60)
        .map(|k| {
            let case = dir.join(format!("case-{k}"));
            std::fs::create_dir_all(case.join("urdf")).unwrap();
            std::fs::copy(dir.join("urdf/ur5.urdf"), case.join("urdf/ur5.urdf")).unwrap();
            std::fs::write(case.join("urdf/ur5_gripper.urdf"), mutate(&urdf, &mut rng)).unwrap();
            (case, "scenes/paper_sim.ron".to_owned())
        })
        .collect();
    let ran = on_two_threads(cases, |(case, scene)| {
        let what = format!("{}", case.display());
        assert_clean(&what, scene, run_limited(&["run", scene, "--headless", "--max-sim-time", "0.3"], Some(case), &what))
    });
    eprintln!("{} of {} mutated URDFs ran, the others were refused", ran.iter().filter(|r| **r).count(), ran.len());
    let n = ran.iter().filter(|r| **r).count();
    // Both outcomes must occur, or the mutations test nothing.
    assert!(n > 0 && n < ran.len(), "{n} of {} ran", ran.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mutated_recordings_are_refused_cleanly() {
    let dir = scratch("replays");
    let good = dir.join("good.replay");
    let (code, err) = run_limited(&["run", "scenes/paper_sim.ron", "--headless", "--max-sim-time", "2", "--record", good.to_str().unwrap()], None, "record");
    assert_eq!(code, Some(0), "{err}");
    let bytes = std::fs::read(&good).unwrap();
    let lab = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/replays/paper_sim.replay")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let cases: Vec<PathBuf> = (0..200)
        .map(|k| {
            let mut b = bytes.clone();
            match k % 4 {
                0 => b.truncate(rng.random_range(0..b.len())),
                1 => {
                    for _ in 0..rng.random_range(1..4) {
                        let at = rng.random_range(0..b.len());
                        b[at] ^= 1 << rng.random_range(0..8);
                    }
                }
                2 => {
                    // Spliced: the head of one recording, the tail of another.
                    let (x, y) = (rng.random_range(0..b.len()), rng.random_range(0..lab.len()));
                    b.truncate(x);
                    b.extend_from_slice(&lab[y..]);
                }
                _ => {
                    let at = rng.random_range(0..b.len());
                    b.insert(at, rng.random());
                }
            }
            let p = dir.join(format!("case-{k}.replay"));
            std::fs::write(&p, b).unwrap();
            p
        })
        .collect();
    let verified = on_two_threads(cases, |p| {
        let f = p.to_str().unwrap();
        assert_clean(f, f, run_limited(&["replay", f, "--verify"], None, f))
    });
    assert_eq!(verified.iter().filter(|v| **v).count(), 0, "every damaged recording is refused");
    let _ = std::fs::remove_dir_all(&dir);
}
