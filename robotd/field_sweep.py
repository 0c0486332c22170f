"""The neural field's merge, bifurcation and hysteresis (paper section 8, Fig. 7), as an experiment.

Two candidate directions feed the field (Eq. 2): A at north, B at ``separation`` degrees east of it, B a
little weaker (two transitions never have exactly the same goal activity; with exact symmetry the choice
after the bifurcation would be decided by rounding). Section 8 claims: close inputs give one attractor at
their (weighted) mean; as they are moved apart a bifurcation appears at a critical distance, the mean
becomes a repeller and two attractors emerge; and the field does not oscillate between them (hysteresis).

- ``up``: the separation grows from 0 in steps, the field carrying its state from one step to the next
  (as a robot whose candidates drift apart);
- ``down``: the separation shrinks from the largest, starting with the field on **B**, the weaker input
  (settled on B alone first: the direction the robot was already following);
- ``rest``: each separation from a field at rest (no history).

At each separation the field settles for ``settle`` updates; the result is where its peak is and how many
attractors are occupied. The hysteresis is the range of separations where ``up`` and ``down`` disagree:
the occupied attractor holds, even against a stronger competitor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model.field import NeuralField
from .model.params import FieldParams


@dataclass(frozen=True)
class Sweep:
    max_separation_deg: float = 120.0
    step_deg: float = 5.0
    weaker: float = 0.95  # B's weight, A's is 1
    settle: int = 300  # field updates at each separation (tau = 5: sixty time constants)


def _deg(a: float) -> float:
    """Radians to degrees in (-180, 180]."""
    return float(-((-math.degrees(a) + 180.0) % 360.0 - 180.0)) + 0.0  # (no "-0.0")


def _settle(f: NeuralField, inp: np.ndarray, n: int) -> dict:
    f.step(inp, n)
    peaks = [_deg(a) for a in f.peaks(0.0)]
    return {"peak_deg": _deg(f.peak()), "attractors": len(peaks), "peaks_deg": sorted(peaks)}


def field_sweep(params: FieldParams | None = None, sweep: Sweep = Sweep()) -> dict:
    seps = np.arange(0.0, sweep.max_separation_deg + 1e-9, sweep.step_deg)
    f = NeuralField(params)

    def inputs(sep: float) -> np.ndarray:
        return f.target_input([0.0, math.radians(sep)], [1.0, sweep.weaker])

    up = []
    f.reset()
    for s in seps:
        up.append(_settle(f, inputs(s), sweep.settle))
    down = []
    f.reset()
    f.step(f.target_input([math.radians(seps[-1])], [sweep.weaker]), sweep.settle)  # on B alone first
    for s in seps[::-1]:
        down.append(_settle(f, inputs(s), sweep.settle))
    down = down[::-1]
    rest = []
    for s in seps:
        f.reset()
        rest.append(_settle(f, inputs(s), sweep.settle))

    def on_mean(r: dict, s: float) -> bool:  # one attractor between the inputs, near their weighted mean
        mean = s * sweep.weaker / (1.0 + sweep.weaker)
        return r["attractors"] == 1 and abs(r["peak_deg"] - mean) <= max(3.0, 0.15 * s)

    def on_input(r: dict, s: float, where: float) -> bool:
        return abs(r["peak_deg"] - where) <= max(3.0, 0.15 * s)

    merged_up = [float(s) for s, r in zip(seps, up, strict=True) if on_mean(r, s)]
    split_up = next((float(s) for s, r in zip(seps, up, strict=True) if s > 0 and not on_mean(r, s)), None)
    held_b = [float(s) for s, r in zip(seps, down, strict=True) if s > 0 and on_input(r, s, s) and not on_mean(r, s)]
    disagree = [float(s) for s, ru, rd in zip(seps, up, down, strict=True)
                if abs(ru["peak_deg"] - rd["peak_deg"]) > max(3.0, 0.15 * s)]
    return {
        "experiment": "field", "params": {"weaker": sweep.weaker, "settle": sweep.settle,
                                          "input_sigma_deg": f.p.input_sigma_deg,
                                          "exc_sigma_deg": f.p.exc_sigma_deg},
        "separations_deg": [float(s) for s in seps],
        "up": up, "down": down, "rest": rest,
        "merged_up_to_deg": max(merged_up) if merged_up else None,
        "bifurcation_up_deg": split_up,
        "down_holds_weaker_from_deg": min(held_b) if held_b else None,
        "hysteresis_deg": [min(disagree), max(disagree)] if disagree else None,
    }


def format_field_sweep(r: dict) -> str:
    lines = [f"neural field: two inputs, A at 0 deg (weight 1) and B at the separation (weight "
             f"{r['params']['weaker']}), {r['params']['settle']} updates at each separation",
             "  separation   up: peak (attractors)   down, from B: peak (attractors)   from rest: peak (attractors)"]
    for s, u, d, z in zip(r["separations_deg"], r["up"], r["down"], r["rest"], strict=True):
        lines.append(f"  {s:7.0f}     {u['peak_deg']:7.1f} ({u['attractors']})           "
                     f"{d['peak_deg']:7.1f} ({d['attractors']})                      "
                     f"{z['peak_deg']:7.1f} ({z['attractors']})")
    h = r["hysteresis_deg"]
    lines.append(f"  one attractor at the mean up to {r['merged_up_to_deg']} deg; going apart, the mean is left at "
                 f"{r['bifurcation_up_deg']} deg; coming together from B, the field stays on B down to "
                 f"{r['down_holds_weaker_from_deg']} deg; up and down disagree "
                 + (f"from {h[0]:.0f} to {h[1]:.0f} deg (hysteresis)" if h else "nowhere (no hysteresis)"))
    return "\n".join(lines)


def draw_field_sweep(r: dict, path: str) -> str:
    """Fig. 7 as measured: the peak's azimuth against the separation, both sweeps, the inputs and their mean."""
    from .plot import Plot

    seps = np.array(r["separations_deg"])
    smax = float(seps.max()) if len(seps) and seps.max() > 0 else 1.0
    hy, merged = r["hysteresis_deg"], r["merged_up_to_deg"]
    caption = ("no merged peak" if merged is None else
               f"one peak at the mean up to {merged:.0f} deg, then on an input; "
               + (f"hysteresis {hy[0]:.0f}-{hy[1]:.0f} deg" if hy else "no hysteresis"))
    plot = Plot((0.0, smax), (-20.0, smax + 20.0),
                "Fig. 7 (measured): where the neural field's peak settles for two inputs", caption,
                "separation of the two inputs (deg)", "peak (deg)")
    plot.ticks(range(0, int(smax) + 1, 20), range(0, int(smax) + 21, 20))
    mean = r["params"]["weaker"] / (1 + r["params"]["weaker"])
    plot.line([0, smax], [0, 0], (120, 120, 120), "A (0), B (separation), weighted mean")
    plot.line([0, smax], [0, smax], (120, 120, 120)).line([0, smax], [0, smax * mean], (200, 200, 200))
    # (the sweeps often agree: "up" is drawn as rings around the others' dots)
    peaks = {k: [d["peak_deg"] for d in r[k]] for k in ("up", "down", "rest")}
    plot.line(seps, peaks["rest"], (0, 150, 0), "each from rest", marker=2)
    plot.line(seps, peaks["down"], (0, 0, 210), "shrinking, started on B", marker=3)
    plot.line(seps, peaks["up"], (200, 80, 0), "separation growing", marker=6, filled=False)
    return plot.save(path)
