"""The HUD's numbers: per-stage milliseconds (input, the step's modules / layering / inference / character (IK), render
of the scene, the imgui panel and HUD) smoothed over recent frames, and frames per second."""

from __future__ import annotations

from dataclasses import dataclass, field

HUD_STAGES = ("input", "modules", "layering", "inference", "character", "render", "ui")
LABELS = {"character": "IK + character", "render": "render (scene)", "ui": "panel + HUD"}


@dataclass
class Timings:
    """Exponential moving averages (``alpha`` per sample) of stage milliseconds and of the display frame time."""

    alpha: float = 0.1
    ms: dict[str, float] = field(default_factory=dict)
    frame_ms: float = 0.0

    def add(self, stage: str, value_ms: float) -> None:
        old = self.ms.get(stage)
        self.ms[stage] = value_ms if old is None else old + self.alpha * (value_ms - old)

    def add_all(self, times_ms: dict[str, float]) -> None:
        for k, v in times_ms.items():
            self.add(k, v)

    def frame(self, seconds: float) -> None:
        ms = seconds * 1e3
        self.frame_ms = ms if self.frame_ms == 0.0 else self.frame_ms + self.alpha * (ms - self.frame_ms)

    @property
    def fps(self) -> float:
        return 1000.0 / self.frame_ms if self.frame_ms > 0 else 0.0


def hud_lines(t: Timings, sim_hz: float = 30.0) -> list[str]:
    """Text lines: fps and frame time, then one line per stage that has been measured, then the step's total."""
    lines = [f"{t.fps:5.1f} fps  ({t.frame_ms:5.2f} ms/frame), simulation {sim_hz:.0f} Hz"]
    for s in HUD_STAGES:
        if s in t.ms:
            lines.append(f"{LABELS.get(s, s):>15s} {t.ms[s]:6.2f} ms")
    step = sum(t.ms.get(s, 0.0) for s in ("modules", "layering", "inference", "character"))
    if step:
        lines.append(f"{'step total':>15s} {step:6.2f} ms (budget {1000 / sim_hz:.1f})")
    return lines
