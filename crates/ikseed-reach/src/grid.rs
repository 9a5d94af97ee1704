//! The sampling grid of the arm joints and the wrist-centre kinematics over it.
//!
//! # The grid
//!
//! Joint `j` with limits `[lo, hi]` and a requested step `s` gets
//! `n = floor((hi - lo) / s + 1e-9) + 1` points (at least 2 when `hi > lo`, exactly 1 when
//! `hi == lo`), evenly spaced with the effective step `h = (hi - lo) / (n - 1)`:
//! `v_k = lo + k h` for `k < n - 1` and `v_{n-1} = hi` exactly. Both limits are samples, and
//! `s <= h < s (1 + 1 / (n - 1))`: the effective step is never finer than requested and at most
//! one part in `n - 1` coarser. The `1e-9` keeps a range that is an exact multiple of the step
//! (up to rounding) from losing its last point.
//!
//! A sample is a vector of grid indices `(i_0, ..., i_{N-1})`, in chain order; its *linear
//! index* is the mixed-radix number `((i_0 n_1 + i_1) n_2 + i_2) ... n_{N-1} + i_{N-1}`: the
//! last (innermost) joint varies fastest.
//!
//! # The wrist centre
//!
//! For sampled joint `k` let `L_k(v) = pre_k * motion_k(v)` (the joint's constant
//! pre-transform times its motion) and let `c` be the wrist centre in the last joint's child
//! frame (the tail transform applied to the centre in the lower-arm frame). The joints are split
//! into `h` *head* joints and `N - h` *tail* joints (`1 <= h < N`, or `h = 0` when `N = 1`). Two
//! tables are computed once:
//!
//! - `Head[a] = L_0(v_{i_0}) * L_1(v_{i_1}) * ... * L_{h-1}(v_{i_{h-1}})` (multiplied left to
//!   right) for every head index `a` (the mixed-radix number of `i_0 .. i_{h-1}`);
//! - `Tail[b] = (L_h(v_{i_h}) * ... * L_{N-2}(v_{i_{N-2}})) * (L_{N-1}(v_{i_{N-1}}) * c)` for
//!   every tail index `b`.
//!
//! A sample with linear index `a * tail_count + b` has its wrist centre at `Head[a] * Tail[b]`:
//! one affine transform of a point. The builder and the query both evaluate exactly this
//! expression, so a centre is the same to the last bit wherever it is computed, and the query's
//! exact distance test agrees with the cell the builder chose.

use ikseed_kinematics::glam::{DAffine3, DMat3, DVec3};
use ikseed_kinematics::math::{rotation_about, sin_cos};

use crate::arm::ArmJointKind;

/// The largest number of sampled joints a map supports.
pub const MAX_ARM_JOINTS: usize = 8;

/// The largest number of samples of one map (`2^40`): linear indices fit in 40 bits.
pub const MAX_SAMPLES: u64 = 1 << 40;

/// The grid of one sampled joint: `count` points from `lower` to `upper`, both included.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointGrid {
    /// The first grid value (the joint's lower limit).
    pub lower: f64,
    /// The last grid value (the joint's upper limit).
    pub upper: f64,
    /// The number of grid points.
    pub count: u32,
}

impl JointGrid {
    /// The grid over `[lower, upper]` for the requested step (see the module documentation).
    /// Returns `None` for a non-finite or inverted range, a non-positive step, or more than
    /// `u32::MAX` points.
    pub fn from_step(lower: f64, upper: f64, step: f64) -> Option<JointGrid> {
        if !(lower.is_finite() && upper.is_finite() && lower <= upper && step.is_finite() && step > 0.0) {
            return None;
        }
        let range = upper - lower;
        let n = (range / step + 1e-9).floor() + 1.0;
        if n.is_nan() || n >= u32::MAX as f64 {
            return None;
        }
        let count = if range > 0.0 { (n as u32).max(2) } else { 1 };
        Some(JointGrid { lower, upper, count })
    }

    /// The effective step `(upper - lower) / (count - 1)` (0 for a single point).
    pub fn step(&self) -> f64 {
        if self.count > 1 { (self.upper - self.lower) / (self.count - 1) as f64 } else { 0.0 }
    }

    /// The value of grid point `k` (`k < count`): `lower + k * step`, the last one exactly `upper`.
    #[inline]
    pub fn value(&self, k: u32) -> f64 {
        if k + 1 >= self.count && self.count > 1 { self.upper } else { self.lower + k as f64 * self.step() }
    }

