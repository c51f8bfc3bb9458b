//! The library's error type, shared by every stage.
//!
//! Every fallible function of the safe Rust API returns [`Result<T>`]; the C layer maps each
//! [`Error`] to a `vq_status` code ([`Error::kind`]) and keeps its message for
//! `vq_last_error_message()`.

use std::fmt;

/// What went wrong, as a stable category. The C status codes are derived from it one to one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// A required pointer or reference was null (C API only).
    NullPointer,
    /// An argument is out of its documented range (zero sizes, bad parameters, ...).
    InvalidArgument,
    /// A coordinate or parameter is NaN or infinite.
    NonFinite,
    /// A site lies outside the domain rectangle.
    OutsideDomain,
    /// A size computation overflows (`width * height`, `stride * height`, counts above `u32`).
    Overflow,
    /// An index (cell, site, bin) is out of range.
    IndexOutOfRange,
    /// A caller-supplied output buffer is too small.
    BufferTooSmall,
    /// Reading or writing a file failed.
    Io,
    /// A file could not be decoded, or exceeds the decoding limits.
    Decode,
    /// Memory could not be allocated.
    OutOfMemory,
    /// The work exceeds a resource limit ([`crate::limits`]: pixels, estimated memory); the
    /// message names the limit and how to raise it.
    LimitExceeded,
    /// An internal error: a bug in the library (a caught panic, a broken invariant).
    Internal,
}

impl ErrorKind {
    /// A stable lower-case name (`invalid_argument`, `decode`, ...), for tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            ErrorKind::NullPointer => "null_pointer",
            ErrorKind::InvalidArgument => "invalid_argument",
            ErrorKind::NonFinite => "non_finite",
            ErrorKind::OutsideDomain => "outside_domain",
            ErrorKind::Overflow => "overflow",
            ErrorKind::IndexOutOfRange => "index_out_of_range",
            ErrorKind::BufferTooSmall => "buffer_too_small",
            ErrorKind::Io => "io",
            ErrorKind::Decode => "decode",
            ErrorKind::OutOfMemory => "out_of_memory",
            ErrorKind::LimitExceeded => "limit_exceeded",
            ErrorKind::Internal => "internal",
        }
    }
}

/// An error with its category and a human-readable message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

/// The library's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An error of the given kind with a message.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Error {
            kind,
            message: message.into(),
        }
    }

    /// An [`ErrorKind::InvalidArgument`] error.
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::InvalidArgument, message)
    }

    /// An [`ErrorKind::NonFinite`] error.
    pub fn non_finite(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::NonFinite, message)
    }

    /// An [`ErrorKind::Overflow`] error.
    pub fn overflow(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Overflow, message)
    }

    /// An [`ErrorKind::IndexOutOfRange`] error.
    pub fn index(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::IndexOutOfRange, message)
    }

    /// An [`ErrorKind::Internal`] error.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Internal, message)
    }

    /// The category of the error.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The human-readable message.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::new(ErrorKind::Io, e.to_string())
    }
}

/// Checks that `value` is finite; `what` names it in the message.
pub fn check_finite(value: f64, what: impl FnOnce() -> String) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::non_finite(format!(
            "{} is {value}, not finite",
            what()
        )))
    }
}

/// Multiplies two sizes, failing with [`ErrorKind::Overflow`] instead of wrapping.
pub fn checked_mul(a: usize, b: usize, what: &str) -> Result<usize> {
    a.checked_mul(b)
        .ok_or_else(|| Error::overflow(format!("{what}: {a} * {b} overflows")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finite_check_names_the_value() {
        let e = check_finite(f64::NAN, || "site 3 x".into()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NonFinite);
        assert!(e.message().contains("site 3 x"), "{}", e);
        assert_eq!(check_finite(1.5, || unreachable!()).unwrap(), 1.5);
    }

    #[test]
    fn overflow_is_reported() {
        assert_eq!(
            checked_mul(usize::MAX, 2, "w*h").unwrap_err().kind(),
            ErrorKind::Overflow
        );
        assert_eq!(checked_mul(3, 4, "w*h").unwrap(), 12);
    }
}
