//! Disjoint mutable access for parallel passes: each parallel task owns a known index range
//! of an array, fixed at set-up, so the tasks never alias and the result does not depend on
//! the number of threads.

/// A raw pointer to an array that parallel tasks write in disjoint ranges.
#[derive(Clone, Copy)]
pub(crate) struct SharedMut<T> {
    ptr: *mut T,
    len: usize,
}

// SAFETY: a SharedMut is only used through `range`, whose callers guarantee that concurrent
// ranges are disjoint; T: Send makes moving the elements' ownership across threads sound.
unsafe impl<T: Send> Send for SharedMut<T> {}
// SAFETY: shared references only hand out disjoint ranges (see `range`), as for Send above.
unsafe impl<T: Send> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    /// Wraps a slice.
    pub(crate) fn new(s: &mut [T]) -> Self {
        SharedMut {
            ptr: s.as_mut_ptr(),
            len: s.len(),
        }
    }

    /// The sub-slice `start..end`.
    ///
    /// # Safety
    /// No two live results of `range` on the same array may overlap, and the wrapped slice
    /// must outlive them and not be accessed otherwise meanwhile.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn range(&self, start: usize, end: usize) -> &mut [T] {
        assert!(
            start <= end && end <= self.len,
            "range {start}..{end} out of 0..{}",
            self.len
        );
        // SAFETY: in bounds (checked above); disjointness is the caller's promise.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start), end - start) }
    }
}

/// Splits `0..n` items into chunks of about `target` items each: returns chunk boundaries
/// (length chunks + 1). Fixed at set-up; independent of the thread count.
pub(crate) fn chunk_bounds(n: usize, target: usize) -> Vec<usize> {
    let target = target.max(1);
    let mut b: Vec<usize> = (0..n).step_by(target).collect();
    b.push(n);
    if n == 0 {
        b = vec![0, 0];
    }
    b
}
