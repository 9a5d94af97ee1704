//! The paper's arm-initial-guess provider: for a hand pose in the arm-base frame, every arm
//! state the map and the arm's completion offer (the spherical-wrist solver, or a pose map's
//! local IK).

use std::ops::ControlFlow;

use ikseed_kinematics::glam::{DAffine3, DMat3, DVec3};
use ikseed_kinematics::{PreparedHand, SphericalWrist, WristLimits};

use crate::arm::{Arm, MAX_STATE, WristSlot};
use crate::completion::{Completion, PoseMap, PoseMapWorkspace};
use crate::error::MapError;
use crate::grid::MAX_ARM_JOINTS;
use crate::map::{Candidate, QueryWorkspace, ReachabilityMap};

/// A map sample as [`ArmInitialGuessProvider::for_each_candidate_where`] shows it, before its
/// wrist is solved. Poses are in the arm-base frame.
#[derive(Clone, Copy, Debug)]
pub struct SampleView<'a> {
    /// The sampled joints' values, in [`Arm::joints`] order.
    pub values: &'a [f64],
    /// The child frame of each sampled joint (the frame after the joint moved), in
    /// [`Arm::joints`] order: its rotation times the joint's axis ([`crate::ArmJoint`]'s `axis`,
    /// in the joint frame) is the axis, its translation the joint's origin.
    pub frames: &'a [DAffine3],
    /// The lower-arm link's pose.
    pub lower: &'a DAffine3,
    /// The wrist centre.
    pub centre: DVec3,
    /// The sample's linear index in the map ([`crate::grid`]), for
    /// [`ArmInitialGuessProvider::for_each_candidate_of_sample`].
    pub linear: u64,
}

/// Full arm joint states, one row per candidate, in [`Arm::state_variables`] order (sampled
/// joints, then every wrist joint, held ones at their value). A caller-owned, reusable buffer.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ArmStates {
    width: usize,
    values: Vec<f64>,
}

impl ArmStates {
    /// An empty buffer.
    pub fn new() -> ArmStates {
        ArmStates::default()
    }

    /// The number of states.
    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.width).unwrap_or(0)
    }

    /// True when there is no state.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The number of joints per state.
    pub fn width(&self) -> usize {
        self.width
    }

    /// State `i`.
    ///
    /// # Panics
    /// If `i >= len()`.
    pub fn get(&self, i: usize) -> &[f64] {
        &self.values[i * self.width..(i + 1) * self.width]
    }

    /// The states in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        self.values.chunks_exact(self.width.max(1))
    }

    /// All values, row after row.
    pub fn as_flat(&self) -> &[f64] {
        &self.values
    }

    fn reset(&mut self, width: usize) {
        self.width = width;
        self.values.clear();
    }
}

/// Per-thread scratch space of the provider: the last query's map samples and hand orientation
/// (for a pose map, its completed states).
#[derive(Clone, Debug, Default)]
pub struct ProviderWorkspace {
    query: QueryWorkspace,
    hits: Vec<Candidate>,
    /// The hand orientation of the last query, prepared for the wrist solver.
    hand: Option<PreparedHand>,
    /// A pose map's last query: its completed states, row after row, and the sample of each.
    states: Vec<f64>,
    linears: Vec<u64>,
    /// The grid indices of the samples a pose map's query completed.
    tried: Vec<[u32; MAX_ARM_JOINTS]>,
    /// A pose map's IK scratch space, made by its first query.
    complete: Option<PoseMapWorkspace>,
}

impl ProviderWorkspace {
    /// An empty workspace.
    pub fn new() -> ProviderWorkspace {
        ProviderWorkspace::default()
    }

    /// The map samples the last call found near the wrist centre (before the wrist solver and
    /// the limits filtered them; for a pose map, the samples near the hand point, before the
    /// angle and the completion filtered them).
    pub fn samples(&self) -> &[Candidate] {
        &self.hits
    }
}

/// The arm-initial-guess provider of one arm: a reachability map plus the analytic
/// spherical-wrist solver.
///
/// ```no_run
/// use ikseed_kinematics::glam::{DAffine3, DVec3};
/// use ikseed_kinematics::{LoadOptions, Model};
/// use ikseed_reach::{Arm, ArmInitialGuessProvider, ArmStates, ArmsFile, ProviderWorkspace, ReachabilityMap};
/// let model = Model::from_urdf_file("data/robots/seednoid/seednoid.urdf", &LoadOptions::default())?;
/// let arms = ArmsFile::read("data/robots/seednoid/arms.toml")?;
/// let arm = Arm::new(&model, arms.arm("right")?)?;
/// let provider = ArmInitialGuessProvider::new(arm, ReachabilityMap::open("right.map")?)?;
/// let (mut ws, mut states) = (ProviderWorkspace::new(), ArmStates::new());
/// let hand = DAffine3::from_translation(DVec3::new(0.25, -0.25, -0.1));
/// provider.candidates(&hand, 0.01, &mut ws, &mut states)?;
/// println!("{} arm states", states.len());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct ArmInitialGuessProvider {
    arm: Arm,
    map: ReachabilityMap,
    solve: Solve,
}

