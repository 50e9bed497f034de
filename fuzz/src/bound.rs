//! A global allocator that refuses any allocation that would take the live heap past
//! [`LIMIT`]: a reader that sizes a buffer from a number in its input, before checking it
//! against the input's length, fails here (Rust's allocation-error handler aborts, which AFL
//! records as a crash) instead of slipping through on a machine with memory to spare.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The live-heap bound: 256 MiB. AFL's inputs are at most 1 MiB, and every reader needs a small
/// multiple of its input; far more means a size was trusted before it was validated.
pub const LIMIT: usize = 256 << 20;

static LIVE: AtomicUsize = AtomicUsize::new(0);

/// The bounded allocator: the system allocator plus a live-byte count.
pub struct Bounded;

impl Bounded {
    fn admit(size: usize) -> bool {
        let before = LIVE.fetch_add(size, Ordering::Relaxed);
        if before.saturating_add(size) > LIMIT {
            LIVE.fetch_sub(size, Ordering::Relaxed);
            return false;
        }
        true
    }

    /// `alloc` if `layout` fits under the bound (null otherwise), the count kept right when the
    /// system allocator itself fails.
    fn admitted(layout: Layout, alloc: impl FnOnce() -> *mut u8) -> *mut u8 {
        if !Self::admit(layout.size()) {
            return std::ptr::null_mut();
        }
        let p = alloc();
        if p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        }
        p
    }
}

// SAFETY: every call is forwarded to `System` with the same layout; the count only decides whether
// to forward, and a refusal returns null, which the `GlobalAlloc` contract allows.
unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::admitted(layout, || unsafe { System.alloc(layout) })
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::admitted(layout, || unsafe { System.alloc_zeroed(layout) })
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = layout.size();
        if new_size > old && !Self::admit(new_size - old) {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if p.is_null() {
            if new_size > old {
                LIVE.fetch_sub(new_size - old, Ordering::Relaxed);
            }
        } else if new_size < old {
            LIVE.fetch_sub(old - new_size, Ordering::Relaxed);
        }
        p
    }
}
