"""The learned avoidance and targeting modules against their stand-ins (motion matching, the analytic redirect), on
the strikes the pair synthesis held out and at placements drawn with a seed of their own.

- avoid rate: an attacker launches a held-out strike at a defender placed where it lands on a defender who only
  stands (checked by playing it so); the defender presses avoid at launch + N frames (N = 1, 4, 8); the share of
  those strikes that then do not hit (a block counts as avoided), per avoidance module.
- hit rate: the attacker launches a held-out strike at a standing defender at a sampled placement, per targeting
  module (and with no targeting, the clip as cut, for reference).
- how far the defender got away: the growth of the hips' horizontal distance from launch to the strike's peak.
- foot skating (cm/s of planted feet sliding) and jerk (m/s^3, mean over joints) of the defender (avoidance) and the
  attacker (targeting) over those duels.
- the AI run: both fighters on the opponent AI for ``ai_seconds`` (``fightdemo run --random 600 --ai-both``) with
  each choice: strikes, hits, avoidances, step time.

Every duel is the game's own step (generator, layering, capsules, combat), two fighters, nothing else on screen.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fightdemo.control.attacks import Strike
from fightdemo.evals.layering import foot_skating, jitter
from fightdemo.game import runner, sim
from fightdemo.game.escape_duels import Placement, duel_start, placements
from fightdemo.game.models import Models
from fightdemo.game.pairs import strike_id
from fightdemo.input.command import Command
from fightdemo.input.script import ScriptInput, random_script

PRESS = (1, 4, 8)  # frames after the launch at which the defender presses avoid
TAIL = 12  # frames played after the strike's end
AVOID_MODULES, AIM_MODULES = ("matching", "learned"), ("analytic", "learned")


def choose(models: Models, avoid: str, targeting: str) -> Models:
    """``models`` with the layer masks' module choices set (the networks must be loaded for "learned")."""
    b = models.layers.behaviours
    layers = replace(
        models.layers,
        behaviours={
            **b,
            "avoid": replace(b["avoid"], module=avoid),
            "targeting": replace(b["targeting"], module=targeting),
        },
    )
    return replace(models, layers=layers)


def duel(models: Models, strike: Strike, at: Placement, press: int | None, targeting: bool = True, seed: int = 0):
    """Play ``strike`` from fighter 1 at the origin against fighter 2 at ``at``; fighter 2 presses avoid ``press``
    frames after the launch (None: never). Returns (hit, attacker positions (T, 21, 3), defender positions)."""
    fighters, hit = duel_start(models, strike, at, seed, targeting), False
    motion: list[list[np.ndarray]] = [[], []]
    idle = Command.idle()
    for frame in range(strike.end - strike.start + TAIL):
        cmds = [idle, Command(avoid=True) if press is not None and frame == press else idle]
        fighters, info = sim.step(fighters, cmds, models, targeting=targeting)
        hit |= any(e["type"] == "hit" and e["attacker"] == 1 for e in info.events)
        for k in range(2):
            motion[k].append(fighters[k].character.positions.copy())
    return hit, np.stack(motion[0]), np.stack(motion[1])


def held_out_strikes(models: Models, pairs: Path) -> list[Strike]:
    """The shipped move set's strikes that the searches (``escapes.json`` of ``fightdemo data escapes``,
    ``aims.json`` of ``fightdemo data aims``; or an older ``pairs.json``) held out of every training row."""
    names = [n for n in ("escapes.json", "aims.json", "pairs.json") if (Path(pairs) / n).is_file()]
    if not names:
        raise ValueError(f"{pairs}: no escapes.json or aims.json (made by `fightdemo data escapes` or `data aims`)")
    doc = json.loads((Path(pairs) / names[0]).read_text())
    held = set(doc["held_out"])
    out = [s for s in models.strikes if strike_id(s) in held]
    if not out:
        raise ValueError(f"{pairs}/{names[0]}: none of its {len(held)} held-out strikes is in the shipped move set")
    return out


