//! The collision checker: compiled robot and environment shapes, the pairs to check, and the
//! queries (in collision?, all colliding pairs, minimum distance) for a robot configuration.
//!
//! The checker is immutable and `Sync`; each thread owns a [`CollisionWorkspace`]. A query
//! computes the forward kinematics of every link into the workspace, places each shape's
//! bounding sphere, culls every pair whose spheres are apart (self pairs from a precomputed list,
//! environment objects through a static bounding-volume hierarchy), and runs the exact narrow
//! phase only on the pairs that remain. Nothing allocates after the workspace is made.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::{DAffine3, DVec3};
use ikseed_kinematics::{FkBuffer, LinkId, Model, VarId};

use crate::acm::{AllowedCollisionMatrix, adjacent_links};
use crate::bvh::{Aabb, Bvh};
use crate::env::Environment;
use crate::error::CollisionError;
use crate::mesh::MeshLoader;
use crate::narrow;
use crate::shape::{CollisionShape, compile_link_shapes};

/// The index of an environment object in a [`CollisionChecker`] (the order of the
/// [`Environment`] it was built with).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectId(pub(crate) u32);

impl ObjectId {
    /// The index as a `usize`.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A thing that can collide: a robot link or an environment object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Body {
    /// A link of the robot.
    Link(LinkId),
    /// An environment object.
    Object(ObjectId),
}

/// Two bodies that collide (or are closest). For a self pair both are links, the smaller id
/// first; for an environment pair `first` is the link and `second` the object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BodyPair {
    /// The first body.
    pub first: Body,
    /// The second body.
    pub second: Body,
}

/// The result of a minimum-distance query: the closest pair of bodies and how far apart they are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proximity {
    /// The distance in metres; 0 when the pair touches or overlaps.
    pub distance: f64,
    /// The closest pair.
    pub pair: BodyPair,
    /// The closest points on the first and the second body (root frame) when they are apart;
    /// `None` when they touch or overlap.
    pub points: Option<[DVec3; 2]>,
}

/// Options of a [`CollisionChecker`].
#[derive(Clone, Debug, PartialEq)]
pub struct CheckerOptions {
    /// Pairs closer than this (m) count as colliding in [`CollisionChecker::in_collision`] and
    /// [`CollisionChecker::colliding_pairs`] (a safety padding); 0 means touching or overlapping.
    /// Distances are reported unpadded.
    pub margin: f64,
}

impl Default for CheckerOptions {
    fn default() -> Self {
        CheckerOptions { margin: 0.0 }
    }
}

/// A pair of robot shapes to check, and the link pair it belongs to.
#[derive(Clone, Copy, Debug)]
struct ShapePair {
    a: u32,
    b: u32,
    link_pair: u32,
    /// The squared sum of the two bounding radii and the margin: the sphere test's threshold.
    reach2: f64,
}

/// What a checker and the checkers restricted from it share: the compiled shapes.
#[derive(Debug)]
struct Shared {
    id: u64,
    /// Robot shapes, grouped by link in link order.
    robot: Vec<CollisionShape>,
    /// The link of each robot shape.
    robot_link: Vec<LinkId>,
    /// Environment shapes (one per object), in the root frame.
    env: Vec<CollisionShape>,
    env_names: Vec<String>,
    /// Each environment shape's pose (its compiled core frame) in the root frame.
    env_pose: Vec<DAffine3>,
    /// Each environment shape's axis-aligned box in the root frame.
    env_box: Vec<Aabb>,
    bvh: Bvh,
    /// The cluster of each robot shape: kinematically close links grouped (see
    /// [`clusters_of_links`]), so that whole blocks of pairs are culled by one box test.
    shape_cluster: Vec<u16>,
    /// The number of clusters.
    clusters: usize,
}

/// A run of shape pairs whose shapes belong to clusters `ca` and `cb`.
#[derive(Clone, Copy, Debug)]
struct Block {
    ca: u16,
    cb: u16,
    start: u32,
    end: u32,
}

