//! The C ABI: a thin layer over the safe Rust API.
//!
//! Conventions, followed by every `vq_*` function:
//!
//! * Every fallible function returns a [`vq_status`]; `VQ_STATUS_OK` (0) is success. Results are
//!   written through out-parameters, and only on success (on failure, handle out-parameters are
//!   set to NULL where the pointer itself is valid).
//! * On failure, [`vq_last_error_message`] returns a message describing the error; it is
//!   thread-local and stays valid until the next failing call on the same thread.
//! * No panic crosses the boundary: it is caught and reported as `VQ_STATUS_INTERNAL`.
//! * Null pointers, zero or overflowing sizes and NaN/inf values give an error status.
//! * Opaque handles are created by a `vq_*_new` function and released by the matching
//!   `vq_*_free`, which accepts NULL.
//! * Pointers returned by accessors borrow from the handle and stay valid until it is freed.
//! * No Rust enum receives a value from C: C allows any integer in an enum, and a Rust enum
//!   holding an undeclared value is undefined behaviour. Enumerations passed in (arguments and
//!   fields read by the library: `vq_channel_order`, `vq_thinning`, `vq_generator`,
//!   `vq_density_kind`) are
//!   `uint32_t` typedefs with `#define`d `VQ_*` values, checked on use (any other value gives
//!   `VQ_STATUS_INVALID_ARGUMENT` naming it); `vq_status_name` takes an `int`. `vq_status`
//!   stays a C enum because it only goes out (the return value of every function).
//! * Flags are C `bool` (`_Bool`) and Rust `bool`, which share one ABI. A C `bool` written by
//!   ordinary C (assignment, initialisation, conversion) is always 0 or 1, so the Rust `bool`
//!   is sound; only bytes forced into one (`memcpy`, type punning, uninitialised memory) could
//!   hold another value, and such a value is no valid `bool` to C compilers either (GCC and
//!   Clang also assume 0 or 1). So flags (`upsample`, `use_harris`, `l2_gradient`, `inverted`)
//!   stay `bool`.

#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]

pub mod centroidal;
pub mod constants;
pub mod image;
pub mod keypoints;
pub mod patterns;
pub mod points;
pub mod quality;
pub mod sites;
pub mod ssim;
pub mod study;
pub mod tessellation;

use crate::error::{Error, ErrorKind};
use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Status code returned by every fallible `vq_*` function.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum vq_status {
    /// Success.
    VQ_STATUS_OK = 0,
    /// A required pointer argument was NULL.
    VQ_STATUS_NULL_POINTER = 1,
    /// An argument is out of its documented range (zero sizes, bad parameters).
    VQ_STATUS_INVALID_ARGUMENT = 2,
    /// A coordinate or parameter is NaN or infinite.
    VQ_STATUS_NON_FINITE = 3,
    /// A site lies outside the domain rectangle.
    VQ_STATUS_OUTSIDE_DOMAIN = 4,
    /// A size computation overflows.
    VQ_STATUS_OVERFLOW = 5,
    /// An index (cell, site, bin) is out of range.
    VQ_STATUS_INDEX_OUT_OF_RANGE = 6,
    /// A caller-supplied output buffer is too small.
    VQ_STATUS_BUFFER_TOO_SMALL = 7,
    /// Reading or writing a file failed.
    VQ_STATUS_IO = 8,
    /// A file could not be decoded or exceeds the decoding limits.
    VQ_STATUS_DECODE = 9,
    /// Memory could not be allocated.
    VQ_STATUS_OUT_OF_MEMORY = 10,
    /// An internal error (a bug in the library, e.g. a caught panic).
    VQ_STATUS_INTERNAL = 11,
    /// The work exceeds a resource limit (`vq_set_limits`: pixels, estimated memory); the
    /// message names the limit and how to raise it.
    VQ_STATUS_LIMIT_EXCEEDED = 12,
}

impl From<ErrorKind> for vq_status {
    fn from(kind: ErrorKind) -> Self {
        match kind {
            ErrorKind::NullPointer => vq_status::VQ_STATUS_NULL_POINTER,
            ErrorKind::InvalidArgument => vq_status::VQ_STATUS_INVALID_ARGUMENT,
            ErrorKind::NonFinite => vq_status::VQ_STATUS_NON_FINITE,
            ErrorKind::OutsideDomain => vq_status::VQ_STATUS_OUTSIDE_DOMAIN,
            ErrorKind::Overflow => vq_status::VQ_STATUS_OVERFLOW,
            ErrorKind::IndexOutOfRange => vq_status::VQ_STATUS_INDEX_OUT_OF_RANGE,
            ErrorKind::BufferTooSmall => vq_status::VQ_STATUS_BUFFER_TOO_SMALL,
            ErrorKind::Io => vq_status::VQ_STATUS_IO,
            ErrorKind::Decode => vq_status::VQ_STATUS_DECODE,
            ErrorKind::OutOfMemory => vq_status::VQ_STATUS_OUT_OF_MEMORY,
            ErrorKind::Internal => vq_status::VQ_STATUS_INTERNAL,
            ErrorKind::LimitExceeded => vq_status::VQ_STATUS_LIMIT_EXCEEDED,
        }
    }
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    // Interior NULs cannot be represented in a C string; replace them.
    let msg = CString::new(message.replace('\0', "?")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = msg);
}