def _gap(apos: np.ndarray, dpos: np.ndarray, frame: int) -> float:
    """Horizontal distance (m) between the two fighters' hips at ``frame``."""
    f = min(frame, len(apos) - 1)
    return float(np.hypot(*(dpos[f, 0] - apos[f, 0])[[0, 2]]))


def _motion_stats(parts: list[np.ndarray]) -> dict:
    if not parts:
        return {"foot_skating_cm_per_s": None, "jerk_m_per_s3": None}
    return {
        "foot_skating_cm_per_s": round(float(np.mean([foot_skating(p) for p in parts])), 2),
        "jerk_m_per_s3": round(float(np.mean([jitter(p) for p in parts])), 1),
    }


def avoid_rates(models: Models, strikes: list[Strike], per_strike: int, seed: int, progress: bool) -> dict:
    """Avoid rate per module and press delay over the held-out strikes that land on a defender who only stands."""
    rng = np.random.default_rng(seed)
    stand = choose(models, "matching", "analytic")
    trials = [(s, p) for s in strikes for p in placements(s, per_strike, rng)]
    landing = [
        (s, p) for s, p in tqdm(trials, desc="avoid: landing", disable=not progress) if duel(stand, s, p, None)[0]
    ]
    out: dict = {"strikes": len(strikes), "placements": len(trials), "landing": len(landing), "modules": {}}
    for module in AVOID_MODULES:
        m = choose(models, module, "analytic")
        rows, motion, away = {}, [], []
        for n in PRESS:
            avoided = 0
            for s, p in tqdm(landing, desc=f"avoid: {module} +{n}", disable=not progress):
                hit, apos, dpos = duel(m, s, p, n)
                avoided += not hit
                motion.append(dpos)
                away.append(_gap(apos, dpos, s.peak - s.start) - _gap(apos, dpos, 0))
            rows[n] = round(avoided / len(landing), 3) if landing else None
        out["modules"][module] = {
            "avoid_rate": rows,
            "away_at_peak_m": round(float(np.mean(away)), 3) if away else None,
            **_motion_stats(motion),
        }
    return out


def hit_rates(models: Models, strikes: list[Strike], per_strike: int, seed: int, progress: bool) -> dict:
    """Hit rate per targeting module (and none) of held-out strikes at sampled placements on a standing defender."""
    rng = np.random.default_rng(seed + 1)
    trials = [(s, p) for s in strikes for p in placements(s, per_strike, rng)]
    out: dict = {"strikes": len(strikes), "placements": len(trials), "modules": {}}
    for module in (*AIM_MODULES, "none"):
        m = choose(models, "matching", "analytic" if module == "none" else module)
        hits, motion = 0, []
        for s, p in tqdm(trials, desc=f"targeting: {module}", disable=not progress):
            hit, apos, _ = duel(m, s, p, None, targeting=module != "none")
            hits += hit
            motion.append(apos)
        out["modules"][module] = {"hit_rate": round(hits / len(trials), 3), **_motion_stats(motion)}
    return out


CHOICES = {
    "stand-ins": ("matching", "analytic"),
    "learned avoidance": ("learned", "analytic"),
    "learned targeting": ("matching", "learned"),
    "both learned": ("learned", "learned"),
}


def ai_runs(models: Models, seconds: float, seed: int) -> dict:
    """Both fighters on the opponent AI for ``seconds`` with each choice of modules: the run's combat summary."""
    out = {}
    for name, (avoid, aim) in CHOICES.items():
        s = runner.run(
            ScriptInput(random_script(seconds, seed=seed)), choose(models, avoid, aim), ai_both=True, seed=seed
        )
        keep = ("attacks_launched", "attacks_in_range", "hits", "hit_rate_in_range", "attacks_reacted_to")
        keep += ("avoid_miss_rate", "blocked", "avoidances", "step_ms_median", "finite")
        out[name] = {k: s.get(k) for k in keep}
    return out


