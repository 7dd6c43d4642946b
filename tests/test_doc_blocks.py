"""Every command block of the README and of the documentation runs, as written.

A command block is a fenced block marked ``sh``; a ``text`` block right after it is what
it prints, and the figures of that listing are compared with what the block printed
(wall times excepted: lines naming a wall time or the time left). Other blocks (``text``
listings and synopses, ``toml``, ``python``) are not run here.

The blocks run after the set-up commands (this suite runs in that install, the FMUs
built), in one scratch copy of the repository's tracked files with ``build/fmus``, two
at a time; a block identical to another runs once. A block too heavy for the suite runs
shortened (:data:`SHORTENINGS`: what is replaced, and why); docs/reference/doc-blocks.md
says what each full run gives and how long it takes. No block may write into a tracked
file. A command may fail only where its page says it does (:data:`ALLOWED_EXIT`).
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.helpers import load_cross

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAGES = [p for p in PAGES if "_build" not in p.parts and "generated" not in p.parts]

#: a Dask scheduler and one single-threaded worker on this machine, in the background, for the
#: rest of a block (stopped when it ends); ``--scheduler`` of its sweeps: :data:`ON_IT`
ONE_CLUSTER = ("dask scheduler --host 127.0.0.1 --port $DASK_PORT --no-dashboard >/dev/null 2>&1 & scheduler=$!\n"
               "dask worker tcp://127.0.0.1:$DASK_PORT --nworkers 1 --nthreads 1 --no-dashboard >/dev/null 2>&1 & worker=$!\n"
               "trap 'kill $worker $scheduler; wait' EXIT")
ON_IT = "--scheduler tcp://127.0.0.1:$DASK_PORT"

#: a block's first command (a prefix of it) -> (replacements applied to the block, whether its
#: listing is compared); the full runs' figures and times: docs/reference/doc-blocks.md
SHORTENINGS: dict[str, tuple[list[tuple[str, str]], bool]] = {
    # the suite runs in the install: no second pip install, build.py finds every FMU up to date
    "python -m pip install -e . && python build.py": ([("python -m pip install -e . && ", "")], True),
    "python -m pip install -e '.[test]' && python build.py": ([("python -m pip install -e '.[test]' && ", "")], True),
    # the suite itself: one file of it
    "python -m pytest -q": ([("python -m pytest -q", "python -m pytest -q -n 0 -p no:cacheprovider tests/master/test_layers.py")], False),
    # the suite itself (installed): one file of it
    "python -m pip install -e '.[test]' && python -m pytest -q": (
        [("python -m pip install -e '.[test]' && python -m pytest -q",
          "python -m pytest -q -n 0 -p no:cacheprovider tests/master/test_layers.py")], False),
    # the documentation: tests/test_docs.py builds it
    "python -m sphinx -W": ([("python -m sphinx -W --keep-going -q -b html docs docs/_build/html", "python -m sphinx --version")], False),
    # the headline tables: Tables 06-10 alone (no runs), 195 of the 285 values
    "python -m master report --only roots,table11": ([("--only roots,table11,table12,table13", "--only roots")], False),
    # the specification suite: one run per compensator
    "python -m master specs --compensator steady_state --compensator total_decoupling --compensator designed":
        ([("--quiet", "--quiet --only depth_change_10ft_9kn")], False),
    "python -m master specs                                            # steady_state":
        ([("python -m master specs                                            # steady_state",
           "python -m master specs --only depth_change_10ft_9kn --workers 1   # steady_state"),
          ("--out runs/specs2 --force", "--out runs/specs2 --force --only depth_change_10ft_9kn --workers 1"),
          ("--planes thesis --json", "--planes thesis --json --only depth_change_10ft_9kn --workers 1")], False),
    "python -m master specs --compensator designed --workers 2": ([("--workers 2", "--workers 2 --only depth_change_10ft_3kn")], False),
    # the monolithic reference (RK4 at 0.01 s): 50 s of the 400
    "python -m master run depth_change --reference": ([("--quiet", "--quiet --set stop_time_s=50")], False),
    # five 400 s runs: two speeds, 100 s each
    "for kn in 7 9 11 13 15; do": ([("for kn in 7 9 11 13 15; do", "for kn in 7 15; do"),
                                    ("--no-plots", "--no-plots --set stop_time_s=100"),
                                    ("runs/dc_7 runs/dc_9 runs/dc_11 runs/dc_13 runs/dc_15", "runs/dc_7 runs/dc_15")], False),
    # the native twins against the Python units, every shipped scenario: two of them
    "python fmus/native/agreement.py": ([("python fmus/native/agreement.py",
                                          "python fmus/native/agreement.py jammed_stern_plane vertical_zigzag")], False),
    # the safe operating envelope: two speeds, one jam angle, 100 s
    "python -m master soe --out runs/soe2": ([("--workers 2", "--workers 2 --speeds 10:15:5 --jam-deg 20 --set stop_time_s=100")], False),
    # the jammed stern planes: 100 s of each run
    "python -m master run jammed_stern_plane --out runs/jam": ([("--out runs/jam ", "--set stop_time_s=100 --out runs/jam "),
                                                                ("--out runs/jam_none", "--set stop_time_s=100 --out runs/jam_none")], False),
    # the dive of seed 21: its first 150 s
    "python -m master specs --compensator designed --only depth_change_100ft_7kn": ([("--out runs/seed21", "--set stop_time_s=150 --out runs/seed21")], False),
    # the SSP run in the three masters: 10 s of the 60
    "python -m master export-ssp depth_change --set stop_time_s=60": ([("stop_time_s=60", "stop_time_s=10"), ("60 * 10**9", "10 * 10**9"),
                                                                       ("range(6000)", "range(1000)"), ("--stopTime 60", "--stopTime 10")], False),
    # OMSimulator in the tests (docs/guide/hosts.md): as written, at the page's example path, where there is
    # none, so every test skips with its reason; the listing is of a machine with OMSimulator
    "SUBPILOT_OMSIMULATOR=/opt/omsimulator/bin/OMSimulator python -m pytest": ([], False),
    # the linear analysis of the three compensators: the designed one, no figures
    "python -m master analyze --compensator steady_state": (
        [("--compensator steady_state --compensator total_decoupling --compensator designed", "--compensator designed --no-figures")], False),
    # the robustness benchmark: one draw, the designed compensator
    "python benchmarks/robustness.py --out runs/robustness --workers 2 --draws 50": (
        [("--draws 50", "--draws 1 --speeds 11"), ("--compensator steady_state --compensator total_decoupling --compensator designed", "--compensator designed")], False),
    # the example studies: fewer points, 2 Monte Carlo samples, the five sweeps on one cluster of one
    # worker started for the block (each sweep's own local cluster would start a worker process each)
    "# Table 11, gain study": ([("# Table 11, gain study", f"{ONE_CLUSTER}\n# Table 11, gain study"),
                                ("--vary compensator.K1=1.0,1.5,2.0 --vary compensator.K2=15,40,60", f"{ON_IT} --vary compensator.K1=1.5 --vary compensator.K2=60"),
                                ("--vary speed_kn=3:15:2", f"{ON_IT} --vary speed_kn=9:9:1"),
                                ("--vary speed_kn=7:15:2 --out runs/table13", f"{ON_IT} --vary speed_kn=9:9:1 --out runs/table13"),
                                ("--vary speed_kn=7:15:2 --out runs/table14", f"{ON_IT} --vary speed_kn=9:9:1 --set stop_time_s=50 --out runs/table14"),
                                ("--samples 200", f"{ON_IT} --samples 2 --set stop_time_s=50")], False),
    # the minimum-time tables: one case of each command (the 10 ft one not replayed, not refined)
    "python -m master limit --speed-kn 3:15:2": ([("--speed-kn 3:15:2 --depth-change-ft 100 --compensator designed --out runs/limit100",
                                                   "--speed-kn 15 --depth-change-ft 100 --compensator designed --out runs/limit100"),
                                                  ("--speed-kn 3:15:2 --depth-change-ft 10 --compensator designed --out runs/limit10",
                                                   "--speed-kn 15 --depth-change-ft 10 --no-replay --no-refine --compensator designed --out runs/limit10"),
                                                  ("--speed-kn 7:15:2 --depth-change-ft 300 --compensator designed --out runs/limit300",
                                                   "--speed-kn 15 --depth-change-ft 300 --no-replay --no-refine --out runs/limit300")], False),
    # specs beside the limit: two of its 17 depth changes
    "python -m master specs --compensator designed --only 'depth_change_*'": (
        [("--only 'depth_change_*'", "--only depth_change_10ft_15kn,depth_change_300ft_7kn")], False),
    # several machines: the scheduler and one worker started here, in the background
    "dask scheduler ": ([("dask scheduler                                                    # on the scheduler machine",
                          "dask scheduler --host 127.0.0.1 --port $DASK_PORT --no-dashboard >/dev/null 2>&1 & scheduler=$!"),
                         ("dask worker tcp://SCHEDULER_HOST:8786 --nworkers auto --nthreads 1   # on each worker machine",
                          "dask worker tcp://127.0.0.1:$DASK_PORT --nworkers 1 --nthreads 1 --no-dashboard >/dev/null 2>&1 & worker=$!; sleep 4"),
                         ("--scheduler tcp://SCHEDULER_HOST:8786 --out runs/speeds",
                          "--scheduler tcp://127.0.0.1:$DASK_PORT --out runs/speeds_cluster; kill $worker $scheduler"),
                         ("--vary speed_kn=3:15:2 --scheduler", "--vary speed_kn=3:15:12 --scheduler")], False),
}

#: commands whose failure their page documents: (prefix, exit status)
ALLOWED_EXIT = [
    ("python -m master specs", 1),        # exit 1: a run fails a criterion (docs/guide/specs.md)
]

#: text of a listing that a block prints only where build.py found a cross compiler (each
#: cross target's binaries folders, fmus/native/cross.py) -> its target; where the target's
#: compiler is missing the text is left out of the expected lines (build.py builds linux64 alone
#: and says so; tests/hosts/test_wine.py installs the tool where it can)
BUILT_WITH = {f", {folder}": target for target in load_cross().TARGETS for folder in target.folders.values()}
_WALL_TIME = re.compile(r"wall time|\bleft\b|runs/s|\bmin\b \d+ s|\d+ min", re.I)


@dataclass(frozen=True)
class Block:
    page: str
    line: int
    script: str
    listing: str | None

    @property
    def first(self) -> str:
        return self.script.lstrip().splitlines()[0]


def _blocks() -> list[Block]:
    found: dict[str, Block] = {}
    fence = re.compile(r"^( *)```(\w*)\n(.*?)^\1```\n", re.S | re.M)
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        matches = list(fence.finditer(text))
        for i, m in enumerate(matches):
            if m.group(2) != "sh":
                continue
            indent = len(m.group(1))
            script = "".join(line[indent:] + "\n" for line in m.group(3).splitlines())
            listing = None
            if i + 1 < len(matches) and matches[i + 1].group(2) == "text":
                between = text[m.end():matches[i + 1].start()]
                if not between.strip() or between.strip().endswith(":"):
                    listing = matches[i + 1].group(3)
            line = text[:m.start()].count("\n") + 1
            found.setdefault(script, Block(str(page.relative_to(ROOT)), line, script, listing))
    return list(found.values())


BLOCKS = _blocks()


def shortened(block: Block) -> tuple[str, bool]:
    for prefix, (replacements, compare) in SHORTENINGS.items():
        if block.script.lstrip().startswith(prefix):
            script = block.script
            for old, new in replacements:
                assert old in script, f"{block.page}:{block.line}: the shortening's {old!r} is not in the block"
                script = script.replace(old, new)
            break
    else:
        script, compare = block.script, True
    # an install in the scratch copy would point this environment's editable install at it
    assert not re.search(r"^[^#\n]*\bpip install", script, re.M), (f"{block.page}:{block.line}: a block that installs must have a "
                                         "shortening that takes the install out (the suite runs in the install)")
    return script, compare


def _tracked() -> list[str]:
    return subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.split("\0")[:-1]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "absent"


def _free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory, built_fmus):
    """A copy of the tracked files and the built FMUs, the set-up done; its tracked files' digests."""
    root = tmp_path_factory.mktemp("repo")
    tracked = [name for name in _tracked() if (ROOT / name).is_file()]
    for name in tracked:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, root / name)
    shutil.copytree(built_fmus, root / "build" / "fmus")
    subprocess.run([sys.executable, "build.py"], cwd=root, check=True, capture_output=True)
    return root, {name: _digest(root / name) for name in tracked}


