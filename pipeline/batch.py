"""``fluidhand batch``: imitate every image in a folder tree, unattended, resumable.

* Images are found recursively (extensions case-insensitive); symlink loops and
  unreadable entries are reported, never fatal.
* ``DIR/<relative path without extension>/`` receives the files of
  ``fluidhand imitate``. Workers compute; the client writes every file
  atomically, ``run.json`` last, so a folder counts as done only when complete.
  A failure writes ``error.json`` instead, with its one-line reason.
* Runs resume by default: complete folders and recorded failures are skipped,
  so an interrupted batch (Ctrl-C, SIGTERM, kill -9) rerun with the same
  command ends with the same summary as an uninterrupted one.
* Each image's seed derives from its relative path and the base seed, so
  results depend neither on the number of workers nor on the executor.
* Executors: a local process pool (default, no server), or an existing Dask
  cluster with ``--scheduler tcp://HOST:PORT`` (tasks retried when a worker dies).
"""

from __future__ import annotations

import os
import signal
import sys
import time
import zlib
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from .errors import FluidhandError
from .outputs import is_complete, write_files
from .render import atomic_write_json

EXTENSIONS = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp", ".gif"}


class BatchError(FluidhandError):
    """The batch cannot start (missing folder, bad scheduler address, ...)."""


@dataclass(frozen=True)
class Job:
    src: str  # absolute path of the image
    rel: str  # path relative to the input folder (posix)
    out: str  # result folder
    seed: int


def find_images(folder: Path, pattern: str = "*") -> tuple[list[Path], list[str]]:
    """Images under ``folder`` (recursive, following links once), and problems met on the way."""
    import fnmatch

    found, problems, seen = [], [], set()
    for root, dirs, files in os.walk(folder, followlinks=True, onerror=lambda e: problems.append(
            f"{e.filename}: unreadable folder ({e.strerror})")):
        real = os.path.realpath(root)
        if real in seen:
            problems.append(f"{root}: symlink loop, skipped")
            dirs[:] = []
            continue
        seen.add(real)
        dirs.sort()
        for name in sorted(files):
            p = Path(root) / name
            if p.suffix.lower() not in EXTENSIONS or not fnmatch.fnmatch(name, pattern):
                continue
            if not p.exists():
                problems.append(f"{p}: broken link, skipped")
                continue
            found.append(p)
    return found, problems


def result_dir(out: Path, rel: Path, taken: set[str]) -> Path:
    """``out/<rel without extension>``, never outside ``out``; same stems get the extension appended."""
    parts = [part for part in rel.with_suffix("").parts if part not in ("", ".", "..")]
    safe = [part.replace(os.sep, "_").lstrip(".") or "_" for part in parts] or ["_"]
    key = "/".join(safe)
    if key.lower() in taken:
        safe[-1] = f"{safe[-1]}_{rel.suffix.lstrip('.').lower()}"
        key = "/".join(safe)
    taken.add(key.lower())
    target = out.joinpath(*safe).resolve()
    root = out.resolve()
    if root != target and root not in target.parents:  # pragma: no cover - parts were cleaned above
        raise BatchError(f"{rel}: result path would leave {out}")
    return target


def seed_for(rel: str, base: int) -> int:
    return (zlib.crc32(rel.encode("utf-8")) ^ (base * 2654435761)) & 0x7FFFFFFF


def run_job(job: Job, preset: str) -> dict:
    """Imitate one image (in a worker); returns ``{'status', 'error', 'scores', 'files'}``."""
    from .imitation import imitate
    from .outputs import render_files
    from .vision import load_image

    t = time.perf_counter()
    try:
        image = load_image(job.src)
        result = imitate(image, preset=preset, seed=job.seed)
        result.params["source"] = job.rel
        files = render_files(result, image)
        return {"status": "ok", "error": "", "scores": result.scores, "files": files,
                "wall_s": time.perf_counter() - t}
    except FluidhandError as e:
        return {"status": "failed", "error": str(e), "scores": {}, "files": {}, "wall_s": time.perf_counter() - t}
    except Exception as e:  # noqa: BLE001 - one bad image never stops the batch
        return {"status": "failed", "error": f"internal error: {type(e).__name__}: {e}", "scores": {}, "files": {},
                "wall_s": time.perf_counter() - t}


def _worker_init(threads: int) -> None:
    os.environ["NUMBA_NUM_THREADS"] = str(threads)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def record(job: Job, res: dict) -> None:
    """Write a finished job's files (client side); failures leave ``error.json``."""
    out = Path(job.out)
    if res["status"] == "ok":
        (out / "error.json").unlink(missing_ok=True)
        write_files(out, res["files"])
    else:
        atomic_write_json(out / "error.json", {"file": job.rel, "status": "failed", "error": res["error"],
                                               "wall_s": res["wall_s"]})


