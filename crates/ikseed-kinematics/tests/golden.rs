//! Golden FK numbers of the bundled Seednoid (the zero pose and the reset pose of
//! `KINEMATICS.md` §4, which come from the upstream URDF) and of the Panda.

// 1.5707 is the limit the Seednoid's URDF writes for its quarter-turn joints, not pi/2.
#![allow(clippy::approx_constant)]

use ikseed_kinematics::glam::{DMat3, DVec3};
use ikseed_kinematics::testing::{panda, seednoid};
use ikseed_kinematics::{Chain, Model};

fn pos(model: &Model, q: &[f64], base: &str, link: &str) -> DVec3 {
    Chain::from_names(model, base, link).unwrap().fk(q).translation
}

fn check(got: DVec3, want: [f64; 3], tol: f64, what: &str) {
    let want = DVec3::from_array(want);
    assert!((got - want).abs().max_element() <= tol, "{what}: got {got}, want {want}");
}

#[test]
fn seednoid_zero_pose() {
    let m = seednoid();
    let q = m.zero_configuration();
    let b = "base_link";
    check(pos(&m, &q, b, "lifter_top_link"), [0.0, 0.0, 0.92], 1e-12, "lifter_top_link");
    check(pos(&m, &q, b, "body_link"), [0.0, 0.0, 1.0655], 1e-12, "body_link");
    check(pos(&m, &q, b, "r_shoulder_link"), [-0.01815, -0.1342, 1.3704], 1e-12, "r_shoulder_link");
    check(pos(&m, &q, b, "r_wrist_center"), [-0.01815, -0.184, 0.8434], 5e-5, "r_wrist_center");
    check(pos(&m, &q, b, "r_hand_link"), [-0.01815, -0.184, 0.8034], 5e-5, "r_hand_link");
    check(pos(&m, &q, b, "r_eef_grasp_link"), [-0.01815, -0.154, 0.7234], 5e-5, "r_eef_grasp_link");
    // The left arm mirrors the right one in y (up to upstream's 2 um shoulder asymmetry).
    check(pos(&m, &q, b, "l_wrist_center"), [-0.01815, 0.184, 0.8434], 5e-5, "l_wrist_center");
    check(pos(&m, &q, b, "l_eef_grasp_link"), [-0.01815, 0.154, 0.7234], 5e-5, "l_eef_grasp_link");
    // (KINEMATICS.md rounds to 4 decimals: 5e-5.)
    // Identity rotation at the wrist centre and hand; the grasp frame's x axis points down.
    let hand = Chain::from_names(&m, b, "r_hand_link").unwrap().fk(&q);
    assert!((hand.matrix3 - DMat3::IDENTITY).abs().to_cols_array().iter().all(|e| *e < 1e-12));
    let grasp = Chain::from_names(&m, b, "r_eef_grasp_link").unwrap().fk(&q).matrix3;
    let want = DMat3::from_cols(DVec3::new(0.0, 0.0, -1.0), DVec3::Y, DVec3::X);
    assert!((grasp - want).abs().to_cols_array().iter().all(|e| *e < 1e-5), "{grasp}");
}

#[test]
fn seednoid_reset_pose() {
    let m = seednoid();
    let d = std::f64::consts::PI / 180.0;
    let mut named: Vec<(&str, f64)> =
        vec![("ankle_joint", 30.0 * d), ("knee_joint", -30.0 * d), ("neck_p_joint", 25.0 * d)];
    let r = ["r_shoulder_p_joint", "r_shoulder_r_joint", "r_shoulder_y_joint", "r_elbow_joint"];
    let l = ["l_shoulder_p_joint", "l_shoulder_r_joint", "l_shoulder_y_joint", "l_elbow_joint"];
    for (n, v) in r.iter().zip([-14.0, -1.5, -17.0, -135.0]) {
        named.push((n, v * d));
    }
    for (n, v) in l.iter().zip([-14.0, 1.5, 17.0, -135.0]) {
        named.push((n, v * d));
    }
    let q = m.configuration_from_named(&m.zero_configuration(), named).unwrap();
    check(pos(&m, &q, "base_link", "r_hand_link"), [0.2484, -0.2785, 1.2992], 1e-4, "r_hand_link");
    check(pos(&m, &q, "base_link", "l_hand_link"), [0.2484, 0.2785, 1.2992], 1e-4, "l_hand_link");
    let top = pos(&m, &q, "base_link", "lifter_top_link");
    assert!((top.z - 0.853).abs() < 1e-3 && top.x.abs() < 1e-12, "lifter_top_link {top}");
    // Mimic joints follow their sources.
    let am = m.joint_id("ankle_joint_mimic").unwrap();
    assert!((m.joint_value(am, &q).unwrap() + 30.0 * d).abs() < 1e-15);
}

#[test]
fn seednoid_variables_are_named_as_upstream() {
    let m = seednoid();
    for name in [
        "base_x_joint",
        "base_y_joint",
        "base_z_joint",
        "base_theta_joint",
        "ankle_joint",
        "knee_joint",
        "waist_y_joint",
        "waist_p_joint",
        "waist_r_joint",
        "neck_y_joint",
        "neck_p_joint",
        "neck_r_joint",
        "r_shoulder_p_joint",
        "r_shoulder_r_joint",
        "r_shoulder_y_joint",
        "r_elbow_joint",
        "r_wrist_y_joint",
        "r_wrist_p_joint",
        "r_wrist_r_joint",
        "r_hand_y_joint",
        "l_hand_y_joint",
    ] {
        m.variable_id(name).unwrap_or_else(|e| panic!("{e}"));
    }
    // Mimic joints are not variables, and their limits narrow their sources'.
    assert!(m.variable_id("ankle_joint_mimic").is_err());
    let ankle = m.variable(m.variable_id("ankle_joint").unwrap());
    assert_eq!((ankle.lower, ankle.upper), (0.0, 1.5707));
    let lp = m.variable(m.variable_id("l_shoulder_r_joint").unwrap());
    assert_eq!((lp.lower, lp.upper), (0.0, 1.5707));
}

#[test]
fn panda_zero_and_mid_pose() {
    let m = panda();
    let q = m.zero_configuration();
    // With every joint at 0 the flange is straight up, offset by the 0.088 m of joint 7.
    check(pos(&m, &q, "panda_link0", "panda_link8"), [0.088, 0.0, 0.926], 1e-12, "panda_link8 at q = 0");
    // The usual "ready" pose (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4): flange at (0.307, 0, 0.59).
    let f = std::f64::consts::FRAC_PI_4;
    let ready = [0.0, -f, 0.0, -3.0 * f, 0.0, 2.0 * f, f];
    check(pos(&m, &ready, "panda_link0", "panda_link8"), [0.30689, 0.0, 0.59028], 1e-4, "ready pose");
    assert!(!m.within_limits(&q, 0.0), "q = 0 is outside joint 4's range");
}
