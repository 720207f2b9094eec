"""Real Ctrl-C: subprocesses running long simulations are sent SIGINT and must stop promptly with
``KeyboardInterrupt`` (the CLI with exit code 130 and nothing written), leaving no threads behind; and
a Rust panic surfaces as :class:`usvdyn.InternalError`, not a crash.

The limits are about responsiveness (bounded waits), not speed: they are generous so that the tests
hold on a loaded 2-core machine. The README promises "Ctrl-C stops a simulation within a fraction of
a second"; the tests allow ``STOP_WITHIN`` seconds.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

import usvdyn

pytestmark = pytest.mark.skipif(
    sys.platform == "win32" or not os.path.isdir("/proc/self/task"), reason="needs POSIX signals and /proc"
)

#: Seconds from SIGINT to the KeyboardInterrupt (and to the process exit).
STOP_WITHIN = 5.0
#: Seconds the work runs before the signal.
RUN_BEFORE_SIGNAL = 1.5
#: Seconds to wait for a subprocess to get ready (interpreter start and imports on a loaded machine).
STARTUP = 60.0
#: A scenario of about 1e8 RK4 steps (a minute of work): it cannot finish before the signal.
LONG = "usvdyn.Scenario.paper(duration=1e5, record_every=100000)"

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: Preamble of the child scripts: thread counting and timestamps.
PRELUDE = """
import os, sys, threading, time
import usvdyn

def native_threads():
    return len(os.listdir("/proc/self/task"))

def say(*words):
    print(*words, flush=True)

def settle(base, timeout=5.0):
    # Worker threads (the scoped thread, rayon's pool) may take a moment to exit after a return.
    deadline = time.monotonic() + timeout
    while native_threads() > base and time.monotonic() < deadline:
        time.sleep(0.01)
    return native_threads()
