//! Proptest fuzzing of the map reader (issue 31), on stable Rust with a bounded number of cases,
//! beside the cargo-fuzz target `fuzz/fuzz_targets/read_map.rs` (whose body `exercise` mirrors).
//! `tests/file.rs` flips bits and overwrites single bytes; here a small valid map is damaged by
//! byte *ranges*: truncated, a range deleted, duplicated or overwritten with random bytes, whole
//! directory entries and cell blocks deleted, duplicated or swapped, with the checksums (and
//! the file length) left as they are or repaired so that the structural checks behind them are
//! reached. Opening, verifying and querying never panic; a map that opens keeps the query
//! invariants; an error of a file names it.

mod common;

use std::path::Path;
use std::sync::OnceLock;
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::time::Duration;

use ikseed_kinematics::glam::DVec3;
use ikseed_reach::format::{DIR_ENTRY, MapHeader, recompute_checksums};
use ikseed_reach::{MapError, QueryWorkspace, ReachabilityMap};
use proptest::prelude::*;
use proptest::sample::Index;

/// The coarse (8 degree) map of the Seednoid's right arm, and where its sections start.
struct Fixture {
    bytes: Vec<u8>,
    header_len: usize,
    data_offset: usize,
    /// The byte ranges of the directory entries (kind 0) and of the cell blocks (kind 1).
    units: Vec<(usize, usize, u8)>,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let bytes = std::fs::read(common::right_map(8.0)).expect("the coarse map");
        let h = MapHeader::decode(&bytes).expect("the coarse map's header");
        let map = ReachabilityMap::from_bytes(bytes.clone()).expect("the coarse map opens");
        map.verify().expect("the coarse map is sound");
        let (header_len, dir, data_offset) =
            (h.header_len as usize, h.directory_offset as usize, h.data_offset as usize);
        let mut units: Vec<(usize, usize, u8)> =
            (dir..data_offset).step_by(DIR_ENTRY).map(|e| (e, e + DIR_ENTRY, 0)).collect();
        let mut at = data_offset;
        for c in map.cells() {
            units.push((at, at + c.bytes as usize, 1));
            at += c.bytes as usize;
        }
        assert_eq!(at, bytes.len());
        Fixture { bytes, header_len, data_offset, units }
    })
}

/// Where an edit applies: anywhere, in the header, the directory or the blocks.
#[derive(Clone, Copy, Debug)]
enum Region {
    Anywhere,
    Header,
    Directory,
    Blocks,
}

fn region() -> impl Strategy<Value = Region> {
    prop_oneof![Just(Region::Anywhere), Just(Region::Header), Just(Region::Directory), Just(Region::Blocks)]
}

/// One edit of the map's bytes. Positions are `Index`es into a region of the bytes as they are
/// when the edit applies.
#[derive(Clone, Debug)]
enum Edit {
    Truncate {
        region: Region,
        at: Index,
    },
    Delete {
        region: Region,
        at: Index,
        len: usize,
    },
    Duplicate {
        region: Region,
        from: Index,
        len: usize,
        to: Index,
    },
    Overwrite {
        region: Region,
        at: Index,
        bytes: Vec<u8>,
    },
    /// A directory entry or cell block (of the undamaged map's layout) deleted.
    DeleteUnit {
        which: Index,
    },
    /// A copy of a directory entry or cell block inserted before another of its kind.
    DuplicateUnit {
        which: Index,
        to: Index,
    },
    /// Two directory entries or two cell blocks exchanged.
    SwapUnits {
        a: Index,
        b: Index,
    },
}

fn len() -> impl Strategy<Value = usize> {
    prop_oneof![3 => 1usize..8, 2 => 1usize..64, 1 => 1usize..4096]
}

