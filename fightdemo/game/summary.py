"""The numbers a two-fighter run is judged by, from its per-step events and root trajectories."""

from __future__ import annotations

import numpy as np

AGREE_FRAMES = 15  # frames after a hit over which the defender's root displacement gives the stumble direction


def stumble_agreement(hits: list[tuple[int, int, np.ndarray]], roots: np.ndarray) -> list[float]:
    """Cosine between each hit's horizontal impact velocity and the defender's root displacement over the next
    :data:`AGREE_FRAMES` frames; ``hits`` are (frame, defender index, world velocity), ``roots`` (frames, fighters,
    3)."""
    out = []
    for frame, d, vel in hits:
        end = min(frame + AGREE_FRAMES, len(roots) - 1)
        if end <= frame:
            continue
        disp = (roots[end, d] - roots[frame, d])[[0, 2]]
        v = np.asarray(vel)[[0, 2]]
        den = float(np.linalg.norm(disp) * np.linalg.norm(v))
        out.append(float(disp @ v / den) if den > 1e-9 else 0.0)
    return out


def _rate(num: int, den: int) -> float | None:
    return round(num / den, 4) if den else None


def combat_summary(
    strikes: list[dict],
    hits: list[dict],
    avoids: list[dict],
    agreement: list[float],
    penetration: list[tuple[float, float]],
) -> dict:
    """Counts and rates over finished strikes (``type == "strike"`` events), hits, avoidances and per-step torso
    overlaps.

    In range: launched with the opponent's root within the strike's reach (and the opponent not reeling from a hit),
    and not cut off by a hit on the attacker first. Reacted to: the opponent started an avoidance while it came.
    """
    in_range = [s for s in strikes if s["in_range"] and not s["interrupted"]]
    reacted = [s for s in strikes if s["reacted"]]
    clean = [s for s in in_range if not s["reacted"]]
    pen = np.array(penetration) if penetration else np.zeros((1, 2))
    hits_in_range, reacted_missed = sum(s["hit"] for s in in_range), sum(not s["hit"] for s in reacted)
    return {
        "attacks_launched": len(strikes),
        "attacks_in_range": len(in_range),
        "attacks_interrupted": sum(s["interrupted"] for s in strikes),
        "hits": sum(s["hit"] for s in strikes),
        "hits_in_range": hits_in_range,
        "hit_rate_in_range": _rate(hits_in_range, len(in_range)),
        "hit_rate_in_range_not_avoided": _rate(sum(s["hit"] for s in clean), len(clean)),
        "attacks_reacted_to": len(reacted),
        "reacted_missed": reacted_missed,
        "avoid_miss_rate": _rate(reacted_missed, len(reacted)),
        "blocked": sum(s["blocked"] for s in strikes),
        "avoidances": len(avoids),
        "reactions": len(hits),
        "reaction_kinds": {k: sum(h.get("reaction_kind") == k for h in hits) for k in ("stumble", "fall")},
        "hit_regions": {r: sum(h["region"] == r for h in hits) for r in ("head", "torso", "arms", "legs")},
        "stumble_direction_agrees": sum(a > 0 for a in agreement),
        "stumble_direction_checked": len(agreement),
        "stumble_direction_cos_min": round(min(agreement), 3) if agreement else None,
        "max_torso_penetration_before_push_m": round(float(max(pen[:, 0].max(), 0.0)), 4),
        "max_torso_penetration_m": round(float(max(pen[:, 1].max(), 0.0)), 4),
    }