def evaluate(
    models: Models,
    pairs: Path,
    per_strike: int = 2,
    seed: int = 1,
    ai_seconds: float = 600.0,
    progress: bool = True,
    parts: tuple[str, ...] = ("avoidance", "targeting"),
) -> dict:
    """Every measurement of the module above (``parts``: the duels of either module only); ``ai_seconds=0`` leaves
    the AI runs out."""
    need = {"avoidance.onnx": models.avoidance_net, "targeting.onnx": models.targeting_net}
    wanted = {
        "avoidance.onnx": "avoidance" in parts or ai_seconds > 0,
        "targeting.onnx": "targeting" in parts or ai_seconds > 0,
    }
    missing = [name for name, net in need.items() if net is None and wanted[name]]
    if missing:
        raise ValueError(f"{' and '.join(missing)} needed in the models folder (see docs/modules.md)")
    strikes = held_out_strikes(models, pairs)
    report = {"held_out_strikes": [strike_id(s) for s in strikes], "seed": seed, "per_strike": per_strike}
    if "avoidance" in parts:
        report["avoidance"] = avoid_rates(models, strikes, per_strike, seed, progress)
    if "targeting" in parts:
        report["targeting"] = hit_rates(models, strikes, per_strike, seed, progress)
    if ai_seconds > 0:
        report["ai_runs"] = ai_runs(models, ai_seconds, seed)
        report["ai_seconds"] = ai_seconds
    return report


def table(report: dict) -> str:
    """The report as text tables."""
    lines = []
    if "avoidance" in report:
        lines += _avoid_table(report["avoidance"])
    if "targeting" in report:
        lines += _aim_table(report["targeting"])
    if "ai_runs" in report:
        lines += _ai_table(report)
    lines.append("skating: cm/s of planted feet sliding; jerk: m/s^3, mean over joints")
    return "\n".join(lines)


def _avoid_table(a: dict) -> list[str]:
    lines = [
        f"avoidance: {a['landing']} of {a['placements']} held-out strike placements land on a standing defender "
        f"({a['strikes']} strikes)",
        f"{'module':<10} "
        + " ".join(f"{'avoid +' + str(n):>9}" for n in PRESS)
        + f" {'away m':>7} {'skating':>9} {'jerk':>7}",
    ]
    for name, row in a["modules"].items():
        rates = " ".join(f"{_pct(row['avoid_rate'][n]):>9}" for n in PRESS)
        lines.append(
            f"{name:<10} {rates} {_num(row['away_at_peak_m']):>7} {_num(row['foot_skating_cm_per_s']):>9} "
            f"{_num(row['jerk_m_per_s3']):>7}"
        )
    return lines + [""]


def _aim_table(t: dict) -> list[str]:
    lines = [
        f"targeting: {t['placements']} placements of {t['strikes']} held-out strikes, standing defender",
        f"{'module':<10} {'hit rate':>9} {'skating':>9} {'jerk':>7}",
    ]
    for name, row in t["modules"].items():
        lines.append(
            f"{name:<10} {_pct(row['hit_rate']):>9} {_num(row['foot_skating_cm_per_s']):>9} "
            f"{_num(row['jerk_m_per_s3']):>7}"
        )
    return lines + [""]


def _ai_table(report: dict) -> list[str]:
    lines = [
        f"AI vs AI, {report['ai_seconds']:.0f} s",
        f"{'choice':<18} {'launched':>8} {'hits':>5} {'hit rate in range':>17} {'avoidances':>10} "
        f"{'avoid miss rate':>15} {'step ms':>8}",
    ]
    for name, r in report["ai_runs"].items():
        lines.append(
            f"{name:<18} {r['attacks_launched']:>8} {r['hits']:>5} {_pct(r['hit_rate_in_range']):>17} "
            f"{r['avoidances']:>10} {_pct(r['avoid_miss_rate']):>15} {_num(r['step_ms_median']):>8}"
        )
    return lines + [""]


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}%"


def _num(v) -> str:
    return "-" if v is None else f"{v:.2f}"