fn edit() -> impl Strategy<Value = Edit> {
    let ix = any::<Index>;
    prop_oneof![
        1 => (region(), ix()).prop_map(|(region, at)| Edit::Truncate { region, at }),
        3 => (region(), ix(), len()).prop_map(|(region, at, len)| Edit::Delete { region, at, len }),
        3 => (region(), ix(), len(), ix()).prop_map(|(region, from, len, to)| Edit::Duplicate { region, from, len, to }),
        3 => (region(), ix(), prop::collection::vec(any::<u8>(), 1..64)).prop_map(|(region, at, bytes)| Edit::Overwrite { region, at, bytes }),
        2 => ix().prop_map(|which| Edit::DeleteUnit { which }),
        2 => (ix(), ix()).prop_map(|(which, to)| Edit::DuplicateUnit { which, to }),
        2 => (ix(), ix()).prop_map(|(a, b)| Edit::SwapUnits { a, b }),
    ]
}

/// What is repaired after the edits: nothing (the checksums catch the damage), the checksums,
/// or the checksums and the header's file length (so that the offsets are what is checked).
#[derive(Clone, Copy, Debug)]
enum Repair {
    Nothing,
    Checksums,
    LengthAndChecksums,
}

fn repair() -> impl Strategy<Value = Repair> {
    prop_oneof![1 => Just(Repair::Nothing), 2 => Just(Repair::Checksums), 2 => Just(Repair::LengthAndChecksums)]
}

/// A position in `region` of bytes of length `n`, from the undamaged layout clipped to `n`.
fn place(f: &Fixture, n: usize, region: Region, at: &Index) -> usize {
    let (lo, hi) = match region {
        Region::Anywhere => (0, n),
        Region::Header => (0, f.header_len),
        Region::Directory => (f.header_len, f.data_offset),
        Region::Blocks => (f.data_offset, n),
    };
    let (lo, hi) = (lo.min(n), hi.min(n).max(lo.min(n)));
    lo + at.index(hi - lo + 1)
}

fn apply(b: &mut Vec<u8>, e: &Edit, f: &Fixture) {
    let n = b.len();
    // The units of the undamaged layout that still lie within the bytes.
    let units: Vec<(usize, usize, u8)> = f.units.iter().copied().filter(|u| u.1 <= n).collect();
    let same_kind = |kind: u8| units.iter().copied().filter(|u| u.2 == kind).collect::<Vec<_>>();
    match e {
        Edit::Truncate { region, at } => b.truncate(place(f, n, *region, at)),
        Edit::Delete { region, at, len } => {
            let a = place(f, n, *region, at);
            b.drain(a..(a + len).min(n));
        }
        Edit::Duplicate { region, from, len, to } => {
            let a = place(f, n, *region, from);
            let piece = b[a..(a + len).min(n)].to_vec();
            let t = place(f, n, *region, to);
            b.splice(t..t, piece);
        }
        Edit::Overwrite { region, at, bytes } => {
            let a = place(f, n, *region, at);
            let end = (a + bytes.len()).min(n);
            b[a..end].copy_from_slice(&bytes[..end - a]);
        }
        Edit::DeleteUnit { which } if !units.is_empty() => {
            let (a, z, _) = *which.get(&units);
            b.drain(a..z);
        }
        Edit::DuplicateUnit { which, to } if !units.is_empty() => {
            let (a, z, kind) = *which.get(&units);
            let (t, _, _) = *to.get(&same_kind(kind));
            let piece = b[a..z].to_vec();
            b.splice(t..t, piece);
        }
        Edit::SwapUnits { a, b: other } if !units.is_empty() => {
            let (p, q, kind) = *a.get(&units);
            let (r, s, _) = *other.get(&same_kind(kind));
            let ((p, q), (r, s)) = if p <= r { ((p, q), (r, s)) } else { ((r, s), (p, q)) };
            if q <= r {
                let (first, second) = (b[p..q].to_vec(), b[r..s].to_vec());
                b.splice(r..s, first);
                b.splice(p..q, second);
            }
        }
        _ => {}
    }
}

fn damaged(edits: &[Edit], repair: Repair) -> Vec<u8> {
    let f = fixture();
    let mut b = f.bytes.clone();
    for e in edits {
        apply(&mut b, e, f);
    }
    repaired(b, repair)
}

fn repaired(mut b: Vec<u8>, repair: Repair) -> Vec<u8> {
    if let Repair::LengthAndChecksums = repair
        && b.len() >= 48
    {
        let n = b.len() as u64;
        b[40..48].copy_from_slice(&n.to_le_bytes());
    }
    if !matches!(repair, Repair::Nothing) {
        recompute_checksums(&mut b);
    }
    b
}

