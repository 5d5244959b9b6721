"""Fixed-step timing: the simulation runs at 30 Hz whatever the display rate; the renderer interpolates in between."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class FixedStep:
    """Accumulates wall time; :meth:`tick` says how many simulation steps are due and where between the last two
    states the display frame lies. At most ``max_steps`` per tick: a machine slower than real time slows the game
    down instead of falling ever further behind."""

    dt: float = 1.0 / 30.0
    max_steps: int = 3
    accumulator: float = 0.0

    def tick(self, elapsed: float, paused: bool = False) -> tuple[int, float]:
        """(steps to run now, interpolation fraction in [0, 1] from the previous to the latest state)."""
        if paused:
            return 0, 1.0
        self.accumulator += max(0.0, elapsed)
        steps = int(self.accumulator // self.dt)
        if steps > self.max_steps:
            steps, self.accumulator = self.max_steps, 0.0
        else:
            self.accumulator -= steps * self.dt
        return steps, min(self.accumulator / self.dt, 1.0)
