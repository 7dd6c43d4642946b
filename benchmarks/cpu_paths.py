"""How far the floating-point paths of this machine move the shipped scenarios' results.

Another machine's CPU can take other paths through OpenBLAS, numpy's SIMD loops and
glibc's libm than this one, and the last bits of a result move with them.  A CPU
feature can only be switched off, never on, so the paths of a stronger machine cannot
be made on a weaker one; what can be made is every path this machine offers below its
own.  This script runs shipped scenarios (fresh processes, ``python -m master run``)
with each such setting and prints, per setting and scenario, the largest difference
from the run with no setting, relative to each signal's scale (to max(1, |value|) for
a metric) and where it is.  The tolerance of the tests' comparisons with recorded
data (``tests/reference_runs.py``: ``RTOL = MEASURED_RTOL * SAFETY_FACTOR``) is the
largest figure printed here times a safety factor.

    python benchmarks/cpu_paths.py                       # the default scenarios, every setting
    python benchmarks/cpu_paths.py --scenarios turn,depth_change --workers 2

Each setting is checked to take effect where that can be seen (numpy's runtime report
names OpenBLAS's core type and numpy's SIMD groups); one that changes nothing is
listed so.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.reference_runs import largest_relative_difference  # noqa: E402

DEFAULT_SCENARIOS = ("turn", "turn_thesis", "turn_depth_change", "horizontal_zigzag", "depth_change",
                     "out_of_trim", "jammed_stern_plane", "vertical_zigzag")
#: name -> environment variables; each is a path this machine can take below its own
SETTINGS = {
    "openblas-haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "openblas-skylakex": {"OPENBLAS_CORETYPE": "SkylakeX"},
    "openblas-sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "openblas-nehalem": {"OPENBLAS_CORETYPE": "Nehalem"},
    "openblas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    # numpy 2.4's groups; AVX512_ICL and AVX512_SPR must go with X86_V4, or they stay on
    "numpy-no-x86v4": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"},
    "numpy-no-x86v3": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"},
    # glibc's libm (and every library's ifuncs) on its SSE2 paths
    "glibc-no-avx2-fma": {
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX512DQ,-AVX512BW,-AVX512VL,-AVX2,-FMA,-FMA4,-BMI2"},
    "backend-python": {"SUBPILOT_BACKEND": "python"},
    "everything-off": {"OPENBLAS_CORETYPE": "Nehalem",
                       "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
                       "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX512DQ,-AVX512BW,-AVX512VL,-AVX2,-FMA,-FMA4,-BMI2",
                       "SUBPILOT_BACKEND": "python"},
}
#: variables that a setting replaces: unset in every run so that only the setting acts
CLEARED = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "NPY_DISABLE_CPU_FEATURES", "GLIBC_TUNABLES",
           "SUBPILOT_BACKEND")


def environment(extra: dict[str, str], fmu_dir: Path | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in CLEARED}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "fmus")])
    if fmu_dir is not None:
        env["SUBPILOT_FMU_DIR"] = str(fmu_dir)
    env.update(extra)
    return env


def runtime_report(extra: dict[str, str]) -> str:
    """What a process under ``extra`` runs: OpenBLAS's core type (threadpoolctl) and the
    numpy SIMD groups it dispatches to."""
    code = ("import numpy\n"
            "from numpy._core._multiarray_umath import __cpu_features__ as f, __cpu_dispatch__ as d\n"
            "from threadpoolctl import threadpool_info\n"
            "blas = ','.join(str(i.get('architecture')) for i in threadpool_info() if i['user_api'] == 'blas')\n"
            "print(f'OpenBLAS {blas}; numpy SIMD ' + ' '.join(k for k in d if f.get(k)))\n")
    proc = subprocess.run([sys.executable, "-c", code], env=environment(extra, None), capture_output=True,
                          text=True, timeout=120)
    return proc.stdout.strip() if proc.returncode == 0 else "fails: " + proc.stderr.strip()[-300:]


def run(scenario: str, out: Path, extra: dict[str, str], fmu_dir: Path | None) -> Path:
    cmd = [sys.executable, "-m", "master", "run", scenario, "--out", str(out), "--force", "--no-plots",
           "--quiet"]
    proc = subprocess.run(cmd, cwd=ROOT, env=environment(extra, fmu_dir), capture_output=True, text=True,
                          timeout=900)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} with {extra}: exit {proc.returncode}\n{proc.stderr}")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="comma-separated scenario names")
    p.add_argument("--settings", default=",".join(SETTINGS), help="comma-separated names of SETTINGS")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--fmu-dir", type=Path, default=None, help="built FMUs (default: the master's own search)")
    p.add_argument("--json", type=Path, default=None, help="also write the table as JSON to this file")
    args = p.parse_args(argv)
    scenarios = [s for s in args.scenarios.split(",") if s]
    settings = {name: SETTINGS[name] for name in args.settings.split(",") if name}
    for name, extra in settings.items():
        print(f"{name:22s} {' '.join(f'{k}={v}' for k, v in extra.items())[:60]:60s}\n{'':22s} numpy reports {runtime_report(extra)}")
    print(f"{'(none)':22s} numpy reports {runtime_report({})}", flush=True)
    t0 = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory(prefix="cpu_paths_") as tmp, \
            concurrent.futures.ThreadPoolExecutor(max_workers=args.workers) as pool:
        base = Path(tmp)
        jobs = {(s, "(none)"): pool.submit(run, s, base / "none" / s, {}, args.fmu_dir) for s in scenarios}
        for i, (name, extra) in enumerate(settings.items()):
            for s in scenarios:
                jobs[(s, name)] = pool.submit(run, s, base / str(i) / s, extra, args.fmu_dir)
        for s in scenarios:
            ref = jobs[(s, "(none)")].result()
            for name in settings:
                worst, where = largest_relative_difference(ref, jobs[(s, name)].result())
                rows.append({"scenario": s, "setting": name, "largest_relative_difference": worst,
                             "where": where})
                print(f"{s:26s} {name:22s} {worst:9.3g}  {where}", flush=True)
    worst = max(rows, key=lambda r: r["largest_relative_difference"])
    print(f"\nlargest of all: {worst['largest_relative_difference']:.3g} ({worst['scenario']}, "
          f"{worst['setting']}, {worst['where']}); {len(rows)} comparisons in {time.perf_counter() - t0:.0f} s")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
