//! Pictures of seeds: the scene of a scenario's robot (its URDF collision geometry, meshes as
//! their triangles), environment objects and targets, placed by the seeds' states through forward
//! kinematics, for [`ikseed_viz`]'s SVG, glTF and JSON renderers. `ikseed seed` writes
//! `poses.svg` and `scene.glb` with it, `ikseed view` draws any `seeds.json`, and the Python
//! package's `ikseed.viz` shows it interactively.

use std::path::Path;
use std::sync::Arc;

use glam::{DAffine3, DQuat, DVec3};
use ikseed_collision::{Environment, MeshLoader};
use ikseed_kinematics::{Geometry, LinkId, LoadOptions, Model};
use ikseed_reach::ArmsFile;
use ikseed_viz::{Body, BodyKind, Frame, FrameKind, Part, Scene, Solid, Step, TriMesh};

use crate::eval::SeedSet;
use crate::generator::{SeedError, SeedRun, scenario_mesh_loader};
use crate::scenario::{Scenario, TargetFrame};

/// The colours of the arms: a right arm (named `right...` or `r_...`) the first, a left arm the
/// second, others in arms-file order from the third (then again); trunk and head links are
/// grey, environment objects sand.
pub const ARM_COLORS: [[f64; 3]; 4] = [[0.27, 0.47, 0.74], [0.86, 0.50, 0.20], [0.30, 0.62, 0.36], [0.58, 0.40, 0.70]];

/// The colour of links outside the arms.
pub const TRUNK_COLOR: [f64; 3] = [0.62, 0.63, 0.66];

/// The colour of environment objects.
pub const OBJECT_COLOR: [f64; 3] = [0.80, 0.71, 0.54];

/// A scenario's robot and environment, ready to be drawn in any state.
#[derive(Debug)]
pub struct SeedView {
    scenario: Scenario,
    model: Arc<Model>,
    bodies: Vec<Body>,
    /// The link of each body, `None` for an environment object.
    links: Vec<Option<LinkId>>,
    /// Each object's world pose (identity for links).
    fixed: Vec<DAffine3>,
    /// Per scenario step, its targets: the arm, the target pose, and the link whose frame the
    /// target is for (hand or grasp link; `None` when the arm names no grasp link).
    targets: Vec<Vec<(String, DAffine3, Option<LinkId>)>>,
}

impl SeedView {
    /// Loads the scenario's robot (with its virtual base) and builds its view.
    pub fn load(scenario: &Scenario) -> Result<SeedView, SeedError> {
        let load = LoadOptions { virtual_base: scenario.virtual_base.clone(), strict: scenario.strict };
        let model = Arc::new(Model::from_urdf_file(&scenario.urdf, &load)?);
        SeedView::new(scenario, model)
    }

