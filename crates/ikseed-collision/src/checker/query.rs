//! The queries of a checker for a robot configuration: placing the shapes, in collision?, all
//! colliding pairs, the colliding self pairs (for the matrix generator), the minimum distance, and
//! the placed shapes after a query.

use glam::{DAffine3, DVec3};
use ikseed_kinematics::LinkId;

use crate::error::CollisionError;
use crate::narrow;
use crate::shape::CollisionShape;

use super::{Body, BodyPair, CollisionChecker, CollisionWorkspace, ObjectId, Proximity};

impl CollisionChecker {
    /// FK and bounding-sphere placement for `q`; the shape poses follow on demand (or all of them
    /// now with `all_poses`). An error for a wrong length or a non-finite value.
    fn place(&self, q: &[f64], ws: &mut CollisionWorkspace, all_poses: bool) -> Result<(), CollisionError> {
        assert_eq!(ws.id, self.shared.id, "CollisionWorkspace made by another checker");
        self.model.check_len(q)?;
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(CollisionError::Invalid(format!(
                "variable '{}' is {} (every value must be finite)",
                self.model.variables()[i].name,
                q[i]
            )));
        }
        // Only the links below a variable that changed since the last check are moved (a search
        // over one arm recomputes that arm); the poses are those of a full FK, to the bit.
        self.model.fk_all_update(q, &mut ws.fk);
        ws.generation = ws.generation.wrapping_add(1).max(1);
        let s = &self.shared;
        for b in ws.cluster.iter_mut() {
            *b = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        }
        for i in 0..s.robot.len() {
            let link = ws.fk.link(s.robot_link[i]);
            let c = link.transform_point3(s.robot[i].center);
            ws.centre[i] = c;
            let r = s.robot[i].bound;
            let b = &mut ws.cluster[s.shape_cluster[i] as usize];
            *b = (b.0.min(c - r), b.1.max(c + r));
        }
        if all_poses {
            for i in 0..s.robot.len() {
                ws.pose_of(s, i);
            }
        }
        Ok(())
    }

    /// True when the robot in configuration `q` collides with itself or the environment (or
    /// comes closer than the margin). Stops at the first colliding pair. Allocates nothing.
    ///
    /// Errors: `q` has the wrong length or a non-finite value.
    ///
    /// # Panics
    /// If `ws` was made by a checker with other shapes.
    pub fn in_collision(&self, q: &[f64], ws: &mut CollisionWorkspace) -> Result<bool, CollisionError> {
        self.place(q, ws, false)?;
        Ok(self.scan(ws, true))
    }

    /// Every colliding pair for configuration `q` (each link pair or link-object pair once):
    /// self pairs first, in [`Self::checked_link_pairs`] order, then environment pairs by link.
    /// Allocates nothing (the slice lives in the workspace).
    ///
    /// Errors: `q` has the wrong length or a non-finite value.
    ///
    /// # Panics
    /// If `ws` was made by a checker with other shapes.
    pub fn colliding_pairs<'w>(
        &self,
        q: &[f64],
        ws: &'w mut CollisionWorkspace,
    ) -> Result<&'w [BodyPair], CollisionError> {
        self.place(q, ws, false)?;
        self.scan(ws, false);
        Ok(&ws.hits)
    }

    /// The indices into [`Self::checked_link_pairs`] of the colliding self pairs, for `q` (used
    /// by the matrix generator).
    pub(crate) fn colliding_link_pair_indices(
        &self,
        q: &[f64],
        ws: &mut CollisionWorkspace,
        out: &mut Vec<u32>,
    ) -> Result<(), CollisionError> {
        self.place(q, ws, false)?;
        out.clear();
        self.scan_self(ws, |lp| {
            out.push(lp);
            false
        });
        Ok(())
    }

    /// Visits the colliding self pairs, once per link pair, until `hit` returns `true` (then
    /// returns `true`).
    #[inline]
    fn scan_self(&self, ws: &mut CollisionWorkspace, mut hit: impl FnMut(u32) -> bool) -> bool {
        let s = &self.shared;
        let m = self.options.margin;
        let mut last = u32::MAX;
        for block in self.blocks.iter() {
            if block.ca != block.cb {
                let ((lo1, hi1), (lo2, hi2)) = (ws.cluster[block.ca as usize], ws.cluster[block.cb as usize]);
                // The clusters' boxes (of their shapes' bounding spheres) are apart on some axis.
                if (lo1 - hi2).max_element() > m || (lo2 - hi1).max_element() > m {
                    continue;
                }
            }
            for p in &self.pairs[block.start as usize..block.end as usize] {
                if p.link_pair == last {
                    continue;
                }
                let (a, b) = (p.a as usize, p.b as usize);
                if ws.centre[a].distance_squared(ws.centre[b]) > p.reach2 {
                    continue;
                }
                let (sa, sb) = (&s.robot[a], &s.robot[b]);
                let (pa, pb) = (ws.pose_of(s, a), ws.pose_of(s, b));
                if narrow::box_sphere_bound(sa, &pa, ws.centre[b], sb.bound) > m
                    || narrow::box_sphere_bound(sb, &pb, ws.centre[a], sa.bound) > m
                {
                    continue;
                }
                if narrow::intersects(sa, &pa, sb, &pb, m) {
                    if hit(p.link_pair) {
                        return true;
                    }
                    last = p.link_pair;
                }
            }
        }
        false
    }

    /// The shared pass of `in_collision` (`first_only`) and `colliding_pairs`.
    fn scan(&self, ws: &mut CollisionWorkspace, first_only: bool) -> bool {
        let s = &self.shared;
        let m = self.options.margin;
        let mut hits = std::mem::take(&mut ws.hits);
        hits.clear();
        let link_pairs = &self.link_pairs;
        let found = self.scan_self(ws, |lp| {
            if first_only {
                return true;
            }
            let (la, lb) = link_pairs[lp as usize];
            hits.push(BodyPair { first: Body::Link(la), second: Body::Link(lb) });
            false
        });
        if found {
            ws.hits = hits;
            return true;
        }
        let n_env = s.env.len();
        if n_env > 0 {
            let CollisionWorkspace { fk, centre, stack, .. } = &mut *ws;
            let mut link_start = 0;
            for i in 0..s.robot.len() {
                if i == 0 || s.robot_link[i] != s.robot_link[i - 1] {
                    link_start = hits.len();
                }
                if !self.env_active[i] {
                    continue;
                }
                let sh = &s.robot[i];
                let link = s.robot_link[i];
                let ci = centre[i];
                let mut pose: Option<DAffine3> = None;
                let found = s.bvh.query_sphere(ci, sh.bound + m, stack, |o| {
                    if self.env_allowed[i * n_env + o] {
                        return false;
                    }
                    let other = &s.env[o];
                    let pi = *pose.get_or_insert_with(|| *fk.link(link) * sh.local);
                    if !narrow::may_touch(sh, &pi, ci, other, &s.env_pose[o], other.center, m) {
                        return false;
                    }
                    let pair = BodyPair { first: Body::Link(link), second: Body::Object(ObjectId(o as u32)) };
                    if !first_only && hits[link_start..].contains(&pair) {
                        return false;
                    }
                    if narrow::intersects(sh, &pi, other, &s.env_pose[o], m) {
                        if first_only {
                            return true;
                        }
                        hits.push(pair);
                    }
                    false
                });
                if found {
                    ws.hits = hits;
                    return true;
                }
            }
        }
        let any = !hits.is_empty();
        ws.hits = hits;
        any
    }

    /// The minimum distance between any checked pair in configuration `q`, with the pair and its
    /// closest points; `None` when the checker has no pair to check. A pair that touches or
    /// overlaps gives distance 0. The margin does not apply. Allocates nothing.
    ///
    /// Errors: `q` has the wrong length or a non-finite value.
    ///
    /// # Panics
    /// If `ws` was made by a checker with other shapes.
    pub fn min_distance(&self, q: &[f64], ws: &mut CollisionWorkspace) -> Result<Option<Proximity>, CollisionError> {
        self.place(q, ws, true)?;
        let s = &self.shared;
        let n_env = s.env.len();
        let n_pairs = self.pairs.len();
        let CollisionWorkspace { pose, centre, candidates, .. } = ws;
        candidates.clear();
        // Pass 1: cheap lower bounds (bounding spheres; a sphere against an object's box), and
        // the few smallest of them.
        const FIRST: usize = 4;
        let mut first = [(f64::INFINITY, u32::MAX); FIRST];
        let mut push = |lb: f64, code: usize| {
            if lb < first[FIRST - 1].0 {
                let mut k = FIRST - 1;
                while k > 0 && first[k - 1].0 > lb {
                    first[k] = first[k - 1];
                    k -= 1;
                }
                first[k] = (lb, code as u32);
            }
            candidates.push((lb, code as u32));
        };
        for (k, p) in self.pairs.iter().enumerate() {
            let (a, b) = (p.a as usize, p.b as usize);
            push(centre[a].distance(centre[b]) - s.robot[a].bound - s.robot[b].bound, k);
        }
        for i in 0..s.robot.len() {
            if !self.env_active[i] {
                continue;
            }
            for o in 0..n_env {
                if !self.env_allowed[i * n_env + o] {
                    let lb = s.env_box[o].distance_squared(centre[i]).sqrt() - s.robot[i].bound;
                    push(lb, n_pairs + i * n_env + o);
                }
            }
        }
        if candidates.is_empty() {
            return Ok(None);
        }
        // The two shapes of a candidate, with their poses and bounding-sphere centres.
        let placed = |code: u32| {
            let code = code as usize;
            if code < n_pairs {
                let p = &self.pairs[code];
                let (a, b) = (p.a as usize, p.b as usize);
                (&s.robot[a], &pose[a], centre[a], &s.robot[b], &pose[b], centre[b])
            } else {
                let (i, o) = ((code - n_pairs) / n_env, (code - n_pairs) % n_env);
                (&s.robot[i], &pose[i], centre[i], &s.env[o], &s.env_pose[o], s.env[o].center)
            }
        };
        let mut best = f64::INFINITY;
        let mut best_pts = None;
        let mut best_code = first[0].1;
        // Pass 2: the oriented-box bound, then the exact distance (stopping once it exceeds the
        // best so far), only for candidates whose cheap bound beats the best: the few smallest
        // first, so that the best is small early.
        let n_first = first.iter().filter(|f| f.1 != u32::MAX).count();
        for (k, &(lb, code)) in first[..n_first].iter().chain(candidates.iter()).enumerate() {
            if best <= 0.0 {
                break;
            }
            if lb >= best || (k >= n_first && first[..n_first].iter().any(|f| f.1 == code)) {
                continue;
            }
            let (a, pa, ca, b, pb, cb) = placed(code);
            if best.is_finite() && narrow::lower_bound(a, pa, ca, b, pb, cb) >= best {
                continue;
            }
            if let Some((d, pts)) = narrow::distance(a, pa, b, pb, best)
                && d < best
            {
                best = d;
                best_pts = pts;
                best_code = code;
            }
        }
        if best_code == u32::MAX {
            // No pair had a finite bound (coordinates so large that the arithmetic overflows):
            // there is no closest pair to name.
            return Ok(None);
        }
        let pair = self.pair_of_code(best_code as usize);
        Ok(Some(Proximity { distance: best, pair, points: best_pts }))
    }

    fn pair_of_code(&self, code: usize) -> BodyPair {
        let s = &self.shared;
        let n_pairs = self.pairs.len();
        if code < n_pairs {
            let p = &self.pairs[code];
            let (la, lb) = self.link_pairs[p.link_pair as usize];
            BodyPair { first: Body::Link(la), second: Body::Link(lb) }
        } else {
            let n_env = s.env.len();
            let (i, o) = ((code - n_pairs) / n_env, (code - n_pairs) % n_env);
            BodyPair { first: Body::Link(s.robot_link[i]), second: Body::Object(ObjectId(o as u32)) }
        }
    }

    /// Every robot shape with its link and the pose of its origin (URDF `<origin>`) in the root
    /// frame after the last query made with `ws`: for drawing, debugging and cross-checks against
    /// other libraries.
    pub fn placed_shapes<'a>(
        &'a self,
        ws: &'a CollisionWorkspace,
    ) -> impl Iterator<Item = (LinkId, &'a CollisionShape, DAffine3)> + 'a {
        let s = &self.shared;
        (0..s.robot.len()).map(move |i| {
            let link = s.robot_link[i];
            (link, &s.robot[i], *ws.fk.link(link) * s.robot[i].origin())
        })
    }
}
