"""Keeping numba's on-disk cache honest across modules, and the kernels' shared options.

numba's ``cache=True`` keys a compiled function by its own source file only (numba issue
#6845): a cached function keeps the machine code of the functions it calls in *other*
modules even after those modules change, and then silently computes with the old code.
:func:`refresh_cache` hashes the sources a module's compiled functions call into and, when
the hash changed since the cache was written, deletes that module's cache entries so numba
compiles afresh. An installed package never hits this (installing rewrites every file); a
developer editing the tire model and rerunning the simulator would.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

import numpy as np

try:
    from numba.core.cpu import CPUTargetOptions

    NO_REFCOUNT: dict[str, bool] = {"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {}
except ImportError:  # numba's internals moved: compile with its defaults
    NO_REFCOUNT = {}
"""njit options of the kernels that allocate nothing: no reference counting of arrays.

numba counts the references to each array a compiled function takes: every call of a
function it does not inline increments and then decrements the count of each array
argument, atomically, twice per array (measured here: 66 ns per call of
``process_model.measurement_row``, which takes five arrays, against 15 ns without; the
simulator's RK4 step 6.1 us against 4.9, the estimator's whole step 13.1-13.5 against
11.9). ``_nrt=False`` compiles a function without numba's runtime (NRT), so without the
counting. It is numba's own option but not in its documented API, hence this one place: on a
numba that drops it, the kernels run as before, slower. Callees inherit it: a function
compiled with it can call only functions that allocate no array (the kernels take
preallocated workspaces for that reason); one that allocates fails to compile, loudly.
"""


def refresh_cache(owner: str | Path, dependencies: Iterable[ModuleType]) -> bool:
    """Drop ``owner``'s numba cache when any of ``dependencies`` changed; True if dropped.

    ``owner`` is the ``__file__`` of the module whose compiled functions call into
    ``dependencies``. Call it at import time, before any of its functions runs.
    """
    owner = Path(owner)
    sources = sorted({Path(m.__file__) for m in dependencies})
    cache = owner.parent / "__pycache__"
    stamp = cache / f"{owner.stem}.dependencies.sha1"
    try:
        digest = hashlib.sha1(b"".join(p.read_bytes() for p in sources)).hexdigest()
        if stamp.is_file() and stamp.read_text() == digest:
            return False
        dropped = False
        for pattern in (f"{owner.stem}.*.nbi", f"{owner.stem}.*.nbc"):
            for entry in cache.glob(pattern):
                entry.unlink(missing_ok=True)
                dropped = True
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
        return dropped
    except OSError:  # a read-only install: numba caches elsewhere (or not at all) there
        return False


ALIGNMENT = 64
"""Bytes to which :func:`aligned_zeros` aligns an array: a cache line, and AVX's 32."""


def aligned_zeros(shape, dtype=np.float64) -> np.ndarray:
    """A C-contiguous array of zeros whose data starts on an :data:`ALIGNMENT` boundary.

    numpy's allocator aligns to 16 bytes, so a small array starts on a 32-byte boundary or
    not by chance: the vectorised loops over the EKF's covariance then split loads across
    cache lines. Measured (benchmarks' 60 s log, the EKF's predict and update in a compiled
    loop, P and the workspaces placed by hand): 7.7 us a step at offsets 0 and 32 from a
    cache line, 8.2-8.4 at 8 and 16. An empty shape gives an empty, unaligned array.
    """
    dtype = np.dtype(dtype)
    count = int(np.prod(shape, dtype=np.int64))
    raw = np.zeros(count * dtype.itemsize + ALIGNMENT, dtype=np.uint8)
    start = -raw.ctypes.data % ALIGNMENT
    return raw[start:start + count * dtype.itemsize].view(dtype).reshape(shape)


def aligned_copy(array: np.ndarray) -> np.ndarray:
    """:func:`aligned_zeros` holding a copy of ``array``."""
    out = aligned_zeros(array.shape, array.dtype)
    out[...] = array
    return out
