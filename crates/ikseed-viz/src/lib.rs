#![doc = include_str!("../README.md")]

pub mod glb;
pub mod solid;
pub mod svg;

use std::sync::Arc;

use glam::{DAffine3, DQuat, DVec3};
use serde::Serialize;

pub use solid::{Solid, TriMesh};

/// What a body is: a robot link (it moves from step to step) or an environment object (fixed in
/// the world).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BodyKind {
    /// A link of the robot.
    Link,
    /// An object of the environment.
    Object,
}

/// A rigid body: solids in the body's own frame.
#[derive(Clone, Debug)]
pub struct Body {
    /// Its name (a URDF link name, an environment object's name).
    pub name: String,
    /// A link or an object.
    pub kind: BodyKind,
    /// Its colour, red, green and blue from 0 to 1.
    pub color: [f64; 3],
    /// Its solids, each at its pose in the body frame.
    pub parts: Vec<Part>,
}

/// A solid at a pose in its body's frame.
#[derive(Clone, Debug)]
pub struct Part {
    /// The solid.
    pub solid: Solid,
    /// Its frame in the body's frame.
    pub pose: DAffine3,
}

/// What a frame marks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrameKind {
    /// A target pose of the hand (what the seed should reach).
    Target,
    /// Where a hand (or its grasp frame) is in the drawn state.
    Hand,
}

/// A named coordinate frame to draw as three short axes (x red, y green, z blue).
#[derive(Clone, Debug)]
pub struct Frame {
    /// Its label.
    pub name: String,
    /// A target or a hand.
    pub kind: FrameKind,
    /// Its pose in the world frame.
    pub pose: DAffine3,
}

/// One state of the scene: a time step of the scenario.
#[derive(Clone, Debug)]
pub struct Step {
    /// Its name (the scenario's step name).
    pub name: String,
    /// Its index in the scenario.
    pub index: usize,
    /// Lines of text drawn under the name (fitness, goodness).
    pub lines: Vec<String>,
    /// The world pose of every body of the scene, in body order; `None` for a step without a
    /// state (a via-point that was not seeded): it is in the interactive view and the trail, not
    /// drawn as a state.
    pub poses: Option<Vec<DAffine3>>,
    /// The frames to draw at this step: its targets, and the hands when it has a state.
    pub frames: Vec<Frame>,
}

/// A scene: bodies and the steps that place them.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// A title (the scenario and robot).
    pub title: String,
    /// The robot's name, for viewers.
    pub robot: String,
    /// The scenario's name, for viewers.
    pub scenario: String,
    /// The bodies.
    pub bodies: Vec<Body>,
    /// The steps, in the scenario's order.
    pub steps: Vec<Step>,
}

/// Why a scene cannot be drawn.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// A step has a pose list whose length is not the number of bodies.
    #[error("step '{step}' places {poses} bodies; the scene has {bodies}")]
    PoseCount {
        /// The step's name.
        step: String,
        /// The poses it has.
        poses: usize,
        /// The scene's bodies.
        bodies: usize,
    },
    /// A pose, a solid size or a vertex is not finite.
    #[error("{what} is not finite")]
    NonFinite {
        /// What it is (`step 'grasp': the pose of body 'hand'`).
        what: String,
    },
    /// A mesh triangle names a vertex that does not exist.
    #[error("body '{body}': a triangle names vertex {index} of {vertices}")]
    BadTriangle {
        /// The body.
        body: String,
        /// The vertex index.
        index: u32,
        /// The mesh's vertex count.
        vertices: usize,
    },
    /// The document could not be encoded.
    #[error("the document could not be encoded: {0}")]
    Encode(String),
}

