"""Running a campaign: the task function, a local process pool, Ray, and the resumable driver.

:func:`run_scenario` is the one task function both engines run: it builds the scenario's config,
runs :func:`yoyo.control.loop.run_closed_loop` and returns the metrics row (a scenario that
raises comes back ``failed`` with its one-line error). Workers only compute; the driver process
stores each row as it arrives, in its own transaction, so a killed campaign loses at most the
scenarios in flight and re-running the same command does only what is missing.

The local pool starts its workers with ``forkserver`` (fresh processes forked from a server that
has imported the package once: no numba/MuJoCo/BLAS state inherited from the driver, and the
imports are paid once, not once per worker as with ``spawn``); each worker loads the numba
kernels from their on-disk cache at its first scenario.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import socket
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from yoyo.tools.campaign.metrics import scenario_metrics
from yoyo.tools.campaign.spec import CampaignSpec, code_version, plan
from yoyo.tools.campaign.store import Store

__all__ = ["run_scenario", "run_campaign", "execute", "start_forkserver", "CampaignError", "open_campaign",
           "RunOptions"]

#: Modules the forkserver imports once before forking workers.
PRELOAD = ["yoyo.tools.campaign.engine", "yoyo.control.loop"]

class CampaignError(RuntimeError):
    """The campaign cannot go on (a mismatched directory, a dead worker pool): one line."""


def exception_summary(exc: BaseException, limit: int = 500) -> str:
    """``Type: message`` on one line, at most ``limit`` characters."""
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _watch_driver(driver_pid: int, period: float = 0.5) -> None:
    """Pool worker start: exit as soon as the driver process is gone.

    A worker of a killed driver would otherwise wait on its task queue forever (the fork server
    exits with the driver, so the worker's parent changes; a dead driver also fails
    ``kill(pid, 0)`` once reaped)."""
    import threading

    ppid = os.getppid()

    def watch():
        while True:
            time.sleep(period)
            try:
                os.kill(driver_pid, 0)
            except ProcessLookupError:
                os._exit(70)
            if os.getppid() != ppid:
                os._exit(70)
    threading.Thread(target=watch, name="yoyo-campaign-watchdog", daemon=True).start()


def run_scenario(task: dict) -> dict:
    """Run one scenario and return its result row.

    Parameters
    ----------
    task : dict
        From :meth:`~yoyo.tools.campaign.spec.Scenario.task`: ``id``, ``base`` (flattened base
        config), ``overrides`` (factor values), ``seed`` (``run.seed``), ``duration`` [s],
        ``plant``, ``code`` (the driver's :func:`code_version`: a worker with other code fails
        the scenario rather than store numbers of another code).

    Returns
    -------
    dict
        ``id``, the :func:`~yoyo.tools.campaign.metrics.scenario_metrics`, ``wall_time`` [s],
        and ``worker`` (host:pid).
    """
    from yoyo.control.loop import run_closed_loop
    from yoyo.tools.campaign.spec import scenario_config

    t0 = time.perf_counter()
    try:
        if task.get("code") not in (None, code_version()):
            raise CampaignError(f"this worker runs code version {code_version()}, the campaign "
                                f"{task['code']}: install the same code on every node")
        cfg = scenario_config(task["base"], task["overrides"], task["seed"])
        res = run_closed_loop(cfg, task["duration"], plant=task["plant"], progress=False)
        row = scenario_metrics(res)
    except Exception as exc:                        # stored as failed, the campaign goes on
        row = {"status": "failed", "reason": exception_summary(exc)}
    row["id"] = task["id"]
    row["wall_time"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


# ----------------------------------------------------------------------------------------------
# The directory


def _meta(spec: CampaignSpec, base_flat: dict, n: int) -> dict:
    return {"spec": spec.to_json(), "base": base_flat, "code_version": code_version(),
            "factor_keys": spec.factor_keys, "name": spec.name, "source": spec.source,
            "description": spec.description, "scenarios": n,
            "factors": [f.to_json() for f in (*spec.sampled, *spec.grid)]}


def open_campaign(spec: CampaignSpec, base, out: str | os.PathLike) -> tuple[Store, list, dict]:
    """Create or reopen the campaign directory ``out`` for ``spec`` on the config ``base``.

    Returns the store (its run lock held), the plan and the flattened base. Raises
    :class:`CampaignError` if ``out`` holds a different campaign or another run is using it.
    """
    scenarios, base_flat = plan(spec, base)
    ids = [s.id for s in scenarios]
    if len(set(ids)) != len(ids):
        raise CampaignError(f"{spec.source}: two scenarios have the same config (a grid value that "
                            f"changes nothing?); every scenario must differ")
    out = Path(out)
    meta = _meta(spec, base_flat, len(scenarios))
    if Store.exists(out):
        store = Store.open(out)
        old = store.meta()
        for key, what in (("code_version", "code version"), ("spec", "spec"), ("base", "base config")):
            new = json.loads(json.dumps(meta[key], sort_keys=True))
            if key == "spec":                      # the name is cosmetic
                new, old[key] = {**new, "name": None}, {**old.get(key, {}), "name": None}
            if old.get(key) != new:
                store.close()
                raise CampaignError(f"--out {out}: holds campaign {old.get('name')!r} with a different "
                                    f"{what}; resume it with the same spec and code, or use a new --out")
    else:
        if out.exists() and any(out.iterdir()):
            raise CampaignError(f"--out {out}: exists and is not a campaign directory (no "
                                f"campaign.sqlite); use an empty or new directory")
        store = Store.create(out, meta, spec.factor_keys)
    try:
        store.lock()
    except BlockingIOError:
        store.close()
        raise CampaignError(f"--out {out}: another `yoyo campaign run` is using this directory") from None
    store.add_scenarios(scenarios)
    return store, scenarios, base_flat


# ----------------------------------------------------------------------------------------------
# Engines: each yields result rows as they finish


def _pool_context():
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def _noop() -> int:
    return os.getpid()


def start_forkserver() -> float:
    """Start the pool's fork server now and fork one worker from it; returns the seconds that
    took (the server's imports of :data:`PRELOAD`, paid once per driver process, and one fork;
    about the fork alone if the server was running)."""
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=1, mp_context=_pool_context()) as ex:
        ex.submit(_noop).result()
    return time.perf_counter() - t0


def _local_rows(tasks: list[dict], workers: int, info: dict):
    info["workers"] = workers
    with ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context(),
                             initializer=_watch_driver, initargs=(os.getpid(),)) as ex:
        todo = iter(tasks)
        running = set()
        try:
            while True:
                # keep 2 tasks per worker queued: a killed driver loses only these
                while len(running) < 2 * workers:
                    task = next(todo, None)
                    if task is None:
                        break
                    running.add(ex.submit(run_scenario, task))
                if not running:
                    return
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
        except BaseException:
            for fut in running:
                fut.cancel()
            ex.shutdown(wait=False, cancel_futures=True)
            raise


#: Object store of a private local Ray instance [bytes] (rows are small; Ray's minimum is 75 MB).
RAY_LOCAL_OBJECT_STORE = 100 * 1024 * 1024


def _ray_rows(tasks: list[dict], workers: int | None, address: str | None, info: dict):
    try:
        import ray
    except ImportError:
        raise CampaignError("--ray: Ray is not installed; pip install 'yoyo-twin[ray]'") from None
    kwargs: dict = {"logging_level": "WARNING", "log_to_driver": False}
    if address == "local":          # a private instance, even if a cluster runs on this machine
        kwargs.update(address="local", num_cpus=workers or os.cpu_count(), include_dashboard=False,
                      object_store_memory=RAY_LOCAL_OBJECT_STORE)
    elif address:
        kwargs["address"] = address
    try:
        ray.init(**kwargs)
    except Exception as exc:
        raise CampaignError(f"--ray {address or os.environ.get('RAY_ADDRESS', '')}: cannot start or "
                            f"join Ray ({exception_summary(exc, 200)})") from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_scenario)
        todo = iter(tasks)
        running: list = []
        info["workers"] = int(ray.cluster_resources().get("CPU", 1))
        limit = 2 * info["workers"]
        while True:
            while len(running) < limit:
                task = next(todo, None)
                if task is None:
                    break
                running.append(remote.remote(task))
            if not running:
                return
            done, running = ray.wait(running, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        ray.shutdown()


@dataclass(frozen=True)
class RunOptions:
    """How to run.

    ``workers``: local pool size (default one per core), or the CPUs of a private local Ray
    instance; ``ray``: None for the local pool, ``""`` for Ray as ``ray.init()`` finds it
    (``RAY_ADDRESS``, else the latest ``ray start`` cluster on this machine, else a new local
    instance), ``"local"`` for a new private local instance, else a cluster address;
    ``retry_failed``: also re-run scenarios stored as failed; ``progress``: the progress bar."""

    workers: int | None = None
    ray: str | None = None
    retry_failed: bool = False
    progress: bool = True


def execute(store: Store, tasks: list[dict], options: RunOptions = RunOptions(),
            name: str = "campaign") -> dict:
    """Run ``tasks`` (:meth:`~yoyo.tools.campaign.spec.Scenario.task` dicts) on the engine of
    ``options`` and store each row in ``store`` as it arrives.

    Returns ``ran`` (rows stored) and ``workers`` (pool size, or the Ray cluster's CPUs)."""
    info: dict = {"ran": 0, "workers": 0}
    if not tasks:
        return info
    from tqdm import tqdm

    workers = min(options.workers or os.cpu_count() or 1, len(tasks))
    total = store.counts()["total"]
    # shutil's size (COLUMNS/LINES, the terminal, else 80 x 24): a terminal that reports 0 x 0
    # (a pty nobody sized) makes tqdm hide its bar
    size = shutil.get_terminal_size()
    bar = tqdm(total=total, initial=max(0, total - len(tasks)), unit="scenario", desc=name,
               disable=None if options.progress else True, file=sys.stderr, smoothing=0.1,
               ncols=size.columns, nrows=size.lines)
    rows = (_local_rows(tasks, workers, info) if options.ray is None
            else _ray_rows(tasks, options.workers, options.ray or None, info))
    try:
        for row in rows:
            store.put(row)
            info["ran"] += 1
            bar.update(1)
            if row["status"] == "failed":
                bar.write(f"scenario {row['id']} failed: {row['reason']}")
    except CampaignError:
        raise
    except Exception as exc:
        raise CampaignError(f"the workers broke after {info['ran']} scenario(s) "
                            f"({exception_summary(exc, 200)}); "
                            f"what finished is stored, run again to resume") from None
    finally:
        bar.close()
    return info


def run_campaign(spec: CampaignSpec, base, out, options: RunOptions = RunOptions()) -> dict:
    """Run what is missing of the campaign ``spec`` on the config ``base`` into the directory
    ``out`` (created, or reopened to resume).

    Returns
    -------
    dict
        ``ran`` (scenarios run now), ``counts`` (:meth:`Store.counts` after the run),
        ``wall_s``, ``engine``, ``workers``, ``sim_s_per_wall_s_per_core`` (simulated time
        run now / wall time / workers) and ``directory``.
    """
    store, scenarios, base_flat = open_campaign(spec, base, out)
    try:
        pending = set(store.pending_ids(options.retry_failed))
        tasks = [s.task(base_flat) for s in scenarios if s.id in pending]
        t0 = time.perf_counter()
        info = execute(store, tasks, options, spec.name)
        wall = time.perf_counter() - t0
        ran, workers = info["ran"], info["workers"]
        return {"directory": str(out), "name": spec.name, "ran": ran, "counts": store.counts(),
                "engine": "local" if options.ray is None else "ray", "workers": workers,
                "wall_s": wall,
                "sim_s_per_wall_s_per_core": ran * spec.duration / wall / workers if ran else None}
    finally:
        store.close()