/// The most shapes a cluster takes when it merges a subtree.
const CLUSTER_SHAPES: usize = 6;

/// Groups the links with geometry into clusters of kinematically adjacent links: subtrees of the
/// link tree with at most [`CLUSTER_SHAPES`] shapes (a link with more is a cluster alone), cut
/// bottom-up. Returns the cluster of each link (`u16::MAX` for a link without shapes) and the
/// number of clusters.
fn clusters_of_links(model: &Model, shapes_per_link: &[usize]) -> (Vec<u16>, usize) {
    fn visit(model: &Model, l: LinkId, counts: &[usize], out: &mut [u16], next: &mut u16) -> (Vec<usize>, usize) {
        let groups: Vec<(Vec<usize>, usize)> =
            model.link(l).children.iter().map(|c| visit(model, *c, counts, out, next)).collect();
        let own = counts[l.index()];
        let mut pending: Vec<usize> = if own > 0 { vec![l.index()] } else { Vec::new() };
        let total = own + groups.iter().map(|g| g.1).sum::<usize>();
        if total <= CLUSTER_SHAPES {
            pending.extend(groups.into_iter().flat_map(|g| g.0));
            return (pending, total);
        }
        for (links, n) in groups {
            if n > 0 {
                for i in links {
                    out[i] = *next;
                }
                *next += 1;
            }
        }
        (pending, own)
    }
    let mut out = vec![u16::MAX; model.links().len()];
    let mut next = 0u16;
    let (rest, n) = visit(model, model.root(), shapes_per_link, &mut out, &mut next);
    if n > 0 {
        for i in rest {
            out[i] = next;
        }
        next += 1;
    }
    (out, next as usize)
}

/// The blocks of a pair list sorted by cluster pair.
fn make_blocks(pairs: &[ShapePair], shape_cluster: &[u16]) -> Vec<Block> {
    let key = |p: &ShapePair| {
        let (x, y) = (shape_cluster[p.a as usize], shape_cluster[p.b as usize]);
        (x.min(y), x.max(y))
    };
    let mut blocks: Vec<Block> = Vec::new();
    for (i, p) in pairs.iter().enumerate() {
        let (ca, cb) = key(p);
        match blocks.last_mut() {
            Some(b) if (b.ca, b.cb) == (ca, cb) => b.end = i as u32 + 1,
            _ => blocks.push(Block { ca, cb, start: i as u32, end: i as u32 + 1 }),
        }
    }
    blocks
}

/// Checks a robot against itself and its environment. Immutable and `Sync`: share one between
/// threads and give each thread a [`CollisionWorkspace`] from [`CollisionChecker::workspace`].
///
/// Which pairs are checked: every pair of links that both have geometry, except adjacent links
/// ([`adjacent_links`]) and pairs the [`AllowedCollisionMatrix`] allows; and every link with
/// geometry against every environment object, except pairs the matrix allows. Environment objects
/// are not checked against each other.
#[derive(Clone, Debug)]
pub struct CollisionChecker {
    model: Arc<Model>,
    shared: Arc<Shared>,
    link_pairs: Arc<Vec<(LinkId, LinkId)>>,
    pairs: Arc<Vec<ShapePair>>,
    /// `pairs` in runs of one cluster pair.
    blocks: Arc<Vec<Block>>,
    /// For each robot shape, whether it is checked against the environment at all.
    env_active: Arc<Vec<bool>>,
    /// `robot shape * num objects + object`: true when that pair is allowed (skipped).
    env_allowed: Arc<Vec<bool>>,
    options: CheckerOptions,
}

/// Builds a [`CollisionChecker`]; see [`CollisionChecker::builder`].
#[derive(Debug)]
pub struct CheckerBuilder {
    model: Arc<Model>,
    loader: MeshLoader,
    acm: AllowedCollisionMatrix,
    env: Environment,
    options: CheckerOptions,
}

