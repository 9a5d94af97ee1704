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

    /// With every head/tail split, the lower-arm pose and each joint's child frame (which start
    /// from the head table's frames) are, to the bit, the running products from the identity.
    #[test]
    fn the_frames_are_the_running_products_for_every_split(u in 0.0f64..1.0, step in prop::sample::select(vec![2.0, 7.0, 20.0])) {
        let base = kinematics(step);
        let n = base.num_joints();
        let centre = common::arm("right").completion().center_in_lower_arm();
        let bits = |a: &DAffine3| a.to_cols_array().map(f64::to_bits);
        for h in 1..n as u32 {
            let Some(kin) = ikseed_reach::CentreKinematics::new(base.joints(), h, base.tail_pose(), centre) else { continue };
            let lin = ((kin.num_samples() as f64 * u) as u64).min(kin.num_samples() - 1);
            let mut idx = [0u32; MAX_ARM_JOINTS];
            kin.unpack(lin, &mut idx);
            let mut values = vec![0.0; n];
            let mut frames = [DAffine3::IDENTITY; MAX_ARM_JOINTS];
            let pose = kin.values_frames_and_lower_arm_pose(lin, &mut values, &mut frames);
            let mut want = DAffine3::IDENTITY;
            for (k, j) in kin.joints().iter().enumerate() {
                want *= j.local(j.grid.value(idx[k]));
                prop_assert_eq!(bits(&frames[k]), bits(&want), "split {}: joint {}'s frame", h, k);
            }
            prop_assert_eq!(bits(&pose), bits(&(want * kin.tail_pose())), "split {}", h);
            prop_assert_eq!(bits(&kin.lower_arm_pose(lin)), bits(&pose), "split {}", h);
        }
    }
}
