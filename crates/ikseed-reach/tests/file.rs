//! The map file: damaged files are rejected with the right error, builds are byte-identical for
//! any thread count and memory budget, writes are atomic.

mod common;

use std::fs;

use ikseed_kinematics::{LoadOptions, Model};
use ikseed_reach::format::{DIR_ENTRY, MapHeader};
use ikseed_reach::{
    Arm, ArmInitialGuessProvider, BuildError, BuildOptions, MapBuilder, MapError, QueryWorkspace, ReachabilityMap,
    Section,
};
use proptest::prelude::*;

fn coarse_bytes() -> Vec<u8> {
    fs::read(common::right_map(8.0)).unwrap()
}

/// Opens the bytes and reads every block: the first error, if any.
fn open_and_read(bytes: Vec<u8>) -> Result<ReachabilityMap, MapError> {
    let map = ReachabilityMap::from_bytes(bytes)?;
    map.verify()?;
    Ok(map)
}

#[test]
fn truncation_at_every_section_boundary_is_reported() {
    let bytes = coarse_bytes();
    let h = MapHeader::decode(&bytes).unwrap();
    let map = ReachabilityMap::from_bytes(bytes.clone()).unwrap();
    let mut cuts = vec![0, 4, 8, 12, 15, 16, 100, h.header_len as usize - 4, h.header_len as usize - 1];
    cuts.extend([h.header_len as usize, h.header_len as usize + DIR_ENTRY, h.data_offset as usize - 1]);
    let mut end = h.data_offset as usize;
    cuts.push(end);
    for (i, c) in map.cells().enumerate() {
        end += c.bytes as usize;
        if i < 5 || i + 5 > map.num_cells() {
            cuts.push(end - 1);
            cuts.push(end);
        }
    }
    cuts.retain(|&c| c < bytes.len());
    for cut in cuts {
        let e = open_and_read(bytes[..cut].to_vec()).err().unwrap_or_else(|| panic!("cut at {cut} accepted"));
        let MapError::Truncated { section, needed, len } = e else { panic!("cut at {cut}: {e}") };
        assert_eq!(len, cut as u64);
        assert!(needed > len, "cut at {cut}: needs {needed}");
        let want = if cut < h.header_len as usize {
            Section::Header
        } else if cut < h.data_offset as usize {
            Section::Directory
        } else {
            Section::Block
        };
        assert_eq!(section, want, "cut at {cut}");
    }
}

#[test]
fn wrong_magic_version_and_trailing_bytes_are_rejected() {
    let bytes = coarse_bytes();
    let mut b = bytes.clone();
    b[0] = b'X';
    assert!(matches!(ReachabilityMap::from_bytes(b).unwrap_err(), MapError::BadMagic));
    // Version 1 (blocks without head tables) and a future version.
    for v in [1u32, 3] {
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&v.to_le_bytes());
        let e = ReachabilityMap::from_bytes(b).unwrap_err();
        assert!(matches!(e, MapError::UnsupportedVersion { found, supported: 2 } if found == v), "{e}");
        assert!(e.to_string().contains(&format!("version {v}")));
    }
    let mut b = bytes.clone();
    b.push(0);
    assert!(matches!(ReachabilityMap::from_bytes(b).unwrap_err(), MapError::Invalid { section: Section::Header, .. }));
    // An empty file, and a file that is not a map.
    assert!(matches!(ReachabilityMap::from_bytes(Vec::new()).unwrap_err(), MapError::Truncated { .. }));
    let text = b"robot = \"seednoid.urdf\"\n[[arm]]\nname = \"right\"\n".to_vec();
    assert!(matches!(ReachabilityMap::from_bytes(text).unwrap_err(), MapError::BadMagic));
}

/// Rewrites a header field and its checksum, as a file written by another build would have it.
fn patch_header(bytes: &[u8], edit: impl FnOnce(&mut MapHeader)) -> Vec<u8> {
    let mut h = MapHeader::decode(bytes).unwrap();
    edit(&mut h);
    let mut b = h.encode();
    b.extend_from_slice(&bytes[b.len()..]);
    b
}

