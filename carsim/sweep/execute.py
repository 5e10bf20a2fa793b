"""Where sweep runs execute: the local process pool (``carsim.batch``) or a Ray cluster.

Both backends take resolved scenarios and a picklable ``run`` callable (a
:func:`functools.partial` of :func:`carsim.sweep.runrow.run_row`) and yield
``(index, row)`` as runs finish; the driver alone writes the results store. Ray is
imported only when the Ray backend is used.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

from carsim.errors import ConfigurationError
from carsim.roster import PlantChoice
from carsim.scenario import Scenario

if TYPE_CHECKING:
    from carsim.batch import BatchPool

#: ``processes``: worker processes on this machine (``carsim.batch``'s name too); ``threads``:
#: threads over the compiled loop in this process (the compiled runs release the GIL; best
#: for sweeps of the MuJoCo car alone); ``ray``: a cluster.
BACKENDS = ("processes", "threads", "ray")
#: Other names of a backend: ``local`` is the process pool.
BACKEND_ALIASES = {"local": "processes"}


def check_backend(name: str) -> str:
    """The backend ``name`` stands for (an alias resolved), or a one-line error."""
    name = BACKEND_ALIASES.get(name, name)
    if name not in BACKENDS:
        raise ConfigurationError(
            f"backend {name!r}; choose one of {', '.join(BACKENDS)} (local = processes)")
    return name
#: ``error_cause`` of a run whose worker died or was lost: not the run's outcome.
LOST = "worker_lost"
#: Longest wait for a Ray cluster's address to resolve and accept a connection [s]; Ray
#: itself retries an unreachable address for minutes.
RAY_CONNECT_TIMEOUT = 10.0
#: Port of a ``ray://`` (Ray Client) address without one.
RAY_CLIENT_PORT = 10001


def check_ray_address(address: str, timeout: float = RAY_CONNECT_TIMEOUT) -> None:
    """Refuse a Ray address whose host does not resolve or accept a connection in ``timeout``.

    ``auto`` (and ``local``) are left to Ray. Checked before the sweep creates anything.

    Raises
    ------
    ConfigurationError
        Naming the address and what failed.
    """
    if address in ("auto", "local"):
        return
    text = address.removeprefix("ray://")
    host, sep, port_text = text.rpartition(":")
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        if address.startswith("ray://") and ":" not in text:
            host, port_text = text, str(RAY_CLIENT_PORT)
        else:
            raise ConfigurationError(
                f"--address {address!r}: give HOST:PORT (e.g. 10.0.0.1:6379), ray://HOST:PORT"
                " or auto")
    host = host.strip("[]")
    pool = concurrent.futures.ThreadPoolExecutor(1)
    try:  # getaddrinfo has no timeout of its own
        infos = pool.submit(socket.getaddrinfo, host, int(port_text), type=socket.SOCK_STREAM
                            ).result(timeout=timeout)
    except concurrent.futures.TimeoutError:
        raise ConfigurationError(f"--address {address}: the host {host!r} did not resolve in"
                                 f" {timeout:g} s; check the address") from None
    except OSError as exc:
        raise ConfigurationError(f"--address {address}: the host {host!r} does not resolve"
                                 f" ({exc.strerror}); check the address") from None
    finally:
        pool.shutdown(wait=False)
    family, kind, proto, _, sockaddr = infos[0]
    try:
        with socket.socket(family, kind, proto) as sock:
            sock.settimeout(timeout)
            sock.connect(sockaddr)
    except OSError as exc:
        why = "timed out" if isinstance(exc, TimeoutError) else exc.strerror
        raise ConfigurationError(
            f"--address {address}: no Ray cluster answers there ({why}); start one (ray start"
            " --head) or check the address") from None


def failure_row(exc: BaseException) -> dict[str, Any]:
    """The row of a run whose worker could not return one (it died, or Ray lost it)."""
    return {"status": "failed", "error_class": type(exc).__name__, "error_cause": LOST,
            "error_time": None, "error_plant": None,
            "error_message": str(exc).splitlines()[0][:500] if str(exc) else "", "metrics": {}}


def run_local(scenarios: Sequence[Scenario], run: Callable[[Scenario], dict[str, Any]],
              plant: PlantChoice, workers: int | None,
              threads: bool = False, pool: BatchPool | None = None,
              ) -> Iterator[tuple[int, dict[str, Any]]]:
    """Every core of this machine (``workers`` runs at a time), on processes or threads;
    ``pool``: worker processes kept across calls (a boundary search's rounds)."""
    from carsim.batch import RunFailure, iter_batch

    backend: Any = "threads" if threads else "processes"
    for i, out in iter_batch(scenarios, plant, workers=workers, run=run, backend=backend,
                             pool=pool):
        yield i, failure_row(out.error) if isinstance(out, RunFailure) else out


def _ray():
    try:
        import ray
    except ImportError:
        raise ConfigurationError(
            "--backend ray needs Ray: pip install 'carsim[ray]' (on every node of the"
            " cluster)") from None
    return ray


def run_ray(scenarios: Sequence[Scenario], run: Callable[[Scenario], dict[str, Any]],
            address: str | None, max_in_flight: int | None = None,
            ) -> Iterator[tuple[int, dict[str, Any]]]:
    """One Ray task per scenario (one CPU each); ``address`` None starts a local Ray.

    At most ``max_in_flight`` tasks are submitted at once (default: twice the cluster's
    CPUs), so an interrupted driver loses only those.
    """
    ray = _ray()
    with ray_session(address):
        task = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
        limit = max_in_flight or max(2, 2 * int(ray.cluster_resources().get("CPU", 1)))
        run_ref = ray.put(run)
        pending: dict[Any, int] = {}
        todo = iter(range(len(scenarios)))

        def fill() -> None:
            while len(pending) < limit:
                i = next(todo, None)
                if i is None:
                    return
                pending[task.remote(run_ref, scenarios[i])] = i

        fill()
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                try:
                    yield i, ray.get(ref)
                except Exception as exc:  # the task or its worker died
                    yield i, failure_row(exc)
            fill()


@contextlib.contextmanager
def ray_session(address: str | None) -> Iterator[None]:
    """Ray connected (``address`` None: a local Ray started) for the block; shut down after
    it only if it was started here, so nested sessions (a boundary search's rounds) share
    one."""
    ray = _ray()
    started_here = False
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
        started_here = True
    try:
        yield
    finally:
        if started_here:
            ray.shutdown()


def _ray_task(run: Callable[[Scenario], dict[str, Any]], scenario: Scenario) -> dict[str, Any]:
    return run(scenario)