impl Scene {
    /// The steps that have a state, in order.
    pub fn posed_steps(&self) -> impl Iterator<Item = (&Step, &[DAffine3])> + '_ {
        self.steps.iter().filter_map(|s| s.poses.as_deref().map(|p| (s, p)))
    }

    /// Checks what the renderers rely on: one pose per body in every posed step, finite poses,
    /// solids and frames, and triangles that name existing vertices.
    pub fn validate(&self) -> Result<(), VizError> {
        for b in &self.bodies {
            for p in &b.parts {
                if !p.pose.is_finite() || !p.solid.is_finite() {
                    return Err(VizError::NonFinite { what: format!("body '{}': a solid or its pose", b.name) });
                }
                if let Solid::Mesh(m) = &p.solid
                    && let Some(&index) = m.triangles.iter().flatten().find(|&&i| i as usize >= m.vertices.len())
                {
                    return Err(VizError::BadTriangle { body: b.name.clone(), index, vertices: m.vertices.len() });
                }
            }
        }
        for s in &self.steps {
            if let Some(p) = &s.poses {
                if p.len() != self.bodies.len() {
                    return Err(VizError::PoseCount {
                        step: s.name.clone(),
                        poses: p.len(),
                        bodies: self.bodies.len(),
                    });
                }
                if let Some(i) = p.iter().position(|a| !a.is_finite()) {
                    return Err(VizError::NonFinite {
                        what: format!("step '{}': the pose of body '{}'", s.name, self.bodies[i].name),
                    });
                }
            }
            if let Some(f) = s.frames.iter().find(|f| !f.pose.is_finite()) {
                return Err(VizError::NonFinite { what: format!("step '{}': frame '{}'", s.name, f.name) });
            }
        }
        Ok(())
    }

    /// The scene as the JSON document `ikseed-scene-1` for viewers: every body as one triangle
    /// mesh in its own frame (its solids triangulated by [`Solid::triangulate`]), and per step
    /// the bodies' world poses (`[tx, ty, tz, qw, qx, qy, qz]`, or `null`) and the frames
    /// (`position`, `wxyz`). Keys in a fixed order, so the same scene gives the same text.
    pub fn to_json(&self) -> Result<String, VizError> {
        self.validate()?;
        #[derive(Serialize)]
        struct JBody<'a> {
            name: &'a str,
            kind: BodyKind,
            color: [f64; 3],
            vertices: Vec<[f64; 3]>,
            triangles: Vec<[u32; 3]>,
        }
        #[derive(Serialize)]
        struct JFrame<'a> {
            name: &'a str,
            kind: FrameKind,
            position: [f64; 3],
            wxyz: [f64; 4],
        }
        #[derive(Serialize)]
        struct JStep<'a> {
            name: &'a str,
            step: usize,
            seeded: bool,
            label: String,
            poses: Option<Vec<[f64; 7]>>,
            frames: Vec<JFrame<'a>>,
        }
        #[derive(Serialize)]
        struct JScene<'a> {
            format: &'static str,
            title: &'a str,
            robot: &'a str,
            scenario: &'a str,
            bodies: Vec<JBody<'a>>,
            steps: Vec<JStep<'a>>,
        }
        let pose7 = |a: &DAffine3| {
            let (t, q) = split(a);
            [t.x, t.y, t.z, q.w, q.x, q.y, q.z]
        };
        let doc = JScene {
            format: SCENE_FORMAT,
            title: &self.title,
            robot: &self.robot,
            scenario: &self.scenario,
            bodies: self
                .bodies
                .iter()
                .map(|b| {
                    let m = b.mesh();
                    JBody {
                        name: &b.name,
                        kind: b.kind,
                        color: b.color,
                        vertices: m.vertices.iter().map(|v| v.to_array()).collect(),
                        triangles: m.triangles,
                    }
                })
                .collect(),
            steps: self
                .steps
                .iter()
                .map(|s| JStep {
                    name: &s.name,
                    step: s.index,
                    seeded: s.poses.is_some(),
                    label: s.lines.join("; "),
                    poses: s.poses.as_ref().map(|p| p.iter().map(pose7).collect()),
                    frames: s
                        .frames
                        .iter()
                        .map(|f| {
                            let (t, q) = split(&f.pose);
                            JFrame { name: &f.name, kind: f.kind, position: t.to_array(), wxyz: [q.w, q.x, q.y, q.z] }
                        })
                        .collect(),
                })
                .collect(),
        };
        serde_json::to_string(&doc).map_err(|e| VizError::Encode(e.to_string()))
    }
}

/// The format name of [`Scene::to_json`]'s document.
pub const SCENE_FORMAT: &str = "ikseed-scene-1";

impl Body {
    /// All the body's solids as one triangle mesh in the body frame.
    pub fn mesh(&self) -> TriMesh {
        let mut out = TriMesh::default();
        for p in &self.parts {
            let m = p.solid.triangulate();
            let base = out.vertices.len() as u32;
            out.vertices.extend(m.vertices.iter().map(|v| p.pose.transform_point3(*v)));
            out.triangles.extend(m.triangles.iter().map(|t| t.map(|i| i + base)));
        }
        out
    }
}

/// A rigid transform's translation and rotation (the rotation normalised).
pub fn split(a: &DAffine3) -> (DVec3, DQuat) {
    (a.translation, DQuat::from_mat3(&a.matrix3).normalize())
}

/// A shared mesh, for solids that several bodies use.
pub fn shared(mesh: TriMesh) -> Solid {
    Solid::Mesh(Arc::new(mesh))
}
