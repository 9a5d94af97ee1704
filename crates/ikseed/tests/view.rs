//! The pictures of seeds against forward kinematics: every link with collision geometry drawn in
//! every view, the projected link origins and box outlines where FK puts them, targets and hands
//! marked; the glTF scene read back, its node transforms equal to FK; bad states refused.

use std::path::PathBuf;

use glam::{DAffine3, DQuat, DVec2, DVec3};
use ikseed::Scenario;
use ikseed::eval::SeedSet;
use ikseed::kinematics::Geometry;
use ikseed::view::SeedView;
use ikseed::viz::svg::{VIEWS, convex_hull_2d, project};
use rand::{Rng, SeedableRng};

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios").join(name);
    Scenario::load(path).unwrap()
}

/// A seed set with a random in-limits state at every seeded step.
fn random_set(view: &SeedView, sc: &Scenario, seed: u64) -> SeedSet {
    let model = view.model();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let states = sc
        .steps
        .iter()
        .map(|st| {
            st.seed.then(|| {
                let unit: Vec<f64> = (0..model.num_variables()).map(|_| rng.random::<f64>()).collect();
                let mut q = model.zero_configuration();
                model.configuration_from_unit(&unit, &mut q);
                q
            })
        })
        .collect();
    SeedSet { name: "random".into(), fitness: Some(1.0), states, by_kind: Vec::new() }
}

fn attr<'a>(n: &roxmltree::Node<'a, 'a>, name: &str) -> &'a str {
    n.attribute(name).unwrap_or_else(|| panic!("<{}> has no {name}", n.tag_name().name()))
}

fn num(n: &roxmltree::Node<'_, '_>, name: &str) -> f64 {
    attr(n, name).parse().unwrap()
}

