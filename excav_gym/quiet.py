"""Silencing C code that prints to the process's stdout/stderr (PyBullet's banners)."""

from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["silenced"]


@contextlib.contextmanager
def silenced():
    """File descriptors 1 and 2 to /dev/null meanwhile: PyBullet's C code prints a "build
    time" banner on import and an ``argv[0]=`` line on connect, which Python cannot
    intercept. The C stdio buffers are flushed before the descriptors come back, so nothing
    printed meanwhile leaks out later; anything else (no usable descriptors): no-op."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = (os.dup(1), os.dup(2))
    except (OSError, ValueError, AttributeError):
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        try:
            import ctypes

            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):
            pass
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)
