//! Per-thread reuse of the filters' large scratch buffers across calls.
//!
//! The streaming filters (keypoints, Canny, Harris) allocate a few megabytes of row rings and
//! octave bases per call. Fresh from the system, that memory is zero pages that fault in one
//! 4 KiB page at a time, and on a virtual machine a fault costs microseconds: at 512 x 512 the
//! keypoint detector spent about a fifth of its time faulting (1700 faults a call) whenever the
//! C library's allocator handed its buffers back to the system between calls, which depends on
//! what else the process allocated (glibc's adaptive `mmap` threshold).
//!
//! A [`Pooled`] buffer goes back to its thread's pool when it is dropped, and the next call on
//! that thread takes it again (the smallest pooled buffer that is large enough), already
//! resident; a request that no pooled buffer fits frees the (smaller) pooled ones, so that
//! buffers left from smaller work never add to the peak of larger work. Every buffer is handed
//! out zeroed, exactly as a fresh `vec![0; len]`, so no result
//! can depend on what a previous call left in it. A thread keeps at most [`POOL_BYTES`]; beyond
//! that the oldest buffers are freed. Buffers smaller than [`MIN_POOLED_BYTES`] are not pooled
//! (the allocator's heap serves those without faults).

use std::cell::RefCell;

/// The most a thread's pool keeps, over all element types (bytes).
pub(crate) const POOL_BYTES: usize = 32 << 20;
/// Buffers below this size (bytes) are allocated and freed normally.
pub(crate) const MIN_POOLED_BYTES: usize = 16 << 10;

/// A thread's pooled buffers of one element type, oldest first.
#[derive(Default)]
pub(crate) struct Shelf<T> {
    free: Vec<Vec<T>>,
}

/// Element types that have a pool (one shelf per type and thread).
pub(crate) trait Recycle: Copy + Default + 'static {
    /// Runs `f` on the thread's shelf of this type; `None` while the thread's storage is being
    /// destroyed.
    fn with_shelf<R>(f: impl FnOnce(&mut Shelf<Self>) -> R) -> Option<R>;
}

thread_local! {
    /// Bytes the current thread's shelves hold, over all types.
    static HELD: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

macro_rules! recycle {
    ($($t:ty => $shelf:ident),*) => {$(
        thread_local! {
            static $shelf: RefCell<Shelf<$t>> = RefCell::new(Shelf { free: Vec::new() });
        }
        impl Recycle for $t {
            fn with_shelf<R>(f: impl FnOnce(&mut Shelf<Self>) -> R) -> Option<R> {
                $shelf.try_with(|s| f(&mut s.borrow_mut())).ok()
            }
        }
    )*};
}
recycle!(f32 => SHELF_F32, i32 => SHELF_I32, u8 => SHELF_U8);

fn bytes<T>(capacity: usize) -> usize {
    capacity.saturating_mul(std::mem::size_of::<T>())
}

/// A zeroed vector of `len` values, from the thread's pool when it holds one large enough.
fn take<T: Recycle>(len: usize) -> Vec<T> {
    if bytes::<T>(len) >= MIN_POOLED_BYTES {
        let found = T::with_shelf(|s| {
            let best = s
                .free
                .iter()
                .enumerate()
                .filter(|(_, v)| v.capacity() >= len)
                .min_by_key(|(_, v)| v.capacity())
                .map(|(i, _)| i);
            if best.is_none() {
                // Every pooled buffer is smaller than this one: they are left from smaller work
                // (the filters ask for their largest buffers first), and kept they would only
                // add to this work's peak. They are freed.
                let freed: usize = s.free.drain(..).map(|v| bytes::<T>(v.capacity())).sum();
                HELD.with(|h| h.set(h.get() - freed));
            }
            Some(s.free.remove(best?))
        });
        if let Some(Some(mut v)) = found {
            HELD.with(|h| h.set(h.get() - bytes::<T>(v.capacity())));
            v.clear();
            v.resize(len, T::default());
            return v;
        }
    }
    vec![T::default(); len]
}

/// Puts `v` back on the thread's shelf (or frees it: small, larger than the pool, or the
/// thread is exiting), freeing the oldest buffers beyond [`POOL_BYTES`].
fn give<T: Recycle>(v: Vec<T>) {
    let size = bytes::<T>(v.capacity());
    if !(MIN_POOLED_BYTES..=POOL_BYTES).contains(&size) {
        return;
    }
    // During thread exit the pool may already be gone; the buffer is then freed.
    let _ = HELD.try_with(|held| {
        T::with_shelf(|s| {
            while held.get() + size > POOL_BYTES && !s.free.is_empty() {
                let old = s.free.remove(0);
                held.set(held.get() - bytes::<T>(old.capacity()));
            }
            if held.get() + size <= POOL_BYTES {
                held.set(held.get() + size);
                s.free.push(v);
            }
        });
    });
}

/// A zeroed buffer that returns to its thread's pool when dropped (see the module docs).
pub(crate) struct Pooled<T: Recycle> {
    v: Vec<T>,
}

impl<T: Recycle> Pooled<T> {
    /// `len` zeroed values.
    pub(crate) fn zeroed(len: usize) -> Self {
        Pooled { v: take(len) }
    }

    /// Clears the buffer and makes it `len` zeroed values (reusing its storage when it is
    /// large enough, else a pooled or new one).
    pub(crate) fn reset(&mut self, len: usize) {
        if self.v.capacity() >= len {
            self.v.clear();
            self.v.resize(len, T::default());
        } else {
            *self = Pooled::zeroed(len);
        }
    }
}

impl<T: Recycle> Drop for Pooled<T> {
    fn drop(&mut self) {
        give(std::mem::take(&mut self.v));
    }
}

impl<T: Recycle> std::ops::Deref for Pooled<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.v
    }
}

