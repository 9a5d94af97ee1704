//! The centre kinematics' index arithmetic and tabulated lower-arm poses, against their
//! definitions: a linear index unpacks to grid indices that pack back to it, and the lower-arm
//! pose from the joint tables equals, to the bit, the product of each joint's transform at its
//! grid value.

mod common;

use ikseed_kinematics::glam::DAffine3;
use ikseed_reach::{BuildOptions, MAX_ARM_JOINTS, MapBuilder};
use proptest::prelude::*;

fn kinematics(step_deg: f64) -> ikseed_reach::CentreKinematics {
    let arm = common::arm("right");
    let options = BuildOptions { step_rad: step_deg.to_radians(), ..BuildOptions::default() };
    MapBuilder::new(&arm, &options).expect("a valid step").kinematics().clone()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn linear_indices_unpack_and_pose_by_definition(u in 0.0f64..1.0, step in prop::sample::select(vec![2.0, 7.0, 20.0])) {
        let kin = kinematics(step);
        let lin = ((kin.num_samples() as f64 * u) as u64).min(kin.num_samples() - 1);
        let n = kin.num_joints();
        let mut idx = [0u32; MAX_ARM_JOINTS];
        kin.unpack(lin, &mut idx);
        for (k, j) in kin.joints().iter().enumerate() {
            prop_assert!(idx[k] < j.grid.count, "joint {k}: index {} of {}", idx[k], j.grid.count);
        }
        prop_assert_eq!(kin.pack(&idx[..n]), lin);
        // The values and the lower-arm pose, together and apart, from their definitions.
        let mut values = vec![0.0; n];
        let pose = kin.values_and_lower_arm_pose(lin, &mut values);
        let mut want = DAffine3::IDENTITY;
        for (k, j) in kin.joints().iter().enumerate() {
            prop_assert_eq!(values[k].to_bits(), j.grid.value(idx[k]).to_bits());
            want *= j.local(values[k]);
        }
        let bits = |a: &DAffine3| a.to_cols_array().map(f64::to_bits);
        prop_assert_eq!(bits(&pose), bits(&kin.lower_arm_pose(lin)));
        prop_assert_eq!(bits(&pose), bits(&(want * kin.tail_pose())));
        let mut apart = vec![0.0; n];
        kin.values(lin, &mut apart);
        prop_assert_eq!(apart, values);
    }
}