#[test]
fn another_robots_map_is_rejected() {
    let bytes = patch_header(&coarse_bytes(), |h| h.fingerprint ^= 1);
    let map = ReachabilityMap::from_bytes(bytes).unwrap();
    let e = ArmInitialGuessProvider::new(common::arm("right"), map).unwrap_err();
    assert!(matches!(e, MapError::WrongRobot { .. }), "{e}");
    // A robot whose URDF differs in one number has another fingerprint.
    let urdf = fs::read_to_string(ikseed_kinematics::testing::seednoid_path()).unwrap();
    let changed = urdf.replacen("0.035 0 -0.1625", "0.036 0 -0.1625", 1);
    assert_ne!(urdf, changed);
    let other = Model::from_urdf_str(&changed, &LoadOptions::default()).unwrap();
    let arms = ikseed_reach::ArmsFile::read(common::arms_path()).unwrap();
    let arm = Arm::new(&other, arms.arm("right").unwrap()).unwrap();
    let map = ReachabilityMap::open(common::right_map(8.0)).unwrap();
    let e = ArmInitialGuessProvider::new(arm, map).unwrap_err();
    // (The arm's kinematics are compared first and name the joint; the fingerprint catches what
    // they do not, such as a limit of a joint the map does not sample.)
    assert!(matches!(e.root(), MapError::WrongRobot { .. } | MapError::WrongArm { .. }), "{e}");
    assert!(e.to_string().contains("right-8.map"), "the error names the file: {e}");
}

#[test]
fn inconsistent_headers_with_valid_checksums_are_rejected() {
    let bytes = coarse_bytes();
    type Edit = Box<dyn FnOnce(&mut MapHeader)>;
    let edits: Vec<(&str, Edit)> = vec![
        ("samples", Box::new(|h| h.samples += 1)),
        ("cells", Box::new(|h| h.cells += 1)),
        ("cell size", Box::new(|h| h.cell_size = -1.0)),
        ("tiny cell size", Box::new(|h| h.cell_size = 1e-300)),
        ("huge cell size", Box::new(|h| h.cell_size = 1e300)),
        ("subdivisions", Box::new(|h| h.subdivisions = 0)),
        ("grid", Box::new(|h| h.joints[0].grid.count = 0)),
        ("head joints", Box::new(|h| h.head_joints = 7)),
        ("codec", Box::new(|h| h.codec = 9)),
        ("file length", Box::new(|h| h.file_len += 1)),
        ("directory crc", Box::new(|h| h.directory_crc ^= 1)),
    ];
    for (what, edit) in edits {
        let b = patch_header(&bytes, edit);
        assert!(ReachabilityMap::from_bytes(b).is_err(), "{what} accepted");
    }
}

