"""What the win64 binaries cost a build: every native FMU built without mingw-w64 and with
it, alternating, as CPU time (this process and the compilers it runs).  A benchmark, not
a test::

    python benchmarks/win64_build_cost.py [--repeat 3]

Each round builds every unit of ``fmus/native/build_units.py``'s ``NATIVE_UNITS`` into a
temporary folder (``build/fmus`` is not touched), once with ``MINGW_CC`` naming no
compiler (linux64 alone, as on a machine without mingw-w64) and once as this machine
has it; the least of each over the rounds counts.  Prints both and their ratio.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _build_units():
    sys.path.insert(0, str(ROOT / "fmus"))
    spec = importlib.util.spec_from_file_location("subpilot_build_units", ROOT / "fmus" / "native" / "build_units.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def cpu_s() -> float:
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def build_all(units, mingw: bool) -> float:
    """CPU seconds to build every native unit (``mingw``: with the cross compiler)."""
    saved = os.environ.get("MINGW_CC")
    if not mingw:
        os.environ["MINGW_CC"] = "no-mingw-w64-in-this-round"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            start = cpu_s()
            for unit in units.NATIVE_UNITS.values():
                units.build_unit(unit, Path(tmp))
            return cpu_s() - start
    finally:
        if saved is None:
            os.environ.pop("MINGW_CC", None)
        else:
            os.environ["MINGW_CC"] = saved


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="rounds (default 3)")
    args = parser.parse_args(argv)
    units = _build_units()
    if not units.cross.available():
        print("win64_build_cost: x86_64-w64-mingw32-gcc not found; nothing to compare", file=sys.stderr)
        return 1
    build_all(units, True)   # warm-up: imports, the sympy traces' caches
    without, with_ = [], []
    for _ in range(args.repeat):
        without.append(build_all(units, False))
        with_.append(build_all(units, True))
    a, b = min(without), min(with_)
    print(f"{len(units.NATIVE_UNITS)} native FMUs: {a:.2f} s CPU linux64 alone, {b:.2f} s with win64 "
          f"({b / a:.2f} x, +{b - a:.2f} s); best of {args.repeat} rounds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
