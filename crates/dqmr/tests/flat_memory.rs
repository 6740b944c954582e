//! A metrics-only flight (`Keep::Metrics`) needs memory that does not grow with its duration:
//! the heap's peak during the paper's flight of 20 s and of 60 s (three times the control
//! steps), counted by a global allocator that tracks the live bytes. The same flights keeping
//! their log show that the counter sees the log grow (about 700 bytes a control step).
//! One test in this binary, so that no other test's allocations run beside it.

use dqmr::flight::{self, Keep};
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::sim::NativePlant;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

struct Counting;
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let live = LIVE.fetch_add(layout.size(), Relaxed) + layout.size();
        PEAK.fetch_max(live, Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            let live = LIVE.fetch_add(new_size - layout.size(), Relaxed) + new_size - layout.size();
            PEAK.fetch_max(live, Relaxed);
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The heap's peak above what was live before, over one flight of `kind` on the paper
/// scenario cut to `duration` seconds, keeping `keep`.
fn peak_of_flight(duration: f64, kind: ControllerKind, keep: Keep) -> usize {
    let text = std::fs::read_to_string("../../scenarios/paper.toml").unwrap().replacen("duration = 60.0", &format!("duration = {duration}"), 1);
    let s = Scenario::from_toml(&text).unwrap();
    let mut c = s.controller(kind).unwrap();
    let mut plant = NativePlant::new(s.vehicle(), s.spec().gravity, s.initial_state());
    let before = LIVE.load(Relaxed);
    PEAK.store(before, Relaxed);
    let result = flight::fly_keeping(&s, kind.name(), c.as_mut(), &mut plant, keep).unwrap();
    assert!(result.flight.outcome.is_ok());
    PEAK.load(Relaxed) - before
}

#[test]
fn a_metrics_only_flight_needs_the_same_memory_whatever_its_duration() {
    for kind in [ControllerKind::Tracking, ControllerKind::Recovery, ControllerKind::RecoveryOptimal] {
        let (short, long) = (peak_of_flight(20.0, kind, Keep::Metrics), peak_of_flight(60.0, kind, Keep::Metrics));
        // The paper's hold (t = 9–16 s) is in both; 40 s more of flight add 20,000 control steps.
        assert!(long <= short + 16 * 1024, "{}: {short} B at 20 s, {long} B at 60 s", kind.name());
        let (short_log, long_log) = (peak_of_flight(20.0, kind, Keep::Full), peak_of_flight(60.0, kind, Keep::Full));
        assert!(long_log > short_log + 20_000 * 500, "{}: the log's {short_log} B and {long_log} B", kind.name());
    }
}
