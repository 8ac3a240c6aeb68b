//! A counting global allocator for the no-allocation tests of the services'
//! steady-state steps.
//!
//! A test binary installs it (`#[global_allocator] static A:
//! CountingAlloc = CountingAlloc;`) and wraps the code under test in
//! [`count_allocations`]; only the calling thread's allocations inside the
//! closure are counted (allocations and reallocations; frees are not).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

/// The system allocator, counting the calls of threads inside
/// [`count_allocations`].
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAlloc;

fn tick() {
    // `try_with`: the thread-local may be gone while the thread exits.
    if ON.try_with(Cell::get).unwrap_or(false) {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: forwards every call to the system allocator; only counts them.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        tick();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        tick();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        tick();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns its result with the number of heap allocations
/// (and reallocations) this thread made meanwhile. Counts only when the
/// test binary installed [`CountingAlloc`] as its global allocator; a test
/// checks that with [`counter_works`].
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    COUNT.with(|c| c.set(0));
    ON.with(|c| c.set(true));
    let r = f();
    ON.with(|c| c.set(false));
    (r, COUNT.with(|c| c.replace(0)))
}

/// True when [`count_allocations`] sees an allocation: [`CountingAlloc`] is
/// installed, so that a count of 0 means something.
pub fn counter_works() -> bool {
    let (v, n) = count_allocations(|| std::hint::black_box(vec![1u8; 3]));
    drop(v);
    n == 1
}