impl CheckerBuilder {
    /// The mesh loader (search paths, `ROS_PACKAGE_PATH`); by default [`MeshLoader::new`].
    pub fn mesh_loader(mut self, loader: MeshLoader) -> Self {
        self.loader = loader;
        self
    }

    /// The allowed-collision matrix (adjacent links are excluded in any case).
    pub fn allowed(mut self, acm: AllowedCollisionMatrix) -> Self {
        self.acm = acm;
        self
    }

    /// The environment objects.
    pub fn environment(mut self, env: Environment) -> Self {
        self.env = env;
        self
    }

    /// The safety margin (see [`CheckerOptions::margin`]).
    pub fn margin(mut self, margin: f64) -> Self {
        self.options.margin = margin;
        self
    }

    /// All options at once.
    pub fn options(mut self, options: CheckerOptions) -> Self {
        self.options = options;
        self
    }

    /// Compiles the shapes (reading and hulling meshes) and the pair lists.
    pub fn build(self) -> Result<CollisionChecker, CollisionError> {
        let mut loader = self.loader;
        CollisionChecker::build(self.model, &mut loader, &self.acm, &self.env, self.options)
    }

    /// Like [`Self::build`], and gives the mesh loader back (with its hull cache) for reuse.
    pub fn build_keeping_loader(self) -> Result<(CollisionChecker, MeshLoader), CollisionError> {
        let mut loader = self.loader;
        let checker = CollisionChecker::build(self.model, &mut loader, &self.acm, &self.env, self.options)?;
        Ok((checker, loader))
    }
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

impl CollisionChecker {
    /// Starts building a checker for `model` (an `Arc<Model>` or a `Model`).
    pub fn builder(model: impl Into<Arc<Model>>) -> CheckerBuilder {
        CheckerBuilder {
            model: model.into(),
            loader: MeshLoader::new(),
            acm: AllowedCollisionMatrix::new(),
            env: Environment::new(),
            options: CheckerOptions::default(),
        }
    }

    /// Builds a checker: compiles the robot's `<collision>` shapes and the environment objects,
    /// resolves the matrix's names, and lists the pairs to check.
    pub fn build(
        model: Arc<Model>,
        loader: &mut MeshLoader,
        acm: &AllowedCollisionMatrix,
        env: &Environment,
        options: CheckerOptions,
    ) -> Result<CollisionChecker, CollisionError> {
        if !(options.margin.is_finite() && options.margin >= 0.0) {
            return Err(CollisionError::Invalid(format!(
                "the margin must be finite and not negative, not {}",
                options.margin
            )));
        }
        let ids = crate::link_ids(&model);
        let base_dir = model.source().and_then(|p| p.parent()).map(|p| p.to_path_buf());
        let mut robot = Vec::new();
        let mut robot_link = Vec::new();
        for (i, link) in model.links().iter().enumerate() {
            let owner = format!("link '{}'", link.name);
            let shapes = compile_link_shapes(&owner, &link.collisions, loader, base_dir.as_deref())?;
            robot_link.extend(std::iter::repeat_n(ids[i], shapes.len()));
            robot.extend(shapes);
        }
        // Environment.
        let mut env_shapes = Vec::new();
        let mut env_names: Vec<String> = Vec::new();
        for (i, o) in env.objects().iter().enumerate() {
            if o.name.is_empty() {
                return Err(CollisionError::Invalid(format!("environment object {i} has an empty name")));
            }
            if env_names.contains(&o.name) || model.link_id(&o.name).is_ok() {
                return Err(CollisionError::DuplicateObject(o.name.clone()));
            }
            let owner = format!("object '{}'", o.name);
            env_shapes.push(CollisionShape::compile(&owner, 0, &o.geometry, o.pose, loader, env.base_dir())?);
            env_names.push(o.name.clone());
        }
        let env_pose: Vec<DAffine3> = env_shapes.iter().map(|s| s.local).collect();
        let boxes: Vec<Aabb> = env_shapes.iter().map(world_aabb).collect();
        let mut per_link = vec![0usize; model.links().len()];
        for l in &robot_link {
            per_link[l.index()] += 1;
        }
        let (link_cluster, n_clusters) = clusters_of_links(&model, &per_link);
        let shape_cluster: Vec<u16> = robot_link.iter().map(|l| link_cluster[l.index()]).collect();
        let shared = Arc::new(Shared {
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            robot,
            robot_link,
            env: env_shapes,
            env_names,
            env_pose,
            bvh: Bvh::build(&boxes),
            env_box: boxes,
            shape_cluster,
            clusters: n_clusters,
        });
        Self::with_matrix(model, shared, acm, true, options)
    }

