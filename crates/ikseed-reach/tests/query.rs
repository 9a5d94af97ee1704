//! Radius queries against a brute-force scan over every sample of the grid.

mod common;

use ikseed_kinematics::glam::DVec3;
use ikseed_reach::{Candidate, QueryWorkspace, ReachabilityMap};
use proptest::prelude::*;

/// Every sample within `r` of `x`, by scanning the whole grid with the map's own centre tables.
fn brute_force(map: &ReachabilityMap, x: DVec3, r: f64) -> Vec<u64> {
    let kin = map.kinematics();
    let mut out = Vec::new();
    for h in 0..kin.head_count() {
        kin.for_each_in_head(h, |lin, p| {
            if (p - x).length_squared() <= r * r {
                out.push(lin);
            }
        });
    }
    out
}

fn query(map: &ReachabilityMap, x: DVec3, r: f64) -> Vec<Candidate> {
    let mut ws = QueryWorkspace::new();
    let mut out = Vec::new();
    map.query(x, r, &mut ws, &mut out).unwrap();
    out
}

fn check(map: &ReachabilityMap, x: DVec3, r: f64) -> Result<usize, TestCaseError> {
    let got = query(map, x, r);
    let mut lins: Vec<u64> = got.iter().map(|c| c.linear).collect();
    let n = lins.len();
    // Within a head, tails ascend.
    let tail_n = map.kinematics().tail_count();
    prop_assert!(lins.windows(2).all(|w| w[0] / tail_n != w[1] / tail_n || w[0] < w[1]), "tails ascend");
    lins.sort_unstable();
    lins.dedup();
    prop_assert_eq!(lins.len(), n, "a sample was returned twice");
    prop_assert_eq!(&lins, &brute_force(map, x, r), "query at {} r {}", x, r);
    Ok(n)
}

fn coarse() -> ReachabilityMap {
    ReachabilityMap::open(common::right_map(8.0)).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Points near sample centres (so that results are non-empty) and anywhere in the bounds.
    #[test]
    fn query_equals_brute_force(
        pick in 0u64..u64::MAX, offset in prop::array::uniform3(-0.03f64..0.03),
        unit in prop::array::uniform3(0.0f64..1.0), r in 0.0f64..0.08, near in any::<bool>(),
    ) {
        let map = coarse();
        let h = map.header();
        let x = if near {
            map.kinematics().centre(pick % map.num_samples()) + DVec3::from_array(offset)
        } else {
            h.bounds_min + (h.bounds_max - h.bounds_min) * DVec3::from_array(unit)
        };
        check(&map, x, r)?;
    }
}

#[test]
fn queries_at_cell_corners_and_edge_cases() {
    let map = coarse();
    let c = map.header().cell_size;
    let centre = map.kinematics().centre(map.num_samples() / 3);
    let corner = (centre / c).round() * c;
    let mut total = 0;
    for r in [0.0, 0.005, 0.01, 0.025, 0.05, 0.12] {
        total += check(&map, corner, r).unwrap();
        total += check(&map, centre, r).unwrap();
    }
    assert!(total > 0, "queries at a sample centre find it");
    // A radius of zero at a sample's centre finds exactly the samples with that centre.
    let at = query(&map, centre, 0.0);
    assert!(at.iter().any(|s| s.linear == map.num_samples() / 3));
    // Far away, non-finite or negative: nothing, and no error.
    for (x, r) in [
        (DVec3::splat(100.0), 0.01),
        (DVec3::splat(f64::NAN), 0.01),
        (centre, f64::INFINITY),
        (centre, -1.0),
        (DVec3::splat(1e300), 1e300),
        (DVec3::new(2e30, 0.0, 0.0), 1e31),
    ] {
        assert!(query(&map, x, r).is_empty(), "{x} {r}");
    }
    // A huge radius finds every sample, from near or far (up to 1e30 m: the lookup runs in
    // single precision).
    assert_eq!(query(&map, centre, 10.0).len() as u64, map.num_samples());
    for (x, r) in [(DVec3::new(1e20, -3e19, 5.0), 2e20), (DVec3::new(-7e29, 1e29, 0.0), 1e30)] {
        assert_eq!(query(&map, x, r).len() as u64, map.num_samples(), "{x} {r}");
    }
}

