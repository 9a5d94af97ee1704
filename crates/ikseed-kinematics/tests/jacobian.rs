//! The design card's proptest-driven verification of Jacobian correctness: for every bundled
//! model and every chain the later layers use, the geometric Jacobian equals central finite
//! differences of FK within 1e-6, for random joint values inside the limits.

use ikseed_kinematics::glam::{DAffine3, DMat3, DQuat, DVec3};
use ikseed_kinematics::math::log3;
use ikseed_kinematics::testing::{configuration_with_margin, panda, seednoid};
use ikseed_kinematics::{Chain, ChainPrefix, JacobianFrame, LoadOptions, Model, VarSubset, VirtualBase};
use proptest::prelude::*;

const H: f64 = 1e-6;
const TOL: f64 = 1e-6;

/// Finite-difference Jacobian of `chain` over `cols` at `q`, in the base frame: linear part the
/// derivative of the tip position, angular part `log3(R(q+h) R(q-h)^T) / 2h`.
fn fd_jacobian(chain: &Chain, q: &[f64], cols: &VarSubset) -> Vec<[f64; 6]> {
    cols.vars()
        .iter()
        .map(|v| {
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[v.index()] += H;
            qm[v.index()] -= H;
            let (tp, tm) = (chain.fk(&qp), chain.fk(&qm));
            let dv = (tp.translation - tm.translation) / (2.0 * H);
            let dw = log3(&(tp.matrix3 * tm.matrix3.transpose())) / (2.0 * H);
            [dv.x, dv.y, dv.z, dw.x, dw.y, dw.z]
        })
        .collect()
}

fn check(chain: &Chain, q: &[f64], cols: &VarSubset) -> Result<(), TestCaseError> {
    let mut jac = vec![[0.0; 6]; cols.len()];
    let pose = chain.jacobian(q, cols, JacobianFrame::Base, &mut jac);
    let fk = chain.fk(q);
    prop_assert!((pose.translation - fk.translation).length() < 1e-14, "jacobian's pose = fk");
    let fd = fd_jacobian(chain, q, cols);
    for (c, (a, b)) in jac.iter().zip(&fd).enumerate() {
        for r in 0..6 {
            prop_assert!(
                (a[r] - b[r]).abs() < TOL,
                "column {c} row {r}: analytic {} vs finite differences {}",
                a[r],
                b[r]
            );
        }
    }
    // The tip-frame Jacobian is the base-frame one rotated into the tip frame.
    let mut local = vec![[0.0; 6]; cols.len()];
    chain.jacobian(q, cols, JacobianFrame::Tip, &mut local);
    let rt = fk.matrix3.transpose();
    for (a, b) in jac.iter().zip(&local) {
        let v = rt * DVec3::new(a[0], a[1], a[2]);
        let w = rt * DVec3::new(a[3], a[4], a[5]);
        for (x, y) in [v.x, v.y, v.z, w.x, w.y, w.z].iter().zip(b) {
            prop_assert!((x - y).abs() < 1e-12);
        }
    }
    Ok(())
}

fn chain_check(model: &Model, base: &str, tip: &str, tool: Option<DAffine3>, q: &[f64]) -> Result<(), TestCaseError> {
    let mut chain = Chain::from_names(model, base, tip).expect("chain");
    if let Some(t) = tool {
        chain = chain.with_tool(t);
    }
    // Over the chain's own variables, and over all variables (others must be zero columns).
    let own = VarSubset::new(model, chain.variables()).expect("subset");
    check(&chain, q, &own)?;
    check(&chain, q, &VarSubset::all(model))
}

fn tool() -> DAffine3 {
    DAffine3::from_rotation_translation(
        DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -0.5, 1.0),
        DVec3::new(0.05, -0.02, 0.1),
    )
}

