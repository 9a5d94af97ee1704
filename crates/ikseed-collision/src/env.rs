//! Environment objects (a table, a shelf, a bottle): named shapes with fixed poses in the robot
//! model's root frame, built from code or read from a TOML file.
//!
//! # File format
//!
//! ```toml
//! # Poses are in the robot model's root frame (`world` for the bundled Seednoid), in metres
//! # and radians. Each [[object]] is one shape; a table with legs is five objects.
//! [[object]]
//! name = "table"
//! shape = "box"
//! size = [1.2, 0.8, 0.04]      # full side lengths along x, y, z
//! xyz = [0.9, 0.0, 0.68]       # the shape's centre
//! rpy = [0.0, 0.0, 0.0]        # roll, pitch, yaw as in URDF (Rz(yaw) Ry(pitch) Rx(roll)); default 0
//!
//! [[object]]
//! name = "bottle"
//! shape = "cylinder"           # along its z axis, centred; also "capsule" (length between the
//! radius = 0.04                # cap centres, as in URDF/SDFormat)
//! length = 0.25
//! xyz = [0.7, 0.1, 0.825]
//! quat = [0.0, 0.0, 0.0, 1.0]  # qx, qy, qz, qw (normalised); give rpy or quat, not both
//!
//! [[object]]
//! name = "ball"
//! shape = "sphere"
//! radius = 0.05
//! xyz = [0.6, -0.2, 0.75]
//!
//! [[object]]
//! name = "shelf"
//! shape = "mesh"               # STL, OBJ or Collada; collided as its convex hull
//! file = "meshes/shelf.stl"    # package://, file:// or relative to this file's folder
//! scale = [1.0, 1.0, 1.0]      # default 1
//! xyz = [1.5, 0.0, 0.0]
//! ```
//!
//! Unknown keys, a key that does not belong to the shape (a `radius` on a box), a missing one,
//! duplicate names and non-finite numbers are errors that name the file, line and column.

use std::path::{Path, PathBuf};

use glam::{DAffine3, DMat3, DQuat, DVec3};
use ikseed_kinematics::Geometry;
use ikseed_kinematics::math::pose_from_xyz_rpy;
use serde::Deserialize;

use crate::error::CollisionError;

/// One environment object: a named shape at a fixed pose in the model's root frame.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvObject {
    /// The object's name, unique among the objects and different from every link name.
    pub name: String,
    /// The shape, with the URDF conventions (a box centred with full side lengths, a cylinder
    /// or capsule along z).
    pub geometry: Geometry,
    /// The shape's pose in the model's root frame.
    pub pose: DAffine3,
}

/// A set of environment objects, and the folder their relative mesh names resolve from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Environment {
    objects: Vec<EnvObject>,
    base_dir: Option<PathBuf>,
}

impl Environment {
    /// An empty environment.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds an object (builder form).
    pub fn with(mut self, name: impl Into<String>, geometry: Geometry, pose: DAffine3) -> Self {
        self.add(name, geometry, pose);
        self
    }

    /// Adds an object. Names are checked for uniqueness when a checker is built.
    pub fn add(&mut self, name: impl Into<String>, geometry: Geometry, pose: DAffine3) -> &mut Self {
        self.objects.push(EnvObject { name: name.into(), geometry, pose });
        self
    }

    /// Adds a box with full side lengths `size`, centred at `pose`.
    pub fn add_box(&mut self, name: impl Into<String>, size: DVec3, pose: DAffine3) -> &mut Self {
        self.add(name, Geometry::Box { size }, pose)
    }

    /// The objects, in the order they were added or read.
    pub fn objects(&self) -> &[EnvObject] {
        &self.objects
    }

    /// The number of objects.
    pub fn len(&self) -> usize {
        self.objects.len()
    }

    /// True when there is no object.
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }

    /// The folder relative mesh names resolve from (the file's folder for a file that was read).
    pub fn base_dir(&self) -> Option<&Path> {
        self.base_dir.as_deref()
    }

    /// Sets the folder relative mesh names resolve from.
    pub fn set_base_dir(&mut self, dir: impl Into<PathBuf>) {
        self.base_dir = Some(dir.into());
    }

    /// Reads an environment file (see the module documentation for the format).
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, CollisionError> {
        let path = path.as_ref();
        let text =
            ikseed_fs::read_text(path).map_err(|error| CollisionError::Io { path: path.to_path_buf(), error })?;
        let mut env = Self::from_toml_str(&text, path)?;
        env.base_dir = Some(path.parent().map(Path::to_path_buf).unwrap_or_default());
        Ok(env)
    }

    /// Parses environment TOML text; `path` names the source in errors.
    pub fn from_toml_str(text: &str, path: impl AsRef<Path>) -> Result<Self, CollisionError> {
        let path = path.as_ref();
        let err = |message: String| CollisionError::Environment { path: path.to_path_buf(), message };
        let doc: RawFile = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|s| position(text, s.start)).unwrap_or_default();
            err(format!("{at}{}", e.message()))
        })?;
        let mut env = Environment::new();
        for raw in doc.object {
            let at = position(text, raw.span().start);
            let o = raw.into_inner();
            let obj = o.to_object().map_err(|m| err(format!("{at}object '{}': {m}", o.name)))?;
            if env.objects.iter().any(|x| x.name == obj.name) {
                return Err(err(format!("{at}object name '{}' is used twice", obj.name)));
            }
            env.objects.push(obj);
        }
        Ok(env)
    }
}

