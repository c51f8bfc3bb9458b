"""The exceptions of voronoi_quality: one class per library error kind (``vq_status``)."""

from __future__ import annotations


class VoronoiQualityError(Exception):
    """Base class of every error the library raises; ``kind`` is the library's error kind
    (``"invalid_argument"``, ``"decode"``, ...), as in ``vq_status_name``."""

    kind = "internal"


class NullPointerError(VoronoiQualityError):
    """A required argument was missing (C API: a NULL pointer)."""

    kind = "null_pointer"


class InvalidArgumentError(VoronoiQualityError, ValueError, TypeError):
    """An argument is out of its documented range, or of the wrong dtype or shape."""

    kind = "invalid_argument"


class NonFiniteError(VoronoiQualityError, ValueError):
    """A coordinate or parameter is NaN or infinite."""

    kind = "non_finite"


class OutsideDomainError(VoronoiQualityError, ValueError):
    """A site lies outside the domain rectangle."""

    kind = "outside_domain"


class SizeOverflowError(VoronoiQualityError, OverflowError):
    """A size computation overflows (the library's ``Overflow`` kind)."""

    kind = "overflow"


class IndexOutOfRangeError(VoronoiQualityError, IndexError):
    """An index (cell, site, bin) is out of range."""

    kind = "index_out_of_range"


class BufferTooSmallError(VoronoiQualityError, ValueError):
    """A buffer is too small for the image it should hold."""

    kind = "buffer_too_small"


class IoError(VoronoiQualityError, OSError):
    """Reading or writing a file failed."""

    kind = "io"


class DecodeError(VoronoiQualityError, ValueError):
    """A file could not be decoded as an image, or exceeds the decoding limits."""

    kind = "decode"


class OutOfMemoryError(VoronoiQualityError, MemoryError):
    """Memory could not be allocated."""

    kind = "out_of_memory"


class LimitExceededError(VoronoiQualityError, MemoryError):
    """The work would exceed a resource limit (pixels or memory); the message names the limit
    and how to raise it."""

    kind = "limit_exceeded"


class InternalError(VoronoiQualityError):
    """A bug in the library (a caught panic, a broken invariant)."""

    kind = "internal"


BY_KIND = {
    c.kind: c
    for c in (
        NullPointerError,
        InvalidArgumentError,
        NonFiniteError,
        OutsideDomainError,
        SizeOverflowError,
        IndexOutOfRangeError,
        BufferTooSmallError,
        IoError,
        DecodeError,
        OutOfMemoryError,
        LimitExceededError,
        InternalError,
    )
}

__all__ = ["VoronoiQualityError", "BY_KIND"] + [c.__name__ for c in BY_KIND.values()]
