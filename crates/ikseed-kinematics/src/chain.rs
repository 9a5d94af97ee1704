//! Compiled kinematic chains: the hot path for FK and geometric Jacobians of one tip.
//!
//! A [`Chain`] is the path from a base link down to a tip link with every fixed transform folded
//! into the next moving joint, axes specialised for the coordinate axes, and mimic couplings
//! applied. It reads the model's full configuration vector, so several chains (both hands over a
//! shared trunk) can be evaluated on one `q`.

use glam::{DAffine3, DMat3, DVec3};

use crate::error::ModelError;
use crate::math::{rotation_about, sin_cos_batch};
use crate::model::{Axis, LinkId, Model, Motion, VarId};

/// One moving joint of a chain, in the chain's *folded* frames.
///
/// A URDF chain is `R_i = R_{i-1} P_i Rot(a_i, x_i)`, `p_i = p_{i-1} + R_{i-1} t_i`, with
/// constant origin rotations `P_i`. With `D_i = P_1 ... P_i` and `R_i = V_i D_i` this becomes
/// `V_i = V_{i-1} Rot(D_i a_i, x_i)` and `p_i = p_{i-1} + V_{i-1} (D_{i-1} t_i)`: no constant
/// rotation is left in the loop, and where `D_i` is a signed permutation (origins that are quarter
/// turns, as in most URDFs) every axis `D_i a_i` is a coordinate axis. The last `D` folds into the
/// tail.
#[derive(Clone, Debug)]
struct ChainJoint {
    /// `D_{i-1} t_i`.
    pre_trans: DVec3,
    /// Which components of `pre_trans` are non-zero (bits 0, 1, 2).
    trans_mask: u8,
    motion: Motion,
    var: u32,
    scale: f64,
    offset: f64,
}

/// Snaps components within 1e-12 of 0 or +-1 to those values: the rotation of rpy = (pi/2, 0, 0)
/// has "zeros" of 6e-17, which would otherwise turn coordinate axes into general ones. The change
/// is below the rounding of the matrix's other entries.
fn snap_vec(v: DVec3) -> DVec3 {
    let f = |x: f64| {
        if x.abs() < 1e-12 {
            0.0
        } else if (x.abs() - 1.0).abs() < 1e-12 {
            x.signum()
        } else {
            x
        }
    };
    DVec3::new(f(v.x), f(v.y), f(v.z))
}

/// A rotation snapped to an exact signed permutation when it is within 1e-12 of one; otherwise
/// unchanged.
fn snap_rotation(m: DMat3) -> DMat3 {
    let s = DMat3::from_cols(snap_vec(m.x_axis), snap_vec(m.y_axis), snap_vec(m.z_axis));
    let is_perm = [s.x_axis, s.y_axis, s.z_axis]
        .iter()
        .all(|c| c.to_array().iter().filter(|x| **x != 0.0).count() == 1 && c.abs().max_element() == 1.0);
    if is_perm && s.determinant() == 1.0 { s } else { m }
}

/// Which frame a Jacobian's rows are expressed in. The reference point is always the tip (with
/// its tool offset): the linear rows are the velocity of that point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JacobianFrame {
    /// The chain's base frame (the world frame when the base is the model's root link).
    Base,
    /// The tip frame (Pinocchio's `LOCAL`).
    Tip,
    /// A frame with this orientation relative to the base, e.g. another link's rotation from
    /// [`Model::fk_all`] (rows are `R^T v` and `R^T w`).
    Rotation(DMat3),
}

/// An ordered subset of a model's variables: the columns of a Jacobian, the unknowns of an IK
/// problem.
#[derive(Clone, Debug, PartialEq)]
pub struct VarSubset {
    vars: Vec<VarId>,
    col_of: Vec<u32>,
}

const NO_COL: u32 = u32::MAX;

impl VarSubset {
    /// The given variables, in the given order. Errors on a duplicate or an id out of range.
    pub fn new(model: &Model, vars: &[VarId]) -> Result<VarSubset, ModelError> {
        let mut col_of = vec![NO_COL; model.num_variables()];
        for (c, v) in vars.iter().enumerate() {
            let slot = col_of
                .get_mut(v.index())
                .ok_or(ModelError::WrongLength { expected: model.num_variables(), got: v.index() + 1 })?;
            if *slot != NO_COL {
                return Err(ModelError::Mechanism(format!("variable '{}' is listed twice", model.variable(*v).name)));
            }
            *slot = c as u32;
        }
        Ok(VarSubset { vars: vars.to_vec(), col_of })
    }

