//! Recordings: the format (a header, then one record per tick, zstd-compressed, with a digest at
//! the end), its reader with one-line errors for every way a file can be wrong, and the
//! tick-by-tick comparison `replay --verify` reports. Pure: no Bevy. The recorder that fills a
//! recording during a run is `record`, a thin Bevy plugin.
//!
//! Layout: the 8 bytes `POMONARP`; the format version (u32); the length of the compressed body
//! (u64) and its digest (FNV-1a, 64 bits), so that a cut file and a flipped byte are told apart
//! and both caught before anything is parsed; then the body, one zstd frame holding the records.
//! Each record is a u32 length and that many bytes of JSON: first the [`Header`], then a
//! [`TickRecord`] per tick. Integers are little-endian.

pub mod mcap;
pub mod record;
pub mod timeline;

use std::io::Read;

use serde::{Deserialize, Serialize};

const MAGIC: &[u8; 8] = b"POMONARP";
/// The format this build writes and the newest it reads.
pub const FORMAT: u32 = 1;
/// Decompressed recordings larger than this are refused (a 5-minute lab run is a few MB).
const MAX_DECOMPRESSED: u64 = 512 << 20;

/// What a recording was made from: enough to run it again.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub format: u32,
    /// The build that recorded it (version and git revision).
    pub pomona: String,
    /// The scene file it came from, as given, and the scene itself as RON (with any
    /// `--tree-seed` applied), so it replays without the file.
    pub scene_path: String,
    pub scene_ron: String,
    pub seed: u64,
    pub strategy: String,
    pub max_sim_time_s: f64,
    pub timestep_s: f64,
    /// The viewer's window was closed after this tick, before the episode ended: the recording
    /// stops there, and so does `--verify`'s re-run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_after_tick: Option<u64>,
}

/// One arm after a tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmRecord {
    pub role: String,
    pub q: Vec<f64>,
    /// The apple (scene index) in its gripper.
    pub holding: Option<usize>,
}

/// An apple whose pose changed in the tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodyRecord {
    pub apple: usize,
    pub translation: [f32; 3],
    pub rotation: [f32; 4],
}

/// A leaf whose swing about its petiole changed in the tick: its turn from where it hangs
/// (x, y, z, w; the identity once it is back at rest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeafRecord {
    pub leaf: usize,
    pub swing: [f32; 4],
}

/// One fixed tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    pub tick: u64,
    pub arms: Vec<ArmRecord>,
    pub bodies: Vec<BodyRecord>,
    /// Leaves whose swing changed (none in recordings made before leaves yielded).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub leaves: Vec<LeafRecord>,
    /// Where a row's platform was after the tick, metres along the row, in the ticks it moved
    /// (none in recordings without a row: their platform stays at 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform_m: Option<f64>,
    /// The tick's events, as `run --events` writes them.
    pub events: Vec<serde_json::Value>,
    /// A digest of the simulation state after the tick: both arms, every apple's pose, the
    /// leaves' swings, and the events so far.
    pub checksum: u64,
}

impl TickRecord {
    /// The branches a hand pushed in this tick, in order: (branch, turn).
    pub fn branch_turns(&self) -> Vec<(usize, [f32; 4])> {
        self.events.iter().filter_map(branch_turn).collect()
    }
}

/// The push of a branch a `hand_branch` event logs: (branch, turn).
pub fn branch_turn(event: &serde_json::Value) -> Option<(usize, [f32; 4])> {
    #[derive(Deserialize)]
    struct Turn {
        branch: usize,
        turn: [f32; 4],
    }
    if event.get("event").and_then(|v| v.as_str()) != Some("hand_branch") {
        return None;
    }
    serde_json::from_value::<Turn>(event.clone()).ok().map(|t| (t.branch, t.turn))
}

/// A recording in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    pub header: Header,
    pub ticks: Vec<TickRecord>,
}