thread_local! {
    /// How many `guard` calls are running on this thread.
    static IN_GUARD: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// How many `guard` calls are running in the process (on any thread).
static ACTIVE_CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Installs, once, a panic hook that stays silent for panics the C boundary catches: those of
/// a thread inside a `vq_*` call, and those of rayon's worker threads while a `vq_*` call
/// runs (their panic is propagated to the call, which reports it through
/// `vq_last_error_message`). Every other panic goes to the hook that was installed before
/// (the host's, or the default one), so a host's own hook is kept, not clobbered; a hook the
/// host installs later replaces this one, as it would any.
fn install_quiet_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let inside = IN_GUARD.try_with(|c| c.get() > 0).unwrap_or(false)
                || (rayon::current_thread_index().is_some()
                    && ACTIVE_CALLS.load(std::sync::atomic::Ordering::Relaxed) > 0);
            if !inside {
                previous(info);
            }
        }));
    });
}

/// Runs `f` under `catch_unwind` with the quiet panic hook (see [`install_quiet_hook`]).
fn quiet_catch<T>(f: impl FnOnce() -> T) -> std::thread::Result<T> {
    install_quiet_hook();
    struct Depth;
    impl Drop for Depth {
        fn drop(&mut self) {
            IN_GUARD.with(|c| c.set(c.get() - 1));
            ACTIVE_CALLS.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
    IN_GUARD.with(|c| c.set(c.get() + 1));
    ACTIVE_CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let _depth = Depth;
    catch_unwind(AssertUnwindSafe(f))
}

/// Runs `f`, converting its error or panic into a status and the thread's last error message.
/// Every exported function that can fail goes through this. A caught panic prints nothing on
/// the host's stderr: its message goes to `vq_last_error_message`.
pub(crate) fn guard(f: impl FnOnce() -> Result<(), Error>) -> vq_status {
    match quiet_catch(f) {
        Ok(Ok(())) => vq_status::VQ_STATUS_OK,
        Ok(Err(e)) => {
            set_last_error(e.message());
            e.kind().into()
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            set_last_error(&format!("internal error (caught panic): {what}"));
            vq_status::VQ_STATUS_INTERNAL
        }
    }
}

/// The constructor protocol: sets `*out` to NULL first (when `out` is not NULL), fails on a NULL
/// `out`, and on success stores the new handle made by `make` in `*out`. Every `vq_*_new`-like
/// function goes through this, so that nothing half-built is ever returned.
pub(crate) unsafe fn guard_new<T>(
    out: *mut *mut T,
    make: impl FnOnce() -> Result<T, Error>,
) -> vq_status {
    if !out.is_null() {
        out.write(std::ptr::null_mut());
    }
    guard(|| {
        check_out(out, "out")?;
        let value = make()?;
        out.write(Box::into_raw(Box::new(value)));
        Ok(())
    })
}

/// Runs an infallible accessor, returning `fallback` if it panics (it never should).
pub(crate) fn guard_value<T>(fallback: T, f: impl FnOnce() -> T) -> T {
    quiet_catch(f).unwrap_or(fallback)
}

/// Error for a NULL argument named `name`.
pub(crate) fn null_error(name: &str) -> Error {
    Error::new(ErrorKind::NullPointer, format!("argument `{name}` is NULL"))
}

/// Borrows `*p`, or fails when `p` is NULL.
pub(crate) unsafe fn borrow<'a, T>(p: *const T, name: &str) -> Result<&'a T, Error> {
    if p.is_null() {
        Err(null_error(name))
    } else {
        Ok(&*p)
    }
}

/// Borrows a C array of `n` elements. A zero-length array may be NULL; a non-empty one may not,
/// and its byte size must fit in `isize`.
pub(crate) unsafe fn borrow_slice<'a, T>(
    p: *const T,
    n: usize,
    name: &str,
) -> Result<&'a [T], Error> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(null_error(name));
    }
    let bytes = n
        .checked_mul(std::mem::size_of::<T>().max(1))
        .filter(|&b| b <= isize::MAX as usize)
        .ok_or_else(|| {
            Error::overflow(format!("`{name}`: {n} elements overflow the address space"))
        })?;
    let _ = bytes;
    if !(p as usize).is_multiple_of(std::mem::align_of::<T>()) {
        return Err(Error::invalid(format!(
            "`{name}` is not aligned for its element type"
        )));
    }
    Ok(std::slice::from_raw_parts(p, n))
}