def _run(root: Path, block: Block) -> dict:
    script, compare = shortened(block)
    status_file = root / f".status_{block.page.replace('/', '_')}_{block.line}"
    env = dict(os.environ, VIRTUAL_ENV=sys.prefix, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}",
               DASK_PORT=str(_free_port()), MPLBACKEND="Agg")
    env.pop("PYTEST_XDIST_WORKER", None)
    prelude = f"set -o pipefail\ntrap 'echo \"$? $BASH_COMMAND\" >> {status_file}' ERR\n"
    start = time.perf_counter()
    proc = subprocess.run(["bash", "-c", prelude + script], cwd=root, env=env, capture_output=True, text=True,
                          timeout=300)
    wall_s = time.perf_counter() - start
    failed = status_file.read_text().splitlines() if status_file.exists() else []
    return {"script": script, "compare": compare, "out": proc.stdout + proc.stderr, "failed": failed,
            "returncode": proc.returncode, "wall_s": wall_s}


@pytest.fixture(scope="module")
def outcomes(scratch):
    root, _ = scratch
    with ThreadPoolExecutor(max_workers=2) as pool:      # the suite's two cores
        results = list(pool.map(lambda b: _run(root, b), BLOCKS))
    for block, result in sorted(zip(BLOCKS, results), key=lambda pair: -pair[1]["wall_s"]):
        print(f"{result['wall_s']:6.1f} s  {block.page}:{block.line}  {block.first[:70]}")
    return dict(zip((b.script for b in BLOCKS), results))


