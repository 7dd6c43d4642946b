"""Run the notebooks of ``examples/`` and store them with their outputs.

``python examples/execute_notebooks.py [--check] [NAME.ipynb ...]`` runs each notebook (all of
``examples/*.ipynb`` by default) top to bottom in a fresh kernel of this Python (the
environment the project is installed in, whatever kernels Jupyter knows), in a scratch
folder (what a notebook writes, ``runs/...``, stays out of the repository), prints its CPU
time (the kernel's and its worker processes') and wall time, and writes it back in place
with its outputs but its cells' stderr, which it prints (with ``--check``: writes nothing).  The notebooks are stored so, for the docs site (which
shows the stored outputs and runs nothing) and for a reader on the web;
``tests/test_notebooks.py`` runs them with :func:`execute` and holds the stored outputs
to a fresh run's.  Needs ``python -m pip install -e '.[notebooks]'`` (or ``.[test]``) and
the built FMUs (``python build.py``).
"""
from __future__ import annotations

import json
import resource
import sys
import time
import tempfile
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent
#: a cell may take this long (s) before the run is an error: the Monte Carlo's 10 runs on
#: two workers take about 20 s on a loaded 2-core machine
CELL_TIMEOUT_S = 600


def notebooks() -> list[Path]:
    """The notebooks of ``examples/``, by name."""
    return sorted(EXAMPLES.glob("*.ipynb"))


def kernel_manager(folder: Path):
    """A kernel manager whose kernel is ``sys.executable -m ipykernel_launcher``: the
    kernel spec ``python3`` written into ``folder`` and only that folder searched."""
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager
    spec = folder / "kernels" / "python3"
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"Python ({sys.prefix})", "language": "python"}))
    return KernelManager(kernel_name="python3", kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(spec.parent)]))


def execute(path: Path, workdir: Path, extra_cells: list[str] = ()):
    """``path`` run top to bottom in a fresh kernel with ``workdir`` its working folder,
    then ``extra_cells`` (code appended to the run copy only); returns the executed
    notebook (:mod:`nbformat`).  A cell that raises is a
    :class:`nbclient.exceptions.CellExecutionError` naming the notebook and the cell."""
    import nbformat
    from nbclient import NotebookClient
    book = nbformat.read(path, as_version=4)
    for code in extra_cells:
        book.cells.append(nbformat.v4.new_code_cell(code))
    workdir.mkdir(parents=True, exist_ok=True)
    km = kernel_manager(workdir / ".kernel")
    client = NotebookClient(book, km=km, timeout=CELL_TIMEOUT_S, record_timing=False,
                            resources={"metadata": {"path": str(workdir)}})
    try:
        client.execute()
    finally:
        if km.has_kernel:   # a kernel manager given to the client is the caller's to shut down
            km.shutdown_kernel(now=True)
    for cell in book.cells:
        if cell.cell_type == "code":
            cell.outputs = _joined_streams(cell.outputs)
    return book


def _joined_streams(outputs: list) -> list:
    """Consecutive outputs of one stream as one: the kernel sends a cell's printing in
    pieces as its flush timer fires, more of them on a loaded machine."""
    joined: list = []
    for out in outputs:
        last = joined[-1] if joined else None
        if (out.output_type == "stream" and last is not None and last.output_type == "stream"
                and last.name == out.name):
            last.text += out.text
        else:
            joined.append(out)
    return joined


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def store(path: Path, write: bool = True) -> str:
    """Run ``path`` in a scratch folder and (``write``) write it back with its outputs;
    returns one line: its code cells, CPU time and wall time."""
    import nbformat
    cpu_s, wall_s = _children_cpu_s(), time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="subpilot-notebook-") as scratch:
        book = execute(path, Path(scratch))
    cpu_s, wall_s = _children_cpu_s() - cpu_s, time.perf_counter() - wall_s
    for cell in book.cells:  # warnings (Dask's at a cluster's close on a loaded machine): shown here, not stored
        if cell.cell_type == "code":
            for out in [o for o in cell.outputs if o.output_type == "stream" and o.name == "stderr"]:
                print(f"{path.name}: stderr of a cell, not stored:\n{out.text}", file=sys.stderr)
                cell.outputs.remove(out)
    nbformat.validate(book)
    if write:
        nbformat.write(book, path)
    cells = sum(c.cell_type == "code" for c in book.cells)
    return f"{path.name:32s} {cells:2d} code cells  cpu {cpu_s:5.1f} s  wall {wall_s:5.1f} s" + \
        ("  stored" if write else "")


if __name__ == "__main__":
    args = sys.argv[1:]
    check = "--check" in args
    for name in [a for a in args if a != "--check"] or [p.name for p in notebooks()]:
        print(store(EXAMPLES / name, write=not check), flush=True)