    /// The variables with these names (URDF joint names), in the given order.
    pub fn from_names<S: AsRef<str>>(model: &Model, names: &[S]) -> Result<VarSubset, ModelError> {
        let ids = names.iter().map(|n| model.variable_id(n.as_ref())).collect::<Result<Vec<_>, _>>()?;
        Self::new(model, &ids)
    }

    /// All variables of the model, in configuration order.
    pub fn all(model: &Model) -> VarSubset {
        let ids: Vec<VarId> = (0..model.num_variables() as u32).map(VarId).collect();
        Self::new(model, &ids).expect("distinct ids")
    }

    /// The number of variables (Jacobian columns).
    pub fn len(&self) -> usize {
        self.vars.len()
    }

    /// True when the subset is empty.
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }

    /// The variables in column order.
    pub fn vars(&self) -> &[VarId] {
        &self.vars
    }

    /// The column of a variable, if it is in the subset.
    #[inline]
    pub fn column(&self, var: VarId) -> Option<usize> {
        match self.col_of.get(var.index()) {
            Some(&c) if c != NO_COL => Some(c as usize),
            _ => None,
        }
    }

    /// The number of variables of the model this subset was made for.
    pub fn model_len(&self) -> usize {
        self.col_of.len()
    }
}

/// The walk down a chain's leading joints at one configuration ([`Chain::prefix`]): where the
/// Jacobians of configurations that share those joints' values can start
/// ([`Chain::jacobian_prefixed`], [`Chain::jacobian4_prefixed`]).
#[derive(Clone, Debug, Default)]
pub struct ChainPrefix {
    /// The chain it was walked on (base, tip, joints, model variables).
    key: Option<(LinkId, LinkId, usize, usize)>,
    /// The variables of the columns it was walked for.
    cols_vars: Vec<VarId>,
    /// The walk's input (`scale * q + offset`) at each joint walked.
    inputs: Vec<f64>,
    r: DMat3,
    p: DVec3,
    /// The columns' sums over the joints walked.
    cols: Vec<[f64; 6]>,
}

impl ChainPrefix {
    /// The number of the chain's joints it covers.
    pub fn num_joints(&self) -> usize {
        self.inputs.len()
    }
}

/// A compiled chain from a base link to a tip link, with an optional tool offset.
///
/// ```
/// use ikseed_kinematics::{Chain, JacobianFrame, LoadOptions, Model, VarSubset};
/// let urdf = r#"<robot name="r">
///   <link name="base"/><link name="l1"/><link name="l2"/>
///   <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
///   <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
///     <origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
/// </robot>"#;
/// let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
/// let chain = Chain::new(&model, model.link_id("base")?, model.link_id("l2")?)?
///     .with_tool(glam::DAffine3::from_translation(glam::DVec3::X));
/// let q = [std::f64::consts::FRAC_PI_2, 0.0];
/// let pose = chain.fk(&q);
/// assert!((pose.translation - glam::DVec3::new(0.0, 2.0, 0.0)).length() < 1e-12);
/// let cols = VarSubset::all(&model);
/// let mut jac = vec![[0.0; 6]; cols.len()];
/// chain.jacobian(&q, &cols, JacobianFrame::Base, &mut jac);
/// // Turning j1 moves the tool point (0, 2, 0) along -x at 2 m/rad.
/// assert!((jac[0][0] + 2.0).abs() < 1e-12);
/// # Ok::<(), ikseed_kinematics::ModelError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Chain {
    base: LinkId,
    tip: LinkId,
    joints: Vec<ChainJoint>,
    tail: DAffine3,
    tool: DAffine3,
    variables: Vec<VarId>,
    num_model_vars: usize,
}