/// The cargo-fuzz target's body: open, verify, then query around the map's bounds and cells
/// and decode the candidates; every candidate lies within the radius. Also: a map that opens
/// describes itself consistently.
fn exercise(data: &[u8]) -> Result<(), TestCaseError> {
    let map = match ReachabilityMap::from_bytes(data.to_vec()) {
        Ok(map) => map,
        Err(e) => {
            prop_assert!(!e.to_string().trim().is_empty(), "an empty message: {:?}", e);
            return Ok(());
        }
    };
    if let Err(e) = map.verify() {
        prop_assert!(!e.to_string().trim().is_empty(), "an empty message: {:?}", e);
    }
    prop_assert_eq!(map.file_len(), data.len() as u64);
    prop_assert_eq!(map.cells().len(), map.num_cells());
    prop_assert_eq!(map.cells().map(|c| c.samples as u64).sum::<u64>(), map.num_samples());
    let h = map.header().clone();
    let c = h.cell_size;
    let mut points: Vec<DVec3> = vec![(h.bounds_min + h.bounds_max) * 0.5, h.bounds_min, DVec3::ZERO];
    points.extend(map.cells().take(4).map(|cell| DVec3::from_array(cell.index.map(|i| (i as f64 + 0.5) * c))));
    let (mut ws, mut out) = (QueryWorkspace::new(), Vec::new());
    let mut values = vec![0.0; map.kinematics().num_joints()];
    for p in points {
        for r in [0.0, 0.01, c, 1e3] {
            if map.query(p, r, &mut ws, &mut out).is_ok() {
                for cand in out.iter().take(8) {
                    prop_assert!(cand.linear < map.num_samples(), "sample {} of {}", cand.linear, map.num_samples());
                    map.joint_values(cand.linear, &mut values);
                    let _ = map.lower_arm_pose(cand.linear);
                    let d2 = (map.kinematics().centre(cand.linear) - p).length_squared();
                    prop_assert!(d2 <= r * r, "a candidate {} m from {:?}, radius {}", d2.sqrt(), p, r);
                }
            }
        }
    }
    Ok(())
}

/// Runs `f`, ending the test binary with a message naming `what` if it takes over 10 s (a case
/// takes milliseconds): a hang is then a failure, not a stuck CI job. No shrinking then, but the
/// message shows the input.
fn watchdog<T>(what: impl FnOnce() -> String, f: impl FnOnce() -> T) -> T {
    let (done, wait) = channel::<()>();
    let what = what();
    let dog = std::thread::spawn(move || {
        if let Err(RecvTimeoutError::Timeout) = wait.recv_timeout(Duration::from_secs(10)) {
            // Past the test harness's capture of `eprintln!`, which `exit` would drop.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "fuzz_map: no answer in 10 s, a hang, for {what}");
            std::process::exit(101);
        }
    });
    let out = f();
    drop(done);
    dog.join().expect("the watchdog ends");
    out
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop_oneof![3 => prop::collection::vec(edit(), 1..3), 1 => prop::collection::vec(edit(), 1..8)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    /// A map damaged by byte ranges, its checksums left or repaired: never a panic, and what
    /// opens keeps the invariants of the answers.
    #[test]
    fn range_damage_is_rejected_or_harmless(edits in edits(), repair in repair()) {
        let bytes = damaged(&edits, repair);
        watchdog(|| format!("edits {edits:?}, repair {repair:?}"), || exercise(&bytes))?;
    }
}

fn scratch() -> &'static Path {
    static D: OnceLock<tempfile::TempDir> = OnceLock::new();
    D.get_or_init(|| tempfile::tempdir().expect("a temporary directory")).path()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The same damage in a file: `ReachabilityMap::open` agrees with `from_bytes`, and its
    /// errors name the file.
    #[test]
    fn damaged_map_files_open_or_fail_naming_the_file(edits in edits(), repair in repair()) {
        let bytes = damaged(&edits, repair);
        let path = scratch().join("damaged.ikmap");
        std::fs::write(&path, &bytes).expect("the scratch file is written");
        let opened = ReachabilityMap::open(&path);
        let from_bytes = ReachabilityMap::from_bytes(bytes.clone());
        match (&opened, &from_bytes) {
            (Ok(a), Ok(b)) => {
                prop_assert_eq!(a.path(), Some(path.as_path()));
                prop_assert_eq!(a.header().encode(), b.header().encode());
                prop_assert_eq!(a.num_cells(), b.num_cells());
                prop_assert_eq!(a.verify().is_ok(), b.verify().is_ok());
            }
            (Err(e), Err(same)) => {
                prop_assert!(matches!(e, MapError::InFile { .. }), "{:?}", e);
                prop_assert_eq!(e.root().to_string(), same.to_string());
                let msg = e.to_string();
                prop_assert!(msg.contains(&path.display().to_string()), "the error does not name the file: {}", msg);
            }
            _ => prop_assert!(false, "open and from_bytes disagree: {:?} vs {:?}", opened.is_ok(), from_bytes.is_ok()),
        }
        if let Ok(map) = opened {
            // An error of a block read from the file names the file too.
            if let Err(e) = map.verify() {
                prop_assert!(e.to_string().contains(&path.display().to_string()), "{}", e);
            }
        }
    }
}

