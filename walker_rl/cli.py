"""Checks of a ``train.py``/``eval.py`` command line that Hydra would otherwise report in
several lines of its own: an unknown key, an unknown config-group option and an output
directory that cannot be written, and (``output_dir_error``, for ``train.py``) an output
directory that Hydra's own files would write over. Each problem is one line naming the key,
the value and what is allowed.
Also ``quiet_library_logs``, which keeps TorchRL's INFO lines out of a run's output, and
``run_entry_point``, which both entry points call: the checks, then ``main``, then a Ctrl-C
ended in one line; and ``fail``, which ends a refused job in one line (and, in a multirun,
fails that job only).
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import tempfile
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any

from walker_rl.config_loading import is_set, unknown_key_error
from walker_rl.resume import existing_run_error, holds_run

INTERRUPTED_EXIT_CODE = 130  # as a shell reports a process ended by SIGINT
# train.py's and eval.py's exit codes: by the status a run ended with, or why it never started
# (bad_input: a refused value, config, checkpoint or run directory; non_finite: a loss or Q
# estimate became NaN or infinite)
EXIT_CODES = {"interrupted": INTERRUPTED_EXIT_CODE, "failed": 1, "bad_input": 2, "non_finite": 3}
# keys whose value is a directory the run writes into
OUTPUT_DIR_KEYS = ("hydra.run.dir", "hydra.sweep.dir", "resume")


def group_options(conf_dir: Path) -> dict[str, list[str]]:
    """``{group: [option, ...]}`` for every config group directory of ``conf_dir``."""
    return {
        group.name: sorted(p.stem for p in group.glob("*.yaml"))
        for group in sorted(conf_dir.iterdir())
        if group.is_dir() and group.name != "hydra"
    }


def _assignments(argv: Sequence[str]) -> list[tuple[str, str]]:
    """``(key, value)`` of each ``key=value`` of ``argv``, the key as typed (``+``/``~`` kept)."""
    return [arg.partition("=")[::2] for arg in argv if not arg.startswith("-") and "=" in arg]


def _overrides(argv: Sequence[str]) -> list[tuple[str, str]]:
    return [(key.lstrip("+~"), value) for key, value in _assignments(argv)]


def _sweep_values(value: str) -> list[str]:
    """The options of ``a,b,c``; nothing for sweep functions such as ``choice(a,b)``."""
    if "(" in value or "$" in value:
        return []
    return [v.strip() for v in value.split(",") if v.strip()]


def _unwritable(directory: Path) -> str | None:
    """Why ``directory`` cannot be created and written, or None if it can."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as error:
        return error.strerror or type(error).__name__
    return None


def _unknown_override_key(argv: Sequence[str], groups: Collection[str], config: type) -> str | None:
    """The error for the first override that sets a key ``config`` does not have, or None.

    Group choices (``env=hardcore``, ``hydra/launcher=joblib``), Hydra's own keys, package
    overrides (``a@b=c``) and additions or deletions (``+key=``, ``~key``) are left to Hydra
    and to ``load_config``.
    """
    for key, _ in _assignments(argv):
        if key.startswith(("+", "~")):
            continue
        if key in groups or key.split(".")[0] == "hydra" or "/" in key or "@" in key:
            continue
        error = unknown_key_error(key, config)
        if error:
            return error
    return None


def command_line_error(
    argv: Sequence[str], conf_dir: Path, config: type | None = None
) -> str | None:
    """The first problem of ``argv`` (overrides as typed), or None. With ``config`` (the
    entry point's ``TrainConfig`` or ``EvalConfig``), a key it does not have is one too."""
    groups = group_options(conf_dir)
    overrides = _overrides(argv)
    if config is not None:
        error = _unknown_override_key(argv, groups, config)
        if error:
            return error
    for key, value in overrides:
        if key not in groups:
            continue
        for option in _sweep_values(value):
            if option != "null" and option not in groups[key]:
                return f"{key}={option}: no such option; choose one of {', '.join(groups[key])}"
    given = dict(overrides)
    for key in OUTPUT_DIR_KEYS:
        value = given.get(key)
        if not is_set(value) or "$" in value:
            continue
        if key == "resume" and not Path(value).is_dir():
            continue  # resume_run reports a missing run directory itself
        reason = _unwritable(Path(value))
        if reason:
            return f"{key}={value}: cannot write there ({reason})"
    chosen = any(is_set(given.get(k)) for k in OUTPUT_DIR_KEYS)
    if not chosen and not os.access(".", os.W_OK):
        return f"the working directory {os.getcwd()} is not writable; give hydra.run.dir=DIR"
    return None