    /// The pair lists for compiled shapes and a matrix; `with_env` false checks no environment
    /// pair.
    fn with_matrix(
        model: Arc<Model>,
        shared: Arc<Shared>,
        acm: &AllowedCollisionMatrix,
        with_env: bool,
        options: CheckerOptions,
    ) -> Result<CollisionChecker, CollisionError> {
        let s = &*shared;
        // Every name the matrix uses must exist.
        let known = |n: &str| model.link_id(n).is_ok() || s.env_names.iter().any(|e| e == n);
        for (a, b, _) in acm.entries() {
            for n in [a, b] {
                if !known(n) {
                    return Err(CollisionError::UnknownName(n.to_string()));
                }
            }
        }
        if let Some(n) = acm.allowed_all().find(|n| !known(n)) {
            return Err(CollisionError::UnknownName(n.to_string()));
        }
        let ids = crate::link_ids(&model);
        let range = |l: LinkId| s.robot_link.partition_point(|x| *x < l)..s.robot_link.partition_point(|x| *x <= l);
        // Self pairs.
        let adjacent = adjacent_links(&model);
        let mut link_pairs = Vec::new();
        for a in 0..ids.len() {
            for b in a + 1..ids.len() {
                let (la, lb) = (ids[a], ids[b]);
                if range(la).is_empty() || range(lb).is_empty() {
                    continue;
                }
                if adjacent.binary_search(&(la, lb)).is_ok()
                    || acm.is_allowed(&model.link(la).name, &model.link(lb).name)
                {
                    continue;
                }
                link_pairs.push((la, lb));
            }
        }
        // Link pairs in runs of one cluster pair (then by link), so that a block is culled at once.
        let cluster_key = |(la, lb): &(LinkId, LinkId)| {
            let (x, y) = (s.shape_cluster[range(*la).start], s.shape_cluster[range(*lb).start]);
            (x.min(y), x.max(y))
        };
        link_pairs.sort_by_key(|lp| (cluster_key(lp), *lp));
        let mut pairs = Vec::new();
        for (lp, &(la, lb)) in link_pairs.iter().enumerate() {
            let lp = lp as u32;
            let (ra, rb) = (range(la), range(lb));
            {
                for sa in ra {
                    for sb in rb.clone() {
                        let reach = s.robot[sa].bound + s.robot[sb].bound + options.margin;
                        pairs.push(ShapePair { a: sa as u32, b: sb as u32, link_pair: lp, reach2: reach * reach });
                    }
                }
            }
        }
        // Environment pairs.
        let n_env = s.env.len();
        let mut env_allowed = vec![false; s.robot.len() * n_env];
        for (i, link) in s.robot_link.iter().enumerate() {
            for (o, name) in s.env_names.iter().enumerate() {
                env_allowed[i * n_env + o] = acm.is_allowed(&model.link(*link).name, name);
            }
        }
        let env_active =
            (0..s.robot.len()).map(|i| with_env && (0..n_env).any(|o| !env_allowed[i * n_env + o])).collect();
        let blocks = make_blocks(&pairs, &s.shape_cluster);
        Ok(CollisionChecker {
            model,
            link_pairs: Arc::new(link_pairs),
            pairs: Arc::new(pairs),
            blocks: Arc::new(blocks),
            shared,
            env_active: Arc::new(env_active),
            env_allowed: Arc::new(env_allowed),
            options,
        })
    }