impl Chain {
    /// The chain from `base` down to `tip`. Errors when `tip` is not `base` or below it.
    pub fn new(model: &Model, base: LinkId, tip: LinkId) -> Result<Chain, ModelError> {
        let base_node = model.link_node[base.index()];
        let mut path: Vec<u32> = Vec::new();
        let mut n = model.link_node[tip.index()];
        while n != base_node {
            path.push(n);
            match model.nodes[n as usize].parent {
                Some(p) => n = p,
                None => {
                    return Err(ModelError::NotBelow {
                        base: model.link(base).name.clone(),
                        tip: model.link(tip).name.clone(),
                    });
                }
            }
        }
        path.reverse();
        let mut joints = Vec::new();
        let mut acc = DAffine3::IDENTITY;
        let mut variables = Vec::new();
        // The cumulative constant rotation D (see `ChainJoint`).
        let mut d = DMat3::IDENTITY;
        for &i in &path {
            let node = &model.nodes[i as usize];
            acc *= node.origin;
            if node.motion == Motion::Fixed {
                continue;
            }
            let t = snap_vec(d * acc.translation);
            d = snap_rotation(d * acc.matrix3);
            let axis = match node.motion {
                Motion::Rot(a) | Motion::Trans(a) => a.vector(),
                Motion::Fixed => continue,
            };
            let (b, sign) = Axis::classify(snap_vec(d * axis));
            let motion = match node.motion {
                Motion::Rot(_) => Motion::Rot(b),
                _ => Motion::Trans(b),
            };
            joints.push(ChainJoint {
                pre_trans: t,
                trans_mask: (t.x != 0.0) as u8 | ((t.y != 0.0) as u8) << 1 | ((t.z != 0.0) as u8) << 2,
                motion,
                var: node.coord.var,
                scale: node.coord.scale * sign,
                offset: node.coord.offset * sign,
            });
            variables.push(VarId(node.coord.var));
            acc = DAffine3::IDENTITY;
        }
        let acc = DAffine3::from_mat3_translation(d * acc.matrix3, d * acc.translation);
        variables.sort();
        variables.dedup();
        Ok(Chain {
            base,
            tip,
            joints,
            tail: acc,
            tool: DAffine3::IDENTITY,
            variables,
            num_model_vars: model.num_variables(),
        })
    }

    /// The chain from the model's root link to `tip`: poses and Jacobians in the world frame.
    pub fn from_root(model: &Model, tip: LinkId) -> Result<Chain, ModelError> {
        Self::new(model, model.root(), tip)
    }

    /// The chain from and to links given by name.
    pub fn from_names(model: &Model, base: &str, tip: &str) -> Result<Chain, ModelError> {
        Self::new(model, model.link_id(base)?, model.link_id(tip)?)
    }

    /// The same chain with a tool offset: poses and Jacobians refer to `tip * tool`.
    pub fn with_tool(mut self, tool: DAffine3) -> Chain {
        self.tail = self.tail * self.tool.inverse() * tool;
        self.tool = tool;
        self
    }

    /// The base link.
    pub fn base(&self) -> LinkId {
        self.base
    }

    /// The tip link.
    pub fn tip(&self) -> LinkId {
        self.tip
    }

    /// The tool offset.
    pub fn tool(&self) -> DAffine3 {
        self.tool
    }

    /// The number of moving joints (mimic joints count separately from their source).
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// The variables that move the tip relative to the base, in configuration order.
    pub fn variables(&self) -> &[VarId] {
        &self.variables
    }

    /// The number of variables of the model the chain was made for.
    pub fn model_len(&self) -> usize {
        self.num_model_vars
    }

    /// Walks the chain: for each joint, computes its value, sine and cosine (a block of joints at
    /// a time, so that the trigonometry runs four lanes wide), applies the step and calls
    /// `visit(joint, r, p)` with the frame after the joint's motion.
    #[inline(always)]
    fn walk(&self, q: &[f64], r: &mut DMat3, p: &mut DVec3, visit: impl FnMut(&ChainJoint, &DMat3, &DVec3)) {
        self.walk_joints(&self.joints, q, r, p, visit);
    }

    /// [`walk`](Self::walk) over `joints` (the chain's, or some of them), from `r` and `p`.
    #[inline(always)]
    fn walk_joints(
        &self,
        joints: &[ChainJoint],
        q: &[f64],
        r: &mut DMat3,
        p: &mut DVec3,
        mut visit: impl FnMut(&ChainJoint, &DMat3, &DVec3),
    ) {
        const BLOCK: usize = 16;
        let mut xs = [0.0f64; BLOCK];
        let mut ss = [0.0f64; BLOCK];
        let mut cs = [0.0f64; BLOCK];
        for block in joints.chunks(BLOCK) {
            let n = block.len();
            for (x, j) in xs.iter_mut().zip(block) {
                *x = j.scale * q[j.var as usize] + j.offset;
            }
            sin_cos_batch(&xs[..n], &mut ss[..n], &mut cs[..n]);
            for (k, j) in block.iter().enumerate() {
                Self::step(j, xs[k], ss[k], cs[k], r, p);
                visit(j, r, p);
            }
        }
    }