impl EnvObject {
    /// One object from its TOML table (the keys of an `[[object]]` entry of an environment
    /// file), for formats that embed objects, such as scenarios. The error says what is wrong
    /// with it, for the caller to place.
    pub fn from_toml_table(table: &toml::Table) -> Result<EnvObject, String> {
        let raw: RawObject = table.clone().try_into().map_err(|e: toml::de::Error| e.message().to_string())?;
        raw.to_object().map_err(|m| format!("object '{}': {m}", raw.name))
    }
}

/// `line L, column C: ` of a byte offset.
fn position(text: &str, offset: usize) -> String {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {column}: ")
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    object: Vec<toml::Spanned<RawObject>>,
}

/// A serde field helper: a list of exactly `N` numbers (`toml` itself accepts a longer list for a
/// fixed-size array and drops the rest, so `xyz = [1, 2, 3, 4]` would pass unnoticed). Use it as
/// `#[serde(deserialize_with = "exact")]`.
pub fn exact<'de, D: serde::Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    let n = v.len();
    v.try_into().map_err(|_| serde::de::Error::invalid_length(n, &format!("an array of length {N}").as_str()))
}

/// [`exact`] for an optional field: `#[serde(default, deserialize_with = "exact_opt")]`.
pub fn exact_opt<'de, D: serde::Deserializer<'de>, const N: usize>(d: D) -> Result<Option<[f64; N]>, D::Error> {
    exact(d).map(Some)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    name: String,
    shape: String,
    #[serde(default, deserialize_with = "exact_opt")]
    size: Option<[f64; 3]>,
    radius: Option<f64>,
    length: Option<f64>,
    file: Option<String>,
    #[serde(default, deserialize_with = "exact_opt")]
    scale: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact")]
    xyz: [f64; 3],
    #[serde(default, deserialize_with = "exact_opt")]
    rpy: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact_opt")]
    quat: Option<[f64; 4]>,
}

impl RawObject {
    fn to_object(&self) -> Result<EnvObject, String> {
        let o = self;
        if o.name.is_empty() {
            return Err("the name is empty".into());
        }
        let allowed: &[&str] = match o.shape.as_str() {
            "box" => &["size"],
            "sphere" => &["radius"],
            "cylinder" | "capsule" => &["radius", "length"],
            "mesh" => &["file", "scale"],
            other => return Err(format!("unknown shape '{other}' (expected box, sphere, cylinder, capsule or mesh)")),
        };
        let given = [
            ("size", o.size.is_some()),
            ("radius", o.radius.is_some()),
            ("length", o.length.is_some()),
            ("file", o.file.is_some()),
            ("scale", o.scale.is_some()),
        ];
        for (key, present) in given {
            if present && !allowed.contains(&key) {
                return Err(format!("a {} takes {}, not '{key}'", o.shape, allowed.join(" and ")));
            }
        }
        let need = |v: Option<f64>, key: &str| v.ok_or_else(|| format!("a {} needs '{key}'", o.shape));
        let geometry = match o.shape.as_str() {
            "box" => Geometry::Box {
                size: DVec3::from_array(o.size.ok_or_else(|| "a box needs 'size' = [x, y, z]".to_string())?),
            },
            "sphere" => Geometry::Sphere { radius: need(o.radius, "radius")? },
            "cylinder" => Geometry::Cylinder { radius: need(o.radius, "radius")?, length: need(o.length, "length")? },
            "capsule" => Geometry::Capsule { radius: need(o.radius, "radius")?, length: need(o.length, "length")? },
            _ => Geometry::Mesh {
                filename: o.file.clone().ok_or_else(|| "a mesh needs 'file'".to_string())?,
                scale: DVec3::from_array(o.scale.unwrap_or([1.0; 3])),
            },
        };
        let finite = |v: &[f64], key: &str| {
            if v.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(format!("'{key}' is not finite")) }
        };
        // Sizes as the shape layer needs them, named here by their key.
        let sizes = [
            ("size", o.size.map(|v| v.to_vec())),
            ("radius", o.radius.map(|r| vec![r])),
            ("length", o.length.map(|l| vec![l])),
            ("scale", o.scale.map(|v| v.to_vec())),
        ];
        for (key, v) in sizes {
            if let Some(v) = v
                && !v.iter().all(|x| x.is_finite() && (0.0..=crate::shape::MAX_SIZE).contains(x))
            {
                let shown = if v.len() == 1 { format!("{:?}", v[0]) } else { format!("{v:?}") };
                return Err(format!("'{key}' = {shown} must be finite, from 0 to 1e6 m"));
            }
        }
        finite(&o.xyz, "xyz")?;
        if o.xyz.iter().any(|x| x.abs() > crate::shape::MAX_SIZE) {
            return Err(format!("'xyz' = {:?} is more than {} m away", o.xyz, crate::shape::MAX_SIZE));
        }
        let pose = match (o.rpy, o.quat) {
            (Some(_), Some(_)) => return Err("give 'rpy' or 'quat', not both".into()),
            (Some(rpy), None) => {
                finite(&rpy, "rpy")?;
                pose_from_xyz_rpy(o.xyz, rpy)
            }
            (None, Some(q)) => {
                finite(&q, "quat")?;
                let q = DQuat::from_array(q);
                let n = q.length();
                if n < 1e-9 {
                    return Err("'quat' is zero".into());
                }
                DAffine3::from_mat3_translation(DMat3::from_quat(q / n), DVec3::from_array(o.xyz))
            }
            (None, None) => DAffine3::from_translation(DVec3::from_array(o.xyz)),
        };
        Ok(EnvObject { name: o.name.clone(), geometry, pose })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Environment, CollisionError> {
        Environment::from_toml_str(s, "env.toml")
    }

