//! A scene as binary glTF 2.0 (`.glb`), written with `gltf-json`: one mesh per body (its solids
//! triangulated, in the body frame; flat-shaded, as glTF viewers shade meshes without normals),
//! one material per body colour, and one glTF scene per posed step, whose root node (named after
//! the step) holds a node per body at its world pose and a small axes marker per frame
//! (`target: NAME`, `hand: NAME`). Meshes are stored once and shared by every step's nodes.
//! glTF's frame is y up; the root nodes turn the scene's z-up world onto it, so the scene stands
//! upright in Blender and in web viewers.

use std::collections::BTreeMap;

use glam::DVec3;
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};

use crate::solid::TriMesh;
use crate::{FrameKind, Scene, Solid, VizError, split};

const MAGIC: &[u8; 4] = b"glTF";
const JSON_CHUNK: u32 = 0x4E4F_534A;
const BIN_CHUNK: u32 = 0x004E_4942;

/// The length of a drawn frame axis (m).
pub const AXIS_LENGTH: f64 = 0.06;

/// The rotation of every step's root node: z up (ROS) onto y up (glTF), `[x, y, z, w]`.
pub const Z_UP_TO_Y_UP: [f32; 4] = [-std::f32::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f32::consts::FRAC_1_SQRT_2];

/// The binary glTF of a scene's posed steps. Errors on a scene that [`Scene::validate`] refuses.
pub fn render(scene: &Scene) -> Result<Vec<u8>, VizError> {
    scene.validate()?;
    let mut b = Builder::default();
    b.root.asset = json::Asset { generator: Some("ikseed-viz".into()), version: "2.0".into(), ..Default::default() };
    let body_meshes: Vec<Option<json::Index<json::Mesh>>> = scene
        .bodies
        .iter()
        .map(|body| {
            let m = body.mesh();
            let material = b.material(&body.name, body.color);
            b.mesh(&body.name, &[(m, material)])
        })
        .collect();
    let axes = {
        let parts: Vec<(TriMesh, json::Index<json::Material>)> = (0..3)
            .map(|a| {
                let mut half = DVec3::splat(0.002);
                half[a] = AXIS_LENGTH / 2.0;
                let mut m = Solid::Box { half }.triangulate();
                for v in &mut m.vertices {
                    v[a] += AXIS_LENGTH / 2.0;
                }
                let mut color = [0.1; 3];
                color[a] = 0.9;
                (m, b.material(["axis x", "axis y", "axis z"][a], color))
            })
            .collect();
        b.mesh("frame axes", &parts)
    };
    for (step, poses) in scene.posed_steps() {
        let mut children = Vec::new();
        for (i, body) in scene.bodies.iter().enumerate() {
            let (t, q) = split(&poses[i]);
            children.push(b.root.push(json::Node {
                name: Some(body.name.clone()),
                mesh: body_meshes[i],
                translation: Some(t.as_vec3().to_array()),
                rotation: Some(json::scene::UnitQuaternion(q.as_quat().to_array())),
                ..Default::default()
            }));
        }
        for f in &step.frames {
            let (t, q) = split(&f.pose);
            let (prefix, scale) = match f.kind {
                FrameKind::Target => ("target", 1.0),
                FrameKind::Hand => ("hand", 0.6),
            };
            children.push(b.root.push(json::Node {
                name: Some(format!("{prefix}: {}", f.name)),
                mesh: axes,
                translation: Some(t.as_vec3().to_array()),
                rotation: Some(json::scene::UnitQuaternion(q.as_quat().to_array())),
                scale: Some([scale; 3]),
                ..Default::default()
            }));
        }
        let root = b.root.push(json::Node {
            name: Some(step.name.clone()),
            children: Some(children),
            rotation: Some(json::scene::UnitQuaternion(Z_UP_TO_Y_UP)),
            ..Default::default()
        });
        let s = b.root.push(json::Scene {
            name: Some(step.name.clone()),
            nodes: vec![root],
            extensions: None,
            extras: Default::default(),
        });
        if b.root.scene.is_none() {
            b.root.scene = Some(s);
        }
    }
    b.finish()
}

/// The JSON document and the binary chunk of a `.glb`, or why the bytes are not one.
pub fn parse(bytes: &[u8]) -> Result<(json::Root, Vec<u8>), String> {
    let word = |at: usize| -> Result<u32, String> {
        bytes
            .get(at..at + 4)
            .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
            .ok_or_else(|| format!("the file ends at byte {} inside a header", bytes.len()))
    };
    if bytes.get(..4) != Some(MAGIC) {
        return Err("not a binary glTF file (no 'glTF' magic)".into());
    }
    if word(4)? != 2 {
        return Err(format!("glTF container version {} (2 is read)", word(4)?));
    }
    if word(8)? as usize != bytes.len() {
        return Err(format!("the header says {} bytes, the file has {}", word(8)?, bytes.len()));
    }
    let mut at = 12;
    let mut doc = None;
    let mut bin = Vec::new();
    while at < bytes.len() {
        let (len, kind) = (word(at)? as usize, word(at + 4)?);
        let data = bytes.get(at + 8..at + 8 + len).ok_or("a chunk runs past the end of the file")?;
        match kind {
            JSON_CHUNK => doc = Some(json::Root::from_slice(data).map_err(|e| format!("the JSON chunk: {e}"))?),
            BIN_CHUNK => bin = data.to_vec(),
            _ => {}
        }
        at += 8 + len;
    }
    Ok((doc.ok_or("no JSON chunk")?, bin))
}

