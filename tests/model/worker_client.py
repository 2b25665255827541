"""Run load requests in a `loading_worker.py` subprocess, restarting it after a crash."""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
from pathlib import Path

WORKER = Path(__file__).with_name("loading_worker.py")


class LoadingWorker:
    """A persistent worker process; `run(request)` returns its answer, or
    {"outcome": "crash", "returncode": ...} / {"outcome": "hang"} when the process died or
    did not answer within `timeout_s`, after which a fresh process is started."""

    def __init__(self, cwd: Path, timeout_s: float = 60.0) -> None:
        self.cwd, self.timeout_s = cwd, timeout_s
        self.process: subprocess.Popen | None = None

    def _start(self) -> subprocess.Popen:
        env = dict(os.environ, PYTHONFAULTHANDLER="1")
        return subprocess.Popen([sys.executable, str(WORKER)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, cwd=self.cwd, env=env, text=True, bufsize=1)

    def run(self, request: dict) -> dict:
        """Send one request; wait for the answer."""
        if self.process is None or self.process.poll() is not None:
            self.process = self._start()
        process = self.process
        try:
            process.stdin.write(json.dumps(request) + "\n")
            process.stdin.flush()
        except BrokenPipeError:
            return self._dead()
        ready, _, _ = select.select([process.stdout], [], [], self.timeout_s)
        if not ready:
            process.kill()
            process.wait()
            self.process = None
            return {"outcome": "hang"}
        line = process.stdout.readline()
        if not line:
            return self._dead()
        return json.loads(line)

    def _dead(self) -> dict:
        assert self.process is not None
        returncode = self.process.wait()
        self.process = None
        return {"outcome": "crash", "returncode": returncode}

    def close(self) -> None:
        """Stop the worker (it exits when its stdin closes)."""
        if self.process is not None:
            self.process.stdin.close()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
            self.process = None
