//! A control step through the C ABI allocates nothing: the allocator below counts what this
//! thread allocates in the controller while every controller of the paper's experiment flies it
//! (the simulated plant, which no vehicle carries, may allocate: its foot-point search does).

use dqmr_ffi::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn control_steps_allocate_nothing() {
    let toml = CString::new(std::fs::read_to_string("../../scenarios/paper.toml").unwrap()).unwrap();
    for name in ["tracking", "pid", "regulation", "regulation-30", "recovery", "recovery-paper", "recovery-optimal", "se3", "se3-regulation"] {
        let name_c = CString::new(name).unwrap();
        let (mut c, mut sim) = (std::ptr::null_mut(), std::ptr::null_mut());
        let before = allocations();
        unsafe {
            assert_eq!(dqmr_controller_new(toml.as_ptr(), name_c.as_ptr(), &mut c), DqmrStatus::Ok);
            assert_eq!(dqmr_sim_new(toml.as_ptr(), &mut sim), DqmrStatus::Ok);
        }
        assert!(allocations() > before, "the allocator counts: building a controller allocates");
        let (mut x, mut cmd) = (DqmrState::default(), DqmrCommand::default());
        // Through the hold (9 to 16 s) and the catch-up after it: every branch of the recovery.
        let mut counted = 0;
        for _ in 0..12_000 {
            unsafe {
                assert_eq!(dqmr_sim_estimate(sim, &mut x), DqmrStatus::Ok);
                let before = allocations();
                assert_eq!(dqmr_controller_command(c, dqmr_sim_time(sim), &x, &mut cmd), DqmrStatus::Ok);
                counted += allocations() - before;
                assert_eq!(dqmr_sim_step(sim, cmd.rotor_speeds.as_ptr(), cmd.rotor_count), DqmrStatus::Ok);
            }
        }
        assert_eq!(counted, 0, "{name}: {counted} allocations in 12,000 control steps");
        unsafe {
            dqmr_sim_free(sim);
            dqmr_controller_free(c);
        }
    }
}