#[derive(Default)]
struct Builder {
    root: json::Root,
    bin: Vec<u8>,
    materials: BTreeMap<(String, [u64; 3]), json::Index<json::Material>>,
}

impl Builder {
    fn material(&mut self, name: &str, color: [f64; 3]) -> json::Index<json::Material> {
        let key = (name.to_string(), color.map(f64::to_bits));
        if let Some(m) = self.materials.get(&key) {
            return *m;
        }
        let m = self.root.push(json::Material {
            name: Some(name.to_string()),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor([
                    color[0] as f32,
                    color[1] as f32,
                    color[2] as f32,
                    1.0,
                ]),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.8),
                ..Default::default()
            },
            ..Default::default()
        });
        self.materials.insert(key, m);
        m
    }

    /// A buffer view of `data` (4-byte aligned).
    fn view(&mut self, data: &[u8], target: json::buffer::Target) -> json::Index<json::buffer::View> {
        let offset = self.bin.len();
        self.bin.extend_from_slice(data);
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(data.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: Some(Valid(target)),
            extensions: None,
            extras: Default::default(),
        })
    }

    fn accessor(
        &mut self,
        view: json::Index<json::buffer::View>,
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        bounds: Option<([f32; 3], [f32; 3])>,
    ) -> json::Index<json::Accessor> {
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min: bounds.map(|(lo, _)| json::Value::from(lo.to_vec())),
            max: bounds.map(|(_, hi)| json::Value::from(hi.to_vec())),
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// A mesh of one primitive per part; `None` when no part has a triangle.
    fn mesh(
        &mut self,
        name: &str,
        parts: &[(TriMesh, json::Index<json::Material>)],
    ) -> Option<json::Index<json::Mesh>> {
        let mut primitives = Vec::new();
        for (m, material) in parts.iter().filter(|(m, _)| !m.triangles.is_empty()) {
            let positions: Vec<[f32; 3]> = m.vertices.iter().map(|v| v.as_vec3().to_array()).collect();
            let (lo, hi) = positions.iter().fold(([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]), |(lo, hi), p| {
                (std::array::from_fn(|k| lo[k].min(p[k])), std::array::from_fn(|k| hi[k].max(p[k])))
            });
            let bytes: Vec<u8> = positions.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
            let pv = self.view(&bytes, json::buffer::Target::ArrayBuffer);
            let pa = self.accessor(
                pv,
                positions.len(),
                json::accessor::ComponentType::F32,
                json::accessor::Type::Vec3,
                Some((lo, hi)),
            );
            let bytes: Vec<u8> = m.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
            let iv = self.view(&bytes, json::buffer::Target::ElementArrayBuffer);
            let ia = self.accessor(
                iv,
                3 * m.triangles.len(),
                json::accessor::ComponentType::U32,
                json::accessor::Type::Scalar,
                None,
            );
            primitives.push(json::mesh::Primitive {
                attributes: [(Valid(json::mesh::Semantic::Positions), pa)].into_iter().collect(),
                extensions: None,
                extras: Default::default(),
                indices: Some(ia),
                material: Some(*material),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            });
        }
        if primitives.is_empty() {
            return None;
        }
        Some(self.root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some(name.to_string()),
            primitives,
            weights: None,
        }))
    }

    fn finish(mut self) -> Result<Vec<u8>, VizError> {
        if !self.bin.is_empty() {
            self.root.push(json::Buffer {
                byte_length: USize64::from(self.bin.len()),
                name: None,
                uri: None,
                extensions: None,
                extras: Default::default(),
            });
        }
        let mut text = self.root.to_vec().map_err(|e| VizError::Encode(e.to_string()))?;
        while !text.len().is_multiple_of(4) {
            text.push(b' ');
        }
        let total = 12 + 8 + text.len() + if self.bin.is_empty() { 0 } else { 8 + self.bin.len() };
        let total =
            u32::try_from(total).map_err(|_| VizError::Encode(format!("{total} bytes are beyond glb's 4 GiB")))?;
        let mut out = Vec::with_capacity(total as usize);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&total.to_le_bytes());
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(&JSON_CHUNK.to_le_bytes());
        out.extend_from_slice(&text);
        if !self.bin.is_empty() {
            out.extend_from_slice(&(self.bin.len() as u32).to_le_bytes());
            out.extend_from_slice(&BIN_CHUNK.to_le_bytes());
            out.extend_from_slice(&self.bin);
        }
        Ok(out)
    }
}
