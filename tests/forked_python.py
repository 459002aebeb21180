"""Run ``python SCRIPT ARGS`` for the tests without paying Python's start-up each time.

Each ``train.py``/``eval.py`` process spends several seconds importing torch, tensordict,
TorchRL, Gymnasium and Hydra before it does anything, and the suite starts a few hundred of
them. ``run_python`` hands each command to a server process (one per pytest process) that
imported those modules once and forks a child per command: the child runs the script as
``__main__`` with the command's arguments, working directory and standard streams, exactly
as ``python SCRIPT ARGS`` would from there on, and exits with the script's exit status.

The fork is used only where it cannot differ from a fresh interpreter. The server runs in
the environment the command would get (the modules read some variables at import time): when
the caller's environment has changed since the server started, a new server starts in it.
On a machine with CUDA (a process that forked from one that touched the CUDA driver cannot
use it), with an ``env`` of the command's own, if the server fails, or with
``WALKER_TESTS_FORK=0``, each command runs as a real ``subprocess.run``. Commands that need
a signal sent to them mid-run (``subprocess.Popen``) are started by the tests themselves.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

# what train.py, eval.py and the scripts import before their first line of work
PRELOADED_MODULES = (
    "torch",
    "tensordict",
    "torchrl.collectors",
    "torchrl.data",
    "torchrl.envs",
    "torchrl.objectives",
    "gymnasium.envs.box2d",
    "hydra",
    "omegaconf",
    "walker_rl.cli",
    "walker_rl.training",
    "walker_rl.evaluation",
)


def run_python(
    args: list[str], cwd: Path, timeout: float | None = None, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """``subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
    timeout=timeout, env=env)``, forked from the preloaded server where that is the same."""
    if env is None and _SERVER.usable():
        result = _SERVER.run(args, cwd, timeout)
        if result is not None:
            return result
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )


class _Server:
    """The client side: starts ``python forked_python.py`` on first use (and again in a changed
    environment) and hands it one command at a time."""

    def __init__(self) -> None:
        self._process: subprocess.Popen | None = None
        self._environment: dict[str, str] | None = None
        self._lock = threading.Lock()
        self._stop_registered = False
        self._broken = os.environ.get("WALKER_TESTS_FORK", "1") == "0" or _has_cuda()

    def usable(self) -> bool:
        return not self._broken

    def run(
        self, args: list[str], cwd: Path, timeout: float | None
    ) -> subprocess.CompletedProcess | None:
        with self._lock:
            if _environment() != self._environment:
                self._stop()  # preloaded under other variables, or not started yet
            if self._process is None and not self._start():
                return None
            with tempfile.TemporaryDirectory() as folder:
                out, err = Path(folder, "stdout"), Path(folder, "stderr")
                request = {
                    "args": args,
                    "cwd": str(cwd),
                    "environment": dict(os.environ),
                    "stdout": str(out),
                    "stderr": str(err),
                }
                try:
                    self._process.stdin.write(json.dumps(request) + "\n")
                    self._process.stdin.flush()
                    pid = json.loads(self._process.stdout.readline())["pid"]
                except (OSError, ValueError, KeyError):
                    self._give_up()
                    return None
                timer = None if timeout is None else threading.Timer(timeout, _kill, (pid,))
                if timer is not None:
                    timer.start()
                try:
                    reply = json.loads(self._process.stdout.readline())
                except (OSError, ValueError):
                    self._give_up()
                    raise
                finally:
                    if timer is not None:
                        timer.cancel()
                if timeout is not None and reply["returncode"] == -signal.SIGKILL:
                    raise subprocess.TimeoutExpired([sys.executable, *args], timeout)
                return subprocess.CompletedProcess(
                    [sys.executable, *args],
                    reply["returncode"],
                    out.read_text(errors="replace"),
                    err.read_text(errors="replace"),
                )

    def _start(self) -> bool:
        try:
            self._process = subprocess.Popen(
                [sys.executable, __file__],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
                cwd=Path(__file__).resolve().parent.parent,
            )
            ready = json.loads(self._process.stdout.readline())
        except (OSError, ValueError):
            self._give_up()
            return False
        if not ready.get("ready"):
            self._give_up()
            return False
        self._environment = _environment()
        if not self._stop_registered:
            atexit.register(self._stop)
            self._stop_registered = True
        return True

    def _give_up(self) -> None:
        self._broken = True
        self._stop()

    def _stop(self) -> None:
        if self._process is not None and self._process.poll() is None:
            self._process.kill()
            self._process.wait()
        self._process = None


def _has_cuda() -> bool:
    import torch

    return torch.cuda.is_available()


def _environment() -> dict[str, str]:
    """The environment a command would get, less what pytest changes from test to test."""
    return {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"}


def _kill(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)


_SERVER = _Server()


def _serve() -> None:
    """The server side: preload, say ready, then fork one child per request line."""
    import importlib

    requests = sys.stdin
    replies = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # whatever an import prints stays off the reply channel
    for name in PRELOADED_MODULES:
        importlib.import_module(name)
    replies.write(json.dumps({"ready": True}) + "\n")
    replies.flush()
    for line in requests:
        request = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            replies.close()
            _child(request)
        replies.write(json.dumps({"pid": pid}) + "\n")
        replies.flush()
        _, status = os.waitpid(pid, 0)
        replies.write(json.dumps({"returncode": _returncode(status)}) + "\n")
        replies.flush()


def _returncode(status: int) -> int:
    """As ``subprocess`` reports it: the exit status, or minus the signal that ended it."""
    if os.WIFSIGNALED(status):
        return -os.WTERMSIG(status)
    return os.WEXITSTATUS(status)


def _child(request: dict) -> None:
    """Become ``python ARGS`` in the request's directory with its streams; never returns."""
    import runpy

    code = 1
    try:
        os.environ.clear()
        os.environ.update(request["environment"])
        os.chdir(request["cwd"])
        stdin = os.open(os.devnull, os.O_RDONLY)
        stdout = os.open(request["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        stderr = os.open(request["stderr"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        # the same stream objects on new files: loggers made at import (TorchRL's) hold them
        for source, target in ((stdin, 0), (stdout, 1), (stderr, 2)):
            os.dup2(source, target)
            os.close(source)
        args = request["args"]
        try:
            if args[0] == "-m":
                sys.argv = [args[1], *args[2:]]
                sys.path[0] = os.getcwd()
                runpy.run_module(args[1], run_name="__main__", alter_sys=True)
            else:
                script = Path(args[0]).resolve()  # python's __file__ for a script
                sys.argv = list(args)
                sys.path[0] = str(script.parent)
                runpy.run_path(str(script), run_name="__main__")
            code = 0
        except SystemExit as exit_request:
            code = _exit_code(exit_request.code)
        except BaseException:
            sys.excepthook(*sys.exc_info())
            code = 1
        atexit._run_exitfuncs()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _exit_code(code: object) -> int:
    """What the interpreter exits with for ``sys.exit(code)``."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return 1


if __name__ == "__main__":
    _serve()