/// Borrows a mutable C array of `n` elements (same rules as [`borrow_slice`]).
pub(crate) unsafe fn borrow_slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    name: &str,
) -> Result<&'a mut [T], Error> {
    borrow_slice(p as *const T, n, name)?;
    if n == 0 {
        return Ok(&mut []);
    }
    Ok(std::slice::from_raw_parts_mut(p, n))
}

/// The size protocol of caller buffers: sets `*count = n`; fails with `BufferTooSmall` when
/// `capacity < n` (so `buffer = NULL, capacity = 0` queries the size), else writes the values.
pub(crate) unsafe fn fill_buffer<T>(
    buffer: *mut T,
    capacity: usize,
    count: *mut usize,
    n: usize,
    values: impl Iterator<Item = T>,
    what: impl FnOnce() -> String,
) -> Result<(), Error> {
    *count = n;
    if capacity < n {
        return Err(Error::new(
            ErrorKind::BufferTooSmall,
            format!("{}, buffer holds {capacity}", what()),
        ));
    }
    let buf = borrow_slice_mut(buffer, n, "buffer")?;
    for (dst, v) in buf.iter_mut().zip(values) {
        *dst = v;
    }
    Ok(())
}

/// Writes `value` through the out-parameter `p`, or fails when it is NULL.
pub(crate) unsafe fn write_out<T>(p: *mut T, value: T, name: &str) -> Result<(), Error> {
    if p.is_null() {
        return Err(null_error(name));
    }
    p.write(value);
    Ok(())
}

/// Fails when the out-parameter `p` is NULL (checked before doing any work).
pub(crate) fn check_out<T>(p: *mut T, name: &str) -> Result<(), Error> {
    if p.is_null() {
        Err(null_error(name))
    } else {
        Ok(())
    }
}

/// The message of the most recent failed `vq_*` call on the calling thread, or an empty string
/// if none has failed. The pointer stays valid until the next failing call on this thread;
/// never NULL, never to be freed.
#[no_mangle]
pub extern "C" fn vq_last_error_message() -> *const c_char {
    guard_value(c"".as_ptr(), || LAST_ERROR.with(|e| e.borrow().as_ptr()))
}

/// The library version as a static NUL-terminated string, e.g. `"0.1.0"`.
#[no_mangle]
pub extern "C" fn vq_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr() as *const c_char
}

/// Every status, in the order of their values (`STATUSES[s as usize] == s`).
const STATUSES: [vq_status; 13] = [
    vq_status::VQ_STATUS_OK,
    vq_status::VQ_STATUS_NULL_POINTER,
    vq_status::VQ_STATUS_INVALID_ARGUMENT,
    vq_status::VQ_STATUS_NON_FINITE,
    vq_status::VQ_STATUS_OUTSIDE_DOMAIN,
    vq_status::VQ_STATUS_OVERFLOW,
    vq_status::VQ_STATUS_INDEX_OUT_OF_RANGE,
    vq_status::VQ_STATUS_BUFFER_TOO_SMALL,
    vq_status::VQ_STATUS_IO,
    vq_status::VQ_STATUS_DECODE,
    vq_status::VQ_STATUS_OUT_OF_MEMORY,
    vq_status::VQ_STATUS_INTERNAL,
    vq_status::VQ_STATUS_LIMIT_EXCEEDED,
];

const _: () = assert!(STATUSES.len() == vq_status::VQ_STATUS_LIMIT_EXCEEDED as usize + 1);

/// The name of a status (exhaustive: a new status fails to compile here).
fn status_name(status: vq_status) -> &'static CStr {
    match status {
        vq_status::VQ_STATUS_OK => c"VQ_STATUS_OK",
        vq_status::VQ_STATUS_NULL_POINTER => c"VQ_STATUS_NULL_POINTER",
        vq_status::VQ_STATUS_INVALID_ARGUMENT => c"VQ_STATUS_INVALID_ARGUMENT",
        vq_status::VQ_STATUS_NON_FINITE => c"VQ_STATUS_NON_FINITE",
        vq_status::VQ_STATUS_OUTSIDE_DOMAIN => c"VQ_STATUS_OUTSIDE_DOMAIN",
        vq_status::VQ_STATUS_OVERFLOW => c"VQ_STATUS_OVERFLOW",
        vq_status::VQ_STATUS_INDEX_OUT_OF_RANGE => c"VQ_STATUS_INDEX_OUT_OF_RANGE",
        vq_status::VQ_STATUS_BUFFER_TOO_SMALL => c"VQ_STATUS_BUFFER_TOO_SMALL",
        vq_status::VQ_STATUS_IO => c"VQ_STATUS_IO",
        vq_status::VQ_STATUS_DECODE => c"VQ_STATUS_DECODE",
        vq_status::VQ_STATUS_OUT_OF_MEMORY => c"VQ_STATUS_OUT_OF_MEMORY",
        vq_status::VQ_STATUS_INTERNAL => c"VQ_STATUS_INTERNAL",
        vq_status::VQ_STATUS_LIMIT_EXCEEDED => c"VQ_STATUS_LIMIT_EXCEEDED",
    }
}

