"""The env steps an agent counted in one mode, read from its diagnostics values (the
``<prefix>_steps`` and ``<prefix>_step_seconds`` keys, contract.STEPPING_KEYS), and how the
tools print them: every steps/s printed is those steps over those seconds."""
from __future__ import annotations

from dataclasses import dataclass

from rl_msgs_py import contract


@dataclass(frozen=True)
class Stepping:
    steps: int = 0
    seconds: float = 0.0

    @classmethod
    def of(cls, values: dict, mode: str) -> Stepping | None:
        """The agent's count for ``mode`` ('train' or 'eval') in one diagnostics message's
        values; None without it (no diagnostics yet, or an agent that does not count)."""
        key = contract.STEPPING_KEYS[mode]
        if f'{key}_steps' not in values:
            return None
        return cls(int(values[f'{key}_steps']), float(values[f'{key}_step_seconds']))

    @classmethod
    def of_counter(cls, counter, mode: str) -> Stepping:
        """What an agent's own counter (rl_agent_node.agent_server.StepCounter: an agent in
        this process) counted in ``mode``."""
        return cls(counter.steps[mode], counter.seconds[mode])

    @classmethod
    def concurrent(cls, parts) -> Stepping:
        """Agents stepping side by side (A3C's workers): all their steps, over the longest
        one's seconds, so the rate is at most theirs together."""
        parts = list(parts)
        return cls(sum(p.steps for p in parts), max((p.seconds for p in parts), default=0.0))

    def since(self, earlier: Stepping) -> Stepping:
        """The steps and seconds counted after ``earlier`` (an earlier count of the same)."""
        return Stepping(self.steps - earlier.steps, self.seconds - earlier.seconds)

    @property
    def per_second(self) -> float | None:
        return self.steps / self.seconds if self.seconds > 0 else None

    def rate_text(self, width: int = 0) -> str:
        """The steps per second as a whole number right-aligned in ``width``, '-' without
        any seconds (a progress line's column)."""
        rate = self.per_second
        return f'{"-" if rate is None else f"{rate:.0f}":>{width}}'

    def text(self) -> str:
        """'N env steps in S s of stepping, R steps/s'."""
        rate = self.per_second
        return f'{self.steps} env steps in {self.seconds:.1f} s of stepping' + (
            '' if rate is None else f', {rate:.0f} steps/s')
