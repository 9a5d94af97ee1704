//! Optional cross-check against the upstream Seednoid description in `../shared` (reference
//! material that is not part of the project): FK of the upstream flat URDF and of the project's
//! own model agree within 1e-9 m and 1e-9 rad on every link they share, for random joint values.
//! When the folder is absent the test says that it skips, naming the missing file, and checks
//! nothing else.

use std::io::Write as _;
use std::path::PathBuf;

use ikseed_kinematics::testing::seednoid;
use ikseed_kinematics::{LoadOptions, Model};
use rand::{Rng, SeedableRng};

fn upstream_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/robots/seednoid-upstream/derived/seed_r7_typeF_handyaw_seedhand.urdf")
}

#[test]
fn fk_agrees_with_the_upstream_urdf() {
    let path = upstream_path();
    if !path.exists() {
        // Straight to standard error: the test harness captures `eprintln!` of a passing test,
        // which would make the skip silent.
        let _ = writeln!(
            std::io::stderr(),
            "skipped: fk_agrees_with_the_upstream_urdf: the upstream Seednoid URDF is not at {} (optional cross-check)",
            path.display()
        );
        return;
    }
    let upstream = Model::from_urdf_file(&path, &LoadOptions::default()).expect("upstream URDF loads");
    let ours = seednoid();
    let base_up = upstream.link_id("base_link").unwrap();
    let base_ours = ours.link_id("base_link").unwrap();
    let shared: Vec<(String, _, _)> = upstream
        .links()
        .iter()
        .filter_map(|l| Some((l.name.clone(), upstream.link_id(&l.name).ok()?, ours.link_id(&l.name).ok()?)))
        .collect();
    assert!(shared.len() >= 40, "only {} shared links", shared.len());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut qu = upstream.zero_configuration();
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..200 {
        for (v, x) in upstream.variables().iter().zip(qu.iter_mut()) {
            let (lo, hi) = upstream.sampling_range(v);
            *x = rng.random_range(lo..=hi);
        }
        // The same values by joint name in our model (its virtual base stays at 0).
        let named = upstream.variables().iter().zip(&qu).map(|(v, &x)| (v.name.as_str(), x));
        let qo =
            ours.configuration_from_named(&ours.zero_configuration(), named).expect("every upstream variable exists");
        let bu = upstream.link_pose(&qu, base_up).inverse();
        let bo = ours.link_pose(&qo, base_ours).inverse();
        for (name, lu, lo) in &shared {
            let a = bu * upstream.link_pose(&qu, *lu);
            let b = bo * ours.link_pose(&qo, *lo);
            let dp = (a.translation - b.translation).length();
            let dr = ikseed_kinematics::math::log3(&(a.matrix3.transpose() * b.matrix3)).length();
            worst = (worst.0.max(dp), worst.1.max(dr));
            assert!(dp < 1e-9 && dr < 1e-9, "link {name}: {dp:.3e} m, {dr:.3e} rad");
        }
    }
    eprintln!("upstream cross-check: {} shared links, worst {:.2e} m, {:.2e} rad", shared.len(), worst.0, worst.1);
}