/// Why a file is not a recording this build can read. Each names the file.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReplayError {
    #[error("{file}: cannot read the recording: {message}")]
    Io { file: String, message: String },
    #[error("{file}: not a Pomona recording (it does not start with POMONARP)")]
    NotARecording { file: String },
    #[error("{file}: recording format {found} is newer than this build reads ({FORMAT}); use a newer pomona")]
    NewerFormat { file: String, found: u32 },
    #[error("{file}: truncated: {size} bytes of the {expected} the recording's header announces")]
    Truncated { file: String, size: usize, expected: u64 },
    #[error("{file}: corrupted: {message}")]
    Corrupt { file: String, message: String },
}

pub use crate::rng::{FNV_START, fnv1a_from as fnv1a};

impl Recording {
    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut body = Vec::new();
        let records = std::iter::once(serde_json::to_vec(&self.header).expect("a header serialises")).chain(self.ticks.iter().map(|t| serde_json::to_vec(t).expect("a tick serialises")));
        for json in records {
            body.extend_from_slice(&(json.len() as u32).to_le_bytes());
            body.extend_from_slice(&json);
        }
        let compressed = ruzstd::encoding::compress_to_vec(body.as_slice(), ruzstd::encoding::CompressionLevel::Fastest);
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&FORMAT.to_le_bytes());
        out.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
        out.extend_from_slice(&fnv1a(FNV_START, &compressed).to_le_bytes());
        out.extend(compressed);
        out
    }

    /// Reads a recording from a file's bytes; `file` names it in errors.
    pub fn decode(bytes: &[u8], file: &str) -> Result<Recording, ReplayError> {
        const PREFIX: usize = 8 + 4 + 8 + 8;
        let file = file.to_owned();
        let corrupt = |message: String| ReplayError::Corrupt { file: file.clone(), message };
        let word = |at: usize, n: usize| bytes.get(at..at + n).map(|b| b.iter().rev().fold(0u64, |v, x| v << 8 | u64::from(*x)));
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(ReplayError::NotARecording { file });
        }
        let (Some(found), Some(expected), Some(digest)) = (word(8, 4), word(12, 8), word(20, 8)) else {
            return Err(ReplayError::Truncated { file, size: bytes.len(), expected: PREFIX as u64 });
        };
        let found = found as u32;
        if found > FORMAT {
            return Err(ReplayError::NewerFormat { file, found });
        }
        if found == 0 {
            return Err(corrupt("format version 0".into()));
        }
        let body = &bytes[PREFIX..];
        if (body.len() as u64) < expected {
            return Err(ReplayError::Truncated { file, size: bytes.len(), expected: PREFIX as u64 + expected });
        }
        if body.len() as u64 > expected {
            return Err(corrupt(format!("{} bytes follow the {expected} its header announces", body.len() as u64 - expected)));
        }
        if fnv1a(FNV_START, body) != digest {
            return Err(corrupt("its contents do not match their digest (a byte changed)".into()));
        }
        let mut records = Vec::new();
        let decoder = ruzstd::decoding::StreamingDecoder::new(body).map_err(|e| corrupt(format!("compressed data: {e}")))?;
        decoder.take(MAX_DECOMPRESSED + 1).read_to_end(&mut records).map_err(|e| corrupt(format!("compressed data: {e}")))?;
        if records.len() as u64 > MAX_DECOMPRESSED {
            return Err(corrupt(format!("it decompresses to more than {} MB", MAX_DECOMPRESSED >> 20)));
        }
        let mut at = 0usize;
        let mut next = || -> Result<Option<&[u8]>, ReplayError> {
            if at == records.len() {
                return Ok(None);
            }
            let len = records.get(at..at + 4).map(|b| u32::from_le_bytes(b.try_into().expect("four bytes")) as usize);
            let json = len.and_then(|len| records.get(at + 4..(at + 4).checked_add(len)?)).ok_or_else(|| corrupt(format!("a record is cut at byte {at}")))?;
            at += 4 + json.len();
            Ok(Some(json))
        };
        let header: Header = match next()? {
            Some(json) => serde_json::from_slice(json).map_err(|e| corrupt(format!("header: {e}")))?,
            None => return Err(corrupt("no header".into())),
        };
        let mut ticks = Vec::new();
        while let Some(json) = next()? {
            ticks.push(serde_json::from_slice(json).map_err(|e| corrupt(format!("tick record {}: {e}", ticks.len())))?);
        }
        Ok(Recording { header, ticks })
    }
}