    #[inline(always)]
    fn step(j: &ChainJoint, x: f64, s: f64, c: f64, r: &mut DMat3, p: &mut DVec3) {
        // p += r * t, skipping zero components (most URDF origins have one or two).
        let t = j.pre_trans;
        if j.trans_mask & 1 != 0 {
            *p += r.x_axis * t.x;
        }
        if j.trans_mask & 2 != 0 {
            *p += r.y_axis * t.y;
        }
        if j.trans_mask & 4 != 0 {
            *p += r.z_axis * t.z;
        }
        match j.motion {
            Motion::Rot(axis) => match axis {
                Axis::X => {
                    let (y, z) = (r.y_axis, r.z_axis);
                    r.y_axis = y * c + z * s;
                    r.z_axis = z * c - y * s;
                }
                Axis::Y => {
                    let (xa, z) = (r.x_axis, r.z_axis);
                    r.x_axis = xa * c - z * s;
                    r.z_axis = xa * s + z * c;
                }
                Axis::Z => {
                    let (xa, y) = (r.x_axis, r.y_axis);
                    r.x_axis = xa * c + y * s;
                    r.y_axis = y * c - xa * s;
                }
                Axis::General(a) => {
                    *r *= rotation_about(a, s, c);
                }
            },
            Motion::Trans(axis) => {
                let dir = match axis {
                    Axis::X => r.x_axis,
                    Axis::Y => r.y_axis,
                    Axis::Z => r.z_axis,
                    Axis::General(a) => *r * a,
                };
                *p += dir * x;
            }
            Motion::Fixed => {}
        }
    }

    /// Adds joint `j`'s contribution, at frame `(r, p)` after its motion, to its variable's
    /// Jacobian column: the angular part and the moment `-s (z x p)` (the lever to the tip is
    /// added once the tip is known).
    #[inline(always)]
    fn add_column(j: &ChainJoint, r: &DMat3, p: &DVec3, col: &mut [f64; 6]) {
        let z = Self::axis_dir(j, r) * j.scale;
        match j.motion {
            Motion::Rot(_) => {
                let m = z.cross(*p);
                col[0] -= m.x;
                col[1] -= m.y;
                col[2] -= m.z;
                col[3] += z.x;
                col[4] += z.y;
                col[5] += z.z;
            }
            Motion::Trans(_) => {
                col[0] += z.x;
                col[1] += z.y;
                col[2] += z.z;
            }
            Motion::Fixed => {}
        }
    }

    /// The world direction of a joint's axis after its motion.
    #[inline(always)]
    fn axis_dir(j: &ChainJoint, r: &DMat3) -> DVec3 {
        let axis = match j.motion {
            Motion::Rot(a) | Motion::Trans(a) => a,
            Motion::Fixed => return DVec3::ZERO,
        };
        match axis {
            Axis::X => r.x_axis,
            Axis::Y => r.y_axis,
            Axis::Z => r.z_axis,
            Axis::General(a) => *r * a,
        }
    }

    /// The pose of the tip (with tool) in the base frame. Allocates nothing.
    ///
    /// # Panics
    /// If `q` is shorter than the model's configuration vector.
    #[inline]
    pub fn fk(&self, q: &[f64]) -> DAffine3 {
        assert!(q.len() >= self.num_model_vars, "configuration length");
        let mut r = DMat3::IDENTITY;
        let mut p = DVec3::ZERO;
        self.walk(q, &mut r, &mut p, |_, _, _| {});
        DAffine3::from_mat3_translation(r * self.tail.matrix3, p + r * self.tail.translation)
    }

