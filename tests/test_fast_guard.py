"""carsim.fast.guard: a MuJoCo error inside compiled code becomes a status, not an exit.

The error provoked throughout: a 40-link chain compiled with ``<size memory="6K"/>`` (enough
to compile and to make ``mjData``, 4.25K-8.5K in MuJoCo 4.1) whose first step overflows
MuJoCo's stack (``mj_stackAlloc: out of memory``, an ``mju_error``). The tests that provoke
it in this process first need the same probe to have passed in a subprocess
(:func:`survives`): a regression then fails the tests instead of exiting pytest.
"""

from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pytest

numba = pytest.importorskip("numba")

import llvmlite.binding as llvm  # noqa: E402

from carsim.fast import guard, mjbind  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_LINK = ('<body pos="0 0 0.1"><joint type="hinge" axis="0 1 0"/>'
         '<geom type="capsule" size=".02" fromto="0 0 0 0 0 .1"/>')
#: Compiles and makes mjData, then overflows the stack in the first mj_step2 / mj_step1.
OVERFLOW_XML = ('<mujoco><size memory="6K"/><worldbody>' + _LINK * 40 + "</body>" * 40
                + "</worldbody></mujoco>")
OVERFLOW_TEXT = "mj_stackAlloc: out of memory"

# The probe, run in a fresh interpreter: a cached (on-disk) njit function steps the overflowing
# model through the guard and prints the outcome; argv[1] == "unarmed" steps it without the
# guard's jump point instead (inside installed()), which must end the process as MuJoCo does.
_PROBE = f'''
import json, sys
import mujoco, numba
from carsim.fast import guard, mjbind

@numba.njit(cache=True, nogil=True)
def guarded(mp, dp, n):
    for k in range(n):
        s = guard.guarded_step21(mp, dp)
        if s != 0:
            return s, k
    return 0, n

@numba.njit(nogil=True)
def unguarded(mp, dp):
    mjbind.mj_step2(mp, dp)
    mjbind.mj_step1(mp, dp)

m = mujoco.MjModel.from_xml_string({OVERFLOW_XML!r})
d = mujoco.MjData(m)
with guard.installed():
    if sys.argv[1:] == ["unarmed"]:
        unguarded(m._address, d._address)
        print("survived an unguarded error")
        sys.exit(3)
    status, k = guarded(m._address, d._address, 5)
print(json.dumps({{"status": status, "k": k, "message": guard.last_error(),
                  "hits": sum(guarded.stats.cache_hits.values()), "time": d.time}}))
'''


def _run_probe(tmp: Path, *args: str) -> subprocess.CompletedProcess[str]:
    script = tmp / "guard_probe.py"
    script.write_text(_PROBE)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(tmp)]),
               NUMBA_CACHE_DIR=str(tmp / "numba_cache"))
    # cwd: MuJoCo's default handler appends to ./MUJOCO_LOG.TXT
    return subprocess.run([sys.executable, str(script), *args], capture_output=True,
                          text=True, timeout=300, cwd=tmp, env=env, check=False)


def _bindings_error(model: mujoco.MjModel) -> str:
    """The ``mujoco.FatalError`` text of mj_step2 then mj_step1 on fresh data."""
    d = mujoco.MjData(model)
    with pytest.raises(mujoco.FatalError) as exc:
        mujoco.mj_step2(model, d)
        mujoco.mj_step1(model, d)
    return str(exc.value)