use ikseed_kinematics::glam;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn panda_link0_to_link8(q in configuration_with_margin(&panda(), 2.0 * H)) {
        let m = panda();
        chain_check(&m, "panda_link0", "panda_link8", None, &q)?;
        chain_check(&m, "panda_link0", "panda_link8", Some(tool()), &q)?;
    }

    #[test]
    fn seednoid_right_arm_alone(q in configuration_with_margin(&seednoid(), 2.0 * H)) {
        let m = seednoid();
        chain_check(&m, "body_link", "r_hand_link", None, &q)?;
        chain_check(&m, "body_link", "r_eef_grasp_link", None, &q)?;
    }

    #[test]
    fn seednoid_left_arm_alone(q in configuration_with_margin(&seednoid(), 2.0 * H)) {
        let m = seednoid();
        chain_check(&m, "body_link", "l_hand_link", Some(tool()), &q)?;
    }

    #[test]
    fn seednoid_arm_waist_lifter_base(q in configuration_with_margin(&seednoid(), 2.0 * H)) {
        let m = seednoid();
        chain_check(&m, "world", "r_hand_link", None, &q)?;
        chain_check(&m, "world", "l_eef_grasp_link", None, &q)?;
    }

    #[test]
    fn seednoid_lifter_with_mimics(q in configuration_with_margin(&seednoid(), 2.0 * H)) {
        let m = seednoid();
        chain_check(&m, "lifter_base_link", "lifter_top_link", None, &q)?;
        chain_check(&m, "world", "body_link", None, &q)?;
    }

    #[test]
    fn seednoid_both_hands_over_the_shared_trunk(q in configuration_with_margin(&seednoid(), 2.0 * H)) {
        let m = seednoid();
        let right = Chain::from_names(&m, "world", "r_hand_link").unwrap();
        let left = Chain::from_names(&m, "world", "l_hand_link").unwrap();
        let mut vars: Vec<_> = right.variables().iter().chain(left.variables()).copied().collect();
        vars.sort();
        vars.dedup();
        let cols = VarSubset::new(&m, &vars).unwrap();
        check(&right, &q, &cols)?;
        check(&left, &q, &cols)?;
    }

    #[test]
    fn seednoid_head(q in configuration_with_margin(&seednoid(), 2.0 * H)) {
        let m = seednoid();
        chain_check(&m, "world", "head_link", None, &q)?;
    }

    #[test]
    fn every_joint_type(q in configuration_with_margin(&synthetic(), 2.0 * H)) {
        let m = synthetic();
        chain_check(&m, "world", "tip", Some(tool()), &q)?;
        chain_check(&m, "world", "side", None, &q)?;
    }

    #[test]
    fn virtual_base_by_load_option(q in configuration_with_margin(&panda_on_base(), 2.0 * H)) {
        let m = panda_on_base();
        chain_check(&m, "world", "panda_link8", Some(tool()), &q)?;
    }

    #[test]
    fn fk_all_update_equals_fk_all_to_the_bit(
        q0 in configuration_with_margin(&seednoid(), 0.0),
        q1 in configuration_with_margin(&seednoid(), 0.0),
        masks in proptest::collection::vec(any::<u64>(), 1..6),
    ) {
        // A buffer updated through a sequence of configurations, each taking the values of q1
        // for a random subset of the variables (nothing, one arm, everything ...), has the poses
        // of a fresh full FK after every step.
        let m = seednoid();
        let (mut inc, mut full) = (m.fk_buffer(), m.fk_buffer());
        let mut q = q0.clone();
        m.fk_all_update(&q, &mut inc);
        for mask in masks {
            for (i, x) in q.iter_mut().enumerate() {
                if mask >> (i % 64) & 1 == 1 {
                    *x = if *x == q1[i] { q0[i] } else { q1[i] };
                }
            }
            m.fk_all_update(&q, &mut inc);
            m.fk_all(&q, &mut full);
            for link in m.links() {
                let id = m.link_id(&link.name).unwrap();
                let (a, b) = (inc.link(id), full.link(id));
                prop_assert!(
                    a.to_cols_array().map(f64::to_bits) == b.to_cols_array().map(f64::to_bits),
                    "link {}", link.name
                );
            }
        }
    }

    #[test]
    fn jacobian4_equals_four_jacobians_to_the_bit(
        qs in prop::collection::vec(configuration_with_margin(&seednoid(), 0.0), 4),
        ps in prop::collection::vec(configuration_with_margin(&synthetic(), 0.0), 4),
        // Far-off angles take the scalar sine path inside the batch (|x| > 1e5).
        far in any::<bool>(),
    ) {
        let mut ps = ps;
        if far {
            let m = synthetic();
            let continuous = m.variable_id("wrist").unwrap().index();
            ps[2][continuous] = 3.0e5;
        }
        for (m, qs, base, tip, subsets) in [
            (seednoid(), &qs, "world", "r_eef_grasp_link", vec![
                vec!["waist_y_joint", "waist_p_joint", "r_shoulder_p_joint", "r_elbow_joint", "r_hand_y_joint"],
                vec!["base_x_joint", "base_theta_joint", "ankle_joint", "knee_joint", "l_elbow_joint"],
            ]),
            (synthetic(), &ps, "world", "tip", vec![vec![]]),
        ] {
            let chain = Chain::from_names(&m, base, tip).unwrap();
            for names in subsets {
                let cols = if names.is_empty() { VarSubset::all(&m) } else { VarSubset::from_names(&m, &names).unwrap() };
                let mut four = vec![vec![[f64::NAN; 6]; cols.len()]; 4];
                let [a, b, c, d] = four.as_mut_slice() else { unreachable!() };
                chain.jacobian4([&qs[0], &qs[1], &qs[2], &qs[3]], &cols, [a, b, c, d]);
                for (q, j) in qs.iter().zip(&four) {
                    let mut one = vec![[0.0; 6]; cols.len()];
                    chain.jacobian(q, &cols, JacobianFrame::Base, &mut one);
                    let bits = |j: &[[f64; 6]]| j.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
                    prop_assert_eq!(bits(&one), bits(j), "{} -> {}", base, tip);
                }
            }
        }
    }

    #[test]
    fn prefixed_jacobians_equal_the_whole_walk_to_the_bit(
        held in configuration_with_margin(&seednoid(), 0.0),
        qs in prop::collection::vec(configuration_with_margin(&seednoid(), 0.0), 4),
        // Which lanes keep the held (trunk) values, and a lane to spoil afterwards.
        keep in prop::collection::vec(any::<bool>(), 4),
        spoil in 0usize..5,
    ) {
        // A prefix walked at `held` over the trunk (everything up to the right arm) serves the
        // configurations that share the trunk's values, and gives the whole walk's bits; the
        // others (and a prefix from another chain or for other columns) fall back to it.
        let m = seednoid();
        let chain = Chain::from_names(&m, "world", "r_eef_grasp_link").unwrap();
        let other = Chain::from_names(&m, "world", "l_eef_grasp_link").unwrap();
        let cols = VarSubset::from_names(&m, &["waist_y_joint", "waist_p_joint", "r_shoulder_p_joint", "r_elbow_joint", "r_hand_y_joint"]).unwrap();
        let fewer = VarSubset::from_names(&m, &["waist_y_joint", "r_elbow_joint"]).unwrap();
        let arm: Vec<_> = ["r_shoulder_p_joint", "r_shoulder_r_joint", "r_shoulder_y_joint", "r_elbow_joint",
            "r_wrist_y_joint", "r_wrist_p_joint", "r_wrist_r_joint", "r_hand_y_joint"]
            .iter().map(|n| m.variable_id(n).unwrap()).collect();
        let mut qs = qs;
        for (q, &k) in qs.iter_mut().zip(&keep) {
            if k {
                for (i, x) in q.iter_mut().enumerate() {
                    if !arm.iter().any(|v| v.index() == i) {
                        *x = held[i];
                    }
                }
            }
        }
        if spoil < 4 {
            // One trunk joint off by one ulp.
            let w = m.variable_id("waist_p_joint").unwrap().index();
            qs[spoil][w] = f64::from_bits(qs[spoil][w].to_bits() + 1);
        }
        let bits = |j: &[[f64; 6]]| j.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        let mut prefix = ChainPrefix::default();
        for (walked, walked_cols) in [(&chain, &cols), (&other, &cols), (&chain, &fewer)] {
            walked.prefix(&held, walked_cols, |v| arm.contains(&v), &mut prefix);
            if std::ptr::eq(walked, &chain) {
                prop_assert!(prefix.num_joints() >= 8, "the trunk's joints: {}", prefix.num_joints());
            }
            let mut four = vec![vec![[f64::NAN; 6]; cols.len()]; 4];
            let [a, b, c, d] = four.as_mut_slice() else { unreachable!() };
            chain.jacobian4_prefixed(&prefix, [&qs[0], &qs[1], &qs[2], &qs[3]], &cols, [a, b, c, d]);
            for (q, j) in qs.iter().zip(&four) {
                let mut whole = vec![[0.0; 6]; cols.len()];
                let pose = chain.jacobian(q, &cols, JacobianFrame::Base, &mut whole);
                let mut one = vec![[f64::NAN; 6]; cols.len()];
                let pose1 = chain.jacobian_prefixed(&prefix, q, &cols, JacobianFrame::Base, &mut one);
                prop_assert_eq!(bits(&whole), bits(&one));
                prop_assert_eq!(pose.to_cols_array().map(f64::to_bits), pose1.to_cols_array().map(f64::to_bits));
                prop_assert_eq!(bits(&whole), bits(j));
            }
        }
    }

    #[test]
    fn fk_all_agrees_with_chains_and_link_pose(q in configuration_with_margin(&seednoid(), 0.0)) {
        let m = seednoid();
        let mut buf = m.fk_buffer();
        m.fk_all(&q, &mut buf);
        for (i, link) in m.links().iter().enumerate() {
            let id = m.link_id(&link.name).unwrap();
            let a = buf.link(id);
            let b = m.link_pose(&q, id);
            let c = Chain::from_root(&m, id).unwrap().fk(&q);
            for (x, y) in [(a, &b), (a, &c)] {
                prop_assert!((x.translation - y.translation).length() < 1e-12, "link {i} {}", link.name);
                prop_assert!((x.matrix3 - y.matrix3).to_cols_array().iter().all(|e| e.abs() < 1e-12));
            }
        }
    }
}