    /// A checker of the same shapes that checks every non-adjacent self pair and no environment
    /// pair (the matrix generator's view).
    pub(crate) fn unrestricted(&self, options: CheckerOptions) -> CollisionChecker {
        Self::with_matrix(self.model.clone(), self.shared.clone(), &AllowedCollisionMatrix::new(), false, options)
            .expect("an empty matrix names nothing")
    }

    /// The robot model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The options.
    pub fn options(&self) -> &CheckerOptions {
        &self.options
    }

    /// A workspace for the queries of this checker (and of the checkers restricted from it).
    /// Make one per thread and reuse it.
    pub fn workspace(&self) -> CollisionWorkspace {
        let n = self.shared.robot.len();
        let candidates = self.pairs.len() + n * self.shared.env.len();
        CollisionWorkspace {
            id: self.shared.id,
            fk: self.model.fk_buffer(),
            pose: vec![DAffine3::IDENTITY; n],
            pose_generation: vec![0; n],
            cluster: vec![(DVec3::ZERO, DVec3::ZERO); self.shared.clusters],
            generation: 0,
            centre: vec![DVec3::ZERO; n],
            candidates: Vec::with_capacity(candidates),
            hits: Vec::with_capacity(self.link_pairs.len() + n * self.shared.env.len()),
            stack: vec![0; self.shared.bvh.stack_size().max(1)],
        }
    }

    /// The compiled shapes of a link, in `<collision>` order (empty for a link without geometry).
    pub fn link_shapes(&self, link: LinkId) -> &[CollisionShape] {
        let s = &self.shared;
        let start = s.robot_link.partition_point(|l| *l < link);
        let end = s.robot_link.partition_point(|l| *l <= link);
        &s.robot[start..end]
    }

    /// The number of environment objects.
    pub fn num_objects(&self) -> usize {
        self.shared.env.len()
    }

    /// The environment objects: their ids and names, in order.
    pub fn objects(&self) -> impl ExactSizeIterator<Item = (ObjectId, &str)> + '_ {
        self.shared.env_names.iter().enumerate().map(|(i, n)| (ObjectId(i as u32), n.as_str()))
    }

    /// An environment object by name.
    pub fn object_id(&self, name: &str) -> Option<ObjectId> {
        self.shared.env_names.iter().position(|n| n == name).map(|i| ObjectId(i as u32))
    }

    /// The compiled shape of an environment object (in the root frame).
    pub fn object_shape(&self, object: ObjectId) -> &CollisionShape {
        &self.shared.env[object.index()]
    }

    /// The name of a link or object.
    pub fn body_name(&self, body: Body) -> &str {
        match body {
            Body::Link(l) => &self.model.link(l).name,
            Body::Object(o) => &self.shared.env_names[o.index()],
        }
    }

    /// The link pairs this checker checks (smaller id first), in the order queries visit them.
    pub fn checked_link_pairs(&self) -> &[(LinkId, LinkId)] {
        &self.link_pairs
    }

    /// The number of shape pairs checked against each other within the robot.
    pub fn num_shape_pairs(&self) -> usize {
        self.pairs.len()
    }

    /// True when the link and the object are checked against each other.
    pub fn checks_object(&self, link: LinkId, object: ObjectId) -> bool {
        let s = &self.shared;
        let n_env = s.env.len();
        let range = self.link_shape_range(link);
        range.into_iter().any(|i| self.env_active[i] && !self.env_allowed[i * n_env + object.index()])
    }

    fn link_shape_range(&self, link: LinkId) -> std::ops::Range<usize> {
        let s = &self.shared;
        s.robot_link.partition_point(|l| *l < link)..s.robot_link.partition_point(|l| *l <= link)
    }