impl<T: Recycle> std::ops::DerefMut for Pooled<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn held() -> usize {
        HELD.with(|h| h.get())
    }

    /// Runs `f` on a new thread, whose pool starts empty.
    fn on_new_thread(f: impl FnOnce() + Send + 'static) {
        std::thread::spawn(f).join().unwrap();
    }

    #[test]
    fn buffers_come_back_zeroed_and_are_reused() {
        on_new_thread(|| {
            let n = 100_000;
            let mut a = Pooled::<f32>::zeroed(n);
            a.iter_mut().for_each(|x| *x = 7.0);
            let ptr = a.as_ptr();
            drop(a);
            assert_eq!(held(), bytes::<f32>(n));
            let b = Pooled::<f32>::zeroed(n - 10);
            assert_eq!(b.as_ptr(), ptr, "the pooled buffer is reused");
            assert!(b.iter().all(|&x| x == 0.0), "and handed out zeroed");
            assert_eq!(b.len(), n - 10);
            assert_eq!(held(), 0);
        });
    }

    #[test]
    fn small_buffers_are_not_pooled_and_the_pool_is_bounded() {
        on_new_thread(|| {
            drop(Pooled::<u8>::zeroed(MIN_POOLED_BYTES - 1));
            assert_eq!(held(), 0);
            // Five buffers of a fifth of the pool and one more: the oldest goes.
            let fifth = POOL_BYTES / 5;
            let bufs: Vec<_> = (0..6).map(|_| Pooled::<u8>::zeroed(fifth)).collect();
            let first = bufs[0].as_ptr();
            drop(bufs);
            assert!(held() <= POOL_BYTES);
            assert_eq!(held(), 5 * fifth);
            let shelf: Vec<*const u8> =
                u8::with_shelf(|s| s.free.iter().map(|v| v.as_ptr()).collect()).unwrap();
            assert!(!shelf.contains(&first), "the oldest buffer was freed");
            // A buffer larger than the whole pool is freed at once (and, larger than every
            // pooled buffer, its request freed those).
            drop(Pooled::<u8>::zeroed(POOL_BYTES + 1));
            assert_eq!(held(), 0);
        });
    }

    #[test]
    fn a_request_larger_than_every_pooled_buffer_frees_them() {
        on_new_thread(|| {
            let (a, b) = (
                Pooled::<f32>::zeroed(1 << 14),
                Pooled::<f32>::zeroed(1 << 15),
            );
            drop((a, b));
            assert_eq!(held(), bytes::<f32>((1 << 14) + (1 << 15)));
            let big = Pooled::<f32>::zeroed(1 << 16);
            assert_eq!(held(), 0, "the smaller buffers were freed");
            drop(big);
            // A smaller request is served by the larger buffer.
            let small = Pooled::<f32>::zeroed(1 << 14);
            assert_eq!(small.len(), 1 << 14);
            assert_eq!(held(), 0);
        });
    }

    #[test]
    fn the_smallest_large_enough_buffer_is_taken() {
        on_new_thread(|| {
            let big = Pooled::<i32>::zeroed(1 << 20);
            let small = Pooled::<i32>::zeroed(1 << 14);
            let (pb, ps) = (big.as_ptr(), small.as_ptr());
            drop(big);
            drop(small);
            assert_eq!(Pooled::<i32>::zeroed(1 << 13).as_ptr(), ps);
            assert_eq!(Pooled::<i32>::zeroed(1 << 15).as_ptr(), pb);
        });
    }
}