fn panda_on_base() -> Model {
    let path = ikseed_kinematics::testing::panda_path();
    Model::from_urdf_file(path, &LoadOptions { virtual_base: Some(VirtualBase::xyz_theta()), ..LoadOptions::default() })
        .unwrap()
}

/// A tree with every joint kind: planar and floating joints, a prismatic joint, negative and
/// general axes, rotated origins, and a chain of mimics (with offsets) that ends on a prismatic
/// joint and on a joint in another branch.
fn synthetic() -> Model {
    let urdf = r#"<robot name="synthetic">
  <link name="world"/><link name="cart"/><link name="float"/><link name="a"/><link name="b"/><link name="c"/>
  <link name="d"/><link name="tip"/><link name="side"/>
  <joint name="planar" type="planar"><parent link="world"/><child link="cart"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/></joint>
  <joint name="free" type="floating"><parent link="cart"/><child link="float"/>
    <origin xyz="0 0 0.5"/></joint>
  <joint name="j1" type="revolute"><parent link="float"/><child link="a"/>
    <origin xyz="0.3 0 0.1" rpy="1.5707963267948966 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0 0.2 0" rpy="0 0.4 -0.2"/><axis xyz="1 1 0"/>
    <limit lower="-0.3" upper="0.4" effort="1" velocity="1"/></joint>
  <joint name="m1" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0.1 0.1 0.1"/><axis xyz="0.3 -0.4 0.5"/>
    <limit lower="-10" upper="10" effort="1" velocity="1"/>
    <mimic joint="j1" multiplier="-1.5" offset="0.2"/></joint>
  <joint name="m2" type="continuous"><parent link="c"/><child link="d"/>
    <origin xyz="0 0 0.2" rpy="0.5 0 0"/><axis xyz="0 0 -1"/>
    <mimic joint="m1" multiplier="0.5" offset="-0.1"/></joint>
  <joint name="wrist" type="continuous"><parent link="d"/><child link="tip"/>
    <origin xyz="0.05 0 0.1"/><axis xyz="1 0 0"/></joint>
  <joint name="m3" type="prismatic"><parent link="float"/><child link="side"/>
    <origin xyz="0 0.3 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="1" velocity="1"/>
    <mimic joint="slide" multiplier="2.0"/></joint>
</robot>"#;
    Model::from_urdf_str(urdf, &LoadOptions::default()).unwrap()
}

