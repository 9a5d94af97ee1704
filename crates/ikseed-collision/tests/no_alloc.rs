//! The queries allocate nothing once the workspace exists: counted by a global allocator that
//! this test binary installs.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwards the caller's layout to the system allocator unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with this layout (see `alloc`).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn queries_do_not_allocate() {
    let c = checker(true);
    let m = model();
    let folded = config_deg(&[("r_shoulder_p_joint", -30.0), ("r_shoulder_y_joint", 90.0), ("r_elbow_joint", -110.0)]);
    let states = [m.zero_configuration(), reset_pose(), folded];
    let arm = c.restricted_to_variables(&[m.variable_id("r_elbow_joint").unwrap()]);
    let mut ws = c.workspace();
    // One warm-up round, then none may allocate.
    for q in &states {
        c.in_collision(q, &mut ws).unwrap();
        c.colliding_pairs(q, &mut ws).unwrap();
        c.min_distance(q, &mut ws).unwrap();
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut hits = 0;
    for _ in 0..10 {
        for q in &states {
            hits += usize::from(c.in_collision(q, &mut ws).unwrap());
            hits += c.colliding_pairs(q, &mut ws).unwrap().len();
            hits += usize::from(c.min_distance(q, &mut ws).unwrap().unwrap().distance == 0.0);
            hits += usize::from(arm.in_collision(q, &mut ws).unwrap());
        }
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(after - before, 0, "{} allocations in the queries", after - before);
    assert!(hits > 0, "the folded arm collides");
}
