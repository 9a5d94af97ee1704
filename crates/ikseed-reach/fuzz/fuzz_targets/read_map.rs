//! Arbitrary bytes as a map file: opening, verifying, querying and decoding samples must never
//! panic, read out of bounds or hang; a damaged file is an error.

#![no_main]

use ikseed_kinematics::glam::DVec3;
use ikseed_reach::{QueryWorkspace, ReachabilityMap};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(map) = ReachabilityMap::from_bytes(data.to_vec()) else { return };
    let _ = map.verify();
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
                    map.joint_values(cand.linear, &mut values);
                    let _ = map.lower_arm_pose(cand.linear);
                    assert!((map.kinematics().centre(cand.linear) - p).length_squared() <= r * r);
                }
            }
        }
    }
});
