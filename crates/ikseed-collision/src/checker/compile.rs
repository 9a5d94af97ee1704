//! Building a checker: the [`CheckerBuilder`], compiling the robot's and the environment's
//! shapes, the clusters of kinematically close links, and the pair lists (self pairs in blocks of
//! one cluster pair, the environment pairs the matrix allows or not).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::DAffine3;
use ikseed_kinematics::{Geometry, LinkId, Model};

use crate::acm::{AllowedCollisionMatrix, adjacent_links};
use crate::bvh::{Aabb, Bvh};
use crate::env::Environment;
use crate::error::CollisionError;
use crate::mesh::MeshLoader;
use crate::shape::{CollisionShape, compile_link_shapes};

use super::{Block, CheckerOptions, CollisionChecker, ShapePair, Shared};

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
pub(super) fn make_blocks(pairs: &[ShapePair], shape_cluster: &[u16]) -> Vec<Block> {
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
        // Every mesh read and hulled at once, in parallel; the shapes then find them cached.
        let robot_meshes = model.links().iter().flat_map(|l| &l.collisions).map(|s| (&s.geometry, base_dir.as_deref()));
        let env_meshes = env.objects().iter().map(|o| (&o.geometry, env.base_dir()));
        loader.prefetch_hulls(robot_meshes.chain(env_meshes).filter_map(|(g, dir)| match g {
            Geometry::Mesh { filename, scale } => Some((filename.as_str(), *scale, dir)),
            _ => None,
        }));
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
    pub(super) fn with_matrix(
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
}

/// The axis-aligned box of an environment shape in the root frame.
fn world_aabb(s: &CollisionShape) -> Aabb {
    let (pose, shape) = s.to_parry();
    let aabb = shape.compute_aabb(&pose);
    Aabb { lo: aabb.mins, hi: aabb.maxs }
}