    #[test]
    fn every_shape_and_pose_form_parses() {
        let env = parse(
            r#"
[[object]]
name = "table"
shape = "box"
size = [1.2, 0.8, 0.04]
xyz = [0.9, 0.0, 0.68]
rpy = [0.0, 0.0, 1.5707963267948966]
[[object]]
name = "bottle"
shape = "cylinder"
radius = 0.04
length = 0.25
quat = [0.0, 0.0, 2.0, 0.0]
[[object]]
name = "ball"
shape = "sphere"
radius = 0.05
[[object]]
name = "pill"
shape = "capsule"
radius = 0.01
length = 0.1
[[object]]
name = "shelf"
shape = "mesh"
file = "package://p/shelf.stl"
"#,
        )
        .unwrap();
        assert_eq!(env.len(), 5);
        let t = &env.objects()[0];
        assert_eq!(t.geometry, Geometry::Box { size: DVec3::new(1.2, 0.8, 0.04) });
        assert!((t.pose.matrix3.x_axis - DVec3::Y).length() < 1e-15);
        assert_eq!(t.pose.translation, DVec3::new(0.9, 0.0, 0.68));
        // The quaternion is normalised: a half turn about z.
        assert!((env.objects()[1].pose.matrix3.x_axis + DVec3::X).length() < 1e-15);
        assert_eq!(env.objects()[2].pose, DAffine3::IDENTITY);
        assert_eq!(
            env.objects()[4].geometry,
            Geometry::Mesh { filename: "package://p/shelf.stl".into(), scale: DVec3::ONE }
        );
    }

    #[test]
    fn bad_files_name_the_line_and_the_problem() {
        let cases = [
            ("[[object]]\nname = \"a\"\nshape = \"cone\"\n", "line 1, column 1: object 'a': unknown shape 'cone'"),
            ("[[object]]\nname = \"a\"\nshape = \"box\"\nradius = 1.0\n", "a box takes size, not 'radius'"),
            ("[[object]]\nname = \"a\"\nshape = \"box\"\n", "a box needs 'size'"),
            ("[[object]]\nname = \"a\"\nshape = \"sphere\"\n", "a sphere needs 'radius'"),
            ("\n[[object]]\nname = \"a\"\nshape = \"box\"\nsize = [1, 1]\n", "line 5"),
            ("[[object]]\nname = \"a\"\nshape = \"box\"\nsize = [1.0,1.0,1.0]\ncolour = 1\n", "unknown field `colour`"),
            (
                "[[object]]\nname = \"a\"\nshape = \"sphere\"\nradius = 1.0\nrpy=[0.0,0.0,0.0]\nquat=[0.0,0.0,0.0,1.0]\n",
                "not both",
            ),
            ("[[object]]\nname = \"a\"\nshape = \"sphere\"\nradius = 1.0\nquat=[0.0,0.0,0.0,0.0]\n", "'quat' is zero"),
            ("[[object]]\nname = \"a\"\nshape = \"sphere\"\nradius = 1.0\nxyz=[nan,0.0,0.0]\n", "'xyz' is not finite"),
            (
                "[[object]]\nname = \"a\"\nshape = \"sphere\"\nradius = 1.0\n[[object]]\nname = \"a\"\nshape = \"sphere\"\nradius = 2.0\n",
                "line 5, column 1: object name 'a' is used twice",
            ),
            ("object = 3\n", "line 1"),
            ("[[object]\n", "line 1"),
        ];
        for (text, want) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.starts_with("env.toml: ") && e.contains(want), "{text:?}: {e}");
        }
    }
}