/// The default largest angle between a pose-map sample's hand orientation and the target's
/// (rad): 30 degrees.
pub const DEFAULT_POSE_ANGLE: f64 = std::f64::consts::PI / 6.0;

/// Two completed states of a pose map closer than this in every joint (rad or m) are one.
const DUPLICATE_TOL: f64 = 1e-6;

/// A spherical wrist with what its solver needs, looked up once per call, not per sample.
#[derive(Clone, Copy)]
struct WristSolve<'a> {
    wrist: &'a SphericalWrist,
    hint: f64,
    limits: &'a WristLimits,
}

/// What completes a sample, prepared for the map.
#[derive(Debug)]
enum Solve {
    /// The spherical wrist: the first wrist joint's value at the singularity and the wrist's
    /// joint limits, prepared for `solve_within`.
    Wrist { hint: f64, limits: WristLimits },
    /// A pose map: the rotation of each tail of the map's tables (the tail joints' product and
    /// the tail pose), so that a sample's hand orientation is its head's times its tail's, and
    /// the query's angle as the least `trace(R_target^T R_sample)`, `1 + 2 cos(angle)`.
    Pose { tails: Vec<DMat3>, angle: f64, least_trace: f64 },
}

impl ArmInitialGuessProvider {
    /// The provider of `arm` over `map`. Errors when the map was built for another robot
    /// (model fingerprint) or another arm (joint names, kinematics or limits).
    pub fn new(arm: Arm, map: ReachabilityMap) -> Result<ArmInitialGuessProvider, MapError> {
        let h = map.header();
        let wrap = |e: MapError| match map.path() {
            Some(p) => e.in_file(p),
            None => e,
        };
        let wrong = |message: String| wrap(MapError::WrongArm { arm: arm.name().to_string(), message });
        let names: Vec<&str> = h.joints.iter().map(|j| j.name.as_str()).collect();
        let arm_names: Vec<&str> = arm.joints().iter().map(|j| j.name.as_str()).collect();
        if names != arm_names {
            return Err(wrong(format!("the map samples {names:?}, the arm's joints are {arm_names:?}")));
        }
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12);
        let aff = |a: &DAffine3| {
            let mut v = a.matrix3.to_cols_array().to_vec();
            v.extend(a.translation.to_array());
            v
        };
        for (m, a) in h.joints.iter().zip(arm.joints()) {
            let same = m.kind == a.kind
                && m.grid.lower == a.lower
                && m.grid.upper == a.upper
                && close(&aff(&m.pre), &aff(&a.pre))
                && close(&m.axis.to_array(), &a.axis.to_array());
            if !same {
                return Err(wrong(format!("joint '{}' has other kinematics or limits than in the map", a.name)));
            }
        }
        if !close(&aff(&h.tail), &aff(&arm.tail()))
            || !close(&h.centre.to_array(), &arm.completion().center_in_lower_arm().to_array())
        {
            return Err(wrong("the lower-arm link or the wrist centre differ from the map's".into()));
        }
        // Last: the same joints and kinematics, but another version of the chain (a limit or an
        // origin of a joint between the arm base and the hand changed in the URDF).
        if h.fingerprint != arm.model_fingerprint() {
            return Err(wrap(MapError::WrongRobot {
                map: h.fingerprint,
                model: arm.model_fingerprint(),
                map_robot: h.robot.clone(),
                model_robot: arm.robot_name().to_string(),
            }));
        }
        let kind = h.completion_kind().map_err(wrap)?;
        if kind != arm.completion().kind() {
            return Err(wrong(format!(
                "the map is a {} map, the arm's completion is {}",
                kind.name(),
                arm.completion().kind().name()
            )));
        }
        let solve = match arm.completion() {
            Completion::SphericalWrist(w) => {
                let (lo, hi) = arm.wrist_limits()[0];
                Solve::Wrist { hint: 0f64.clamp(lo, hi), limits: w.limits(*arm.wrist_limits()) }
            }
            Completion::PoseMap(_) => Solve::Pose {
                tails: map.kinematics().tail_rotations(),
                angle: DEFAULT_POSE_ANGLE,
                least_trace: 1.0 + 2.0 * DEFAULT_POSE_ANGLE.cos(),
            },
        };
        Ok(ArmInitialGuessProvider { arm, map, solve })
    }

    /// The arm's spherical wrist and its prepared limits, when that is the completion.
    #[inline]
    fn wrist(&self) -> Option<WristSolve<'_>> {
        match (self.arm.completion(), &self.solve) {
            (Completion::SphericalWrist(wrist), Solve::Wrist { hint, limits }) => {
                Some(WristSolve { wrist, hint: *hint, limits })
            }
            _ => None,
        }
    }

    /// The arm's pose map, when that is the completion.
    #[inline]
    fn pose_map(&self) -> Option<&PoseMap> {
        self.arm.completion().pose_map()
    }

    /// A pose map's query angle (rad): samples whose hand orientation is farther from the
    /// target's are not completed. `None` for a spherical-wrist arm.
    pub fn pose_angle(&self) -> Option<f64> {
        match self.solve {
            Solve::Pose { angle, .. } => Some(angle),
            Solve::Wrist { .. } => None,
        }
    }

    /// Sets a pose map's query angle (rad, above 0 and at most pi; default
    /// [`DEFAULT_POSE_ANGLE`]). Errors for another value, or for a spherical-wrist arm.
    pub fn set_pose_angle(&mut self, value: f64) -> Result<(), MapError> {
        let arm = self.arm.name().to_string();
        match &mut self.solve {
            Solve::Pose { angle, least_trace, .. } if value > 0.0 && value <= std::f64::consts::PI => {
                *angle = value;
                *least_trace = 1.0 + 2.0 * value.cos();
                Ok(())
            }
            Solve::Pose { .. } => Err(MapError::WrongArm {
                arm,
                message: format!("a pose map's angle is above 0 and at most pi rad, got {value}"),
            }),
            Solve::Wrist { .. } => {
                Err(MapError::WrongArm { arm, message: "a spherical-wrist arm's map has no pose angle".into() })
            }
        }
    }

    /// The arm.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The map.
    pub fn map(&self) -> &ReachabilityMap {
        &self.map
    }

    /// The number of joints of a state: sampled joints plus all wrist joints.
    pub fn state_len(&self) -> usize {
        self.arm.state_variables().len()
    }

    /// Step one of listing candidates lazily: the map samples whose wrist centre is within
    /// `radius` of the centre that `hand` (a pose of the hand link in the arm-base frame)
    /// demands, kept in `ws` with the hand pose. Returns their number: 0 means no candidate;
    /// more means candidates are possible (the wrist limits filter them in
    /// [`for_each_candidate`](Self::for_each_candidate)). Allocates nothing once `ws` has grown.
    /// Errors only for a damaged map block.
    ///
    /// For a pose map, `radius` bounds the distance of the sample's hand point to the target's;
    /// the samples within [`pose_angle`](Self::pose_angle) of the target's orientation are
    /// completed here (a local IK each, [`PoseMap::complete`]), and the number returned is that
    /// of the distinct converged states, which the next steps list.
    pub fn query(&self, hand: &DAffine3, radius: f64, ws: &mut ProviderWorkspace) -> Result<usize, MapError> {
        let centre = hand.transform_point3(self.arm.completion().center_in_hand());
        ws.states.clear();
        ws.linears.clear();
        ws.hand = None;
        self.map.query(centre, radius, &mut ws.query, &mut ws.hits)?;
        match (self.wrist(), self.pose_map(), &self.solve) {
            (Some(w), _, _) => {
                ws.hand = Some(w.wrist.prepare_hand(&hand.matrix3));
                Ok(ws.hits.len())
            }
            (None, Some(pm), Solve::Pose { tails, least_trace, .. }) => {
                self.complete_hits(pm, tails, *least_trace, hand, ws);
                Ok(ws.linears.len())
            }
            _ => Ok(0),
        }
    }

    /// A pose map's query after the map's: every hit within the angle completed toward `hand`,
    /// the distinct converged states kept in `ws` in hit order.
    fn complete_hits(
        &self,
        pm: &PoseMap,
        tails: &[DMat3],
        least_trace: f64,
        hand: &DAffine3,
        ws: &mut ProviderWorkspace,
    ) {
        let kin = self.map.kinematics();
        let heads = kin.tables().0;
        let tail_n = kin.tail_count();
        let n = self.arm.joints().len();
        ws.tried.clear();
        let cw = ws.complete.get_or_insert_with(|| pm.workspace());
        let (mut values, mut out) = ([0.0; MAX_STATE], [0.0; MAX_STATE]);
        let (mut last, mut m) = (u64::MAX, DMat3::ZERO);
        for hit in &ws.hits {
            let (h, t) = (hit.linear / tail_n, hit.linear % tail_n);
            // trace(R*^T H T) = <H^T R*, T> (Frobenius), H^T R* once per head.
            if h != last {
                m = heads[h as usize].matrix3.transpose() * hand.matrix3;
                last = h;
            }
            let r = &tails[t as usize];
            if m.x_axis.dot(r.x_axis) + m.y_axis.dot(r.y_axis) + m.z_axis.dot(r.z_axis) < least_trace {
                continue;
            }
            // A grid neighbour of a sample already completed (every joint within one step)
            // would converge next to it: one IK per neighbourhood.
            let mut idx = [0u32; MAX_ARM_JOINTS];
            kin.unpack(hit.linear, &mut idx);
            if ws.tried.iter().any(|a| a[..n].iter().zip(&idx[..n]).all(|(&x, &y)| x.abs_diff(y) <= 1)) {
                continue;
            }
            ws.tried.push(idx);
            kin.values_of(&idx, &mut values[..n]);
            if !pm.complete(&values[..n], hand, cw, &mut out[..n]) {
                continue;
            }
            let seen =
                ws.states.chunks_exact(n).any(|s| s.iter().zip(&out[..n]).all(|(a, b)| (a - b).abs() <= DUPLICATE_TOL));
            if !seen {
                ws.states.extend_from_slice(&out[..n]);
                ws.linears.push(hit.linear);
            }
        }
    }

    /// Step two: solves the wrist for each sample of the last [`query`](Self::query) in `ws`,
    /// both branches, and calls `f` with every full arm state whose wrist angles lie inside
    /// the joint limits (each angle taken modulo 2 pi into the range where possible), in
    /// [`Arm::state_variables`] order, until `f` breaks. At the wrist singularity the first
    /// wrist joint takes 0 (or the limit nearest to it). Returns the number of states `f` saw.
    /// Allocates nothing.
    ///
    /// For a pose map: the states its query completed, in the order of their samples.
    pub fn for_each_candidate(&self, ws: &ProviderWorkspace, mut f: impl FnMut(&[f64]) -> ControlFlow<()>) -> usize {
        let n = self.arm.joints().len();
        if self.pose_map().is_some() {
            let mut seen = 0;
            for s in ws.states.chunks_exact(n) {
                seen += 1;
                if f(s).is_break() {
                    break;
                }
            }
            return seen;
        }
        let (Some(hand), Some(wrist)) = (&ws.hand, self.wrist()) else { return 0 };
        let mut state = [0.0; MAX_STATE];
        let mut seen = 0;
        for hit in &ws.hits {
            let lower = self.map.kinematics().values_and_lower_arm_pose(hit.linear, &mut state[..n]);
            if self.solve_sample(wrist, &lower, hand, &mut state, &mut seen, &mut f).is_break() {
                break;
            }
        }
        seen
    }

    /// Solves the wrist of one sample (its joint values in `state`) and calls `f` with each
    /// state inside the limits, counting them in `seen`, until `f` breaks.
    #[inline]
    fn solve_sample(
        &self,
        w: WristSolve<'_>,
        lower: &DAffine3,
        hand: &PreparedHand,
        state: &mut [f64; MAX_STATE],
        seen: &mut usize,
        f: &mut impl FnMut(&[f64]) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let n = self.arm.joints().len();
        let width = self.state_len();
        let sols = w.wrist.solve_within(&lower.matrix3, hand, w.hint, w.limits);
        for t in sols.as_slice() {
            for (v, slot) in state[n..width].iter_mut().zip(self.arm.wrist_slots()) {
                *v = match *slot {
                    WristSlot::Held(x) => x,
                    WristSlot::Free(k) => t[k],
                };
            }
            *seen += 1;
            f(&state[..width])?;
        }
        ControlFlow::Continue(())
    }

    /// [`for_each_candidate`](Self::for_each_candidate) for the samples that `keep` accepts:
    /// `keep` sees each map sample before its wrist is solved ([`SampleView`]: its joint values
    /// and frames, lower-arm pose and wrist centre), and a sample it rejects gives no state and
    /// costs no wrist solve. A sample whose wrist fails the solver's first, cheap check
    /// ([`SphericalWrist::may_solve_within`]) has no state and is not shown. The states of the
    /// kept samples are the same, to the bit, and in the same order. Returns the number of states
    /// `f` saw.
    pub fn for_each_candidate_where(
        &self,
        ws: &ProviderWorkspace,
        mut keep: impl FnMut(&SampleView<'_>) -> bool,
        mut f: impl FnMut(&[f64]) -> ControlFlow<()>,
    ) -> usize {
        let n = self.arm.joints().len();
        let kinematics = self.map.kinematics();
        let mut state = [0.0; MAX_STATE];
        let mut frames = [DAffine3::IDENTITY; MAX_ARM_JOINTS];
        let mut seen = 0;
        if self.pose_map().is_some() {
            // The view of each completed state's sample.
            for (s, &linear) in ws.states.chunks_exact(n).zip(&ws.linears) {
                let lower = kinematics.values_frames_and_lower_arm_pose(linear, &mut state[..n], &mut frames);
                let view = SampleView {
                    values: &state[..n],
                    frames: &frames[..n],
                    lower: &lower,
                    centre: kinematics.centre(linear),
                    linear,
                };
                if keep(&view) {
                    seen += 1;
                    if f(s).is_break() {
                        break;
                    }
                }
            }
            return seen;
        }
        let Some(hand) = &ws.hand else { return 0 };
        let Some(w) = self.wrist() else { return 0 };
        for hit in &ws.hits {
            let lower = kinematics.values_frames_and_lower_arm_pose(hit.linear, &mut state[..n], &mut frames);
            // The wrist's cheap first check before `keep`, which may cost more.
            if !w.wrist.may_solve_within(&lower.matrix3, hand, w.limits) {
                continue;
            }
            let view = SampleView {
                values: &state[..n],
                frames: &frames[..n],
                lower: &lower,
                centre: kinematics.centre(hit.linear),
                linear: hit.linear,
            };
            if keep(&view) && self.solve_sample(w, &lower, hand, &mut state, &mut seen, &mut f).is_break() {
                break;
            }
        }
        seen
    }

    /// The candidates of one map sample (its linear index, as [`SampleView::linear`] gives it)
    /// for a pose of the hand link in the arm-base frame: the states that
    /// [`for_each_candidate`](Self::for_each_candidate) gives for this sample, the same to the
    /// bit and in the same order, until `f` breaks. Returns the number of states `f` saw; 0 for
    /// an index out of range.
    pub fn for_each_candidate_of_sample(
        &self,
        hand: &DAffine3,
        linear: u64,
        mut f: impl FnMut(&[f64]) -> ControlFlow<()>,
    ) -> usize {
        let kinematics = self.map.kinematics();
        if linear >= kinematics.num_samples() {
            return 0;
        }
        let n = self.arm.joints().len();
        let mut state = [0.0; MAX_STATE];
        let lower = kinematics.values_and_lower_arm_pose(linear, &mut state[..n]);
        if let Some(pm) = self.pose_map() {
            // A pose map's sample: its completion, with scratch space of its own.
            let mut out = [0.0; MAX_STATE];
            if !pm.complete(&state[..n], hand, &mut pm.workspace(), &mut out[..n]) {
                return 0;
            }
            let _ = f(&out[..n]);
            return 1;
        }
        let Some(w) = self.wrist() else { return 0 };
        let prepared = w.wrist.prepare_hand(&hand.matrix3);
        let mut seen = 0;
        let _ = self.solve_sample(w, &lower, &prepared, &mut state, &mut seen, &mut f);
        seen
    }

    /// The arm states for a pose of the hand link in the arm-base frame, all of them, written
    /// into `out` (cleared first): [`query`](Self::query) then
    /// [`for_each_candidate`](Self::for_each_candidate). Returns the number of states. An
    /// unreachable pose gives no states; errors only for a damaged map block.
    pub fn candidates(
        &self,
        hand: &DAffine3,
        radius: f64,
        ws: &mut ProviderWorkspace,
        out: &mut ArmStates,
    ) -> Result<usize, MapError> {
        out.reset(self.state_len());
        self.query(hand, radius, ws)?;
        Ok(self.for_each_candidate(ws, |s| {
            out.values.extend_from_slice(s);
            ControlFlow::Continue(())
        }))
    }

    /// The arm states for a pose of the grasp link in the arm-base frame: the hand pose is
    /// `grasp * (hand -> grasp)^-1`. Errors when the arm has no grasp link.
    pub fn candidates_for_grasp(
        &self,
        grasp: &DAffine3,
        radius: f64,
        ws: &mut ProviderWorkspace,
        out: &mut ArmStates,
    ) -> Result<usize, MapError> {
        let Some(offset) = self.arm.hand_to_grasp() else {
            return Err(MapError::WrongArm {
                arm: self.arm.name().to_string(),
                message: "the arm description names no grasp_link".into(),
            });
        };
        self.candidates(&(*grasp * offset.inverse()), radius, ws, out)
    }
}
