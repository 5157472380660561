//! A counting global allocator: every process of the stack installs it and reports how
//! many allocations its steady-state loop made, so "the hot loop allocates nothing" is a
//! measured, tested fact rather than a promise. The cost is one relaxed atomic add per
//! allocation — and, in a loop that allocates nothing, nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Set on threads that are not a loop (the supervisor's record writer): their
    /// allocations are not counted. `const` and without a destructor, so reading it
    /// from the allocator never allocates and works until the thread is gone.
    static UNCOUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if !UNCOUNTED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

/// Stops counting the calling thread's allocations: for a helper thread that runs off
/// the loop (it formats and writes files) and whose allocations say nothing about it.
pub fn uncounted_thread() {
    UNCOUNTED.with(|u| u.set(true));
}

/// The system allocator, counting allocations and reallocations.
pub struct CountingAlloc;

// SAFETY: defers every call to `System`, only counting.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations so far in this process, on every thread but the [`uncounted_thread`]s (0
/// forever where `CountingAlloc` is not installed).
pub fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}