#[test]
fn synthetic_model_has_the_expected_variables() {
    let m = synthetic();
    let names: Vec<&str> = m.variable_names().collect();
    assert_eq!(
        names,
        [
            "planar/x",
            "planar/y",
            "planar/theta",
            "free/x",
            "free/y",
            "free/z",
            "free/roll",
            "free/pitch",
            "free/yaw",
            "j1",
            "slide",
            "wrist"
        ]
    );
    // m1 = -1.5 j1 + 0.2 within [-10, 10] does not narrow j1; m2 = 0.5 m1 - 0.1 = -0.75 j1 + 0.0.
    let m2 = m.joint(m.joint_id("m2").unwrap());
    let mimic = m2.mimic.unwrap();
    assert_eq!(m.joint(mimic.source).name, "j1");
    assert!((mimic.multiplier + 0.75).abs() < 1e-15 && (mimic.offset - 0.0).abs() < 1e-15);
    // The floating joint's rotation is Rz(yaw) Ry(pitch) Rx(roll), as URDF's rpy.
    let mut q = m.zero_configuration();
    let (r, p, y) = (0.3, -0.2, 1.1);
    q[m.variable_id("free/roll").unwrap().index()] = r;
    q[m.variable_id("free/pitch").unwrap().index()] = p;
    q[m.variable_id("free/yaw").unwrap().index()] = y;
    let cart = m.link_pose(&q, m.link_id("cart").unwrap());
    let float = m.link_pose(&q, m.link_id("float").unwrap());
    let rel = cart.inverse() * float;
    let expect = DMat3::from_euler(glam::EulerRot::ZYX, y, p, r);
    assert!((rel.matrix3 - expect).to_cols_array().iter().all(|e| e.abs() < 1e-14));
}
