//! numpy in and out: float64 arrays read C-contiguous (anything else is converted by
//! `numpy.ascontiguousarray`), shapes checked with errors that name the argument and the shape
//! expected, poses as 4x4 homogeneous matrices (or `x, y, z, qx, qy, qz, qw`).

use ikseed::kinematics::glam::{DAffine3, DMat3, DVec3};
use ikseed::kinematics::math::pose_from_xyz_quat;
use numpy::ndarray::IntoDimension;
use numpy::prelude::*;
use numpy::{PyArray, PyArrayDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;

/// A shape as Python prints it: `(7,)`, `(4, 4)`, `(n, 7)`.
pub fn shape_text<T: std::fmt::Display>(dims: &[T]) -> String {
    match dims {
        [one] => format!("({one},)"),
        _ => format!("({})", dims.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// The error of an argument whose shape is not the one expected.
pub fn shape_error(name: &str, expected: &str, got: &[usize]) -> PyErr {
    PyValueError::new_err(format!("{name}: expected an array of shape {expected}, got shape {}", shape_text(got)))
}

/// A C-contiguous float64 numpy array read from an argument.
#[derive(Debug)]
pub struct Array<'py>(Bound<'py, PyArrayDyn<f64>>);

impl Array<'_> {
    /// The shape.
    pub fn shape(&self) -> &[usize] {
        self.0.shape()
    }

    /// The number of dimensions.
    pub fn ndim(&self) -> usize {
        self.0.ndim()
    }

    /// The values, row-major.
    pub fn values(&self) -> &[f64] {
        // SAFETY: the array is C-contiguous (`read` checks it or makes it so), and the view
        // borrows `self`, which lives while the caller is attached to the interpreter and runs no
        // Python code: no Python thread writes to the array meanwhile. Calls that release the GIL
        // copy the values first. (numpy's borrow tracking would cost about 0.1 us per call and
        // only guards against other Rust borrows, and this module takes none that write.)
        unsafe { self.0.as_slice() }.expect("read() returns C-contiguous arrays")
    }
}

/// `obj` as a C-contiguous float64 array: itself when it already is one, else converted.
pub fn read<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Array<'py>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>()
        && a.is_c_contiguous()
    {
        return Ok(Array(a.clone()));
    }
    static CONVERT: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    let py = obj.py();
    let convert = CONVERT.get_or_try_init(py, || -> PyResult<Py<PyAny>> {
        Ok(py.import("numpy")?.getattr("ascontiguousarray")?.unbind())
    })?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let converted = convert
        .bind(py)
        .call((obj,), Some(&kwargs))
        .map_err(|e| PyTypeError::new_err(format!("{name}: not an array of numbers ({e})")))?;
    let array = converted
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: not an array of numbers")))?;
    Ok(Array(array))
}

/// A new float64 array of shape `dims`, filled by `fill` (which sees it zeroed, row-major).
pub fn new_array<'py, D: IntoDimension>(
    py: Python<'py>,
    dims: D,
    fill: impl FnOnce(&mut [f64]),
) -> Bound<'py, PyArray<f64, D::Dim>> {
    // SAFETY: the array is new (uninitialised, C-contiguous) and no one else holds it; every
    // element is written (zeroed, then by `fill`) before it is returned.
    unsafe {
        let a = PyArray::<f64, D::Dim>::new(py, dims, false);
        let s = std::slice::from_raw_parts_mut(a.data(), a.len());
        s.fill(0.0);
        fill(s);
        a
    }
}

/// Writes a pose as a row-major 4x4 homogeneous matrix.
pub fn write_pose(pose: &DAffine3, out: &mut [f64]) {
    let m = pose.matrix3;
    let t = pose.translation;
    let rows = [
        [m.x_axis.x, m.y_axis.x, m.z_axis.x, t.x],
        [m.x_axis.y, m.y_axis.y, m.z_axis.y, t.y],
        [m.x_axis.z, m.y_axis.z, m.z_axis.z, t.z],
    ];
    for (r, row) in rows.iter().enumerate() {
        out[4 * r..4 * r + 4].copy_from_slice(row);
    }
    out[12..16].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
}

/// A pose from a row-major 4x4 homogeneous matrix (`v`, 16 values); `name` names it in errors.
pub fn pose_from_matrix(v: &[f64], name: &str) -> PyResult<DAffine3> {
    let bottom = &v[12..16];
    if bottom.iter().zip([0.0, 0.0, 0.0, 1.0]).any(|(a, b)| (a - b).abs() > 1e-9) {
        return Err(PyValueError::new_err(format!(
            "{name}: the last row of a 4x4 pose must be [0, 0, 0, 1], got {bottom:?}"
        )));
    }
    let m = DMat3::from_cols(DVec3::new(v[0], v[4], v[8]), DVec3::new(v[1], v[5], v[9]), DVec3::new(v[2], v[6], v[10]));
    Ok(DAffine3::from_mat3_translation(m, DVec3::new(v[3], v[7], v[11])))
}

/// What a target (or a pose) of one tip is, from the trailing dimensions of its array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseKind {
    /// A 4x4 homogeneous matrix.
    Matrix,
    /// `x, y, z, qx, qy, qz, qw`.
    XyzQuat,
    /// A position `x, y, z` (IK targets only).
    Position,
}

impl PoseKind {
    /// The kind of a shape's trailing dimensions and how many they are, if any fits.
    pub fn of(shape: &[usize], positions: bool) -> Option<(PoseKind, usize)> {
        match shape {
            [.., 4, 4] => Some((PoseKind::Matrix, 2)),
            [.., 7] => Some((PoseKind::XyzQuat, 1)),
            [.., 3] if positions => Some((PoseKind::Position, 1)),
            _ => None,
        }
    }

    /// The number of values of one pose of this kind.
    pub fn size(self) -> usize {
        match self {
            PoseKind::Matrix => 16,
            PoseKind::XyzQuat => 7,
            PoseKind::Position => 3,
        }
    }
}

/// A pose of one of the full kinds from its values.
pub fn pose(kind: PoseKind, v: &[f64], name: &str) -> PyResult<DAffine3> {
    match kind {
        PoseKind::Matrix => pose_from_matrix(v, name),
        PoseKind::XyzQuat => {
            let a: [f64; 7] = v.try_into().expect("seven values");
            pose_from_xyz_quat(&a).ok_or_else(|| {
                PyValueError::new_err(format!("{name}: the quaternion is zero or a value is not finite"))
            })
        }
        PoseKind::Position => Err(PyValueError::new_err(format!("{name}: a pose is needed, not a position"))),
    }
}

/// One pose (4x4 or 7 values) from a Python object.
pub fn read_pose(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<DAffine3> {
    let a = read(obj, name)?;
    match PoseKind::of(a.shape(), false) {
        Some((kind, k)) if a.ndim() == k => pose(kind, a.values(), name),
        _ => Err(shape_error(name, "(4, 4) or (7,) (x, y, z, qx, qy, qz, qw)", a.shape())),
    }
}
