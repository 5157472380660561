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

/// [`trap`]: print where each counted allocation comes from.
static TRAP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

thread_local! {
    /// Inside the trap's own printing (which allocates).
    static IN_TRAP: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if !UNCOUNTED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        if TRAP.load(Ordering::Relaxed) && !IN_TRAP.with(Cell::get) {
            IN_TRAP.with(|t| t.set(true));
            let bt = std::backtrace::Backtrace::force_capture();
            eprintln!(
                "counted allocation on {:?}:\n{bt}",
                std::thread::current().name()
            );
            IN_TRAP.with(|t| t.set(false));
        }
    }
}

/// With `EDRM_ALLOC_TRAP=1` in the environment, from `trap(true)` to `trap(false)`
/// every counted allocation prints its backtrace to stderr: for finding what makes a
/// loop allocate (a debugging aid; off otherwise).
pub fn trap(on: bool) {
    let wanted = on && std::env::var_os("EDRM_ALLOC_TRAP").is_some_and(|v| v == "1");
    TRAP.store(wanted, Ordering::Relaxed);
}

/// Stops counting the calling thread's allocations: for a helper thread that runs off
/// the loop (it formats and writes files) and whose allocations say nothing about it.
pub fn uncounted_thread() {
    UNCOUNTED.with(|u| u.set(true));
}

/// The system allocator, counting allocations and reallocations. `alloc_zeroed` and
/// `realloc` are `GlobalAlloc`'s own defaults over these two (an allocation then a
/// zeroing or a copy): each counts once, as before; what they cost over `System`'s own
/// (a copy where it might grow in place) falls off the loop, which allocates nothing.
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
}

/// Allocations so far in this process, on every thread but the [`uncounted_thread`]s (0
/// forever where `CountingAlloc` is not installed).
pub fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}