/// The vertices of an SVG path `M x y L x y ... Z`.
fn path_points(d: &str) -> Vec<DVec2> {
    let nums: Vec<f64> = d
        .split(|c: char| c == 'M' || c == 'L' || c == 'Z' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect();
    nums.chunks(2).map(|c| DVec2::new(c[0], c[1])).collect()
}

/// Whether `p` is inside the convex polygon `poly` or within `tol` of its boundary.
fn inside(p: DVec2, poly: &[DVec2], tol: f64) -> bool {
    let n = poly.len();
    let area: f64 = (0..n).map(|i| poly[i].perp_dot(poly[(i + 1) % n])).sum();
    let edges = || (0..n).map(|i| (poly[i], poly[(i + 1) % n]));
    let strictly = edges().all(|(a, b)| (b - a).perp_dot(p - a) * area.signum() >= 0.0);
    let to_segment = |(a, b): (DVec2, DVec2)| {
        let t = ((p - a).dot(b - a) / (b - a).length_squared().max(1e-300)).clamp(0.0, 1.0);
        (a + t * (b - a)).distance(p)
    };
    strictly || edges().map(to_segment).fold(f64::INFINITY, f64::min) <= tol
}

#[test]
fn poses_svg_draws_every_link_where_fk_puts_it() {
    for name in ["front-grasp.toml", "pouring.toml"] {
        let sc = scenario(name);
        let view = SeedView::load(&sc).unwrap();
        let model = view.model().clone();
        let set = random_set(&view, &sc, 11);
        let scene = view.scene("test", &set, &[]).unwrap();
        let svg = ikseed::viz::svg::render(&scene, &Default::default()).unwrap();
        let doc = roxmltree::Document::parse(&svg).expect("the SVG is well-formed XML");
        let linked: Vec<_> = model.links().iter().filter(|l| !l.collisions.is_empty()).collect();
        assert!(linked.len() >= 10, "{name}: the robot has links with geometry");
        let views: Vec<_> = doc.descendants().filter(|n| n.attribute("class") == Some("view")).collect();
        let seeded: Vec<usize> = sc.seeded_steps().collect();
        assert_eq!(views.len(), 3 * seeded.len(), "{name}: three views per seeded step");
        let mut boxes_checked = 0;
        for v in &views {
            let step_name = attr(v, "data-step");
            let k = sc.steps.iter().position(|s| s.name == step_name).unwrap();
            let q = set.states[k].as_ref().unwrap();
            let axes = VIEWS.iter().find(|w| w.name == attr(v, "data-view")).unwrap();
            let (s, x0, y0) = (num(v, "data-scale"), num(v, "data-x0"), num(v, "data-y0"));
            let px = |p: DVec3| {
                let u = project(axes, p);
                DVec2::new(x0 + s * u.x, y0 - s * u.y)
            };
            let parts: Vec<_> = v.descendants().filter(|n| n.attribute("class") == Some("part")).collect();
            for link in &linked {
                let id = model.link_id(&link.name).unwrap();
                let pose = model.link_pose(q, id);
                let mine: Vec<_> = parts.iter().filter(|p| attr(p, "data-body") == link.name).collect();
                assert_eq!(mine.len(), link.collisions.len(), "{name}: link '{}' in view {}", link.name, axes.name);
                let want = px(pose.translation);
                for p in &mine {
                    let o: Vec<f64> = attr(p, "data-origin").split(' ').map(|x| x.parse().unwrap()).collect();
                    assert!(
                        (DVec2::new(o[0], o[1]) - want).length() < 0.01,
                        "{name}: link '{}' origin drawn at {o:?}, FK projects it to {want}",
                        link.name
                    );
                }
                // A box is drawn as the hull of its projected corners.
                for p in &mine {
                    let shape = &link.collisions[attr(p, "data-part").parse::<usize>().unwrap()];
                    let Geometry::Box { size } = shape.geometry else { continue };
                    let world = pose * shape.origin;
                    let corners: Vec<DVec2> = (0..8)
                        .map(|i| {
                            let c = DVec3::new(
                                if i & 1 == 0 { -0.5 } else { 0.5 },
                                if i & 2 == 0 { -0.5 } else { 0.5 },
                                if i & 4 == 0 { -0.5 } else { 0.5 },
                            ) * size;
                            px(world.transform_point3(c))
                        })
                        .collect();
                    let want = convex_hull_2d(corners);
                    let got = path_points(attr(p, "d"));
                    // The same polygon: each one's vertices inside the other (its first vertex, its
                    // direction and whether it keeps a corner that lies on an edge are the
                    // renderer's choice).
                    let near = |a: &[DVec2], b: &[DVec2]| a.iter().all(|x| inside(*x, b, 0.01));
                    assert!(
                        near(&want, &got) && near(&got, &want),
                        "{name}: box of '{}': {got:?}, the hull of its projected corners is {want:?}",
                        link.name
                    );
                    boxes_checked += 1;
                }
            }
            // Every part is a link's (front grasp and pouring have no environment objects).
            assert_eq!(parts.len(), linked.iter().map(|l| l.collisions.len()).sum::<usize>());
            // The step's targets and hands are marked.
            let targets = v.descendants().filter(|n| n.attribute("class") == Some("target")).count();
            let hands = v.descendants().filter(|n| n.attribute("class") == Some("hand")).count();
            assert_eq!(targets, sc.steps[k].targets.len());
            assert_eq!(hands, sc.steps[k].targets.len());
        }
        assert!(boxes_checked > 0, "{name}: some box outlines were checked");
        // Deterministic.
        assert_eq!(
            svg,
            ikseed::viz::svg::render(&view.scene("test", &set, &[]).unwrap(), &Default::default()).unwrap()
        );
    }
}

#[test]
fn scene_glb_reads_back_with_fk_transforms() {
    let sc = scenario("front-grasp.toml");
    let view = SeedView::load(&sc).unwrap();
    let model = view.model().clone();
    let set = random_set(&view, &sc, 5);
    let scene = view.scene("test", &set, &[]).unwrap();
    let glb = ikseed::viz::glb::render(&scene).unwrap();
    let (doc, bin) = ikseed::viz::glb::parse(&glb).unwrap();
    let seeded: Vec<usize> = sc.seeded_steps().collect();
    assert_eq!(doc.scenes.len(), seeded.len());
    let frames: usize = seeded.iter().map(|&k| 2 * sc.steps[k].targets.len()).sum();
    assert_eq!(doc.nodes.len(), seeded.len() * (1 + scene.bodies.len()) + frames);
    // Every buffer view lies inside the binary chunk.
    for v in &doc.buffer_views {
        assert!(v.byte_offset.map_or(0, |o| o.0) + v.byte_length.0 <= bin.len() as u64);
    }
    let z_up = DQuat::from_array(ikseed::viz::glb::Z_UP_TO_Y_UP.map(f64::from));
    for (scene_ix, &k) in doc.scenes.iter().zip(&seeded) {
        assert_eq!(scene_ix.name.as_deref(), Some(sc.steps[k].name.as_str()));
        let root = &doc.nodes[scene_ix.nodes[0].value()];
        let q = set.states[k].as_ref().unwrap();
        let children = root.children.as_ref().unwrap();
        for c in children {
            let node = &doc.nodes[c.value()];
            let name = node.name.as_deref().unwrap();
            let Ok(id) = model.link_id(name) else { continue };
            let t = DVec3::from_array(node.translation.unwrap().map(f64::from));
            let r = DQuat::from_array(node.rotation.unwrap().0.map(f64::from));
            let fk = model.link_pose(q, id);
            // The root turns z up onto y up; undone, the node is the link's FK pose.
            let got = DAffine3::from_quat(z_up) * DAffine3::from_rotation_translation(r, t);
            let want = DAffine3::from_quat(z_up) * fk;
            assert!((got.translation - want.translation).length() < 1e-5, "link '{name}'");
            assert!(got.matrix3.abs_diff_eq(want.matrix3, 1e-5), "link '{name}'");
            assert!(node.mesh.is_some(), "link '{name}' has its mesh");
        }
        assert_eq!(children.len(), scene.bodies.len() + 2 * sc.steps[k].targets.len());
    }
}

#[test]
fn bad_states_and_scenes_are_refused() {
    let sc = scenario("front-grasp.toml");
    let view = SeedView::load(&sc).unwrap();
    let mut set = random_set(&view, &sc, 1);
    let k = sc.seeded_steps().next().unwrap();
    set.states[k].as_mut().unwrap()[0] = f64::NAN;
    let e = view.scene("t", &set, &[]).unwrap_err().to_string();
    assert!(e.contains(&format!("step[{k}]")) && e.contains("finite"), "{e}");
    set.states[k] = Some(vec![0.0; 3]);
    assert!(view.scene("t", &set, &[]).is_err());
    // A scene whose step places too few bodies.
    let mut scene = view.scene("t", &random_set(&view, &sc, 1), &[]).unwrap();
    scene.steps[k].poses.as_mut().unwrap().pop();
    let e = ikseed::viz::svg::render(&scene, &Default::default()).unwrap_err().to_string();
    assert!(e.contains("places") && e.contains(&sc.steps[k].name), "{e}");
    assert!(ikseed::viz::glb::render(&scene).is_err());
    // Seeds made for another scenario.
    let text = r#"{"format": "ikseed-seeds-1", "scenario": "pouring", "robot": "seednoid"}"#;
    let e = view.seeds_json_scene(text, std::path::Path::new("s.json")).unwrap_err().to_string();
    assert!(e.contains("scenario") && e.contains("pouring"), "{e}");
}

#[test]
fn environment_objects_are_drawn_and_placed() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios/front-grasp.toml");
    let text = std::fs::read_to_string(&path).unwrap().replace(
        "[collision]\nenabled = true\n",
        "[collision]\nenabled = true\n[[collision.object]]\nname = \"table\"\nshape = \"box\"\n\
         size = [0.6, 1.2, 0.04]\nxyz = [0.95, 0.0, 0.76]\nrpy = [0.0, 0.0, 0.3]\n",
    );
    let sc = Scenario::parse(&text, &path).unwrap();
    let view = SeedView::load(&sc).unwrap();
    let table = view.bodies().iter().position(|b| b.name == "table").expect("the table is a body");
    assert_eq!(view.bodies()[table].kind, ikseed::viz::BodyKind::Object);
    let set = random_set(&view, &sc, 3);
    let scene = view.scene("t", &set, &[]).unwrap();
    let want = DAffine3::from_rotation_translation(DQuat::from_rotation_z(0.3), DVec3::new(0.95, 0.0, 0.76));
    for (_, poses) in scene.posed_steps() {
        assert!(poses[table].abs_diff_eq(want, 1e-12), "the table stays where the scenario puts it");
    }
    let svg = ikseed::viz::svg::render(&scene, &Default::default()).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let drawn = doc.descendants().filter(|n| n.attribute("data-body") == Some("table")).count();
    assert_eq!(drawn, 3 * scene.posed_steps().count(), "the table in every view of every step");
    let (gltf, _) = ikseed::viz::glb::parse(&ikseed::viz::glb::render(&scene).unwrap()).unwrap();
    let nodes = gltf.nodes.iter().filter(|n| n.name.as_deref() == Some("table")).count();
    assert_eq!(nodes, scene.posed_steps().count());
    let json: serde_json::Value = serde_json::from_str(&scene.to_json().unwrap()).unwrap();
    assert_eq!(json["bodies"][table]["kind"], "object");
    assert_eq!(json["bodies"][table]["triangles"].as_array().unwrap().len(), 12);
}