/// An event as compared between runs: without its measured times (`planning_time_ms`, CPU time
/// that differs from run to run), which are reported, never simulated.
pub fn comparable(event: &serde_json::Value) -> serde_json::Value {
    match event {
        serde_json::Value::Object(map) => map.iter().filter(|(k, _)| !k.ends_with("_time_ms")).map(|(k, v)| (k.clone(), comparable(v))).collect(),
        serde_json::Value::Array(items) => items.iter().map(comparable).collect(),
        other => other.clone(),
    }
}

/// Where a re-run first differs from a recording: the tick, and what differs there.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub tick: u64,
    pub what: String,
}

/// The first tick at which `actual` (a re-run) differs from `expected` (the recording), and the
/// first thing that differs there, or `None` when every tick matches.
pub fn first_divergence(expected: &[TickRecord], actual: &[TickRecord]) -> Option<Divergence> {
    for (e, a) in expected.iter().zip(actual) {
        let same_events = e.events.len() == a.events.len() && e.events.iter().zip(&a.events).all(|(x, y)| comparable(x) == comparable(y));
        if e.checksum == a.checksum && e.arms == a.arms && e.bodies == a.bodies && e.leaves == a.leaves && same_events {
            continue;
        }
        let what = describe(e, a);
        return Some(Divergence { tick: e.tick, what });
    }
    match (expected.len(), actual.len()) {
        (n, m) if n > m => Some(Divergence { tick: expected[m].tick, what: format!("the re-run ended after {m} ticks; the recording goes on to {n}") }),
        (n, m) if m > n => Some(Divergence { tick: actual[n].tick, what: format!("the re-run goes on past the recording's {n} ticks") }),
        _ => None,
    }
}