    /// A checker that only checks pairs in which at least one link is in `links`: for a motion
    /// that moves only those links, the other pairs cannot change. It shares this checker's
    /// shapes (and its workspaces).
    pub fn restricted_to(&self, links: &[LinkId]) -> CollisionChecker {
        let mut keep = vec![false; self.model.links().len()];
        for l in links {
            if let Some(k) = keep.get_mut(l.index()) {
                *k = true;
            }
        }
        let s = &self.shared;
        let pairs: Vec<ShapePair> = self
            .pairs
            .iter()
            .copied()
            .filter(|p| keep[s.robot_link[p.a as usize].index()] || keep[s.robot_link[p.b as usize].index()])
            .collect();
        let env_active = self.env_active.iter().enumerate().map(|(i, &a)| a && keep[s.robot_link[i].index()]).collect();
        CollisionChecker {
            model: self.model.clone(),
            shared: self.shared.clone(),
            link_pairs: self.link_pairs.clone(),
            blocks: Arc::new(make_blocks(&pairs, &s.shape_cluster)),
            pairs: Arc::new(pairs),
            env_active: Arc::new(env_active),
            env_allowed: self.env_allowed.clone(),
            options: self.options.clone(),
        }
    }

    /// A checker restricted to the links that `vars` move ([`moving_links`]).
    pub fn restricted_to_variables(&self, vars: &[VarId]) -> CollisionChecker {
        self.restricted_to(&moving_links(&self.model, vars))
    }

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

/// The axis-aligned box of an environment shape in the root frame.
fn world_aabb(s: &CollisionShape) -> Aabb {
    let (pose, shape) = s.to_parry();
    let aabb = shape.compute_aabb(&pose);
    Aabb { lo: aabb.mins, hi: aabb.maxs }
}

/// The links whose pose in the root frame changes when any of `vars` changes: the links below
/// any joint that owns one of the variables or mimics a joint that does. Sorted by id.
pub fn moving_links(model: &Model, vars: &[VarId]) -> Vec<LinkId> {
    let moves_joint = |j: &ikseed_kinematics::Joint| {
        let owner = match j.mimic {
            Some(m) => model.joint(m.source),
            None => j,
        };
        owner.variables.iter().any(|v| vars.contains(v))
    };
    let ids = crate::link_ids(model);
    let mut out: Vec<LinkId> = ids
        .iter()
        .copied()
        .filter(|&l| {
            let mut cur = Some(l);
            while let Some(c) = cur {
                let link = model.link(c);
                if let Some(j) = link.parent_joint
                    && moves_joint(model.joint(j))
                {
                    return true;
                }
                cur = link.parent;
            }
            false
        })
        .collect();
    out.sort();
    out
}

/// Per-thread scratch space of a [`CollisionChecker`]: link poses, shape poses and the
/// candidate lists of the queries. Made by [`CollisionChecker::workspace`].
#[derive(Clone, Debug)]
pub struct CollisionWorkspace {
    id: u64,
    fk: FkBuffer,
    /// Shape core poses, valid where `pose_generation` equals `generation`.
    pose: Vec<DAffine3>,
    pose_generation: Vec<u64>,
    /// Counts the queries, so that a pose computed for an older query is recomputed.
    generation: u64,
    centre: Vec<DVec3>,
    /// Each cluster's axis-aligned box (of its shapes' bounding spheres) for the current query.
    cluster: Vec<(DVec3, DVec3)>,
    candidates: Vec<(f64, u32)>,
    hits: Vec<BodyPair>,
    stack: Vec<u32>,
}

impl CollisionWorkspace {
    /// The core pose of robot shape `i` for the current query, computed on first use.
    #[inline]
    fn pose_of(&mut self, s: &Shared, i: usize) -> DAffine3 {
        if self.pose_generation[i] != self.generation {
            self.pose[i] = *self.fk.link(s.robot_link[i]) * s.robot[i].local;
            self.pose_generation[i] = self.generation;
        }
        self.pose[i]
    }

    /// The link poses of the last query (forward kinematics of every link).
    pub fn link_poses(&self) -> &FkBuffer {
        &self.fk
    }
}