/// The short name of a status code, e.g. `"VQ_STATUS_NULL_POINTER"`, or `"VQ_STATUS_UNKNOWN"`
/// when `status` is not a `vq_status` value (static, never NULL, never to be freed). The
/// parameter is an `int`, not a `vq_status`, so that any value is accepted; a `vq_status`
/// converts to it implicitly.
#[no_mangle]
pub extern "C" fn vq_status_name(status: c_int) -> *const c_char {
    guard_value(c"VQ_STATUS_UNKNOWN".as_ptr(), || {
        usize::try_from(status)
            .ok()
            .and_then(|i| STATUSES.get(i))
            .map_or(c"VQ_STATUS_UNKNOWN", |&s| status_name(s))
            .as_ptr()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panics_become_internal_errors() {
        let st = guard(|| panic!("boom"));
        assert_eq!(st, vq_status::VQ_STATUS_INTERNAL);
        let msg = unsafe { CStr::from_ptr(vq_last_error_message()) };
        assert!(msg.to_str().unwrap().contains("boom"));
    }

    #[test]
    fn caught_panics_are_silent() {
        if std::env::var_os("VQ_QUIET_PANIC_CHILD").is_some() {
            let st = guard(|| panic!("boom-inside"));
            assert_eq!(st, vq_status::VQ_STATUS_INTERNAL);
            let msg = unsafe { CStr::from_ptr(vq_last_error_message()) };
            assert!(msg.to_str().unwrap().contains("boom-inside"));
            // A panic on one of rayon's workers during a call: propagated, silent.
            let st = guard(|| {
                rayon::scope(|s| s.spawn(|_| panic!("boom-worker")));
                Ok(())
            });
            assert_eq!(st, vq_status::VQ_STATUS_INTERNAL);
            let msg = unsafe { CStr::from_ptr(vq_last_error_message()) };
            assert!(msg.to_str().unwrap().contains("boom-worker"));
            // Outside a call, the hook installed before (here the default one) still prints.
            let _ = std::panic::catch_unwind(|| panic!("loud-outside"));
            return;
        }
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "ffi::tests::caught_panics_are_silent",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("VQ_QUIET_PANIC_CHILD", "1")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        assert!(
            !err.contains("boom-inside") && !err.contains("boom-worker"),
            "a caught panic printed: {err}"
        );
        assert!(err.contains("loud-outside"), "{err}");
    }

    #[test]
    fn errors_set_the_message_per_thread() {
        let st = guard(|| Err(Error::invalid("bad width")));
        assert_eq!(st, vq_status::VQ_STATUS_INVALID_ARGUMENT);
        std::thread::spawn(|| {
            let msg = unsafe { CStr::from_ptr(vq_last_error_message()) };
            assert_eq!(msg.to_bytes(), b"");
        })
        .join()
        .unwrap();
        let msg = unsafe { CStr::from_ptr(vq_last_error_message()) };
        assert_eq!(msg.to_str().unwrap(), "bad width");
    }

    #[test]
    fn status_names_accept_any_int() {
        let name = |s: c_int| {
            unsafe { CStr::from_ptr(vq_status_name(s)) }
                .to_str()
                .unwrap()
        };
        for (i, &s) in STATUSES.iter().enumerate() {
            assert_eq!(s as usize, i, "STATUSES is in the order of the values");
            assert_eq!(name(s as c_int), status_name(s).to_str().unwrap());
            assert!(name(s as c_int).starts_with("VQ_STATUS_"));
        }
        assert_eq!(name(vq_status::VQ_STATUS_OK as c_int), "VQ_STATUS_OK");
        assert_eq!(
            name(vq_status::VQ_STATUS_INTERNAL as c_int),
            "VQ_STATUS_INTERNAL"
        );
        for bad in [13, 99, 12345, -1, c_int::MIN, c_int::MAX] {
            assert_eq!(name(bad), "VQ_STATUS_UNKNOWN", "{bad}");
        }
        // The status of every error kind has its own name.
        let mut names: Vec<&str> = STATUSES.iter().map(|&s| name(s as c_int)).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), STATUSES.len());
    }

    #[test]
    fn version_matches_cargo() {
        let v = unsafe { CStr::from_ptr(vq_version()) };
        assert_eq!(v.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    }
}