/// Header fields that opening cannot check without reading every block (the bounds, the arm
/// description, the cells' samples against the grid) are checked by `verify`, which `ikseed map
/// info --verify` runs: a header edited behind valid checksums opens, but does not verify.
#[test]
fn verify_checks_header_fields_against_the_samples() {
    let bytes = coarse_bytes();
    ReachabilityMap::from_bytes(bytes.clone()).unwrap().verify().unwrap();
    type Edit = Box<dyn FnOnce(&mut MapHeader)>;
    let edits: Vec<(&str, Edit, &str)> = vec![
        ("bounds_max", Box::new(|h| h.bounds_max.x = h.bounds_min.x), "outside the bounds"),
        ("bounds_min", Box::new(|h| h.bounds_min.z = h.bounds_max.z), "outside the bounds"),
        ("arm_toml", Box::new(|h| h.arm_toml = h.arm_toml.replacen('=', "?", 1)), "arm description"),
        ("centre", Box::new(|h| h.centre.x += 1.0), "outside"),
    ];
    for (what, edit, want) in edits {
        let b = patch_header(&bytes, edit);
        let map = ReachabilityMap::from_bytes(b).unwrap_or_else(|e| panic!("{what}: {e}"));
        let e = map.verify().expect_err(what).to_string();
        assert!(e.contains(want), "{what}: {e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Every byte is covered by a checksum: a flipped bit is found when opening (header,
    /// directory) or when the block is first read.
    #[test]
    fn any_bit_flip_is_detected(pos in 0usize..usize::MAX, bit in 0u8..8) {
        let mut bytes = coarse_bytes();
        let i = pos % bytes.len();
        bytes[i] ^= 1 << bit;
        let h = MapHeader::decode(&coarse_bytes()).unwrap();
        match open_and_read(bytes) {
            Ok(_) => prop_assert!(false, "the flip at byte {} bit {} went unnoticed", i, bit),
            Err(e) => {
                if i >= h.data_offset as usize {
                    let block = matches!(e, MapError::Checksum { section: Section::Block, cell: Some(_) });
                    prop_assert!(block, "byte {}: {}", i, e);
                } else if i >= h.header_len as usize {
                    prop_assert!(matches!(e, MapError::Checksum { section: Section::Directory, .. }), "byte {}: {}", i, e);
                }
            }
        }
    }
}

#[test]
fn a_damaged_block_fails_queries_that_touch_it_and_only_those() {
    let bytes = coarse_bytes();
    let good = ReachabilityMap::from_bytes(bytes.clone()).unwrap();
    let h = good.header().clone();
    let first = good.cells().next().unwrap();
    let mut b = bytes.clone();
    b[h.data_offset as usize] ^= 0x40;
    let map = ReachabilityMap::from_bytes(b).unwrap();
    let c = h.cell_size;
    let inside = |i: i32| (i as f64 + 0.5) * c;
    let x = ikseed_kinematics::glam::DVec3::new(inside(first.index[0]), inside(first.index[1]), inside(first.index[2]));
    let (mut ws, mut out) = (QueryWorkspace::new(), Vec::new());
    for _ in 0..2 {
        let e = map.query(x, 0.001, &mut ws, &mut out).unwrap_err();
        assert!(matches!(e, MapError::Checksum { section: Section::Block, cell: Some(i) } if i == first.index), "{e}");
    }
    let last = good.cells().last().unwrap();
    let y = ikseed_kinematics::glam::DVec3::new(inside(last.index[0]), inside(last.index[1]), inside(last.index[2]));
    map.query(y, 0.001, &mut ws, &mut out).unwrap();
}

/// A head table that does not name exactly the heads of its cell's samples (behind a valid
/// checksum, as only a faulty writer makes) is rejected by `verify` and by a query of the cell.
#[test]
fn a_head_table_that_misses_a_head_is_rejected() {
    let bytes = coarse_bytes();
    let good = ReachabilityMap::from_bytes(bytes.clone()).unwrap();
    let h = good.header().clone();
    // A block starts with its head count and the byte length of the deltas, then one varint per
    // head. Raising a one-byte delta after the first moves every later head by one: the table
    // then lacks the head that delta stood for. Take the first cell where that is possible.
    let varint = |i: &mut usize| {
        let (mut v, mut shift) = (0u64, 0);
        while bytes[*i] >= 0x80 {
            v |= ((bytes[*i] & 0x7f) as u64) << shift;
            shift += 7;
            *i += 1;
        }
        v |= (bytes[*i] as u64) << shift;
        *i += 1;
        v
    };
    let mut offset = h.data_offset as usize;
    let (cell, at) = good
        .cells()
        .find_map(|cell| {
            let mut i = offset;
            offset += cell.bytes as usize;
            let _count = varint(&mut i);
            let end = varint(&mut i) as usize + i;
            varint(&mut i);
            while i < end {
                if bytes[i] < 0x7f {
                    return Some((cell, i));
                }
                varint(&mut i);
            }
            None
        })
        .expect("a cell with a one-byte delta after its first head");
    let mut b = bytes.clone();
    b[at] += 1;
    ikseed_reach::format::recompute_checksums(&mut b);
    let map = ReachabilityMap::from_bytes(b).unwrap();
    map.verify_checksums().unwrap();
    let e = map.verify().unwrap_err();
    assert!(e.to_string().contains("head table"), "{e}");
    let c = h.cell_size;
    let x = ikseed_kinematics::glam::DVec3::from_array(cell.index.map(|i| (i as f64 + 0.5) * c));
    let (mut ws, mut out) = (QueryWorkspace::new(), Vec::new());
    let e = map.query(x, 0.001, &mut ws, &mut out).unwrap_err();
    assert!(matches!(e, MapError::Invalid { section: Section::Block, cell: Some(i), .. } if i == cell.index), "{e}");
    // The workspace is left clean: the same workspace answers a query of the intact map.
    good.query(x, 0.02, &mut ws, &mut out).unwrap();
    let mut fresh = Vec::new();
    good.query(x, 0.02, &mut QueryWorkspace::new(), &mut fresh).unwrap();
    assert_eq!(out, fresh);
}

#[test]
fn checksum_verification_finds_damage_in_any_block_up_front() {
    let bytes = coarse_bytes();
    let good = ReachabilityMap::from_bytes(bytes.clone()).unwrap();
    good.verify_checksums().unwrap();
    let h = good.header().clone();
    let cells: Vec<_> = good.cells().collect();
    // A flipped bit in the first, a middle and the last block (its last byte) names that block's cell.
    let mut offset = h.data_offset;
    let mut starts = Vec::new();
    for c in &cells {
        starts.push((offset, c.bytes as u64, c.index));
        offset += c.bytes as u64;
    }
    for &(start, len, index) in [starts[0], starts[starts.len() / 2], starts[starts.len() - 1]].iter() {
        for at in [start, start + len - 1] {
            let mut b = bytes.clone();
            b[at as usize] ^= 0x01;
            let map = ReachabilityMap::from_bytes(b).unwrap();
            let e = map.verify_checksums().unwrap_err();
            assert!(
                matches!(e, MapError::Checksum { section: Section::Block, cell: Some(i) } if i == index),
                "byte {at}: {e}"
            );
        }
    }
    // With several damaged blocks, the first in directory order is named.
    let mut b = bytes.clone();
    let (mid, last) = (starts[starts.len() / 2], starts[starts.len() - 1]);
    b[last.0 as usize] ^= 0x80;
    b[mid.0 as usize] ^= 0x80;
    let e = ReachabilityMap::from_bytes(b).unwrap().verify_checksums().unwrap_err();
    assert!(matches!(e, MapError::Checksum { cell: Some(i), .. } if i == mid.2), "{e}");
}

#[test]
fn builds_are_byte_identical_for_any_thread_count_and_memory_budget() {
    let arm = common::arm("right");
    let dir = tempfile::tempdir().unwrap();
    let build = |threads: usize, budget: u64, name: &str| {
        let opts = BuildOptions { memory_budget: budget, ..common::options(5.0) };
        let b = MapBuilder::new(&arm, &opts).unwrap();
        let path = dir.path().join(name);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let report = pool.install(|| b.build(&path, &|_| {})).unwrap();
        (fs::read(&path).unwrap(), report)
    };
    let (one, r1) = build(1, 2 << 30, "one.map");
    let (two, r2) = build(2, 2 << 30, "two.map");
    let (small, r3) = build(2, 1 << 20, "small.map");
    assert_eq!(r1.groups, 1);
    assert!(r3.groups > 1, "a 1 MiB budget needs several fill passes ({} samples)", r3.samples);
    assert!(r3.largest_buffer <= 1 << 20);
    assert_eq!(r1.file_len, one.len() as u64);
    assert!(one == two, "1 and 2 threads differ");
    assert!(one == small, "the memory budget changed the file");
    assert_eq!((r1.samples, r1.cells), (r2.samples, r3.cells));
}

#[test]
fn writes_are_atomic_and_leave_no_temporary_file() {
    let arm = common::arm("right");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("arm.map");
    fs::write(&path, b"old").unwrap();
    let b = MapBuilder::new(&arm, &common::options(10.0)).unwrap();
    b.build(&path, &|_| {}).unwrap();
    let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["arm.map"]);
    ReachabilityMap::open(&path).unwrap().verify().unwrap();
    // A target that is a directory: an error naming it, the directory untouched, no temporary.
    let sub = dir.path().join("sub");
    fs::create_dir(&sub).unwrap();
    let e = b.build(&sub, &|_| {}).unwrap_err();
    assert!(matches!(e, BuildError::Io { .. }) && e.to_string().contains("sub"), "{e}");
    let mut names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    assert_eq!(names, ["arm.map", "sub"]);
    assert!(sub.is_dir());
}

#[test]
fn a_folder_is_not_a_map() {
    let dir = tempfile::tempdir().unwrap();
    let e = ReachabilityMap::open(dir.path()).unwrap_err().to_string();
    assert!(e.contains("it is a folder, not a regular file") && e.contains(&dir.path().display().to_string()), "{e}");
}

#[test]
fn open_reads_only_the_header_and_directory() {
    let path = common::right_map(8.0);
    let map = ReachabilityMap::open(&path).unwrap();
    assert_eq!(map.path(), Some(path.as_path()));
    assert_eq!(map.file_len(), fs::metadata(&path).unwrap().len());
    assert_eq!(map.cells().map(|c| c.samples as u64).sum::<u64>(), map.num_samples());
    // A damaged block does not stop the map from opening: blocks are verified when first read.
    let mut bytes = fs::read(&path).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    let map = ReachabilityMap::from_bytes(bytes).unwrap();
    assert!(matches!(map.verify().unwrap_err(), MapError::Checksum { section: Section::Block, .. }));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Damage behind valid checksums (as a buggy writer could produce) is rejected by the
    /// structural checks or yields a map whose answers still keep the invariants: never a panic.
    #[test]
    fn structural_damage_behind_valid_checksums(
        edits in prop::collection::vec((0usize..usize::MAX, any::<u8>()), 1..6),
        in_header in any::<bool>(),
    ) {
        let mut b = coarse_bytes();
        let h = MapHeader::decode(&b).unwrap();
        for (pos, val) in edits {
            // Half of the cases hit the header and directory, where the structure lives.
            let span = if in_header { h.data_offset as usize } else { b.len() };
            let i = 12 + pos % (span - 12);
            b[i] = val;
        }
        ikseed_reach::format::recompute_checksums(&mut b);
        if let Ok(map) = ReachabilityMap::from_bytes(b) {
            let _ = map.verify();
            let kin = map.kinematics();
            let (mut ws, mut out) = (QueryWorkspace::new(), Vec::new());
            let hd = map.header().clone();
            for x in [hd.bounds_min, hd.bounds_max, (hd.bounds_min + hd.bounds_max) * 0.5] {
                for r in [0.0, 0.02, 0.3] {
                    if map.query(x, r, &mut ws, &mut out).is_ok() {
                        for c in &out {
                            prop_assert!(c.linear < map.num_samples());
                            prop_assert!((kin.centre(c.linear) - x).length_squared() <= r * r);
                        }
                    }
                }
            }
        }
    }
}