def output_dir_error(argv: Sequence[str]) -> str | None:
    """What is wrong with where a ``train.py`` command line would write, or None.

    Checked before Hydra starts, since Hydra writes its own files (``.hydra/``) into the run
    directory before ``train.py`` can look: a new run into a directory that holds a run, a
    sweep into one that holds runs, a resume into another directory than the run's own or
    inside a multirun (whose jobs write into the sweep's directories), or with its own
    ``hydra.output_subdir``.
    """
    given = dict(_overrides(argv))
    multirun = any(arg in ("-m", "--multirun") for arg in argv)
    resume = given.get("resume")
    run_dir, sweep_dir = given.get("hydra.run.dir"), given.get("hydra.sweep.dir")
    if is_set(resume):
        if multirun:
            return f"resume={resume}: a run is resumed on its own, not in a multirun (-m)"
        if run_dir and Path(run_dir).resolve() != Path(resume).resolve():
            return (
                f"hydra.run.dir={run_dir}: a resumed run continues in its own directory "
                f"(resume={resume}); leave hydra.run.dir out"
            )
        if "hydra.output_subdir" in given:
            # a resume keeps Hydra's record in a new .hydra-resume-* folder of its own, which
            # a refused resume removes again: another name could be one of the run's folders
            return (
                f"hydra.output_subdir={given['hydra.output_subdir']}: a resumed run writes "
                "Hydra's record into a new .hydra-resume-* folder; leave hydra.output_subdir out"
            )
        return None
    if not multirun and run_dir and "$" not in run_dir and holds_run(run_dir):
        return existing_run_error(run_dir)
    if multirun and sweep_dir and "$" not in sweep_dir and _holds_runs(Path(sweep_dir)):
        return f"hydra.sweep.dir={sweep_dir}: already holds runs; choose another directory"
    return None


def eval_output_dir_error(argv: Sequence[str]) -> str | None:
    """What is wrong with where an ``eval.py`` command line would write, or None: a training
    run's directory, whose ``.hydra/`` record Hydra would overwrite with the evaluation's."""
    run_dir = dict(_overrides(argv)).get("hydra.run.dir")
    if run_dir and "$" not in run_dir and holds_run(run_dir):
        return (
            f"hydra.run.dir={run_dir}: holds a training run, whose .hydra/ record eval.py "
            f"would overwrite; give the evaluation a directory of its own, e.g. "
            f"hydra.run.dir={Path(run_dir) / 'eval'}"
        )
    return None


def _holds_runs(sweep_dir: Path) -> bool:
    return sweep_dir.is_dir() and any(holds_run(job) for job in sweep_dir.iterdir())


def quiet_library_logs() -> None:
    """Keeps TorchRL's INFO lines ("Initialized LazyTensorStorage ...") out of the output.

    TorchRL reads its level from ``RL_LOGGING_LEVEL`` when it is imported (default INFO);
    this makes the default WARNING. ``RL_LOGGING_LEVEL=INFO python train.py`` shows them again.
    Set in the environment, the level also holds in the processes a run starts.
    """
    level = os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")
    if "torchrl" in sys.modules:  # imported already, at its own default
        logging.getLogger("torchrl").setLevel(level)


def exit_on_bad_command_line(
    conf_dir: Path,
    config: type | None = None,
    argv: Sequence[str] | None = None,
    also: Callable[[Sequence[str]], str | None] | None = None,
) -> None:
    """Prints ``error: ...`` and exits 2 when ``argv`` has a problem Hydra would report, or
    one that the entry point's own check ``also`` (e.g. ``output_dir_error``) finds."""
    argv = sys.argv[1:] if argv is None else argv
    # ``also`` first: command_line_error creates the output directories it checks
    error = (also(argv) if also else None) or command_line_error(argv, conf_dir, config)
    if error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(EXIT_CODES["bad_input"])


class JobFailed(Exception):
    """In a multirun, a failed job raises this (Hydra records it) so the other jobs still run."""


class SweepInterrupted(BaseException):
    """Ends a multirun after Ctrl-C: Hydra's launchers record a job's ``Exception`` and start
    the next job, but let a ``BaseException`` through."""


def fail(message: str, code: int) -> None:
    """One line on stderr, then exit ``code``; in a multirun, fail this job only, or stop the
    whole sweep when the job was interrupted. Both entry points end a refused job with it."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hydra_config = HydraConfig.get()
    if hydra_config.mode == RunMode.MULTIRUN and code == EXIT_CODES["interrupted"]:
        from walker_rl.sweep import mark_interrupted, write_sweep_summary

        sweep_dir, job = hydra_config.sweep.dir, hydra_config.job.num
        mark_interrupted(sweep_dir, job)
        write_sweep_summary(sweep_dir)
        print(
            f"error: sweep interrupted in job {job}, later jobs not started "
            f"({sweep_dir}/summary.md): {message}",
            file=sys.stderr,
        )
        raise SweepInterrupted(message)
    print(f"error: {message}", file=sys.stderr)
    if hydra_config.mode == RunMode.MULTIRUN:
        raise JobFailed(message)
    # everything is saved; a late Ctrl-C must not print a traceback while Python exits
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(code)


def run_entry_point(
    main: Callable[[], Any],
    conf_dir: Path,
    config: type,
    also: Callable[[Sequence[str]], str | None] | None = None,
    stops: tuple[type[BaseException], ...] = (),
) -> None:
    """What ``train.py`` and ``eval.py`` do around their Hydra ``main``: check the command
    line (``exit_on_bad_command_line``), quiet TorchRL's INFO lines, run ``main``, and end a
    Ctrl-C (or one of ``stops``, which has said why already) with exit code 130.
    """
    exit_on_bad_command_line(conf_dir, config, also=also)
    quiet_library_logs()
    try:
        main()
    except (KeyboardInterrupt, *stops) as stop:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C prints no traceback
        if isinstance(stop, KeyboardInterrupt):
            print("error: interrupted", file=sys.stderr)
        sys.exit(INTERRUPTED_EXIT_CODE)
