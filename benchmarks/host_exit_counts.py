#!/usr/bin/env python3
"""How often do the FMUs of a build abort their host at exit?  Before and after, in one run.

    python benchmarks/host_exit_counts.py [--runs N] BUILD_FMU_DIR [BUILD_FMU_DIR ...]

For each folder of built FMUs (e.g. ``build/fmus`` and that of an earlier commit,
built in a ``git worktree``), every FMU runs ``--runs`` times (default 10) in each
host, started as a shell starts it, in the environment as it is (``--malloc-check``:
under ``MALLOC_CHECK_=3`` with glibc's debug allocator preloaded, which aborts at the
first heap corruption it sees; ``tests/hosts/malloc_check.py``):

* ``fmpy``: ``fmpy simulate FMU --stop-time 20`` (fmpy unloads the library, then the
  process exits normally);
* ``c-return`` / ``c-dlclose``: ``tests/hosts/c_host/fmu_host.c``, returning from ``main``
  with the library loaded / after ``dlclose``.  The C host gets libpython preloaded,
  ``PYTHONHOME`` and ``PYTHONPATH`` (what pythonfmu's own binary needs; the project's
  export library needs none of it and ignores it).

It prints, per folder and host, the number of runs that did not exit with 0 out of
the runs made, and the exit codes seen (134 / -6: SIGABRT).
"""
from __future__ import annotations

import argparse
import os
import site
import subprocess
import sys
import sysconfig
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.hosts.malloc_check import AS_A_SHELL, malloc_check_env  # noqa: E402


def compile_host(workdir: Path) -> Path:
    import fmpy
    exe = workdir / "fmu_host"
    cc = os.environ.get("CC", "cc")
    subprocess.run([cc, "-std=c99", "-O2", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(ROOT / "tests" / "hosts" / "c_host" / "fmu_host.c"), "-o", str(exe), "-ldl", "-lm"], check=True)
    return exe


CHECK = {"on": False}
#: read once, here: sysconfig's first read is not thread-safe
LIBPYTHON = str(Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME"))


def base_env() -> dict[str, str]:
    return malloc_check_env() if CHECK["on"] else dict(os.environ)


def python_env() -> dict[str, str]:
    env = base_env()
    env.update(LD_PRELOAD=" ".join(p for p in (env.get("LD_PRELOAD"), LIBPYTHON) if p), PYTHONHOME=sys.base_prefix,
               PYTHONPATH=os.pathsep.join(site.getsitepackages()))
    return env


def fmpy_run(fmu: Path, workdir: Path) -> int:
    fmpy_cmd = Path(sys.executable).with_name("fmpy")
    proc = subprocess.run([str(fmpy_cmd), "simulate", str(fmu), "--stop-time", "20",
                           "--output-file", str(workdir / "out.csv")],
                          capture_output=True, env=base_env(), cwd=workdir, **AS_A_SHELL)
    return proc.returncode


def c_run(host: Path, fmu: Path, workdir: Path, mode: str) -> int:
    from fmpy import extract, read_model_description
    md = read_model_description(str(fmu))
    unzipped = Path(extract(str(fmu), unzipdir=str(workdir / "fmu")))
    binary = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    outputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    cmd = [str(host), str(binary), md.guid, (unzipped / "resources").as_uri(), "0", "20", "0.01",
           str(workdir / "out.csv"), ",".join(outputs)]
    env = dict(python_env(), FMU_HOST_EXIT=mode)
    return subprocess.run(cmd, capture_output=True, env=env, **AS_A_SHELL).returncode


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=lambda p: Path(p).resolve())
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--only", help="comma-separated FMU names")
    parser.add_argument("--malloc-check", action="store_true",
                        help="MALLOC_CHECK_=3 with glibc's debug allocator preloaded (default: as a user runs)")
    args = parser.parse_args(argv)
    CHECK["on"] = args.malloc_check
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        host = compile_host(tmp)
        for folder in args.folders:
            fmus = sorted(folder.glob("*.fmu"))
            if args.only:
                fmus = [f for f in fmus if f.stem in args.only.split(",")]
            print(f"{folder}:")
            for fmu in fmus:
                line = []
                for kind in ("fmpy", "c-return", "c-dlclose"):
                    dirs = []
                    for i in range(args.runs):
                        d = tmp / f"{len(args.folders)}-{args.folders.index(folder)}-{fmu.stem}-{kind}-{i}"
                        d.mkdir(parents=True)
                        dirs.append(d)
                    with ThreadPoolExecutor(max_workers=2) as pool:
                        if kind == "fmpy":
                            codes = list(pool.map(lambda d: fmpy_run(fmu, d), dirs))
                        else:
                            mode = kind.split("-")[1]
                            codes = list(pool.map(lambda d: c_run(host, fmu, d, mode), dirs))
                    bad = [c for c in codes if c != 0]
                    seen = ", ".join(f"{c}x{n}" for c, n in Counter(bad).items())
                    line.append(f"{kind} {len(bad)}/{len(codes)}" + (f" ({seen})" if seen else ""))
                print(f"  {fmu.stem:22s} " + "; ".join(line), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