    /// The grid index nearest to `x` (clamped into the grid).
    pub fn nearest(&self, x: f64) -> u32 {
        if self.count <= 1 {
            return 0;
        }
        let k = ((x - self.lower) / self.step()).round();
        k.clamp(0.0, (self.count - 1) as f64) as u32
    }
}

/// The kinematic description of one sampled joint as the map stores it.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpec {
    /// The URDF joint name.
    pub name: String,
    /// Rotation or translation.
    pub kind: ArmJointKind,
    /// The grid.
    pub grid: JointGrid,
    /// The joint frame in the previous sampled joint's child frame (fixed joints folded in).
    pub pre: DAffine3,
    /// The unit axis in the joint frame.
    pub axis: DVec3,
}

impl JointSpec {
    /// `pre * motion(value)`.
    pub fn local(&self, value: f64) -> DAffine3 {
        let motion = match self.kind {
            ArmJointKind::Revolute => {
                let (s, c) = sin_cos(value);
                DAffine3::from_mat3(rotation_about(self.axis, s, c))
            }
            ArmJointKind::Prismatic => DAffine3::from_translation(self.axis * value),
        };
        self.pre * motion
    }
}

/// The largest number of entries of the head or tail table.
pub const MAX_TABLE: u64 = 1 << 21;

/// The head/tail split that minimises the larger table (ties: the fewer head joints).
pub fn head_split(grids: &[JointGrid]) -> u32 {
    let n = grids.len();
    if n <= 1 {
        return 0;
    }
    let size = |a: &[JointGrid]| a.iter().fold(1u128, |p, g| p * g.count as u128);
    (1..n).min_by_key(|&h| size(&grids[..h]).max(size(&grids[h..]))).unwrap_or(1) as u32
}

/// Precomputed wrist-centre tables over the grid (see the module documentation): the wrist
/// centre of any sample in one affine transform, bit-identical wherever it is computed, and its
/// lower-arm pose in a few more.
#[derive(Clone, Debug)]
pub struct CentreKinematics {
    joints: Vec<JointSpec>,
    tail_pose: DAffine3,
    head_joints: usize,
    head: Vec<DAffine3>,
    /// The first joint's frame after its motion at each grid point, as the walk computes it
    /// (the identity times its transform).
    first: Vec<DAffine3>,
    tail: Vec<DVec3>,
    radix: Vec<u64>,
    total: u64,
    /// `locals[k][i]`: joint `k`'s transform at grid point `i` (`JointSpec::local` of its
    /// value), so that a sample's lower-arm pose needs no sines or cosines.
    locals: Vec<Vec<DAffine3>>,
}

impl CentreKinematics {
    /// The tables for these joints (1 to [`MAX_ARM_JOINTS`]), `head_joints` of them in the head
    /// (see [`head_split`]), the lower-arm link's pose `tail` in the last joint's child frame,
    /// and the wrist centre in the lower-arm frame. Returns `None` when the split is out of
    /// range or a table would exceed [`MAX_TABLE`] entries.
    pub fn new(joints: &[JointSpec], head_joints: u32, tail: DAffine3, centre: DVec3) -> Option<CentreKinematics> {
        let n = joints.len();
        let h = head_joints as usize;
        if n == 0 || n > MAX_ARM_JOINTS || (n == 1 && h != 0) || (n > 1 && (h == 0 || h >= n)) {
            return None;
        }
        let grids: Vec<JointGrid> = joints.iter().map(|j| j.grid).collect();
        let count = |a: &[JointGrid]| a.iter().fold(1u64, |p, g| p.saturating_mul(g.count as u64));
        let (head_n, tail_n) = (count(&grids[..h]), count(&grids[h..]));
        if head_n > MAX_TABLE || tail_n > MAX_TABLE || grids.iter().any(|g| g.count == 0) {
            return None;
        }
        let mut radix = vec![1u64; n];
        for k in (0..n - 1).rev() {
            radix[k] = radix[k + 1] * grids[k + 1].count as u64;
        }
        let total = radix[0] * grids[0].count as u64;
        let tables: Vec<Vec<DAffine3>> =
            joints.iter().map(|j| (0..j.grid.count).map(|k| j.local(j.grid.value(k))).collect()).collect();
        let mut idx = [0u32; MAX_ARM_JOINTS];
        let mut head = Vec::with_capacity(head_n as usize);
        for a in 0..head_n {
            unpack_into(&grids[..h], a, &mut idx[..h]);
            // The walk's own products (from the identity), so that a sample's walk can start
            // from its head frame and give the same bits (`walk`).
            let mut t = DAffine3::IDENTITY;
            for k in 0..h {
                t *= tables[k][idx[k] as usize];
            }
            head.push(t);
        }
        let c = tail.transform_point3(centre);
        let last: Vec<DVec3> = tables[n - 1].iter().map(|l| l.transform_point3(c)).collect();
        let mut tail_points = Vec::with_capacity(tail_n as usize);
        for b in 0..tail_n {
            unpack_into(&grids[h..], b, &mut idx[h..n]);
            let p = last[idx[n - 1] as usize];
            if n - h == 1 {
                tail_points.push(p);
            } else {
                let mut t = tables[h][idx[h] as usize];
                for k in h + 1..n - 1 {
                    t *= tables[k][idx[k] as usize];
                }
                tail_points.push(t.transform_point3(p));
            }
        }
        let first = tables[0].iter().map(|l| DAffine3::IDENTITY * *l).collect();
        Some(CentreKinematics {
            joints: joints.to_vec(),
            tail_pose: tail,
            head_joints: h,
            head,
            first,
            tail: tail_points,
            radix,
            total,
            locals: tables,
        })
    }

