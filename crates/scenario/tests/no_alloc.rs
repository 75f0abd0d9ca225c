//! Once warm, a step allocates nothing per robot or per squad (issue 5:
//! no allocation in the step). What is left is the text of the events it
//! logs and a robot's own buffers growing the first time it meets more
//! than it ever did (its first obstacle in range, say): a few, now and
//! then, however many robots there are.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use formica_core::simulation::Simulation;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_warm_step_allocates_nothing_per_robot_or_squad() {
    // Squads among obstacles, with sensing, gap finding, detours and the
    // safety layer: the bench's `squads` workload, small.
    let squads = 30;
    let text = format!(
        "seed = 2\n[sim]\nduration = 1000.0\nstop_on_catch = false\n[swarm]\nsquads = {squads}\nrobots = 10\nfield = [170.0, 170.0]\nobstacles = 60\ntarget_distance = 170.0\n"
    );
    let sc = formica_scenario::parse(&text, "t", "t").unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::new(sc.config);
        for _ in 0..1000 {
            sim.step();
        }
        sim.drain_events();
        let (steps, mut quiet, mut worst, mut total) = (400, 0, 0, 0);
        for _ in 0..steps {
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            formica_core::on_pool(|| sim.step());
            let n = ALLOCATIONS.load(Ordering::Relaxed) - before;
            if sim.drain_events().is_empty() {
                quiet += 1;
                worst = worst.max(n);
                total += n;
            }
        }
        assert!(quiet >= steps / 2, "only {quiet} steps without events");
        // One allocation a squad (or a robot) a step would be 30 (300)
        // in every step; the step allocated 105 times before its buffers
        // were kept. Half a squad's worth: a thread's buffers grow the
        // first time it is handed a bigger scan or crowd than it ever had,
        // and which thread gets which squad depends on the load: 3 or 4 on
        // a quiet machine, up to 9 beside other work (7 failed a CI run
        // when the bound was a quarter).
        assert!(
            worst < squads / 2,
            "a step without events allocated {worst} times"
        );
        assert!(
            total < quiet / 4,
            "{total} allocations in {quiet} steps without events"
        );
    });
}