    /// The view of a scenario's robot `model`: a body for every link with collision geometry
    /// (meshes read through the scenario's mesh search path, as the collision checker reads
    /// them), coloured by arm, and one for every environment object. A mesh that cannot be found
    /// or read is an error naming the link and the file.
    pub fn new(scenario: &Scenario, model: Arc<Model>) -> Result<SeedView, SeedError> {
        let arms = ArmsFile::read(&scenario.arms)?;
        // The arm of every link: the links below each arm's first joint.
        let mut arm_of: Vec<Option<usize>> = vec![None; model.links().len()];
        for (a, arm) in arms.arms.iter().enumerate() {
            let Some(first) = arm.arm_joints.first() else { continue };
            let Ok(j) = model.joint_id(first) else { continue };
            let mut stack = vec![model.joint(j).child];
            while let Some(l) = stack.pop() {
                arm_of[l.index()] = Some(a);
                stack.extend(model.link(l).children.iter().copied());
            }
        }
        let mut loader = scenario_mesh_loader(scenario);
        let urdf_dir = scenario.urdf.parent().map(Path::to_path_buf);
        let mut bodies = Vec::new();
        let mut links = Vec::new();
        let mut fixed = Vec::new();
        for (i, link) in model.links().iter().enumerate() {
            if link.collisions.is_empty() {
                continue;
            }
            let owner = format!("link '{}'", link.name);
            let mut parts = Vec::new();
            for s in &link.collisions {
                parts.push(Part {
                    solid: solid(&owner, &s.geometry, &mut loader, urdf_dir.as_deref())?,
                    pose: s.origin,
                });
            }
            let color = arm_of[i].map_or(TRUNK_COLOR, |a| arm_color(&arms.arms[a].name, a));
            let id = model.link_id(&link.name)?;
            bodies.push(Body { name: link.name.clone(), kind: BodyKind::Link, color, parts });
            links.push(Some(id));
            fixed.push(DAffine3::IDENTITY);
        }
        if !scenario.environment_toml.is_empty() {
            let env = Environment::from_toml_str(&scenario.environment_toml, &scenario.path)?;
            let env_dir = scenario.path.parent().map(Path::to_path_buf);
            for o in env.objects() {
                let owner = format!("object '{}'", o.name);
                let solid = solid(&owner, &o.geometry, &mut loader, env_dir.as_deref())?;
                bodies.push(Body {
                    name: o.name.clone(),
                    kind: BodyKind::Object,
                    color: OBJECT_COLOR,
                    parts: vec![Part { solid, pose: DAffine3::IDENTITY }],
                });
                links.push(None);
                fixed.push(o.pose);
            }
        }
        let mut targets = Vec::with_capacity(scenario.steps.len());
        for spec in &scenario.steps {
            let mut step = Vec::with_capacity(spec.targets.len());
            for t in &spec.targets {
                let arm = arms.arm(&t.arm)?;
                let pose = DAffine3::from_rotation_translation(
                    DQuat::from_xyzw(t.quat[0], t.quat[1], t.quat[2], t.quat[3]).normalize(),
                    DVec3::from_array(t.xyz),
                );
                let link = match t.frame {
                    TargetFrame::Hand => Some(&arm.hand_link),
                    TargetFrame::Grasp => arm.grasp_link.as_ref(),
                };
                step.push((t.arm.clone(), pose, link.and_then(|n| model.link_id(n).ok())));
            }
            targets.push(step);
        }
        Ok(SeedView { scenario: scenario.clone(), model, bodies, links, fixed, targets })
    }

    /// The robot model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The bodies drawn: links with collision geometry, then environment objects.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// The scene of one seed set: every scenario step with its targets; a step with a state (a
    /// full configuration, indexed by the model's variables) also places the bodies and marks
    /// the hand (or grasp) frame its targets are for. `lines` are the text lines of each step
    /// (by scenario step; missing entries are none).
    pub fn scene(&self, title: &str, set: &SeedSet, lines: &[Vec<String>]) -> Result<Scene, SeedError> {
        let sc = &self.scenario;
        let mut fk = self.model.fk_buffer();
        let mut steps = Vec::new();
        for (k, spec) in sc.steps.iter().enumerate() {
            let state = set.states.get(k).and_then(|s| s.as_ref());
            let targets = &self.targets[k];
            let mut frames: Vec<Frame> = targets
                .iter()
                .map(|(arm, pose, _)| Frame { name: arm.clone(), kind: FrameKind::Target, pose: *pose })
                .collect();
            let poses = match state {
                Some(q) => {
                    if q.len() != self.model.num_variables() || q.iter().any(|x| !x.is_finite()) {
                        return Err(SeedError::Invalid {
                            path: sc.path.clone(),
                            field: format!("step[{k}]"),
                            message: format!(
                                "the state to draw has {} values, not the robot's {} finite ones",
                                q.len(),
                                self.model.num_variables()
                            ),
                        });
                    }
                    self.model.fk_all(q, &mut fk);
                    for (arm, _, link) in targets {
                        if let Some(link) = link {
                            frames.push(Frame { name: arm.clone(), kind: FrameKind::Hand, pose: *fk.link(*link) });
                        }
                    }
                    Some(self.links.iter().zip(&self.fixed).map(|(l, f)| l.map_or(*f, |l| *fk.link(l))).collect())
                }
                None => None,
            };
            steps.push(Step {
                name: spec.name.clone(),
                index: k,
                lines: lines.get(k).cloned().unwrap_or_default(),
                poses,
                frames,
            });
        }
        Ok(Scene {
            title: title.to_string(),
            robot: self.model.name().to_string(),
            scenario: self.scenario.name.clone(),
            bodies: self.bodies.clone(),
            steps,
        })
    }