    /// The sampled joints.
    pub fn joints(&self) -> &[JointSpec] {
        &self.joints
    }

    /// The lower-arm link's pose in the child frame of the last sampled joint.
    pub fn tail_pose(&self) -> DAffine3 {
        self.tail_pose
    }

    /// The number of sampled joints.
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// The number of head joints.
    pub fn head_joints(&self) -> usize {
        self.head_joints
    }

    /// The number of samples (the product of the grid counts).
    pub fn num_samples(&self) -> u64 {
        self.total
    }

    /// The number of head indices (entries of the head table).
    pub fn head_count(&self) -> u64 {
        self.head.len() as u64
    }

    /// The number of tail indices (entries of the tail table).
    pub fn tail_count(&self) -> u64 {
        self.tail.len() as u64
    }

    /// The grid indices of a linear index (`linear < num_samples`), into the first
    /// [`num_joints`](Self::num_joints) entries of `idx`.
    #[inline]
    pub fn unpack(&self, linear: u64, idx: &mut [u32; MAX_ARM_JOINTS]) {
        self.unpack_head(linear, idx);
    }

    /// [`unpack`](Self::unpack), returning the head index.
    #[inline]
    fn unpack_head(&self, linear: u64, idx: &mut [u32; MAX_ARM_JOINTS]) -> u32 {
        // One 64-bit division splits head and tail (each below 2^21 entries); the joints of
        // each then take 32-bit divisions.
        let tail_n = self.tail.len() as u64;
        let (head, tail) = ((linear / tail_n) as u32, (linear % tail_n) as u32);
        let h = self.head_joints;
        let split = |mut x: u32, joints: &[JointSpec], out: &mut [u32]| {
            for (j, o) in joints.iter().zip(out.iter_mut()).rev() {
                *o = x % j.grid.count;
                x /= j.grid.count;
            }
        };
        split(head, &self.joints[..h], &mut idx[..h]);
        split(tail, &self.joints[h..], &mut idx[h..self.joints.len()]);
        head
    }

    /// The linear index of grid indices.
    #[inline]
    pub fn pack(&self, idx: &[u32]) -> u64 {
        idx.iter().zip(&self.radix).map(|(&i, &r)| i as u64 * r).sum()
    }

    /// The joint values of the sample with this linear index, into `out` (one per sampled joint).
    pub fn values(&self, linear: u64, out: &mut [f64]) {
        let mut idx = [0u32; MAX_ARM_JOINTS];
        self.unpack(linear, &mut idx);
        self.values_of(&idx, out);
    }

    /// The joint values of grid indices (from [`unpack`](Self::unpack)), into `out`.
    #[inline]
    pub(crate) fn values_of(&self, idx: &[u32; MAX_ARM_JOINTS], out: &mut [f64]) {
        for ((o, &i), j) in out.iter_mut().zip(idx).zip(&self.joints) {
            *o = j.grid.value(i);
        }
    }

    /// The head and tail tables.
    #[inline]
    pub(crate) fn tables(&self) -> (&[DAffine3], &[DVec3]) {
        (&self.head, &self.tail)
    }

    /// The rotation of each tail index (in tail order): the tail joints' transforms' product
    /// times the tail pose, so that a sample's lower-arm orientation is its head's rotation
    /// times its tail's (to rounding: the walk multiplies in another order).
    pub fn tail_rotations(&self) -> Vec<DMat3> {
        let h = self.head_joints;
        let n = self.joints.len();
        let grids: Vec<JointGrid> = self.joints.iter().map(|j| j.grid).collect();
        let mut idx = [0u32; MAX_ARM_JOINTS];
        (0..self.tail.len() as u64)
            .map(|b| {
                unpack_into(&grids[h..], b, &mut idx[h..n]);
                let r = (h..n).fold(DMat3::IDENTITY, |r, k| r * self.locals[k][idx[k] as usize].matrix3);
                r * self.tail_pose.matrix3
            })
            .collect()
    }