"""


class Child:
    """A Python subprocess whose stdout lines are collected with their arrival times."""

    def __init__(self, args: list[str], cwd: Path | None = None) -> None:
        self.proc = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
            cwd=cwd,
        )
        self.lines: queue.Queue[tuple[float, str]] = queue.Queue()
        self.seen: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    @classmethod
    def script(cls, body: str, cwd: Path | None = None) -> Child:
        return cls([sys.executable, "-c", PRELUDE + textwrap.dedent(body)], cwd=cwd)

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put((time.monotonic(), line.strip()))

    def wait_line(self, prefix: str, timeout: float) -> tuple[float, str]:
        """The first line starting with ``prefix`` (fails after ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                pytest.fail(f"no {prefix!r} line within {timeout} s; got {self.seen}; {self.stop()}")
            try:
                t, line = self.lines.get(timeout=min(left, 0.1))
            except queue.Empty:
                if self.proc.poll() is not None and self.lines.empty():
                    pytest.fail(f"exited ({self.proc.returncode}) before {prefix!r}; got {self.seen}; {self.stop()}")
                continue
            self.seen.append(line)
            if line.startswith(prefix):
                return t, line

    def interrupt(self) -> float:
        self.proc.send_signal(signal.SIGINT)
        return time.monotonic()

    def wait_exit(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self) -> str:
        """Kill the child if it still runs; return its stderr (for messages)."""
        if self.proc.poll() is None:
            self.proc.kill()
        try:
            _, err = self.proc.communicate(timeout=10)
        except (subprocess.TimeoutExpired, ValueError):
            err = ""
        return f"stderr: {(err or '').strip()[-2000:]}"


def _fields(line: str) -> dict[str, str]:
    return dict(w.split("=", 1) for w in line.split()[1:])


def _interrupt_and_check(body: str) -> None:
    """Run ``body`` (which prints READY, then works until KeyboardInterrupt, then prints CAUGHT and
    CLEAN lines), send SIGINT and check it stops in time with no thread left."""
    child = Child.script(body)
    try:
        child.wait_line("READY", STARTUP)
        time.sleep(RUN_BEFORE_SIGNAL)
        assert child.proc.poll() is None, f"the work ended before the signal: {child.stop()}"
        sent = child.interrupt()
        caught_at, _ = child.wait_line("CAUGHT", STOP_WITHIN + 1)
        assert caught_at - sent < STOP_WITHIN, f"KeyboardInterrupt {caught_at - sent:.2f} s after SIGINT"
        _, clean = child.wait_line("CLEAN", 10)
        f = _fields(clean)
        assert f["py_threads"] == "1", f"Python threads left running: {clean}"
        assert int(f["native"]) <= int(f["base"]), f"native threads left running: {clean}"
        code = child.wait_exit(STOP_WITHIN)
        assert code is not None, f"the process did not exit after the interrupt; {child.stop()}"
        assert time.monotonic() - sent < STOP_WITHIN + 2
        assert code == 0, child.stop()
    finally:
        child.stop()


def test_ctrl_c_stops_simulate() -> None:
    _interrupt_and_check(
        f"""
        s = {LONG}
        base = native_threads()
        say("READY")
        try:
            usvdyn.simulate(s)
        except KeyboardInterrupt:
            say("CAUGHT")
        else:
            say("FINISHED")
            sys.exit(3)
        say(f"CLEAN py_threads={{threading.active_count()}} native={{settle(base)}} base={{base}}")
        # The engine is still usable after an interrupt.
        run = usvdyn.simulate(usvdyn.Scenario.paper(duration=0.1))
        assert run.finite()
        """
    )


@pytest.mark.parametrize(
    "progress",
    [
        "False",
        pytest.param("lambda done, total: calls.append(done)", id="callback"),
        pytest.param("True", id="text-bar"),
    ],
    ids=lambda p: "no-progress" if p == "False" else p,
)
def test_ctrl_c_stops_simulate_many(progress: str) -> None:
    _interrupt_and_check(
        f"""
        scenarios = [{LONG} for _ in range(4)]
        base = native_threads()
        calls = []
        say("READY")
        try:
            usvdyn.simulate_many(scenarios, threads=2, progress={progress})
        except KeyboardInterrupt:
            say("CAUGHT")
        else:
            say("FINISHED")
            sys.exit(3)
        say(f"CLEAN py_threads={{threading.active_count()}} native={{settle(base)}} base={{base}}")
        runs = usvdyn.simulate_many([usvdyn.Scenario.paper(duration=0.1)] * 3, threads=2)
        assert all(isinstance(r, usvdyn.Run) for r in runs)
        """
    )


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize("existing", [False, True], ids=["fresh", "force-over-existing"])
def test_ctrl_c_stops_the_cli_and_writes_nothing(tmp_path: Path, existing: bool) -> None:
    scenario = tmp_path / "long.toml"
    usvdyn.Scenario.paper(duration=1e5, record_every=100000).save_toml(scenario)
    out = tmp_path / "out"
    before: dict[str, bytes] = {}
    if existing:
        # Earlier results: an interrupted --force run must leave them exactly as they were.
        out.mkdir()
        for name in ("summary.json", "fig1.png", "run.csv"):
            (out / name).write_bytes(f"old {name}\n".encode())
        before = {p.name: p.read_bytes() for p in out.iterdir()}
    args = [sys.executable, "-m", "usvdyn.cli", "run", str(scenario), "--out", str(out)]
    child = Child([*args, "--force"] if existing else args, cwd=tmp_path)
    try:
        # The CLI says when it starts the simulation (it creates --out only to write results).
        child.wait_line("usvdyn: running", STARTUP)
        time.sleep(RUN_BEFORE_SIGNAL)
        assert child.proc.poll() is None, f"the CLI ended before the signal: {child.stop()}"
        sent = child.interrupt()
        code = child.wait_exit(STOP_WITHIN)
        assert code is not None, f"the CLI did not exit within {STOP_WITHIN} s of SIGINT; {child.stop()}"
        assert time.monotonic() - sent < STOP_WITHIN
        err = child.stop()
        assert code == 130, err
        assert "interrupted" in err and "Traceback" not in err, err
    finally:
        child.stop()
    if existing:
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    else:
        assert not out.exists() or _tree(out) == [], "an interrupted run wrote to --out"
    leftovers = [p for p in _tree(tmp_path) if ".usvdyn-" in p]
    assert leftovers == [], f"temporary files or staging directories left: {leftovers}"


def test_a_rust_panic_is_an_internal_error_in_process() -> None:
    with pytest.raises(usvdyn.InternalError, match="deliberate test panic") as info:
        usvdyn._core._panic_for_test()
    assert isinstance(info.value, usvdyn.UsvError) and isinstance(info.value, RuntimeError)
    # The module keeps working after the panic.
    assert usvdyn.simulate(usvdyn.Scenario.paper(duration=0.1)).finite()


def test_a_rust_panic_does_not_crash_the_interpreter() -> None:
    child = Child.script(
        """
        try:
            usvdyn._core._panic_for_test()
        except usvdyn.InternalError as e:
            say("CAUGHT", type(e).__name__, isinstance(e, usvdyn.UsvError))
        say("ALIVE", usvdyn.simulate(usvdyn.Scenario.paper(duration=0.1)).finite())
        """
    )
    try:
        code = child.wait_exit(STARTUP)
        _, caught = child.wait_line("CAUGHT", 5)
        _, alive = child.wait_line("ALIVE", 5)
        assert caught == "CAUGHT InternalError True"
        assert alive == "ALIVE True"
        assert code == 0, child.stop()
    finally:
        child.stop()


def test_a_gauss_markov_run_with_a_tiny_knot_spacing_is_refused_up_front() -> None:
    # Regression: 1e15 knots inside one RK4 stage used to hang where Ctrl-C could not reach.
    with pytest.raises(usvdyn.ResourceLimitError, match="knots"):
        usvdyn.Scenario.paper(duration=1.0, disturbance=usvdyn.GaussMarkovDisturbance(dt_knot=1e-300))