def _expected_lines(listing: str) -> list[str]:
    for text, target in BUILT_WITH.items():
        if target.find_compiler() is None:
            listing = listing.replace(text, "")
    return [line for line in listing.splitlines() if line.strip() and not _WALL_TIME.search(line)]


def _printed(expected: str, out: str) -> bool:
    """An expected line (its ``...`` standing for what the listing leaves out) is one printed line."""
    parts = [" ".join(part.split()) for part in expected.split("...")]
    pattern = ".*".join(re.escape(part) for part in parts if part)
    return any(re.search(pattern, " ".join(line.split())) for line in out.splitlines())


@pytest.mark.parametrize("block", BLOCKS, ids=[f"{b.page}:{b.line}" for b in BLOCKS])
def test_command_block_runs_as_written(block, outcomes):
    outcome = outcomes[block.script]
    unexpected = [line for line in outcome["failed"]
                  if not any(line.split(" ", 1)[1].startswith(prefix) and int(line.split(" ", 1)[0]) == code
                             for prefix, code in ALLOWED_EXIT)]
    assert not unexpected, f"{block.page}:{block.line}: failed: {unexpected}\n{outcome['out'][-3000:]}"
    if block.listing is not None and outcome["compare"]:
        missing = [line for line in _expected_lines(block.listing) if not _printed(line, outcome["out"])]
        assert not missing, f"{block.page}:{block.line}: not printed: {missing}\n{outcome['out'][-3000:]}"


def test_no_command_block_writes_a_tracked_file(scratch, outcomes):
    root, before = scratch
    changed = [name for name, digest in before.items() if _digest(root / name) != digest]
    assert not changed, changed


def test_every_shortened_block_exists():
    """A shortening whose block is gone (renamed, rewritten) would silently apply to nothing."""
    starts = [b.script.lstrip() for b in BLOCKS]
    stale = [prefix for prefix in SHORTENINGS if not any(s.startswith(prefix) for s in starts)]
    assert not stale, stale


def test_no_block_installs_into_this_environment():
    """A block's ``pip install -e`` run in the scratch copy would repoint this environment's
    editable install at that copy (and break it when the copy is removed): every block that
    installs has a shortening that takes the install out."""
    for block in BLOCKS:
        shortened(block)
