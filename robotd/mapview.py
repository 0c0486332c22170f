"""The learned cognitive map as a message and as a picture (``robotd map show``).

The map itself is topological (sections 3-5): places, the transitions between them, the links between
transitions and which transitions lead to a goal. Where the places are comes from
:class:`robotd.model.place_poses.PlacePoses` (the dead reckoning at each recruitment; on the simulator
also the true position). The picture puts each place at that position, each transition as a line from its
source place to its target place, darker the stronger the cognitive-map links into it (section 5:
reinforced when used, decaying when not), the places a goal transition leads to in the goal's colour, and
the robot where its dead reckoning says it is.
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np

from . import messages as M
from .plot import BLACK, Plot

GOAL_COLOURS = {"eat": (60, 160, 60), "drink": (200, 120, 30), "rest": (40, 140, 230)}  # BGR
PLACE, CURRENT, ROBOT, WALL = (90, 90, 90), (30, 30, 220), (200, 40, 160), (150, 190, 215)


def _rows(a: np.ndarray) -> list[list[float] | None]:
    return [[round(float(x), 3), round(float(y), 3)] if math.isfinite(x) and math.isfinite(y) else None
            for x, y in a]


def map_message(agent, cycle: int) -> M.MapMessage:
    """The ``robot/<name>/map`` answer for ``agent`` at ``cycle`` (reading the links does not move the map's
    clock)."""
    w = agent.map.weights(cycle) if agent.map.n_links else np.zeros(0)
    ts = agent.transitions.state()
    n_places, n_nodes = int(agent.places.count[0]), int(agent.map.n_nodes)
    poses = agent.poses.state(n_places)
    motor = np.zeros((n_nodes, 2))
    k = min(n_nodes, len(agent.motor.vec))
    motor[:k] = agent.motor.vec[:k]
    truth = poses["truth"]
    return M.MapMessage(
        nodes=n_nodes, place_cells=n_places,
        transitions=[[int(s), int(g)] for s, g in zip(ts["source"], ts["target"], strict=True)],
        links=[[int(s), int(g), round(float(x), 4)] for s, g, x in zip(agent.map.src, agent.map.dst, w, strict=True)],
        goals={k: sorted(int(n) for n in v) for k, v in agent.motivation.goal_nodes.items()},
        place_xy=_rows(poses["odometry"]), place_true_xy=_rows(truth) if np.isfinite(truth).any() else None,
        motor=np.round(motor, 3).tolist(), robot_xy=[round(float(v), 3) for v in poses["position"]],
        place=int(agent.place))


def from_model_file(path: str | os.PathLike) -> dict:
    """The map message (JSON) of a saved model, at the map's own time (its links as they were when saved)."""
    from dataclasses import fields

    from firmware_protocol.profiles import KOALA

    from .model.agent import Agent, BodyGeometry
    from .model.params import MapParams, ModelParams
    from .model.persistence import read

    header, _ = read(path)
    # the links decay with the map parameters the robot ran with (saved in the header), not today's defaults
    saved = header.get("params", {}).get("map", {})
    mp = MapParams(**{f.name: saved[f.name] for f in fields(MapParams) if f.name in saved})
    agent = Agent(BodyGeometry.of(KOALA), ModelParams(map=mp))
    agent.load(path)
    # a loaded map reads its links at its own saved time, whatever cycle number is given
    return M.to_json(map_message(agent, 0)) | {"summary": header.get("summary", {})}