fn describe(e: &TickRecord, a: &TickRecord) -> String {
    for (x, y) in e.arms.iter().zip(&a.arms) {
        if let Some(j) = x.q.iter().zip(&y.q).position(|(p, q)| p.to_bits() != q.to_bits()) {
            return format!("{} arm joint {j}: recorded {}, re-run {}", x.role, x.q[j], y.q[j]);
        }
        if x.holding != y.holding {
            return format!("{} arm holds apple {:?} in the recording, {:?} in the re-run", x.role, x.holding, y.holding);
        }
    }
    if e.bodies != a.bodies {
        fn apples(t: &TickRecord) -> std::collections::BTreeMap<usize, &BodyRecord> {
            t.bodies.iter().map(|b| (b.apple, b)).collect()
        }
        let (x, y) = (apples(e), apples(a));
        let apple = x.keys().chain(y.keys()).find(|k| x.get(k) != y.get(k)).expect("the body lists differ");
        return match (x.get(apple), y.get(apple)) {
            (Some(p), Some(q)) => format!("apple {apple}: recorded at {:?}, re-run at {:?}", p.translation, q.translation),
            (Some(_), None) => format!("apple {apple} moved in the recording, not in the re-run"),
            _ => format!("apple {apple} moved in the re-run, not in the recording"),
        };
    }
    if let Some(i) = (0..e.events.len().max(a.events.len())).find(|i| e.events.get(*i).map(comparable) != a.events.get(*i).map(comparable)) {
        let show = |v: Option<&serde_json::Value>| v.map_or_else(|| "nothing".to_owned(), |v| v.to_string());
        return format!("event {i} of the tick: recorded {}, re-run {}", show(e.events.get(i)), show(a.events.get(i)));
    }
    format!("the state checksum: recorded {:016x}, re-run {:016x}", e.checksum, a.checksum)
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn sample(ticks: u64) -> Recording {
        let header = Header {
            format: FORMAT,
            pomona: "test".into(),
            scene_path: "scenes/x.ron".into(),
            scene_ron: "(name: \"x\")".into(),
            seed: 3,
            strategy: "hpirc".into(),
            max_sim_time_s: 10.0,
            timestep_s: 1.0 / 60.0,
            stopped_after_tick: None,
        };
        let ticks = (1..=ticks)
            .map(|tick| TickRecord {
                tick,
                arms: vec![ArmRecord { role: "grasp".into(), q: vec![0.1 * tick as f64; 6], holding: None }],
                bodies: vec![BodyRecord { apple: 2, translation: [tick as f32, 0.0, 1.0], rotation: [0.0, 0.0, 0.0, 1.0] }],
                leaves: vec![],
                platform_m: None,
                events: if tick == 2 { vec![serde_json::json!({"event": "pick", "apple": 2})] } else { vec![] },
                checksum: tick * 7,
            })
            .collect();
        Recording { header, ticks }
    }

    #[test]
    fn a_recording_reads_back_as_written() {
        let r = sample(50);
        assert_eq!(Recording::decode(&r.encode(), "f").unwrap(), r);
    }

    fn err_text(bytes: &[u8]) -> String {
        Recording::decode(bytes, "f").unwrap_err().to_string()
    }

    #[test]
    fn every_kind_of_damage_gets_its_own_error() {
        let bytes = sample(200).encode();
        assert!(matches!(Recording::decode(b"hello world", "f"), Err(ReplayError::NotARecording { .. })));
        let mut newer = bytes.clone();
        newer[8..12].copy_from_slice(&(FORMAT + 1).to_le_bytes());
        assert_eq!(Recording::decode(&newer, "f").unwrap_err().to_string(), format!("f: recording format {} is newer than this build reads ({FORMAT}); use a newer pomona", FORMAT + 1));
        for cut in [10, 20, bytes.len() / 2, bytes.len() - 1] {
            let err = Recording::decode(&bytes[..cut], "f").unwrap_err();
            assert!(matches!(err, ReplayError::Truncated { .. }), "cut at {cut}: {err}");
        }
        assert!(err_text(&bytes[..100]).starts_with("f: truncated: 100 bytes of the"));
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(Recording::decode(&longer, "f"), Err(ReplayError::Corrupt { .. })));
        for at in 12..bytes.len() {
            let mut flipped = bytes.clone();
            flipped[at] ^= 0x10;
            let err = Recording::decode(&flipped, "f").unwrap_err();
            // The length field flipped reads as a cut or an overlong file; any other byte, as damage.
            assert!(matches!(err, ReplayError::Corrupt { .. }) || (12..20).contains(&at), "byte {at}: {err}");
        }
    }

    #[test]
    fn the_first_divergence_names_the_tick_and_what_differs() {
        let r = sample(10);
        assert_eq!(first_divergence(&r.ticks, &r.ticks), None);
        let mut other = r.ticks.clone();
        other[4].arms[0].q[3] = 9.0;
        other[7].checksum = 1;
        let d = first_divergence(&r.ticks, &other).unwrap();
        assert_eq!(d.tick, 5);
        assert!(d.what.starts_with("grasp arm joint 3: recorded 0.5"), "{}", d.what);
        let mut moved = r.ticks.clone();
        moved[1].bodies[0].translation[2] = 2.0;
        assert!(first_divergence(&r.ticks, &moved).unwrap().what.starts_with("apple 2: recorded at"));
        let mut timed = r.ticks.clone();
        timed[1].events[0]["planning_time_ms"] = serde_json::json!(3.5);
        assert_eq!(first_divergence(&r.ticks, &timed), None, "measured times are not simulation");
        let mut quiet = r.ticks.clone();
        quiet[1].events.clear();
        assert!(first_divergence(&r.ticks, &quiet).unwrap().what.starts_with("event 0 of the tick"));
        assert!(first_divergence(&r.ticks, &r.ticks[..6]).unwrap().what.contains("ended after 6 ticks"));
    }
}
