"""Schedules of the paper (section 1.6), the stall-reward trigger, and the hook that applies them.

A schedule is a small picklable object: ``schedule(t)`` is the value after ``t`` episodes
counted from the trigger. What a value does to the running objects is a knob's business
(``walker_rl.knobs``); this module only says how values change over time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from walker_rl.config import SCHEDULE_KINDS, ScheduleConfig


class Schedule(Protocol):
    def __call__(self, t: float) -> float: ...


@dataclass(frozen=True)
class ConstantSchedule:
    """Always ``value``."""

    value: float

    def __call__(self, t: float) -> float:
        return self.value


@dataclass(frozen=True)
class _Interpolation:
    """From ``start`` at t = 0 to ``end`` at t = ``horizon``, held at ``end`` after."""

    start: float
    end: float
    horizon: float

    def __post_init__(self) -> None:
        _check_horizon(self.horizon)

    def __call__(self, t: float) -> float:
        progress = min(max(t / self.horizon, 0.0), 1.0)
        return self.end + (self.start - self.end) * self._remaining(progress)

    @staticmethod
    def _remaining(progress: float) -> float:
        raise NotImplementedError


@dataclass(frozen=True)
class LinearSchedule(_Interpolation):
    """``end + (start - end) * (1 - t / horizon)``, held at ``end`` from ``t = horizon`` on.

    The paper's ``x_min + (x_max - x_min)(1 - t/t')`` with x_max the start and x_min the end;
    the end may be the larger one (the batch size grows from 100 to 512).

    Examples:
        >>> round(LinearSchedule(start=0.25, end=0.05, horizon=60)(30), 6)
        0.15
    """

    @staticmethod
    def _remaining(progress: float) -> float:
        return 1.0 - progress


@dataclass(frozen=True)
class CosineSchedule(_Interpolation):
    """``end + 0.5 * (start - end) * (1 + cos(pi * t / horizon))``, held at ``end`` after.

    Examples:
        >>> round(CosineSchedule(start=1.0, end=0.0, horizon=10)(5), 6)
        0.5
    """

    @staticmethod
    def _remaining(progress: float) -> float:
        return 0.5 * (1.0 + math.cos(math.pi * progress))


def _check_horizon(horizon: float) -> None:
    if not horizon > 0:
        raise ValueError(f"horizon={horizon}: must be > 0 episodes")


def make_schedule(kind: str, start: float, end: float, horizon: float) -> Schedule:
    """The schedule of ``kind`` (one of ``SCHEDULE_KINDS``) from ``start`` to ``end``."""
    if kind == "constant":
        return ConstantSchedule(start)
    if kind == "linear":
        return LinearSchedule(start, end, horizon)
    if kind == "cosine":
        return CosineSchedule(start, end, horizon)
    raise ValueError(f"schedule kind {kind!r}: must be one of {', '.join(SCHEDULE_KINDS)}")


@dataclass
class StallTrigger:
    """Starts the clock at the first episode whose clipped return exceeds ``stall_reward``.

    The paper noticed that agents converge soon after their first few steps, so schedules wait
    for that moment instead of starting at episode 1. ``t(episode)`` is 0 until the trigger
    and at the trigger episode, then counts episodes since it.

    Examples:
        >>> trigger = StallTrigger(stall_reward=60.0)
        >>> trigger.observe(episode=1, clipped_return=-20.0); trigger.t(1)
        0
        >>> trigger.observe(episode=7, clipped_return=75.0); trigger.t(10)
        3
    """

    stall_reward: float
    fired_at: int | None = None

    def observe(self, episode: int, clipped_return: float) -> None:
        if self.fired_at is None and clipped_return > self.stall_reward:
            self.fired_at = episode

    def t(self, episode: int) -> int:
        return 0 if self.fired_at is None else max(episode - self.fired_at, 0)


class ScheduleHook:
    """Applies each parameter's schedule through its knob at the end of every episode.

    Args:
        schedules: parameter name -> schedule.
        knobs: parameter name -> setter on a live object (see ``walker_rl.knobs``).
        trigger: decides when ``t`` starts counting.
        before_trigger: parameter name -> value held until the trigger fires (set for the
            first episode by ``apply_before_trigger``); the others hold their start value.

    Examples:
        >>> applied = {}
        >>> hook = ScheduleHook(
        ...     {"tau": LinearSchedule(0.25, 0.05, horizon=4)},
        ...     {"tau": lambda v: applied.update(tau=v)},
        ...     StallTrigger(stall_reward=60.0),
        ... )
        >>> hook.on_episode_end(episode=1, clipped_return=100.0)  # fires, t = 0
        {'tau': 0.25}
        >>> round(hook.on_episode_end(episode=3, clipped_return=0.0)["tau"], 3)
        0.15
        >>> hook.cap("tau", 0.1, current=0.15)  # e.g. once the actor is shown to walk
        0.1
        >>> hook.on_episode_end(episode=4, clipped_return=0.0)
        {'tau': 0.1}
    """

    def __init__(
        self,
        schedules: Mapping[str, Schedule],
        knobs: Mapping[str, Callable[[float], None]],
        trigger: StallTrigger,
        before_trigger: Mapping[str, float] | None = None,
    ) -> None:
        before_trigger = dict(before_trigger or {})
        unknown = sorted((set(schedules) | set(before_trigger)) - set(knobs))
        if unknown:
            raise ValueError(f"no knob for scheduled parameter(s) {unknown}; have {sorted(knobs)}")
        self.schedules = dict(schedules)
        self.knobs = dict(knobs)
        self.trigger = trigger
        self.before_trigger = before_trigger
        self.ceilings: dict[str, float] = {}  # set by cap(); each parameter stays at or below

    def values(self, episode: int) -> dict[str, float]:
        t = self.trigger.t(episode)
        values = {name: schedule(t) for name, schedule in self.schedules.items()}
        if self.trigger.fired_at is None:
            values.update(self.before_trigger)
        for name, ceiling in self.ceilings.items():
            if name in values:
                values[name] = min(values[name], ceiling)
        return values

    def apply(self, episode: int) -> dict[str, float]:
        values = self.values(episode)
        for name, value in values.items():
            self.knobs[name](value)
        return values

    def apply_before_trigger(self) -> dict[str, float]:
        """Sets the values held until the trigger, for a run's first episode."""
        for name, value in self.before_trigger.items():
            self.knobs[name](value)
        return dict(self.before_trigger)

    def on_episode_end(self, episode: int, clipped_return: float) -> dict[str, float]:
        """Feeds the trigger, then sets every parameter for the next episode."""
        self.trigger.observe(episode, clipped_return)
        return self.apply(episode)

    def cap(self, name: str, ceiling: float, current: float) -> float:
        """From now on ``name`` stays at or below ``ceiling``, its schedule or not; its knob
        is set at once from ``current`` (the live value). Returns the value set."""
        if name not in self.knobs:
            raise ValueError(f"no knob for parameter {name!r}; have {sorted(self.knobs)}")
        self.ceilings[name] = min(ceiling, self.ceilings.get(name, ceiling))
        value = min(current, self.ceilings[name])
        self.knobs[name](value)
        return value

    def state_dict(self) -> dict[str, Any]:
        return {"fired_at": self.trigger.fired_at, "ceilings": dict(self.ceilings)}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.trigger.fired_at = state["fired_at"]
        self.ceilings = dict(state.get("ceilings", {}))  # none in older checkpoints


def build_schedule_hook(
    config: ScheduleConfig,
    starts: Mapping[str, float],
    knobs: Mapping[str, Callable[[float], None]],
) -> ScheduleHook:
    """The hook for every parameter ``config`` schedules, each starting at ``starts[name]``."""
    schedules, before_trigger = {}, {}
    for name, param in config.active().items():
        end = starts[name] if param.end is None else param.end
        horizon = config.horizon * param.horizon_scale
        schedules[name] = make_schedule(param.kind, starts[name], end, horizon)
        if param.before_trigger is not None:
            before_trigger[name] = param.before_trigger
    return ScheduleHook(schedules, knobs, StallTrigger(config.stall_reward), before_trigger)