@pytest.fixture(scope="module")
def survives(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """The probe's outcome in a subprocess; fails (here, not by exiting) if it died."""
    p = _run_probe(tmp_path_factory.mktemp("probe"))
    if p.returncode != 0:
        pytest.fail(f"the guard did not survive a MuJoCo error in a subprocess (exit code"
                    f" {p.returncode}):\n{p.stdout}\n{p.stderr}")
    out: dict[str, object] = json.loads(p.stdout.strip().splitlines()[-1])
    return out


@numba.njit(nogil=True)
def _guarded(mp: int, dp: int, ctrl: np.ndarray, n: int) -> tuple[int, int]:
    for k in range(n):
        if ctrl.shape[0]:
            ctrl[0] = 0.5 + 1e-3 * k
        s = guard.guarded_step21(mp, dp)
        if s != guard.STEP_OK:
            return s, k
    return guard.STEP_OK, n


@numba.njit(nogil=True)
def _plain(mp: int, dp: int, ctrl: np.ndarray, n: int) -> None:
    for k in range(n):
        if ctrl.shape[0]:
            ctrl[0] = 0.5 + 1e-3 * k
        mjbind.mj_step2(mp, dp)
        mjbind.mj_step1(mp, dp)



def _overflow() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(OVERFLOW_XML)
    return m, mujoco.MjData(m)


def _tls_handler() -> int | None:
    """MuJoCo's thread-local log handler of the calling thread (NULL: None)."""
    set_tls = ctypes.CDLL(mjbind.LIB_PATH)._mjPRIVATE_setTlsLogHandler
    set_tls.argtypes = [ctypes.c_void_p]
    set_tls.restype = ctypes.c_void_p
    current = set_tls(None)
    set_tls(current)
    return current  # type: ignore[no-any-return]


_NO_CTRL = np.zeros(0)


@pytest.mark.slow
def test_error_in_a_subprocess_is_a_status_with_mujocos_message(
        survives: dict[str, object]) -> None:
    model, _ = _overflow()
    assert survives["status"] == guard.STEP_MUJOCO_ERROR and survives["k"] == 0
    assert survives["message"] == _bindings_error(model)
    assert OVERFLOW_TEXT in str(survives["message"])


@pytest.mark.slow
def test_cached_compiled_caller_resolves_the_guard_in_a_fresh_process(
        tmp_path: Path) -> None:
    first = _run_probe(tmp_path)
    second = _run_probe(tmp_path)  # loads `guarded` from the on-disk cache
    outs = []
    for p in (first, second):
        assert p.returncode == 0, p.stderr
        outs.append(json.loads(p.stdout.strip().splitlines()[-1]))
    assert outs[0]["hits"] == 0 and outs[1]["hits"] > 0
    assert outs[0]["status"] == outs[1]["status"] == guard.STEP_MUJOCO_ERROR
    assert outs[0]["message"] == outs[1]["message"]


@pytest.mark.slow
def test_error_without_an_armed_step_still_ends_the_process_as_mujoco_does(
        tmp_path: Path) -> None:
    # installed() forwards what it does not catch to MuJoCo's default handler (print, exit)
    p = _run_probe(tmp_path, "unarmed")
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    assert "ERROR" in p.stderr and OVERFLOW_TEXT in p.stderr
    assert "survived" not in p.stdout


@pytest.mark.slow  # the subprocess probe first
def test_error_in_a_compiled_call_is_caught_in_process(survives: dict[str, object]) -> None:
    m, d = _overflow()
    expected = _bindings_error(m)
    with guard.installed():
        assert guard.last_error() is None
        assert _guarded(m._address, d._address, _NO_CTRL, 5) == (guard.STEP_MUJOCO_ERROR, 0)
        assert guard.error_count() == 1
        assert guard.last_error() == expected
        # the process goes on; reset, the same data fails the same way again
        mujoco.mj_resetData(m, d)
        assert _guarded(m._address, d._address, _NO_CTRL, 5) == (guard.STEP_MUJOCO_ERROR, 0)
        assert guard.error_count() == 2
    assert guard.last_error() == expected  # still readable after the block
    with guard.installed():
        assert guard.last_error() is None and guard.error_count() == 0  # a new block: cleared


@pytest.mark.slow  # the subprocess probe first
def test_bindings_errors_inside_the_block_still_raise(survives: dict[str, object]) -> None:
    m, d = _overflow()
    with guard.installed():
        with pytest.raises(mujoco.FatalError, match=OVERFLOW_TEXT):
            mujoco.mj_step(m, d)
        assert guard.error_count() == 0  # the bindings caught that one, not the guard
        mujoco.mj_resetData(m, d)
        assert _guarded(m._address, d._address, _NO_CTRL, 1)[0] == guard.STEP_MUJOCO_ERROR


def test_not_installed_returns_a_status_without_stepping(shipped_car: Callable[[], tuple]) -> None:
    m, d = shipped_car()
    t0 = d.time
    assert not guard.is_installed()
    assert _guarded(m._address, d._address, _NO_CTRL, 3) == (guard.STEP_NOT_INSTALLED, 0)
    assert d.time == t0


def test_guarded_steps_are_bit_identical_to_mj_step2_then_mj_step1(
        shipped_car: Callable[[], tuple]) -> None:
    m, da = shipped_car()
    _, db = shipped_car()
    n = 300
    with guard.installed():
        assert _guarded(m._address, da._address, da.ctrl, n) == (guard.STEP_OK, n)
    _plain(m._address, db._address, db.ctrl, n)
    assert da.time == db.time > 0.0
    for name in ("qpos", "qvel", "act", "ctrl", "sensordata", "qacc_warmstart"):
        assert np.array_equal(getattr(da, name), getattr(db, name)), name


def test_warnings_are_counted_and_reported_as_through_the_bindings(
        capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        shipped_car: Callable[[], tuple]) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo's default handler appends to ./MUJOCO_LOG.TXT
    m, dg = shipped_car()
    _, db = shipped_car()
    dg.qvel[0] = db.qvel[0] = np.nan
    capfd.readouterr()
    with guard.installed():
        assert _guarded(m._address, dg._address, _NO_CTRL, 2) == (guard.STEP_OK, 2)
    guarded_err = capfd.readouterr().err
    for _ in range(2):
        mujoco.mj_step2(m, db)
        mujoco.mj_step1(m, db)
    bindings_err = capfd.readouterr().err
    bad = int(mujoco.mjtWarning.mjWARN_BADQPOS)  # mj_step2 integrated the NaN into qpos
    assert dg.warning.number[bad] >= 1
    assert np.array_equal(dg.warning.number, db.warning.number)
    assert "WARNING" in guarded_err and guarded_err == bindings_err
    assert guard.error_count() == 0


def test_installed_nests_per_thread_and_restores_the_handler() -> None:
    handler = llvm.address_of_symbol("carsim_log_handler")
    assert handler and _tls_handler() is None
    seen: list[tuple[bool, int | None]] = []

    def other() -> None:
        seen.append((guard.is_installed(), _tls_handler()))

    with guard.installed():
        assert _tls_handler() == handler and guard.is_installed()
        with guard.installed():
            assert _tls_handler() == handler
            t = threading.Thread(target=other)
            t.start()
            t.join()
        assert _tls_handler() == handler and guard.is_installed()
    assert _tls_handler() is None and not guard.is_installed()
    assert seen == [(False, None)]


@pytest.mark.slow
def test_two_threads_at_once_one_erroring(
        survives: dict[str, object], shipped_car: Callable[[], tuple]) -> None:
    n = 3000
    m, d = shipped_car()
    _, ref = shipped_car()
    _plain(m._address, ref._address, ref.ctrl, n)
    mb, db = _overflow()
    expected = _bindings_error(mb)
    start = threading.Barrier(2)
    good_done = threading.Event()
    out: dict[str, object] = {}

    def good() -> None:
        with guard.installed():
            start.wait()
            out["good"] = (_guarded(m._address, d._address, d.ctrl, n), guard.error_count(),
                           guard.last_error())
        good_done.set()

    def bad() -> None:
        codes = []
        with guard.installed():
            start.wait()
            while not good_done.is_set() or len(codes) < 50:
                mujoco.mj_resetData(mb, db)
                codes.append(_guarded(mb._address, db._address, _NO_CTRL, 5))
            out["bad"] = (codes, guard.error_count(), guard.last_error())

    threads = [threading.Thread(target=good), threading.Thread(target=bad)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out["good"] == ((guard.STEP_OK, n), 0, None)
    assert np.array_equal(d.qpos, ref.qpos) and np.array_equal(d.qvel, ref.qvel)
    codes, count, message = out["bad"]  # type: ignore[misc]
    assert set(codes) == {(guard.STEP_MUJOCO_ERROR, 0)} and count == len(codes)
    assert message == expected