def previous(job: Job) -> dict | None:
    """The recorded outcome of a job from an earlier run, or None if it must (re)run."""
    import json

    out = Path(job.out)
    if is_complete(out):
        scores = json.loads((out / "scores.json").read_text())
        run = json.loads((out / "run.json").read_text())
        return {"status": "ok", "error": "", "scores": scores, "wall_s": run["timings_s"]["total"]}
    err = out / "error.json"
    if err.is_file():
        e = json.loads(err.read_text())
        return {"status": "failed", "error": e["error"], "scores": {}, "wall_s": e.get("wall_s", 0.0)}
    return None


def _local(jobs: list[Job], preset: str, workers: int, done, threads: int | None = None):
    threads = threads or max(1, (os.cpu_count() or 1) // workers)
    import multiprocessing as mp

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_worker_init,
                             initargs=(threads,)) as pool:
        pending = {pool.submit(run_job, j, preset): j for j in jobs}
        try:
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    job = pending.pop(f)
                    try:
                        res = f.result()
                    except Exception as e:  # noqa: BLE001 - a worker crashed (killed, out of memory)
                        res = {"status": "failed", "error": f"worker crashed: {type(e).__name__}", "scores": {},
                               "files": {}, "wall_s": 0.0}
                    done(job, res)
        except BaseException:
            for f in pending:
                f.cancel()
            raise


def _dask(jobs: list[Job], preset: str, address: str, done):
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover
        raise BatchError("--scheduler needs dask[distributed]: pip install 'fluidhand[cluster]'") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as e:
        raise BatchError(f"cannot reach the Dask scheduler at {address}: {e}") from None
    try:
        futures = {client.submit(run_job, j, preset, key=f"fluidhand-{i}-{zlib.crc32(j.rel.encode())}",
                                 retries=3, pure=False): j for i, j in enumerate(jobs)}
        for f in as_completed(futures):
            job = futures[f]
            try:
                res = f.result()
            except Exception as e:  # noqa: BLE001 - retries exhausted
                res = {"status": "failed", "error": f"task failed on the cluster: {type(e).__name__}: {e}",
                       "scores": {}, "files": {}, "wall_s": 0.0}
            done(job, res)
            f.release()
    finally:
        client.close()


def batch(folder: str | Path, out: str | Path | None = None, preset: str = "balanced", workers: int | None = None,
          scheduler: str | None = None, resume: bool = True, pattern: str = "*", seed: int = 0,
          progress: bool = True, threads: int | None = None) -> list[dict]:
    """Imitate every image under ``folder``; returns one summary row per image (see :mod:`pipeline.summary`).

    ``threads`` sets the numba threads of each local worker (default: cores / workers).
    """
    from .summary import write_summaries

    folder = Path(folder)
    if not folder.is_dir():
        raise BatchError(f"{folder}: not a folder")
    out = Path(out) if out is not None else Path("out") / "batch" / folder.resolve().name
    out.mkdir(parents=True, exist_ok=True)
    images, problems = find_images(folder, pattern)
    taken: set[str] = set()
    jobs = []
    for p in images:
        rel = p.relative_to(folder)
        jobs.append(Job(str(p), rel.as_posix(), str(result_dir(out, rel, taken)), seed_for(rel.as_posix(), seed)))
    outcomes: dict[str, dict] = {}
    todo = []
    for j in jobs:
        prev = previous(j) if resume else None
        if prev is None:
            todo.append(j)
        else:
            outcomes[j.rel] = {**prev, "skipped": True}
    for msg in problems:
        print(f"warning: {msg}", file=sys.stderr)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), unit="img", desc="batch", dynamic_ncols=True)

    def done(job: Job, res: dict) -> None:
        record(job, res)
        outcomes[job.rel] = {k: v for k, v in res.items() if k != "files"}
        if bar is not None:
            bar.update(1)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        if todo:
            if scheduler:
                _dask(todo, preset, scheduler, done)
            else:
                _local(todo, preset, max(1, workers or os.cpu_count() or 1), done, threads)
    finally:
        signal.signal(signal.SIGTERM, old)
        if bar is not None:
            bar.close()
    rows = write_summaries(out, jobs, outcomes, problems)
    return rows


__all__ = ["BatchError", "Job", "batch", "find_images", "result_dir", "run_job", "seed_for"]
