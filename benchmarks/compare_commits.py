"""Before and after, in one run: the wall time of shipped scenarios by co-simulation
with an earlier commit of this project (the baseline) and with the working tree,
as a ratio.  A benchmark, not a test::

    python benchmarks/compare_commits.py BASE [SCENARIO ...] [--rounds 2] [--repeat 3]

``BASE`` is any git revision (a commit, ``HEAD~5``, a tag).  It is checked out
into a temporary ``git worktree`` and its FMUs are built there with its own
``build.py``; the two trees never share a process (pythonfmu runs all FMUs of a
process in one interpreter, so the two builds of ``subpilot`` must not meet).
Each round runs every scenario once per tree, in a fresh process per tree, and
keeps the best of ``--repeat`` warm runs (after a first one that loads the FMUs);
the rounds alternate between the trees, so that load from other programs falls
on both alike, and the best over the rounds counts.  A scenario a tree does not
have (or cannot run) is reported as such.  Default scenarios: the depth change,
the linear depth change and the initial-pitch run.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENARIOS = ("depth_change", "linear_depth_change", "initial_pitch")

#: what runs in each tree's own process: best warm wall time per scenario, JSON
_CHILD = r"""
import json, os, sys
from master import load_scenario, run   # the public API: the same in every commit
repeat = int(sys.argv[1])
out = {}
for name in sys.argv[2:]:
    try:
        sc = load_scenario(name, [])
        first = run(sc)
        if first.status != "ok":
            out[name] = f"failed: {first.message}"
            continue
        out[name] = min(run(sc).wall_time_s for _ in range(repeat))
    except Exception as exc:
        out[name] = f"{type(exc).__name__}: {exc}"
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)   # pythonfmu 0.7.0 can abort at normal interpreter exit
"""


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True, text=True).stdout.strip()


def _timings(tree: Path, scenarios: list[str], repeat: int) -> dict[str, float | str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tree), str(tree / "fmus")]))
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(repeat), *scenarios], cwd=tree, env=env,
                          capture_output=True, text=True)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"{tree}: the timing process failed: {proc.stderr.strip()[-2000:]}")
    return json.loads(lines[-1])


def compare(base: str, scenarios: list[str], rounds: int, repeat: int) -> list[tuple[str, object, object]]:
    """(scenario, best wall s of BASE, best wall s of the working tree) per scenario."""
    commit = _git("rev-parse", "--verify", f"{base}^{{commit}}")
    with tempfile.TemporaryDirectory(prefix="subpilot-base-") as tmp:
        base_tree = Path(tmp) / "base"
        _git("worktree", "add", "--detach", str(base_tree), commit)
        try:
            build = subprocess.run([sys.executable, "build.py"], cwd=base_tree, capture_output=True, text=True)
            if build.returncode != 0:
                raise RuntimeError(f"build.py of {base} failed: {build.stderr.strip()[-2000:]}")
            trees = {"base": base_tree, "work": ROOT}
            best: dict[str, dict[str, float | str]] = {"base": {}, "work": {}}
            for _ in range(rounds):
                for label, tree in trees.items():
                    for name, value in _timings(tree, scenarios, repeat).items():
                        old = best[label].get(name)
                        if isinstance(value, float) and (not isinstance(old, float) or value < old):
                            best[label][name] = value
                        elif old is None:
                            best[label][name] = value
        finally:
            _git("worktree", "remove", "--force", str(base_tree))
    return [(name, best["base"].get(name), best["work"].get(name)) for name in scenarios]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="the baseline's git revision")
    ap.add_argument("scenarios", nargs="*", default=list(DEFAULT_SCENARIOS), help="shipped scenario names")
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds (default 2)")
    ap.add_argument("--repeat", type=int, default=3, help="warm runs per scenario and round (default 3)")
    args = ap.parse_args(argv)
    rows = compare(args.base, args.scenarios, max(1, args.rounds), max(1, args.repeat))
    print(f"{'scenario':30s} {'base (s)':>10s} {'work (s)':>10s} {'base / work':>12s}")
    for name, b, w in rows:
        if isinstance(b, float) and isinstance(w, float):
            print(f"{name:30s} {b:10.3f} {w:10.3f} {b / w:11.2f}x")
        else:
            print(f"{name:30s} {str(b):>10s} {str(w):>10s} {'':>12s}")
    print(f"(base: {args.base}; best of {args.repeat} warm runs, {args.rounds} alternating rounds, "
          f"a fresh process per tree and round)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
