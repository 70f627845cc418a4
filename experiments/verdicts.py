"""Verdicts shared by the denoising experiments (torus, text-mesh, ella, curves): criteria applied to intervals.

criterion(name, pairs)      one criterion at several stopping rules → its outcome and its text
middle_beta_claim(...)      "an intermediate β keeps edges without TV's staircasing", from denoise_stats

Each criterion compares two flows' numbers (mean ± std over the seeds) by the interval rule of
common.compare, at each stopping rule; it is met only if met at every one, not met if it fails at any,
and ties otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence

from common import OUTCOME, claim, compare, criteria_verdict, pm

STOPS = (("equal", "at equal noise"), ("best", "at the best times"))
WORDS = {"psnr": ("PSNR", True, " dB"), "edge": ("edge error", False, ""), "stair": ("staircasing", False, ""),
         "speckle": ("speckle share", False, "")}


def criterion(pairs: Sequence[tuple[str, object, object, bool]]) -> tuple[str, list[str]]:
    """pairs: (where, A, B, higher_is_better) at each stopping rule → (outcome over them, per-rule outcomes)."""
    outs = [OUTCOME[compare(a, b, hib)] for _, a, b, hib in pairs]
    if any(o == "not met" for o in outs):
        return "not met", outs
    return ("met" if all(o == "met" for o in outs) else "tie"), outs


def value(stats: dict, label: str, stop: str, key: str):
    s = stats[label][stop]
    return s[key] if s is not None else {"mean": float("nan"), "std": 0.0, "n": 0, "missing": 1, "values": []}


def share(x):
    """A stat of shares as percentages, for the text."""
    if not isinstance(x, dict):
        return 100 * x
    return {**x, "mean": 100 * x["mean"], "std": 100 * x["std"]}


def compare_text(stats: dict, a: str, b: str, key: str, stop: str) -> str:
    word, hib, unit = WORDS[key]
    va, vb = value(stats, a, stop, key), value(stats, b, stop, key)
    if key == "speckle":
        va, vb, unit = share(va), share(vb), " %"
    return f"{pm(va, unit)} vs {pm(vb, unit)}"


def pair_criterion(stats: dict, a: str, others: Sequence[str], key: str, label: str) -> dict:
    """Criterion "A's key is better than each of others'" at both stopping rules."""
    word, hib, _ = WORDS[key]
    pairs, texts, per = [], [], {}
    for stop, where in STOPS:
        for b in others:
            pairs.append((where, value(stats, a, stop, key), value(stats, b, stop, key), hib))
            texts.append(f"{where} vs {b} {compare_text(stats, a, b, key, stop)}")
            per[(stop, b)] = OUTCOME[compare(pairs[-1][1], pairs[-1][2], hib)]
    outcome, outs = criterion(pairs)
    detail = "; ".join(f"{t} ({o})" for t, o in zip(texts, outs))
    return {"label": label, "outcome": outcome, "detail": detail, "key": key, "a": a, "others": list(others),
            "per": per}


def phrase(c: dict, stats: dict, a_name: str) -> str:
    """A headline's part: "β = 0.1's edge error (22.3 ± 0.3) is below heat's (31.3 ± 0.4)" at equal noise, with
    the best times' relation added where it differs."""
    word, hib, unit = WORDS[c["key"]]

    def num(label, stop):
        v = value(stats, label, stop, c["key"])
        return pm(share(v), " %") if c["key"] == "speckle" else pm(v, unit)
    rel = {"met": "above" if hib else "below", "not met": "not above" if hib else "not below", "tie": "level with"}
    parts = []
    for o in c["others"]:
        name = o.split(" ε")[0]
        eq, best = c["per"][("equal", o)], c["per"][("best", o)]
        text = f"{rel[eq]} {name}'s ({num(o, 'equal')})"
        if best != eq:
            text += f", {rel[best]} it at the best times ({num(c['a'], 'best')} vs {num(o, 'best')})"
        parts.append(text)
    return f"{a_name}'s {word} ({num(c['a'], 'equal')}) is " + " and ".join(parts)


def criteria_claim(key: str, crits: list[dict], stats: dict, a_name: str, where: str, rule: str,
                   quote: str, extra: str = "") -> dict:
    verdict = criteria_verdict([c["outcome"] for c in crits])
    why = " ".join(f"({c['label']}) {c['outcome']}: {c['detail']}." for c in crits) + extra
    order = {"not met": 0, "tie": 1, "met": 2}
    parts = [phrase(c, stats, a_name) for c in sorted(crits, key=lambda c: order[c["outcome"]])]
    headline = f"{where[0].upper() + where[1:]}, at equal noise " + "; ".join(parts) + "."
    return claim(key, quote=quote, rule=rule, verdict=verdict, why=why, headline=headline)


def middle_beta_claim(stats: dict, middle: str, heat: str, tv: str, rule: str, where: str, quote: str,
                      key: str = "middle-beta", extra: str = "") -> dict:
    """(a) PSNR above heat's and TV's, (b) edge error below heat's, (c) staircasing below TV's; see RULES."""
    crits = [pair_criterion(stats, middle, [heat, tv], "psnr", "a"),
             pair_criterion(stats, middle, [heat], "edge", "b"),
             pair_criterion(stats, middle, [tv], "stair", "c")]
    return criteria_claim(key, crits, stats, "β = 0.1" if "0.1" in middle else middle, where, rule, quote, extra)