def parse_map(text: str) -> dict:
    """A map message received as JSON (another robotd, perhaps of another version), checked against the
    message's schema and its own indices; ValueError naming what is wrong."""
    import json

    import jsonschema

    try:
        m = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"not JSON ({e})") from None
    try:
        jsonschema.validate(m, M.json_schema(M.MapMessage))
    except jsonschema.ValidationError as e:
        where = "/".join(str(p) for p in e.absolute_path) or "the message"
        raise ValueError(f"{where}: {e.message}") from None
    for key, length in (("transitions", 2), ("links", 3), ("place_xy", 2), ("place_true_xy", 2)):
        rows = m.get(key) or []
        bad = next((i for i, r in enumerate(rows) if r is not None and len(r) != length), None)
        if bad is not None:
            raise ValueError(f"{key}/{bad}: {rows[bad]} is not {length} numbers")
    if m.get("robot_xy") is not None and len(m["robot_xy"]) != 2:
        raise ValueError(f"robot_xy: {m['robot_xy']} is not 2 numbers")
    n, nt = m["place_cells"], len(m["transitions"])
    if n < 0:
        raise ValueError(f"place_cells: {n} is negative")
    if any(not (0 <= p < n) for t in m["transitions"] for p in t):
        raise ValueError(f"transitions: a place index outside the map's {n} place cells")
    if any(not (0 <= k[i] < nt) for k in m["links"] for i in (0, 1)):
        raise ValueError(f"links: a transition index outside the map's {nt} transitions")
    if any(not (0 <= t < nt) for nodes in m["goals"].values() for t in nodes):
        raise ValueError(f"goals: a transition index outside the map's {nt} transitions")
    return m


def transition_strength(m: dict) -> np.ndarray:
    """Per transition of a map message, 0..1: the strongest cognitive-map link into it, from the weakest link of
    this map (links decay towards the map's floor, section 5) to 1. A transition no link leads to: 0."""
    strength = np.zeros(len(m["transitions"]))
    if not m["links"]:
        return strength
    links = np.asarray(m["links"], float)
    np.maximum.at(strength, links[:, 1].astype(np.int64), links[:, 2])
    floor = min(float(links[:, 2].min()), 0.99)
    return np.clip((strength - floor) / (1.0 - floor), 0.0, 1.0)


def place_positions(m: dict, truth: bool = False) -> np.ndarray:
    """(place_cells, 2) east/north metres of each place of a map message; NaN where unknown."""
    n = int(m["place_cells"])
    xy = np.full((n, 2), np.nan)
    for i, p in enumerate((m.get("place_true_xy" if truth else "place_xy") or [])[:n]):
        if p is not None:
            xy[i] = p
    return xy


