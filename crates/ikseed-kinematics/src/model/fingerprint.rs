//! The model's fingerprint: FNV-1a over its variables and kinematic nodes, stable across runs
//! and platforms.

use glam::DVec3;

use super::Model;
use super::nodes::Motion;

/// FNV-1a, 64 bit.
struct Fnv(u64);
impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn f64(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.bytes(&(s.len() as u64).to_le_bytes());
        self.bytes(s.as_bytes());
    }
}

pub(super) fn compute_fingerprint(model: &Model) -> u64 {
    let mut h = Fnv::new();
    h.str("ikseed-kinematics-model-v1");
    for v in &model.variables {
        h.str(&v.name);
        h.f64(v.lower);
        h.f64(v.upper);
    }
    for n in &model.nodes {
        h.bytes(&n.parent.map_or(u32::MAX, |p| p).to_le_bytes());
        for x in n.origin.to_cols_array() {
            h.f64(x);
        }
        let (tag, axis) = match n.motion {
            Motion::Fixed => (0u8, DVec3::ZERO),
            Motion::Rot(a) => (1, a.vector()),
            Motion::Trans(a) => (2, a.vector()),
        };
        h.bytes(&[tag]);
        h.f64(axis.x);
        h.f64(axis.y);
        h.f64(axis.z);
        h.bytes(&n.coord.var.to_le_bytes());
        h.f64(n.coord.scale);
        h.f64(n.coord.offset);
        match n.link {
            Some(l) => h.str(&model.links[l.index()].name),
            None => h.str(""),
        }
    }
    h.0
}
