//! Picture benchmarks: what `ikseed seed` spends on `poses.svg` and `scene.glb` after its GA, on
//! the bundled front-grasp (two seeded steps) and pouring (four) seeds of the paper's setting:
//! the robot's geometry read once (`SeedView::new`: the URDF's collision shapes, meshes as
//! triangles), the scene of the run's best seeds placed by FK and drawn as SVG, and as binary
//! glTF; and TALOS's front grasp (example-robot-data 6.0.0, meshes: the heaviest geometry),
//! skipped, saying so, without the package. The seeds come from one GA run per scenario before
//! measuring.

use std::path::PathBuf;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ikseed::view::SeedView;
use ikseed::{GeneratorOptions, Scenario, SeedGenerator};
use ikseed_benches::data_dir;

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("viz");
    g.sample_size(20).warm_up_time(Duration::from_millis(200)).measurement_time(Duration::from_secs(3));
    let options = GeneratorOptions {
        cache_dir: Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-maps")),
        ..GeneratorOptions::default()
    };
    let tmp = std::env::temp_dir().join(format!("ikseed-bench-viz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let mut cases = vec![
        ("front_grasp", data_dir().join("scenarios/front-grasp.toml")),
        ("pouring", data_dir().join("scenarios/pouring.toml")),
    ];
    match ikseed_benches::your_robot_dir(&tmp) {
        Some(dir) => cases.push(("talos_front_grasp", dir.join("talos/front-grasp.toml"))),
        None => eprintln!("skipped talos_front_grasp: example-robot-data not installed (docs/your-robot.md)"),
    }
    for (id, file) in cases {
        let scenario = Scenario::load(&file).expect("scenario");
        let generator = SeedGenerator::new(scenario, &options, &|_| {}).expect("generator");
        let run = generator.run(&mut |_, _| {}).expect("run");
        let new_view = || SeedView::new(generator.scenario(), generator.model().clone()).expect("view");
        let view = new_view();
        let scene = view.run_scene(&run).expect("scene");
        let svg = ikseed::viz::svg::render(&scene, &Default::default()).expect("svg");
        let glb = ikseed::viz::glb::render(&scene).expect("glb");
        eprintln!(
            "{id}: {} bodies, {} seeded steps; poses.svg {} bytes, scene.glb {} bytes",
            scene.bodies.len(),
            scene.posed_steps().count(),
            svg.len(),
            glb.len()
        );
        g.bench_function(format!("{id}_geometry"), |b| b.iter(new_view));
        g.bench_function(format!("{id}_poses_svg"), |b| {
            b.iter(|| ikseed::viz::svg::render(&view.run_scene(&run).expect("scene"), &Default::default()))
        });
        g.bench_function(format!("{id}_scene_glb"), |b| {
            b.iter(|| ikseed::viz::glb::render(&view.run_scene(&run).expect("scene")))
        });
        g.bench_function(format!("{id}_all_pictures"), |b| {
            b.iter(|| {
                let view = new_view();
                let scene = view.run_scene(&run).expect("scene");
                (ikseed::viz::svg::render(&scene, &Default::default()), ikseed::viz::glb::render(&scene))
            })
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&tmp);
}

criterion_group!(viz, benches);
criterion_main!(viz);
