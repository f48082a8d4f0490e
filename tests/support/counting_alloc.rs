//! A counting global allocator for the no-allocation tests: each test binary that includes
//! this (`#[path = "support/counting_alloc.rs"] mod counting_alloc;`) runs in its own process.
//! Only threads that called [`track_this_thread`] are counted, so the test harness's own
//! threads (output capture, timing) cannot make a test fail.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static TRACKED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    // `try_with`: the allocator also runs while thread-locals are torn down.
    if TRACKED.try_with(|t| t.get()).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Counts the allocations of the calling thread from now on.
pub fn track_this_thread() {
    TRACKED.with(|t| t.set(true));
}

/// Allocations (and reallocations) so far on the tracked threads.
pub fn allocations() -> usize {
    ALLOCATIONS.load(Ordering::SeqCst)
}