#[test]
fn empty_and_tiny_inputs_are_clean_errors() {
    let f = fixture();
    for bytes in [&b""[..], b"\xef\xbb\xbf", b"IKSEEDRM", &f.bytes[..16], &f.bytes[..f.header_len]] {
        assert!(ReachabilityMap::from_bytes(bytes.to_vec()).is_err());
        exercise(bytes).unwrap();
    }
    // The same as files.
    let path = scratch().join("tiny.ikmap");
    for bytes in [&b""[..], b"\x00", &f.bytes[..100]] {
        std::fs::write(&path, bytes).unwrap();
        let e = ReachabilityMap::open(&path).unwrap_err();
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
    }
}

#[test]
fn every_block_and_directory_entry_deleted_or_duplicated_is_handled() {
    let f = fixture();
    for &(a, z, _) in &f.units {
        let mut deleted = f.bytes.clone();
        deleted.drain(a..z);
        let mut doubled = f.bytes.clone();
        doubled.splice(a..a, f.bytes[a..z].to_vec());
        for repair in [Repair::Nothing, Repair::Checksums, Repair::LengthAndChecksums] {
            exercise(&repaired(deleted.clone(), repair)).unwrap();
            exercise(&repaired(doubled.clone(), repair)).unwrap();
        }
    }
}

/// The first hang the fuzzing found: random bytes over the first sampled joint's kinematics in
/// the header, behind valid checksums, give wrist centres near 1e165 m; the map opens, `verify`
/// refuses a block, and a query never returns (building its tail index).
#[test]
fn garbage_joint_kinematics_behind_valid_checksums_do_not_hang_queries() {
    let f = fixture();
    let mut b = f.bytes.clone();
    // Into the first sampled joint's `pre` transform (after the fixed header, the joint's name,
    // kind, grid limits and count), from its 62nd byte on.
    let first = &MapHeader::decode(&b).unwrap().joints[0];
    let at = 264 + 2 + first.name.len() + 2 + 16 + 4 + 61;
    let garbage: [u8; 32] = [
        95, 127, 181, 44, 241, 242, 233, 105, 115, 108, 178, 98, 243, 159, 222, 153, 1, 72, 222, 83, 118, 63, 62, 155,
        247, 112, 225, 204, 206, 72, 16, 158,
    ];
    b[at..at + garbage.len()].copy_from_slice(&garbage);
    recompute_checksums(&mut b);
    watchdog(|| "32 random bytes at byte 367, checksums repaired".into(), || exercise(&b)).unwrap();
}

#[test]
fn a_doubled_map_is_rejected() {
    let f = fixture();
    let doubled = [f.bytes.clone(), f.bytes.clone()].concat();
    assert!(ReachabilityMap::from_bytes(doubled.clone()).is_err());
    exercise(&repaired(doubled, Repair::LengthAndChecksums)).unwrap();
}
