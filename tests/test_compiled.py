"""The numba cache is dropped when a module that compiled code calls into changes; the kernels
compile without reference counting."""

from __future__ import annotations

import types

from gripwatch.compiled import refresh_cache


def test_cache_dropped_only_when_a_dependency_changes(tmp_path):
    owner = tmp_path / "owner.py"
    owner.write_text("# owner\n")
    dep_file = tmp_path / "dep.py"
    dep_file.write_text("x = 1\n")
    dep = types.ModuleType("dep")
    dep.__file__ = str(dep_file)
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    entry = cache / "owner.kernel-1.py311.nbi"
    other = cache / "someone_else.kernel-1.py311.nbi"

    entry.write_text("compiled")
    other.write_text("compiled")
    refresh_cache(owner, [dep])  # first sight: records the hash
    entry.write_text("compiled")
    assert refresh_cache(owner, [dep]) is False
    assert entry.exists()

    dep_file.write_text("x = 2\n")
    assert refresh_cache(owner, [dep]) is True
    assert not entry.exists() and other.exists()
    entry.write_text("compiled again")
    assert refresh_cache(owner, [dep]) is False
    assert entry.exists()


def test_every_module_whose_compiled_code_calls_another_refreshes_its_cache():
    """A module with cached numba functions that imports another gripwatch module with
    numba functions must name it in its ``refresh_cache`` call (a review found the tire
    dispatcher running an edited Magic Formula's old machine code)."""
    import ast
    from pathlib import Path

    import gripwatch

    root = Path(gripwatch.__file__).parent
    compiled_modules = {
        ".".join(path.relative_to(root.parent).with_suffix("").parts): path
        for path in root.rglob("*.py") if "@njit" in path.read_text()
    }
    missing = []
    for name, path in compiled_modules.items():
        source = path.read_text()
        if "cache=True" not in source:
            continue
        tree = ast.parse(source)
        called, alias_of = set(), {}
        assigned = {}  # module-level NAME = (...) whose source a refresh_cache call may use
        for node in tree.body:  # module level only: a function's import is Python-side use
            if isinstance(node, ast.ImportFrom) and node.module:
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    target = full if full in compiled_modules else node.module
                    if target in compiled_modules and target != name:
                        called.add(target)
                        if full in compiled_modules:
                            alias_of[a.asname or a.name] = full
            elif isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(
                    node.targets[0], ast.Name):
                assigned[node.targets[0].id] = ast.get_source_segment(source, node.value)
        listed = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "refresh_cache":
                text = " ".join(ast.get_source_segment(source, arg) for arg in node.args)
                text += " " + " ".join(assigned.get(word, "") for word in text.split())
                listed |= {full for alias, full in alias_of.items() if alias in text}
        if called - listed:
            missing.append(f"{name} calls {sorted(called - listed)} without refreshing")
    assert not missing, missing


def test_kernels_compiled_without_reference_counting_call_no_runtime():
    """numba counts the references of every array a compiled function takes, per call
    (compiled.NO_REFCOUNT: a quarter of the estimator's step, a fifth of the simulator's).
    On this numba the kernels' option turns that off; a numba without it would run them as
    before, only slower, and this test is what would notice."""
    import numpy as np
    from numba import njit

    from gripwatch.compiled import NO_REFCOUNT

    assert NO_REFCOUNT == {"_nrt": False}

    def pick(k, a, b):  # several exits: numba's own pruning leaves the counting in
        if k == 0:
            return a[0]
        if k == 1:
            return b[0]
        total = 0.0
        for i in range(a.shape[0]):
            total += a[i] * b[i]
        return total

    counted = njit(pick)
    plain = njit(**NO_REFCOUNT)(pick)
    a, b = np.arange(3.0), np.arange(1.0, 4.0)
    assert counted(2, a, b) == plain(2, a, b) == 8.0
    assert "NRT_incref" in next(iter(counted.inspect_llvm().values()))
    assert "NRT_incref" not in next(iter(plain.inspect_llvm().values()))


def test_aligned_arrays_start_on_a_cache_line_and_hold_what_numpy_would():
    """The EKF's covariance and workspaces are allocated on 64-byte boundaries: whether
    numpy's 16-byte alignment happened to land on 32 moved the EKF's step by 7 %."""
    import numpy as np

    from gripwatch.compiled import ALIGNMENT, aligned_copy, aligned_zeros

    keep = [np.empty(k) for k in range(1, 9)]  # shift the allocator between the tries
    for shape in [(40, 40), (4, 40, 40), (13, 40), 800, (4, 10, 160), (1,)]:
        a = aligned_zeros(shape)
        assert a.ctypes.data % ALIGNMENT == 0
        assert a.shape == np.zeros(shape).shape and a.dtype == np.float64
        assert a.flags.c_contiguous and a.flags.writeable and not a.any()
    ints = aligned_zeros((3, 5), np.int64)
    assert ints.dtype == np.int64 and ints.ctypes.data % ALIGNMENT == 0
    src = np.arange(12.0).reshape(3, 4)
    b = aligned_copy(src)
    assert np.array_equal(b, src) and b.ctypes.data % ALIGNMENT == 0
    b[0, 0] = -1.0
    assert src[0, 0] == 0.0  # a copy
    del keep