    /// The wrist centre of the sample `head * tail_count + tail`, in the arm-base frame.
    ///
    /// # Panics
    /// If an index is out of range.
    #[inline(always)]
    pub fn centre_of(&self, head: u64, tail: u64) -> DVec3 {
        self.head[head as usize].transform_point3(self.tail[tail as usize])
    }

    /// The wrist centre of the sample with this linear index, in the arm-base frame.
    ///
    /// # Panics
    /// If `linear >= num_samples`.
    #[inline]
    pub fn centre(&self, linear: u64) -> DVec3 {
        let t = self.tail.len() as u64;
        self.centre_of(linear / t, linear % t)
    }

    /// The pose of the lower-arm link of a sample in the arm-base frame (for the wrist solver;
    /// its translation agrees with the model's FK, not necessarily to the bit with
    /// [`CentreKinematics::centre`]).
    pub fn lower_arm_pose(&self, linear: u64) -> DAffine3 {
        let mut idx = [0u32; MAX_ARM_JOINTS];
        let head = self.unpack_head(linear, &mut idx);
        self.walk(&idx, head, |_, _| {})
    }

    /// [`CentreKinematics::lower_arm_pose`] and [`CentreKinematics::values`] at once, from one
    /// unpacking of the linear index: the joint values go into `out`.
    #[inline]
    pub fn values_and_lower_arm_pose(&self, linear: u64, out: &mut [f64]) -> DAffine3 {
        let mut idx = [0u32; MAX_ARM_JOINTS];
        let head = self.unpack_head(linear, &mut idx);
        self.values_of(&idx, out);
        self.walk(&idx, head, |_, _| {})
    }

    /// The lower-arm pose of grid indices `idx` (head index `head`), calling `frame(k, t)` with
    /// each sampled joint's child frame on the way: the product of the joints' transforms from
    /// the identity, one joint at a time. The first joint's frame and the head joints' last
    /// come from the tables, which hold those very products.
    #[inline(always)]
    fn walk(&self, idx: &[u32; MAX_ARM_JOINTS], head: u32, mut frame: impl FnMut(usize, &DAffine3)) -> DAffine3 {
        let h = self.head_joints.max(1);
        let mut t = self.first[idx[0] as usize];
        frame(0, &t);
        for (k, table) in self.locals.iter().enumerate().take(h).skip(1) {
            if k + 1 == h {
                t = self.head[head as usize];
            } else {
                t *= table[idx[k] as usize];
            }
            frame(k, &t);
        }
        for (k, table) in self.locals.iter().enumerate().skip(h) {
            t *= table[idx[k] as usize];
            frame(k, &t);
        }
        t * self.tail_pose
    }

    /// [`CentreKinematics::values_and_lower_arm_pose`], also keeping the child frame of every
    /// sampled joint in the arm-base frame: `frames[k]` is the frame after joint `k` moved, so
    /// its rotation applied to the joint's axis is the axis in the arm-base frame, and its
    /// translation the joint's origin. The lower-arm pose is the same, to the bit.
    #[inline]
    pub fn values_frames_and_lower_arm_pose(
        &self,
        linear: u64,
        out: &mut [f64],
        frames: &mut [DAffine3; MAX_ARM_JOINTS],
    ) -> DAffine3 {
        let mut idx = [0u32; MAX_ARM_JOINTS];
        let head = self.unpack_head(linear, &mut idx);
        self.values_of(&idx, out);
        self.walk(&idx, head, |k, t| frames[k] = *t)
    }

    /// Calls `f(linear, centre)` for every sample of head index `head`, in increasing linear
    /// order (the builder's inner loop).
    #[inline]
    pub fn for_each_in_head(&self, head: u64, mut f: impl FnMut(u64, DVec3)) {
        let h = self.head[head as usize];
        let base = head * self.tail.len() as u64;
        for (b, p) in self.tail.iter().enumerate() {
            f(base + b as u64, h.transform_point3(*p));
        }
    }
}

fn unpack_into(grids: &[JointGrid], mut x: u64, out: &mut [u32]) {
    for (g, o) in grids.iter().zip(out.iter_mut()).rev() {
        *o = (x % g.count as u64) as u32;
        x /= g.count as u64;
    }
}