    /// [`jacobian`](Self::jacobian) in the base frame at four configurations at once: `out[l]`
    /// gets the Jacobian at `qs[l]`, the same values as `jacobian` gives, to the bit. The four
    /// walks down the chain run side by side, so each hides the others' latency (a walk is a
    /// chain of dependent rotations). The goodness crate's batches use it (`paper_batch4` in
    /// `cargo xtask bench --layer goodness`). Allocates nothing.
    ///
    /// # Panics
    /// As [`jacobian`](Self::jacobian), for any of the four.
    ///
    /// ```
    /// use ikseed_kinematics::{Chain, JacobianFrame, LoadOptions, Model, VarSubset};
    /// let urdf = r#"<robot name="planar2">
    ///   <link name="base"/><link name="upper"/><link name="lower"/>
    ///   <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    ///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    ///   <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    ///     <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    /// </robot>"#;
    /// let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
    /// let chain = Chain::from_names(&model, "base", "lower")?;
    /// let cols = VarSubset::all(&model);
    /// let qs = [[0.0, 1.0], [0.5, -1.0], [1.0, 0.2], [-2.0, 2.5]];
    /// let mut four = [[[0.0; 6]; 2]; 4];
    /// let [a, b, c, d] = &mut four;
    /// chain.jacobian4([&qs[0], &qs[1], &qs[2], &qs[3]], &cols, [a, b, c, d]);
    /// for (q, j) in qs.iter().zip(&four) {
    ///     let mut one = [[0.0; 6]; 2];
    ///     chain.jacobian(q, &cols, JacobianFrame::Base, &mut one);
    ///     assert_eq!(&one, j);
    /// }
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn jacobian4(&self, qs: [&[f64]; 4], cols: &VarSubset, out: [&mut [[f64; 6]]; 4]) {
        for (q, o) in qs.iter().zip(&out) {
            assert!(q.len() >= self.num_model_vars, "configuration length");
            assert_eq!(o.len(), cols.len(), "one Jacobian column per variable");
        }
        assert_eq!(cols.model_len(), self.num_model_vars, "VarSubset made for another model");
        self.jacobian4_from(None, qs, cols, out);
    }

    /// [`jacobian4`](Self::jacobian4) of four configurations that share the values of the
    /// joints `prefix` walked ([`Chain::prefix`]): the walk starts where the prefix ends. The
    /// same values as `jacobian4` give, to the bit; a prefix that does not fit (made by another
    /// chain or for other columns, or a configuration whose value differs on one of its joints)
    /// is not used.
    ///
    /// # Panics
    /// As [`jacobian`](Self::jacobian), for any of the four.
    pub fn jacobian4_prefixed(
        &self,
        prefix: &ChainPrefix,
        qs: [&[f64]; 4],
        cols: &VarSubset,
        out: [&mut [[f64; 6]]; 4],
    ) {
        for (q, o) in qs.iter().zip(&out) {
            assert!(q.len() >= self.num_model_vars, "configuration length");
            assert_eq!(o.len(), cols.len(), "one Jacobian column per variable");
        }
        assert_eq!(cols.model_len(), self.num_model_vars, "VarSubset made for another model");
        let fits = self.prefix_made_for(prefix, cols) && qs.iter().all(|q| self.prefix_inputs_match(prefix, q));
        self.jacobian4_from(fits.then_some(prefix), qs, cols, out);
    }

