"""Where the runs go: a Dask client of a local cluster or a running one, the FMUs
shipped to its workers, the worker side of a run (:func:`run_point`) and the
submission of every run with its recording as it finishes."""
from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any, Mapping, Sequence

from master.outputs.files import atomic_write, write_csv, write_json
from master.outputs.metrics import undefined_reasons
from master.scenario.document import fmu_dir, from_document
from master.studies.runner import FMU_DIR_ENV, remove_snapshot, run_in_worker, snapshot_fmus
from master.studies.sweep.design import Design, Point, SweepError
from master.studies.sweep.progress import Progress
from master.studies.sweep.store import Journal, SweepTable, row_of


def run_point(document: Mapping[str, Any], path: str | None, parameters: Mapping[str, Any],
              options: Mapping[str, Any], keep_files: bool = False, shipped_fmus: bool = False
              ) -> dict[str, Any]:
    """Run one point (in a Dask worker process, :func:`master.studies.runner.run_in_worker`):
    the scenario document with the run's parameters.  Never raises for a bad point
    or a failed run: returns ``{"metrics": {...}, "files": {name: text}}``, with
    status and message in the metrics (those of ``metrics.json``)."""
    fmus = None
    if shipped_fmus:
        from distributed import get_worker
        fmus = get_worker().local_directory
    measured = run_in_worker(lambda: from_document(document, Path(path) if path else None, dict(parameters)),
                             options, fmus=fmus)
    files: dict[str, str] = {}
    if keep_files and measured.results is not None:
        import tempfile
        with tempfile.TemporaryDirectory(prefix="subpilot_run_") as tmp:
            write_csv(Path(tmp) / "results.csv", measured.results)
            write_json(Path(tmp) / "metrics.json", measured.metrics)
            files = {n: (Path(tmp) / n).read_text(encoding="utf-8") for n in ("results.csv", "metrics.json")}
    undefined = undefined_reasons(measured.results, measured.metrics) if measured.results is not None else {}
    return {"metrics": measured.metrics, "files": files, "undefined": undefined}


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def open_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: of a running scheduler, or of a new local cluster of
    ``workers`` single-threaded processes, which load a snapshot of the built
    FMUs (:func:`master.studies.runner.snapshot_fmus`).  Returns (client, cluster or None)."""
    import logging
    from dask.distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    import signal
    # the worker processes inherit an ignored SIGINT: a Ctrl-C in the terminal (sent
    # to the whole process group) is the client's to handle, the runs are cancelled
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    snapshot = snapshot_fmus("subpilot-sweep-fmus-")
    script = _hide_main()
    try:
        import warnings
        with warnings.catch_warnings():  # its HTTP (health) port taken by another cluster: another is chosen
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   env={FMU_DIR_ENV: str(snapshot)} if snapshot else {})
    except BaseException:
        remove_snapshot(snapshot)
        _restore_main(script)
        raise
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    cluster.subpilot_fmu_snapshot, cluster.subpilot_main = snapshot, script
    try:
        return Client(cluster), cluster
    except BaseException:
        close_client(None, cluster)
        raise


def _hide_main():
    """While a local cluster lives, ``sys.modules["__main__"]`` is a bare module, as
    in an interactive session, so that the worker processes it starts (with
    multiprocessing's spawn, also when a worker is restarted) do not import the
    caller's script again: a script calls :func:`run_sweep` at its top level,
    without ``if __name__ == "__main__":``.  The runs need nothing of the script
    (they run :func:`run_point`).  Returns the script's module, for :func:`_restore_main`."""
    import sys
    import types
    script = sys.modules.get("__main__")
    if script is None or not (getattr(script, "__file__", None) or getattr(script, "__spec__", None)):
        return None  # interactive, a notebook: nothing would be imported
    bare = types.ModuleType("__main__", "stands for the caller's script while a local sweep cluster runs")
    bare.__builtins__ = __builtins__
    sys.modules["__main__"] = bare
    return script


def _restore_main(script) -> None:
    import sys
    if script is not None:
        sys.modules["__main__"] = script


def ship_fmus(client, directory: Path | None = None) -> list[str]:
    """Upload every built FMU of ``directory`` (the client's FMU folder) into the
    local directory of each worker of ``client``, present and future: Dask's
    ``UploadFile`` worker plugin (what ``Client.upload_file`` registers), one per
    FMU under a fixed name, so a second sweep replaces the files rather than
    piling up copies on the cluster."""
    from distributed.diagnostics.plugin import UploadFile
    directory = Path(directory or fmu_dir())
    fmus = sorted(directory.glob("*.fmu"))
    if not fmus:
        raise SweepError(f"--ship-fmus: no .fmu in {directory} (run python build.py)")
    for p in fmus:
        try:
            plugin = UploadFile(str(p), load=False)
        except TypeError:  # distributed before load=: an .fmu is not imported anyway
            plugin = UploadFile(str(p))
        client.register_plugin(plugin, name=f"subpilot-fmu-{p.name}")
    return [p.name for p in fmus]


class _WholeRows:
    """While a finished run is being recorded (files, journal line, CSV row), a
    Ctrl-C or SIGTERM waits for the row to be whole, then interrupts."""

    def __init__(self):
        self.busy = self.pending = False
        self.previous: dict[int, Any] = {}

    def _handler(self, signum, frame):
        if self.busy:
            self.pending = True
        else:
            raise KeyboardInterrupt

    def install(self) -> None:
        import signal
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.previous[sig] = signal.signal(sig, self._handler)

    def restore(self) -> None:
        import signal
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def __enter__(self):
        self.busy = True

    def __exit__(self, *exc):
        self.busy = False
        if self.pending and exc[0] is None:
            raise KeyboardInterrupt


def submit_and_record(client, todo: Sequence[Point], document, path: Path, design: Design, keep_runs: bool,
             ship: bool, out: Path, journal: Journal, table: SweepTable,
             finished: dict[str, dict[str, Any]], bar: Progress) -> bool:
    """Submit every run, record each as it finishes; True if interrupted (Ctrl-C)."""
    import uuid
    from dask.distributed import as_completed
    tag = uuid.uuid4().hex[:8]
    futures = {}
    whole = _WholeRows()
    whole.install()
    try:
        for p in todo:
            params = {**design.fixed, **p.values}
            f = client.submit(run_point, document, str(path), params, design.options, keep_runs, ship,
                              key=f"subpilot-run-{p.run_id}-{tag}", pure=False)
            futures[f] = p
        for f in as_completed(futures):
            p = futures[f]
            if f.status == "finished":
                out_ = f.result()
            elif f.status == "cancelled":
                continue  # not run (the cluster lost it): done on the next resume
            else:  # e.g. KilledWorker: the point crashed its worker process, again and again
                exc = f.exception()
                out_ = {"metrics": {"status": "failed", "message": f"{type(exc).__name__}: {exc}",
                                    "wall_time_s": None}, "files": {}}
            metrics = out_["metrics"]
            if metrics.get("status") == "interrupted":
                continue  # a worker saw the Ctrl-C: the run is redone next time
            with whole:
                if out_["files"]:
                    run_dir = out / "runs" / p.run_id
                    run_dir.mkdir(parents=True, exist_ok=True)
                    for name, text in out_["files"].items():
                        atomic_write(run_dir / name, text)
                row = row_of(p, metrics, out_.get("undefined"))
                journal.append(row)
                table.append(row)
                finished[p.run_id] = row
                bar.update(failed=row["status"] != "ok")
            f.release()
        return False
    except KeyboardInterrupt:
        try:
            client.cancel(list(futures))
        except Exception:  # the cluster may be gone already; the runs are not recorded either way
            pass
        return True
    finally:
        whole.restore()


def close_client(client, cluster) -> None:
    """Close the client and, if given, its local cluster (its FMU snapshot removed,
    the caller's ``__main__`` back in place)."""
    try:
        if client is not None:
            client.close(timeout=10)
    except Exception:
        pass
    if cluster is not None:
        try:
            cluster.close(timeout=10)
        except Exception:
            pass
        remove_snapshot(getattr(cluster, "subpilot_fmu_snapshot", None))
        _restore_main(getattr(cluster, "subpilot_main", None))
