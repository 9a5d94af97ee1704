//! Another robot's arm, described by configuration only: a revolute and a prismatic sampled
//! joint, a Z-Y-Z spherical wrist. The centre tables agree with the model's FK, queries agree
//! with brute force, and the provider's states reach the target.

use ikseed_kinematics::glam::DVec3;
use ikseed_kinematics::math::log3;
use ikseed_kinematics::{Chain, LoadOptions, Model};
use ikseed_reach::{
    Arm, ArmDescription, ArmInitialGuessProvider, ArmStates, BuildOptions, MapBuilder, ProviderWorkspace,
    QueryWorkspace, ReachabilityMap,
};
use proptest::prelude::*;

const URDF: &str = r#"<robot name="slider">
  <link name="base"/><link name="turn"/><link name="slide"/><link name="lower"/>
  <link name="w1"/><link name="w2"/><link name="centre"/><link name="hand"/><link name="tcp"/>
  <joint name="turn_joint" type="revolute"><parent link="base"/><child link="turn"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2" upper="2.5" effort="1" velocity="1"/></joint>
  <joint name="slide_joint" type="prismatic"><parent link="turn"/><child link="slide"/>
    <origin xyz="0.1 0 0" rpy="0 0.3 0"/><axis xyz="1 0 0"/><limit lower="0.05" upper="0.4" effort="1" velocity="1"/></joint>
  <joint name="lower_fixed" type="fixed"><parent link="slide"/><child link="lower"/><origin xyz="0.05 0 0"/></joint>
  <joint name="wa" type="revolute"><parent link="lower"/><child link="w1"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="wb" type="revolute"><parent link="w1"/><child link="w2"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="centre_fixed" type="fixed"><parent link="w2"/><child link="centre"/></joint>
  <joint name="wc" type="revolute"><parent link="centre"/><child link="hand"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tcp_fixed" type="fixed"><parent link="hand"/><child link="tcp"/><origin xyz="0 0 0.12"/></joint>
</robot>"#;

const ARMS: &str = r#"
[[arm]]
name = "only"
base_link = "base"
lower_arm_link = "lower"
wrist_center_link = "centre"
hand_link = "hand"
grasp_link = "tcp"
arm_joints = ["turn_joint", "slide_joint"]
wrist_joints = ["wa", "wb", "wc"]
"#;

fn setup() -> (Model, Arm, ReachabilityMap) {
    let model = Model::from_urdf_str(URDF, &LoadOptions::default()).unwrap();
    let arm = Arm::new(&model, &ArmDescription::from_toml(ARMS).unwrap()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("slider.map");
    let options = BuildOptions { step_rad: 1f64.to_radians(), step_m: 0.002, cell_size: 0.04, ..Default::default() };
    MapBuilder::new(&arm, &options).unwrap().build(&path, &|_| {}).unwrap();
    let map = ReachabilityMap::open(&path).unwrap();
    (model, arm, map)
}

#[test]
fn config_only_arm_with_a_prismatic_joint() {
    let (model, arm, map) = setup();
    let kin = map.kinematics();
    assert_eq!(kin.joints()[1].grid.count, 176, "0.35 m at 2 mm");
    assert_eq!(kin.num_samples(), 258 * 176, "4.5 rad at 1 degree");
    // The centre tables agree with the model's FK of the wrist-centre link.
    let centre = Chain::from_names(&model, "base", "centre").unwrap();
    let lower = Chain::from_names(&model, "base", "lower").unwrap();
    let mut v = [0.0; 2];
    for lin in (0..kin.num_samples()).step_by(97) {
        kin.values(lin, &mut v);
        let q = model
            .configuration_from_named(&model.zero_configuration(), [("turn_joint", v[0]), ("slide_joint", v[1])])
            .unwrap();
        assert!((kin.centre(lin) - centre.fk(&q).translation).length() < 1e-12);
        let (a, b) = (kin.lower_arm_pose(lin), lower.fk(&q));
        assert!(
            (a.translation - b.translation).length() < 1e-12
                && log3(&(a.matrix3.transpose() * b.matrix3)).length() < 1e-12
        );
    }
    // Queries equal a brute-force scan.
    let (mut ws, mut out) = (QueryWorkspace::new(), Vec::new());
    for lin in (0..kin.num_samples()).step_by(4099) {
        for r in [0.0, 0.003, 0.02, 0.1] {
            let x = kin.centre(lin) + DVec3::new(0.004, -0.002, 0.001);
            map.query(x, r, &mut ws, &mut out).unwrap();
            let mut got: Vec<u64> = out.iter().map(|c| c.linear).collect();
            got.sort_unstable();
            let want: Vec<u64> =
                (0..kin.num_samples()).filter(|&l| (kin.centre(l) - x).length_squared() <= r * r).collect();
            assert_eq!(got, want, "sample {lin} r {r}");
        }
    }
    let _ = arm;
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Grasp-frame targets of random configurations: every state reaches the exact orientation
    /// and a wrist centre within the radius.
    #[test]
    fn provider_round_trip(q in ikseed_kinematics::testing::configuration(&Model::from_urdf_str(URDF, &LoadOptions::default()).unwrap())) {
        let (model, arm, map) = setup();
        let tcp = Chain::from_names(&model, "base", "tcp").unwrap();
        let centre = Chain::from_names(&model, "base", "centre").unwrap();
        let target = tcp.fk(&q);
        let p = ArmInitialGuessProvider::new(arm, map).unwrap();
        let (mut ws, mut states) = (ProviderWorkspace::new(), ArmStates::new());
        p.candidates_for_grasp(&target, 0.01, &mut ws, &mut states).unwrap();
        prop_assert!(!states.is_empty(), "the sample nearest to q is within 1 cm");
        for s in states.iter() {
            let mut qc = q.clone();
            for (var, x) in p.arm().state_variables().iter().zip(s) {
                qc[var.index()] = *x;
            }
            prop_assert!(model.within_limits(&qc, 1e-12));
            let got = tcp.fk(&qc);
            prop_assert!(log3(&(target.matrix3.transpose() * got.matrix3)).length() < 1e-9);
            prop_assert!((centre.fk(&qc).translation - centre.fk(&q).translation).length() <= 0.01 + 1e-12);
        }
    }
}
