"""Where the estimator's step spends its time: a sampling profile of the compiled kernels.

    perf record -F 5000 -o perf.data python benchmarks/profile_kernels.py
    perf report -i perf.data --sort sym

``perf`` (Debian's ``linux-perf``) samples the process; numba's machine code has no symbols,
so this script writes ``/tmp/perf-<pid>.map`` (perf's map of JIT code) before it exits: the
address and size of each compiled function, read from the object code numba produced for it.
That object code exists only for functions compiled in this process, so the script compiles
into a fresh temporary cache (a minute), then runs the estimator over the benchmark's 60 s
log ``--repeats`` times. The report's ``[JIT]`` lines are the kernels; what numba inlined is
counted in its caller. A development tool: it reads numba internals
(``CodeLibrary.serialize_using_object_code``), which may change between numba releases.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import shutil
import subprocess
import sys
import tempfile
import warnings


def symbol_table(obj: bytes, scratch: str) -> dict[str, tuple[int, int]]:
    """``{name: (offset, size)}`` of the text symbols of an ELF object (via ``nm``)."""
    path = os.path.join(scratch, "kernel.o")
    with open(path, "wb") as f:
        f.write(obj)
    out = subprocess.run(["nm", "-S", "--defined-only", path], capture_output=True, text=True,
                         check=True).stdout
    table = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tT":
            table[parts[3]] = (int(parts[0], 16), int(parts[1], 16))
    return table


def kernel_map(scratch: str) -> list[tuple[int, int, str]]:
    """(address, size, module.function) of every compiled gripwatch function."""
    import numba

    import gripwatch

    entries = []
    for info in pkgutil.walk_packages(gripwatch.__path__, "gripwatch."):
        try:
            module = importlib.import_module(info.name)
        except Exception:  # an optional extra not installed
            continue
        for name, obj in vars(module).items():
            if not (isinstance(obj, numba.core.registry.CPUDispatcher)
                    and obj.__module__ == module.__name__):
                continue
            for cres in obj.overloads.values():
                symbol = cres.fndesc.llvm_func_name
                try:
                    obj_code = cres.library.serialize_using_object_code()[2][0]
                    entry = cres.library.get_pointer_to_function(symbol)
                except Exception:  # loaded from a cache: no object code kept
                    continue
                table = symbol_table(obj_code, scratch)
                if not entry or symbol not in table:
                    continue
                size = table[symbol][1]
                entries.append((entry, max(size, 1), f"{module.__name__.split('.')[-1]}.{name}"))
    return sorted(entries)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=60, help="estimates of the 60 s log")
    args = parser.parse_args(argv)
    if "numba" in sys.modules:  # its functions would load from the cache: no object code
        parser.error("run it as a script, before anything imports numba")
    scratch = tempfile.mkdtemp(prefix="gripwatch-profile-")
    os.environ["NUMBA_CACHE_DIR"] = scratch  # compile here: the object code is then kept
    try:
        warnings.simplefilter("ignore")
        from gripwatch.estimation import estimate
        from gripwatch.model.params import load_vehicle
        from gripwatch.simulation import simulate

        car = load_vehicle()
        log = simulate("benign", mu=0.9, duration=60.0)
        estimate(log.iloc[:50], car)
        for _ in range(args.repeats):
            estimate(log, car)
        entries = kernel_map(scratch)
        path = f"/tmp/perf-{os.getpid()}.map"
        with open(path, "w") as f:
            for address, size, name in entries:
                f.write(f"{address:x} {size:x} {name}\n")
        print(f"{len(entries)} compiled functions mapped in {path}", file=sys.stderr)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
