//! Forward kinematics of the whole tree into a caller-owned buffer, and of a single link.

use glam::DAffine3;

use crate::model::{LinkId, Model, node_local};

/// Caller-owned storage for the poses of every link (and of the model's internal nodes), filled
/// by [`Model::fk_all`]. Create one per thread with [`Model::fk_buffer`] and reuse it.
#[derive(Clone, Debug)]
pub struct FkBuffer {
    nodes: Vec<DAffine3>,
    link_node: Vec<u32>,
    fingerprint: u64,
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
