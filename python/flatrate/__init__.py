"""flatrate — a thin ctypes wrapper over the C ABI (include/flatrate/flatrate.h).

The shared library is found through the environment variable FLATRATE_C_LIB, or in
the build tree (build/src/libflatrate_c.so) next to this package. No compiled Python
extension is involved.
"""
from __future__ import annotations

import ctypes
import os
from pathlib import Path

__all__ = ["FlatrateError", "library", "version", "status_name"]

_REPO = Path(__file__).resolve().parents[2]


class FlatrateError(RuntimeError):
    """A flatrate call returned an error status; `status` holds the code."""

    def __init__(self, status: int, message: str):
        super().__init__(f"{message} (status {status}: {status_name(status)})")
        self.status = status


def _find_library() -> str:
    env = os.environ.get("FLATRATE_C_LIB")
    if env:
        return env
    build = os.environ.get("FLATRATE_BUILD_DIR", str(_REPO / "build"))
    candidate = Path(build) / "src" / "libflatrate_c.so"
    if candidate.exists():
        return str(candidate)
    raise OSError("libflatrate_c.so not found: set FLATRATE_C_LIB or build the project (make test)")


_lib = None


def library() -> ctypes.CDLL:
    """The loaded C library, with argument and result types declared."""
    global _lib
    if _lib is None:
        lib = ctypes.CDLL(_find_library())
        lib.flatrate_version.restype = ctypes.c_char_p
        lib.flatrate_version.argtypes = []
        lib.flatrate_last_error.restype = ctypes.c_char_p
        lib.flatrate_last_error.argtypes = []
        lib.flatrate_status_name.restype = ctypes.c_char_p
        lib.flatrate_status_name.argtypes = [ctypes.c_int]
        _lib = lib
    return _lib


def check(status: int) -> int:
    """Raise FlatrateError for a negative status; return warnings (>= 0) unchanged."""
    if status < 0:
        raise FlatrateError(status, library().flatrate_last_error().decode())
    return status


def version() -> str:
    return library().flatrate_version().decode()


def status_name(status: int) -> str:
    return library().flatrate_status_name(int(status)).decode()