def draw(m: dict, truth: bool = False, size: int = 720, walls: np.ndarray | None = None) -> np.ndarray:
    """The picture of a map message (JSON). ``truth``: places at their true positions (simulator);
    ``walls``: (n, 4) wall segments x0, y0, x1, y1 drawn behind (the simulated world, in the true frame)."""
    if truth and m.get("place_true_xy") is None:
        raise ValueError("map show --truth: this map has no true positions (only the simulator knows them)")
    n = int(m["place_cells"])
    xy = place_positions(m, truth)
    known = np.isfinite(xy).all(axis=1)
    robot = None if truth or m.get("robot_xy") is None else np.asarray(m["robot_xy"], float)
    shown = xy[known] if robot is None else np.vstack([xy[known], robot[None]])
    if walls is not None and len(walls):
        shown = np.vstack([shown, np.asarray(walls, float).reshape(-1, 2)])
    lo, hi = (shown.min(axis=0), shown.max(axis=0)) if len(shown) else (np.zeros(2), np.ones(2))
    span = max(float((hi - lo).max()), 0.5) * 1.08  # one scale on both axes: a metre is a metre either way
    mid = (lo + hi) / 2
    frame = "true position" if truth else "dead reckoning"
    title = f"cognitive map: {n} places, {len(m['transitions'])} transitions, {len(m['links'])} links"
    caption = (f"places where they were recruited ({frame}, m); a line per transition, darker = stronger links; "
               f"{n - int(known.sum())} places without a position")
    plot = Plot((mid[0] - span / 2, mid[0] + span / 2), (mid[1] - span / 2, mid[1] + span / 2), title, caption,
                "east (m)", "north (m)", size=(size + 90, size + 142))
    step = _tick_step(span)
    plot.ticks(np.arange(math.ceil((mid[0] - span / 2) / step) * step, mid[0] + span / 2, step).tolist(),
               np.arange(math.ceil((mid[1] - span / 2) / step) * step, mid[1] + span / 2, step).tolist(), ".1f")
    for x0, y0, x1, y1 in (walls if walls is not None else ()):
        cv2.line(plot.img, plot.px(x0, y0), plot.px(x1, y1), WALL, 2, cv2.LINE_AA)
    strength = transition_strength(m)
    order = np.argsort(strength, kind="stable")  # strongest drawn last, on top
    for t in order.tolist():
        s, g = m["transitions"][t]
        if s < n and g < n and known[s] and known[g]:
            shade = int(round(225 - 200 * strength[t]))
            cv2.line(plot.img, plot.px(*xy[s]), plot.px(*xy[g]), (shade, shade, shade), 1, cv2.LINE_AA)
    for i in np.nonzero(known)[0].tolist():
        cv2.circle(plot.img, plot.px(*xy[i]), 3, PLACE, -1, cv2.LINE_AA)
    for kind, nodes in m["goals"].items():
        colour = GOAL_COLOURS.get(kind, BLACK)
        for t in nodes:
            g = m["transitions"][t][1] if t < len(m["transitions"]) else -1
            if 0 <= g < n and known[g]:
                cv2.circle(plot.img, plot.px(*xy[g]), 6, colour, 2, cv2.LINE_AA)
        if nodes:
            plot.line([], [], colour, label=f"{kind}: where its goal transitions lead")
    here = m.get("place")
    if here is not None and 0 <= here < n and known[here]:
        cv2.circle(plot.img, plot.px(*xy[here]), 5, CURRENT, -1, cv2.LINE_AA)
        plot.line([], [], CURRENT, label="the place the robot is in")
    if robot is not None:
        cv2.drawMarker(plot.img, plot.px(*robot), ROBOT, cv2.MARKER_CROSS, 14, 2, cv2.LINE_AA)
        plot.line([], [], ROBOT, label="the robot (dead reckoning)")
    return plot.finish("upper left")


def _tick_step(span: float) -> float:
    for step in (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0):
        if span / step <= 8:
            return step
    return 100.0


def draw_field(v: dict) -> np.ndarray:
    """The picture of a ``robot/<name>/model`` message: the neural field's activity u over azimuth (Eq. 2,
    section 8; the paper's Fig. 8 at one instant), its resting level, the robot's heading and the peak."""
    u = np.asarray(v["field"], float)
    az = np.arange(len(u)) * 360.0 / len(u)
    lo, hi = math.floor(min(u.min(), -5.0)), math.ceil(max(u.max(), 1.0))
    p = v.get("place", -1)
    plot = Plot((0.0, 360.0), (float(lo), float(hi)), f"neural field at cycle {v['cycle']}",
                f"u by azimuth (Eq. 2); the robot is in place {p} of {len(v.get('place_activity', []))}",
                "azimuth (degrees from north, clockwise)", "u")
    plot.ticks(list(range(0, 361, 45)), list(range(lo, hi + 1, max(1, (hi - lo) // 6))), "g")
    plot.line([0, 360], [0, 0], (170, 170, 170), label="output threshold (u = 0)")
    plot.line(az, u, (200, 90, 20), label="u", thickness=2)
    if v.get("heading_deg") is not None:
        h = float(v["heading_deg"]) % 360.0
        plot.line([h, h], [lo, hi], (40, 140, 40), label=f"heading {h:.0f} deg")
    peak = float(v["field_peak_deg"])
    plot.line([peak], [float(u[int(round(peak * len(u) / 360.0)) % len(u)])], (30, 30, 220),
              label=f"peak {peak:.0f} deg", marker=5)
    return plot.finish("lower left")