    /// The scene of a run's best seeds, titled with the scenario, the robot and the fitness, each
    /// seeded step labelled with its goodness per target.
    pub fn run_scene(&self, run: &SeedRun) -> Result<Scene, SeedError> {
        let mut states = vec![None; self.scenario.steps.len()];
        let mut lines = vec![Vec::new(); self.scenario.steps.len()];
        for st in &run.best.steps {
            if st.step < states.len() {
                states[st.step] = st.state.clone();
                lines[st.step] =
                    step_lines(&self.scenario, st.step, run.best.fitness, &st.goodness, st.state.is_some());
            }
        }
        let set = SeedSet { name: "best".into(), fitness: Some(run.best.fitness), states, by_kind: Vec::new() };
        self.scene(&self.title(run.best.fitness, Some(run.best_generation)), &set, &lines)
    }

    /// The scene of the best seeds of a `seeds.json` (checked against the scenario and robot as
    /// `ikseed eval --seeds` checks it).
    pub fn seeds_json_scene(&self, text: &str, path: &Path) -> Result<Scene, SeedError> {
        let sets = crate::eval::seed_sets_from_json(&self.scenario, &self.model, text, path)?;
        let best = sets.last().ok_or_else(|| SeedError::Invalid {
            path: path.to_path_buf(),
            field: "best".into(),
            message: "no seed set".into(),
        })?;
        // The goodness per step, for the labels (the file was checked above).
        let doc: serde_json::Value = serde_json::from_str(text).unwrap_or_default();
        let mut lines = vec![Vec::new(); self.scenario.steps.len()];
        for st in doc["best"]["steps"].as_array().into_iter().flatten() {
            if let Some(k) = st["step"].as_u64().map(|k| k as usize).filter(|&k| k < lines.len()) {
                let g: Vec<f64> =
                    st["goodness"].as_array().into_iter().flatten().filter_map(serde_json::Value::as_f64).collect();
                let fitness = best.fitness.unwrap_or(f64::NAN);
                lines[k] = step_lines(&self.scenario, k, fitness, &g, !st["state"].is_null());
            }
        }
        let generation = doc["best_generation"].as_u64().map(|g| g as usize);
        self.scene(&self.title(best.fitness.unwrap_or(f64::NAN), generation), best, &lines)
    }

    fn title(&self, fitness: f64, generation: Option<usize>) -> String {
        let g = generation.map(|g| format!(", generation {g}")).unwrap_or_default();
        format!("{}: robot '{}', best seeds (fitness {fitness:.4e}{g})", self.scenario.name, self.model.name())
    }
}

/// The colour of arm `name`, the `index`-th of its arms file (see [`ARM_COLORS`]).
fn arm_color(name: &str, index: usize) -> [f64; 3] {
    let n = name.to_ascii_lowercase();
    if n.starts_with("right") || n.starts_with("r_") {
        ARM_COLORS[0]
    } else if n.starts_with("left") || n.starts_with("l_") {
        ARM_COLORS[1]
    } else {
        ARM_COLORS[(2 + index) % ARM_COLORS.len()]
    }
}

/// A seeded step's label: the seed set's fitness (the minimum over its steps), then the goodness
/// of each target, a line per arm.
fn step_lines(sc: &Scenario, step: usize, fitness: f64, goodness: &[f64], seeded: bool) -> Vec<String> {
    if !seeded {
        return vec!["no collision-free seed".into()];
    }
    let mut lines = vec![format!("fitness {fitness:.4e} (the minimum over the steps)")];
    lines.extend(sc.steps[step].targets.iter().zip(goodness).map(|(t, g)| format!("{}: goodness {g:.3e}", t.arm)));
    lines
}

/// A URDF geometry as a solid to draw; a mesh is read as its triangles.
fn solid(owner: &str, g: &Geometry, loader: &mut MeshLoader, base_dir: Option<&Path>) -> Result<Solid, SeedError> {
    Ok(match g {
        Geometry::Box { size } => Solid::Box { half: size.abs() * 0.5 },
        Geometry::Sphere { radius } => Solid::Sphere { radius: radius.abs() },
        Geometry::Cylinder { radius, length } => {
            Solid::Cylinder { radius: radius.abs(), half_length: 0.5 * length.abs() }
        }
        Geometry::Capsule { radius, length } => {
            Solid::Capsule { radius: radius.abs(), half_length: 0.5 * length.abs() }
        }
        Geometry::Mesh { filename, scale } => {
            let (vertices, triangles) = loader.triangles(owner, filename, *scale, base_dir)?;
            Solid::Mesh(Arc::new(TriMesh { vertices, triangles }))
        }
    })
}
