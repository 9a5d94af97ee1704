//! Forward kinematics of the whole tree into a caller-owned buffer, and of a single link.

use glam::DAffine3;

use crate::model::{LinkId, Model, Motion, node_local};

/// Caller-owned storage for the poses of every link (and of the model's internal nodes), filled
/// by [`Model::fk_all`]. Create one per thread with [`Model::fk_buffer`] and reuse it.
#[derive(Clone, Debug)]
pub struct FkBuffer {
    nodes: Vec<DAffine3>,
    link_node: Vec<u32>,
    fingerprint: u64,
    /// The configuration the poses are for (empty before the first FK), for
    /// [`Model::fk_all_update`], and its per-node scratch.
    q: Vec<f64>,
    dirty: Vec<bool>,
}

impl FkBuffer {
    /// The pose of a link in the root frame, as of the last [`Model::fk_all`].
    #[inline]
    pub fn link(&self, link: LinkId) -> &DAffine3 {
        &self.nodes[self.link_node[link.index()] as usize]
    }

    /// The poses of all links, in link order, as of the last [`Model::fk_all`].
    pub fn links(&self) -> impl ExactSizeIterator<Item = &DAffine3> + '_ {
        self.link_node.iter().map(|&n| &self.nodes[n as usize])
    }
}

impl Model {
    /// A buffer for [`Model::fk_all`], sized for this model.
    pub fn fk_buffer(&self) -> FkBuffer {
        FkBuffer {
            nodes: vec![DAffine3::IDENTITY; self.nodes.len()],
            link_node: self.link_node.clone(),
            fingerprint: self.fingerprint(),
            q: Vec::new(),
            dirty: vec![false; self.nodes.len()],
        }
    }

    /// The poses of all links in the root frame for configuration `q`, written into `buf`.
    /// Allocates nothing.
    ///
    /// # Panics
    /// If `q` does not have [`Model::num_variables`] entries or `buf` was made for another model.
    pub fn fk_all(&self, q: &[f64], buf: &mut FkBuffer) {
        assert_eq!(q.len(), self.num_variables(), "configuration length");
        assert_eq!(buf.fingerprint, self.fingerprint(), "FkBuffer made for another model");
        buf.nodes[0] = DAffine3::IDENTITY;
        for i in 1..self.nodes.len() {
            let node = &self.nodes[i];
            let parent = node.parent.expect("only the root has no parent") as usize;
            let local = node_local(node, q);
            buf.nodes[i] = buf.nodes[parent] * local;
        }
        buf.q.clear();
        buf.q.extend_from_slice(q);
    }

    /// [`Model::fk_all`] for a buffer that already holds the poses of an earlier configuration:
    /// only the links below a variable whose value changed (bit for bit) are recomputed, by the
    /// same expression, so the poses are the same to the bit as a full [`Model::fk_all`]. A
    /// search that moves one arm of a whole robot recomputes that arm only. Allocates nothing.
    ///
    /// ```
    /// use ikseed_kinematics::testing::seednoid;
    /// let model = seednoid();
    /// let mut q = model.mid_configuration();
    /// let (mut full, mut incremental) = (model.fk_buffer(), model.fk_buffer());
    /// model.fk_all_update(&q, &mut incremental); // the first call computes everything
    /// q[model.variable_id("r_elbow_joint")?.index()] = -0.7;
    /// model.fk_all_update(&q, &mut incremental);
    /// model.fk_all(&q, &mut full);
    /// let hand = model.link_id("r_hand_link")?;
    /// assert_eq!(full.link(hand), incremental.link(hand));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Panics
    /// As [`Model::fk_all`].
    pub fn fk_all_update(&self, q: &[f64], buf: &mut FkBuffer) {
        assert_eq!(q.len(), self.num_variables(), "configuration length");
        assert_eq!(buf.fingerprint, self.fingerprint(), "FkBuffer made for another model");
        if buf.q.len() != q.len() {
            return self.fk_all(q, buf);
        }
        buf.dirty[0] = false;
        for i in 1..self.nodes.len() {
            let node = &self.nodes[i];
            let parent = node.parent.expect("only the root has no parent") as usize;
            let moved = match node.motion {
                Motion::Fixed => false,
                _ => {
                    let v = node.coord.var as usize;
                    q[v].to_bits() != buf.q[v].to_bits()
                }
            };
            let dirty = moved || buf.dirty[parent];
            buf.dirty[i] = dirty;
            if dirty {
                let local = node_local(node, q);
                buf.nodes[i] = buf.nodes[parent] * local;
            }
        }
        buf.q.copy_from_slice(q);
    }

    /// The pose of one link in the root frame: walks from the link up to the root, touching only
    /// the joints on that path. Allocates nothing. For repeated queries of one link prefer a
    /// [`Chain`](crate::Chain).
    ///
    /// # Panics
    /// If `q` does not have [`Model::num_variables`] entries.
    pub fn link_pose(&self, q: &[f64], link: LinkId) -> DAffine3 {
        assert_eq!(q.len(), self.num_variables(), "configuration length");
        let mut node = self.link_node[link.index()] as usize;
        let mut acc = DAffine3::IDENTITY;
        while let Some(parent) = self.nodes[node].parent {
            acc = node_local(&self.nodes[node], q) * acc;
            node = parent as usize;
        }
        acc
    }
}
