"""A YADE process that runs many impacts one after another: no start-up per impact.

``scene.py --serve`` reads one request per line on its stdin (the paths of an impact's input and
output JSON), runs it on a scene rebuilt from nothing (``O.reset()``), writes the output and
waits for the next. The host keeps the guarantees of one process per impact:

- a crash of the process (no output, process gone) is that impact's ``crashed`` status, and
  the next impact gets a new process;
- a hang past the impact's hard limit kills the process: that impact's ``timeout``;
- nothing of one impact reaches the next one's answer: every scene is built from an empty
  ``Omega`` (``tests/test_worker.py`` checks that an impact run after another in one process
  gives the same numbers, bit for bit, as in a fresh process);
- a process serves at most ``IMPACTS_PER_PROCESS`` impacts, so that what YADE keeps of each
  one does not grow without bound over a campaign.

A worker belongs to one thread; ``thread_worker()`` gives each thread its own, started on first
use and stopped when its stdin closes (the host exiting) or by ``close()``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import tempfile
import threading
import time
import weakref
from pathlib import Path

POLL_INTERVAL = 0.02  # s between looks at the output file and the process
# YADE's O.reset() does not hand back all of an impact's memory: a campaign's workers grew by
# gigabytes over a few hundred impacts each. A process serves this many impacts and is then
# replaced (the next impact pays one start-up: small next to this many impacts' time).
IMPACTS_PER_PROCESS = 50
TEARDOWN_ALLOWANCE = 30.0  # s beyond an impact's timeout before its process is killed


class SceneWorker:
    """One ``yade -n -x scene.py --serve`` process and its private directory."""

    def __init__(self, executable: str, scene: Path, threads: int = 1):
        self.executable, self.scene, self.threads = executable, scene, threads
        self.process: subprocess.Popen | None = None
        self.impacts = 0  # impacts run by the current process
        self._directory = tempfile.TemporaryDirectory(prefix="rockbounce-worker-")
        self.work = Path(self._directory.name)
        self._finalizer = weakref.finalize(self, SceneWorker._stop, None, self._directory)

    def _start(self) -> None:
        env = dict(os.environ, HOME=str(self.work), TMPDIR=str(self.work), OMP_NUM_THREADS=str(self.threads))
        env.pop("DISPLAY", None)
        self.log = self.work / "yade.log"
        with open(self.log, "ab") as log:
            self.process = subprocess.Popen(
                [self.executable, "-n", "-x", "-j", str(self.threads), str(self.scene), "--serve"],
                cwd=self.work,
                env=env,
                stdin=subprocess.PIPE,
                stdout=log,
                stderr=subprocess.STDOUT,
                text=True,
                start_new_session=True,
            )
        self.impacts = 0
        self._finalizer.detach()
        self._finalizer = weakref.finalize(self, SceneWorker._stop, self.process, self._directory)

    @staticmethod
    def _stop(process, directory) -> None:
        if process is not None and process.poll() is None:
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            process.wait()
        directory.cleanup()

    def _kill(self) -> None:
        if self.process is not None and self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        self.process = None

    def close(self) -> None:
        """Stop the process and remove the directory."""
        self._kill()
        self._finalizer()

    def run(self, spec: dict, timeout: float | None) -> tuple[dict, str, float]:
        """Run one impact: (raw result, the process' output during it, wall time [s]).

        The wall time counts building and running the scene, not YADE's start-up (paid once
        per process)."""
        if self.process is not None and self.impacts >= IMPACTS_PER_PROCESS:
            self._kill()
        if self.process is None or self.process.poll() is not None:
            self._start()
        number = self.impacts
        self.impacts += 1
        request, output = self.work / f"input-{number}.json", self.work / f"output-{number}.json"
        request.write_text(json.dumps(spec))
        log_start = self.log.stat().st_size
        started = time.monotonic()
        try:
            self.process.stdin.write(json.dumps({"input": str(request), "output": str(output)}) + "\n")
            self.process.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # the process died before the request: found below
        hard_limit = None if timeout is None else timeout + TEARDOWN_ALLOWANCE
        raw = None
        while raw is None:
            if output.exists():
                raw = json.loads(output.read_text())
            elif self.process.poll() is not None:
                raw = {
                    "status": "crashed",
                    "message": f"yade exited with code {self.process.returncode} and wrote no result",
                }
                self.process = None
            elif hard_limit is not None and time.monotonic() - started > hard_limit:
                elapsed = time.monotonic() - started
                self._kill()
                raw = {"status": "timeout", "message": f"killed after {elapsed:.1f} s (limit {timeout} s)"}
            else:
                time.sleep(POLL_INTERVAL)
        elapsed = time.monotonic() - started
        with open(self.log, "rb") as log:
            log.seek(log_start)
            text = log.read().decode(errors="replace")
        for path in (request, output):
            path.unlink(missing_ok=True)
        return raw, text, elapsed


_local = threading.local()


def thread_worker(executable: str, scene: Path, threads: int) -> SceneWorker:
    """The calling thread's worker for ``(executable, scene, threads)``, started on first use."""
    workers = getattr(_local, "workers", None)
    if workers is None:
        workers = _local.workers = {}
    key = (executable, str(scene), threads)
    if key not in workers:
        workers[key] = SceneWorker(executable, scene, threads)
    return workers[key]