/// Radii at a sample's own distance from the point, and one float below and above: the
/// sample lies on the sphere, where only the exact test (not the prefilter) can decide, and the
/// query keeps it exactly when the brute-force scan does.
#[test]
fn samples_on_the_sphere_are_decided_exactly() {
    let map = coarse();
    let kin = map.kinematics();
    let (mut inside, mut outside) = (0, 0);
    for k in 0..300u64 {
        let s = k * 104_729 % map.num_samples();
        let off = DVec3::new((k % 7) as f64 - 3.5, (k % 5) as f64 - 2.5, (k % 3) as f64 - 1.5) * 0.0017;
        let x = kin.centre(s) + off;
        let d = (kin.centre(s) - x).length();
        for r in [d, d.next_down(), d.next_up(), d * (1.0 - 1e-9), d * (1.0 + 1e-9)] {
            check(&map, x, r).unwrap();
            let got = query(&map, x, r).iter().any(|c| c.linear == s);
            assert_eq!(got, (kin.centre(s) - x).length_squared() <= r * r, "sample {s} at {x}, r {r}");
            if got { inside += 1 } else { outside += 1 }
        }
    }
    assert!(inside > 300 && outside > 300, "{inside} inside, {outside} outside");
}

#[test]
fn workspace_and_output_are_reused() {
    let map = coarse();
    let mut ws = QueryWorkspace::new();
    let mut out = Vec::new();
    let x = map.kinematics().centre(12345);
    map.query(x, 0.03, &mut ws, &mut out).unwrap();
    let first = out.clone();
    assert!(!first.is_empty());
    let cap = out.capacity();
    map.query(DVec3::splat(50.0), 0.03, &mut ws, &mut out).unwrap();
    assert!(out.is_empty());
    map.query(x, 0.03, &mut ws, &mut out).unwrap();
    assert_eq!(out, first, "same query, same answer, same order");
    assert_eq!(out.capacity(), cap, "no reallocation");
}

/// A cell's head table is decoded once, by the first query that reads it, and kept: the memory
/// grows with the cells read, within its bound, and the answers do not change once it is kept.
#[test]
fn head_tables_are_decoded_once_and_kept() {
    let map = coarse();
    assert_eq!(map.head_bitmap_bytes(), 0, "opening reads no block");
    let mut ws = QueryWorkspace::new();
    let (mut first, mut again) = (Vec::new(), Vec::new());
    let a = map.kinematics().centre(12345);
    map.query(a, 0.01, &mut ws, &mut first).unwrap();
    let after_one = map.head_bitmap_bytes();
    assert!(after_one > 0);
    map.query(a, 0.01, &mut QueryWorkspace::new(), &mut again).unwrap();
    assert_eq!(map.head_bitmap_bytes(), after_one, "the same cells: nothing decoded again");
    assert_eq!(again, first);
    let mut found: Vec<u64> = first.iter().map(|c| c.linear).collect();
    found.sort_unstable();
    assert_eq!(found, brute_force(&map, a, 0.01));
    // A sphere over the whole map reads every cell.
    let (lo, hi) = (map.header().bounds_min, map.header().bounds_max);
    map.query((lo + hi) * 0.5, (hi - lo).length(), &mut ws, &mut again).unwrap();
    let words = map.kinematics().head_count().div_ceil(64) as usize;
    let all = map.head_bitmap_bytes();
    assert!(all > after_one && all <= map.header().cells as usize * words * 8, "{all} bytes");
    assert_eq!(again.len() as u64, map.header().samples, "every sample");
}

/// Every sub-division (1 to 4 sub-cells per axis: streams grouped differently, the same head
/// tables) gives the brute-force answer, at sample centres and beside them, for radii below and
/// above a sub-cell.
#[test]
fn every_subdivision_answers_exactly() {
    let arm = common::arm("right");
    for s in 1..=4 {
        let path = common::scratch().join(format!("right-10deg-s{s}.map"));
        let options = ikseed_reach::BuildOptions { subdivisions: s, ..common::options(10.0) };
        ikseed_reach::MapBuilder::new(&arm, &options).unwrap().build(&path, &|_| {}).unwrap();
        let map = ReachabilityMap::open(&path).unwrap();
        assert_eq!(map.header().subdivisions, s);
        map.verify().unwrap();
        let mut found = 0;
        for k in 0..40u64 {
            let c = map.kinematics().centre(k * 7919 % map.num_samples());
            for (x, r) in [(c, 0.01), (c + DVec3::new(0.006, -0.004, 0.003), 0.02), (c, 0.06)] {
                found += check(&map, x, r).unwrap();
            }
        }
        assert!(found > 120, "s = {s}: {found} samples");
    }
}
