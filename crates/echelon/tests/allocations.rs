//! A steady flight step allocates nothing: every buffer a step needs lives from step to step.
//! A counting global allocator counts every allocation of the process (rayon's threads too)
//! over flight steps after a warm-up. Steps that log an event (a fault, a re-formation, a
//! plan) allocate its text and are left out: they are not steady.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use echelon::builtin::builtin;
use echelon::generate::bench_swarm;
use echelon::mission::Phase;
use echelon::scenario::DEFAULT_SUBSWARM;
use echelon::{Mission, Scenario};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Flies `scenario` with frames off into flight, `warm_up` flight steps more, then counts the
/// allocations of each of the next `steps` flight steps that logged no event. Returns the
/// steps counted and the allocations in them.
fn steady(scenario: Scenario, warm_up: u64, steps: u64) -> (u64, u64) {
    let mut mission = Mission::new(scenario).unwrap().without_frames();
    while mission.phase() == Phase::Gathering {
        assert!(mission.step(), "ended in gathering");
    }
    for _ in 0..warm_up {
        assert!(mission.step(), "ended in the warm-up");
    }
    let (mut counted, mut allocated) = (0, 0);
    let mut events = mission.events_logged();
    for _ in 0..steps {
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let going = mission.step();
        let after = ALLOCATIONS.load(Ordering::Relaxed);
        if mission.events_logged() == events {
            counted += 1;
            allocated += after - before;
        }
        events = mission.events_logged();
        if !going {
            break;
        }
    }
    (counted, allocated)
}

// One test: the count is the whole process's, and the harness allocates for a test that ends.
#[test]
fn a_steady_flight_step_allocates_nothing() {
    // Every worker of rayon's pool up first: each allocates as it starts, and a loaded machine
    // can delay that into the counted steps (once 4 allocations in 339 steps, from nothing the
    // step did).
    rayon::broadcast(|_| ());
    // The paper's swarm, frames off (the paper's complete graph, one thread).
    let scenario = builtin("field-6uav-3down").unwrap().unwrap();
    let (counted, allocated) = steady(scenario, 20, 400);
    assert!(counted > 300, "only {counted} steady steps");
    assert_eq!(
        allocated, 0,
        "field-6uav-3down: {allocated} allocations in {counted} steps"
    );

    // Five thousand members in subswarms among columns (the sparse graph, every thread, the
    // closest pair searched in parallel). Flown on
    // a worker of rayon's pool, as a sweep flies its missions: a thread outside the pool
    // hands each parallel stage in through rayon's injector queue, which takes a block from
    // the heap every 63 jobs.
    let scenario = bench_swarm(5000, DEFAULT_SUBSWARM).unwrap();
    let (counted, allocated) = rayon::scope(|_| steady(scenario, 5, 25));
    assert_eq!(counted, 25);
    assert_eq!(
        allocated, 0,
        "5,000 members: {allocated} allocations in {counted} steps"
    );
}