    /// The walk down the chain's leading joints at `q`, up to the first joint that a variable
    /// for which `varying` is true moves, for Jacobians over `cols` (written into `out`): the
    /// part of the walk that configurations with the same values on those joints share
    /// ([`jacobian_prefixed`](Self::jacobian_prefixed),
    /// [`jacobian4_prefixed`](Self::jacobian4_prefixed)). A seed generator scoring many arm
    /// states at one trunk state walks the trunk once.
    ///
    /// # Panics
    /// If `q` is shorter than the model's configuration vector or `cols` belongs to another
    /// model.
    ///
    /// ```
    /// use ikseed_kinematics::{Chain, ChainPrefix, JacobianFrame, LoadOptions, Model, VarSubset};
    /// let urdf = r#"<robot name="planar3">
    ///   <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
    ///   <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    ///     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    ///   <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
    ///     <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    ///   <joint name="j3" type="revolute"><parent link="b"/><child link="c"/>
    ///     <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    /// </robot>"#;
    /// let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
    /// let chain = Chain::from_names(&model, "base", "c")?;
    /// let cols = VarSubset::all(&model);
    /// // j1 is held at 0.3; j2 and j3 vary.
    /// let j1 = model.variable_id("j1")?;
    /// let mut prefix = ChainPrefix::default();
    /// chain.prefix(&[0.3, 0.0, 0.0], &cols, |v| v != j1, &mut prefix);
    /// assert_eq!(prefix.num_joints(), 1);
    /// let (mut a, mut b) = ([[0.0; 6]; 3], [[0.0; 6]; 3]);
    /// chain.jacobian(&[0.3, 1.0, -0.5], &cols, JacobianFrame::Base, &mut a);
    /// chain.jacobian_prefixed(&prefix, &[0.3, 1.0, -0.5], &cols, JacobianFrame::Base, &mut b);
    /// assert_eq!(a, b);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn prefix(&self, q: &[f64], cols: &VarSubset, varying: impl Fn(VarId) -> bool, out: &mut ChainPrefix) {
        assert!(q.len() >= self.num_model_vars, "configuration length");
        assert_eq!(cols.model_len(), self.num_model_vars, "VarSubset made for another model");
        let k = self.joints.iter().position(|j| varying(VarId(j.var))).unwrap_or(self.joints.len());
        out.key = Some(self.prefix_key());
        out.cols_vars.clear();
        out.cols_vars.extend_from_slice(cols.vars());
        out.inputs.clear();
        out.inputs.extend(self.joints[..k].iter().map(|j| j.scale * q[j.var as usize] + j.offset));
        out.cols.clear();
        out.cols.resize(cols.len(), [0.0; 6]);
        let (mut r, mut p) = (DMat3::IDENTITY, DVec3::ZERO);
        let pcols = &mut out.cols;
        self.walk_joints(&self.joints[..k], q, &mut r, &mut p, |j, r, p| {
            let c = cols.col_of[j.var as usize];
            if c != NO_COL {
                Self::add_column(j, r, p, &mut pcols[c as usize]);
            }
        });
        out.r = r;
        out.p = p;
    }

    /// What a prefix of this chain records of it.
    fn prefix_key(&self) -> (LinkId, LinkId, usize, usize) {
        (self.base, self.tip, self.joints.len(), self.num_model_vars)
    }

    /// True when `prefix` was walked on this chain for `cols`.
    #[inline]
    fn prefix_made_for(&self, prefix: &ChainPrefix, cols: &VarSubset) -> bool {
        prefix.key == Some(self.prefix_key()) && prefix.cols_vars == cols.vars()
    }

    /// True when `q` has the values `prefix` was walked at on its joints (compared as the walk's
    /// inputs, to the bit).
    #[inline]
    fn prefix_inputs_match(&self, prefix: &ChainPrefix, q: &[f64]) -> bool {
        self.joints
            .iter()
            .zip(&prefix.inputs)
            .all(|(j, x)| (j.scale * q[j.var as usize] + j.offset).to_bits() == x.to_bits())
    }

    /// Where a walk starts: after `prefix`'s joints with its columns in `out`, or at the base
    /// with `out` zeroed. Returns the first joint to walk and the frame there.
    #[inline(always)]
    fn walk_start(prefix: Option<&ChainPrefix>, out: &mut [[f64; 6]]) -> (usize, DMat3, DVec3) {
        match prefix {
            Some(pre) => {
                out.copy_from_slice(&pre.cols);
                (pre.inputs.len(), pre.r, pre.p)
            }
            None => {
                out.fill([0.0; 6]);
                (0, DMat3::IDENTITY, DVec3::ZERO)
            }
        }
    }

    /// The four-wide walk and Jacobian, from `prefix` (which fits) or from the base.
    #[inline(always)]
    fn jacobian4_from(
        &self,
        prefix: Option<&ChainPrefix>,
        qs: [&[f64]; 4],
        cols: &VarSubset,
        out: [&mut [[f64; 6]]; 4],
    ) {
        let mut out = out;
        let mut start = (0, DMat3::IDENTITY, DVec3::ZERO);
        for o in out.iter_mut() {
            start = Self::walk_start(prefix, o);
        }
        let (start, r0, p0) = start;
        let mut r = [r0; 4];
        let mut p = [p0; 4];
        const BLOCK: usize = 16;
        let mut xs = [0.0f64; 4 * BLOCK];
        let mut ss = [0.0f64; 4 * BLOCK];
        let mut cs = [0.0f64; 4 * BLOCK];
        for block in self.joints[start..].chunks(BLOCK) {
            let n = block.len();
            for (l, q) in qs.iter().enumerate() {
                for (x, j) in xs[l * n..(l + 1) * n].iter_mut().zip(block) {
                    *x = j.scale * q[j.var as usize] + j.offset;
                }
            }
            sin_cos_batch(&xs[..4 * n], &mut ss[..4 * n], &mut cs[..4 * n]);
            for (k, j) in block.iter().enumerate() {
                for l in 0..4 {
                    let at = l * n + k;
                    Self::step(j, xs[at], ss[at], cs[at], &mut r[l], &mut p[l]);
                }
                let c = cols.col_of[j.var as usize];
                if c == NO_COL {
                    continue;
                }
                for l in 0..4 {
                    Self::add_column(j, &r[l], &p[l], &mut out[l][c as usize]);
                }
            }
        }
        for l in 0..4 {
            let pt = p[l] + r[l] * self.tail.translation;
            for col in out[l].iter_mut() {
                let w = DVec3::new(col[3], col[4], col[5]);
                let v = DVec3::new(col[0], col[1], col[2]) + w.cross(pt);
                *col = [v.x, v.y, v.z, w.x, w.y, w.z];
            }
        }
    }

    /// The geometric Jacobian of the tip (with tool) over the variables of `cols`, written into
    /// `out` (one `[vx, vy, vz, wx, wy, wz]` column per variable of `cols`), and the tip pose.
    ///
    /// A variable that moves several joints of the chain (through mimics) gets the sum of their
    /// contributions, each scaled by its multiplier; variables that do not move the chain get
    /// zero columns. Allocates nothing.
    ///
    /// # Panics
    /// If `out.len() != cols.len()`, or `q` or `cols` belong to another model.
    pub fn jacobian(&self, q: &[f64], cols: &VarSubset, frame: JacobianFrame, out: &mut [[f64; 6]]) -> DAffine3 {
        assert!(q.len() >= self.num_model_vars, "configuration length");
        assert_eq!(out.len(), cols.len(), "one Jacobian column per variable");
        assert_eq!(cols.model_len(), self.num_model_vars, "VarSubset made for another model");
        self.jacobian_from(None, q, cols, frame, out)
    }

    /// [`jacobian`](Self::jacobian) at a configuration that shares the values of the joints
    /// `prefix` walked ([`Chain::prefix`]): the walk starts where the prefix ends. The same
    /// values and pose as `jacobian` give, to the bit; a prefix that does not fit is not used.
    ///
    /// # Panics
    /// As [`jacobian`](Self::jacobian).
    pub fn jacobian_prefixed(
        &self,
        prefix: &ChainPrefix,
        q: &[f64],
        cols: &VarSubset,
        frame: JacobianFrame,
        out: &mut [[f64; 6]],
    ) -> DAffine3 {
        assert!(q.len() >= self.num_model_vars, "configuration length");
        assert_eq!(out.len(), cols.len(), "one Jacobian column per variable");
        assert_eq!(cols.model_len(), self.num_model_vars, "VarSubset made for another model");
        let fits = self.prefix_made_for(prefix, cols) && self.prefix_inputs_match(prefix, q);
        self.jacobian_from(fits.then_some(prefix), q, cols, frame, out)
    }

    #[inline(always)]
    fn jacobian_from(
        &self,
        prefix: Option<&ChainPrefix>,
        q: &[f64],
        cols: &VarSubset,
        frame: JacobianFrame,
        out: &mut [[f64; 6]],
    ) -> DAffine3 {
        let (start, mut r, mut p) = Self::walk_start(prefix, out);
        // Pass 1: angular parts and the moments -s (z x p_j); the lever to the tip is added once
        // the tip is known (linear = (sum s z) x p_tip - sum s (z x p_j)).
        self.walk_joints(&self.joints[start..], q, &mut r, &mut p, |j, r, p| {
            let c = cols.col_of[j.var as usize];
            if c == NO_COL {
                return;
            }
            Self::add_column(j, r, p, &mut out[c as usize]);
        });
        let tip = DAffine3::from_mat3_translation(r * self.tail.matrix3, p + r * self.tail.translation);
        let pt = tip.translation;
        let rot = match frame {
            JacobianFrame::Base => None,
            JacobianFrame::Tip => Some(tip.matrix3.transpose()),
            JacobianFrame::Rotation(m) => Some(m.transpose()),
        };
        for col in out.iter_mut() {
            let w = DVec3::new(col[3], col[4], col[5]);
            let mut v = DVec3::new(col[0], col[1], col[2]) + w.cross(pt);
            let mut w = w;
            if let Some(rt) = rot {
                v = rt * v;
                w = rt * w;
            }
            *col = [v.x, v.y, v.z, w.x, w.y, w.z];
        }
        tip
    }
}
