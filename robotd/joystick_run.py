"""Fig. 8 measured: the robot driven by a joystick that always says "go straight", through a room with an
obstacle in the way (paper section 8). Every turn of its trajectory is the obstacle reflex acting on the
neural field: the IR sensors give negative inputs that move the field's bubble away from the obstacle.

The run goes through the daemon's own cycle kernel (:class:`robotd.experiments.SimRun`) with one joystick
command at cycle 0 (held: no timeout). Reported: the trajectory; point A, a cycle far from everything
(the field's peak should be the joystick's direction); point B, the cycle where the peak is turned furthest
from it while the IR sensors see the obstacle; the field's activity at both; and the run's outcome
(collisions, closest approach, how far it went, how much of the free running was on the joystick heading).
"""

from __future__ import annotations

import math

import numpy as np

from .commands import Command
from .model.params import ModelParams


def _off(a_deg: float, b_deg: float) -> float:
    """Signed a - b in degrees, in (-180, 180]."""
    return float(-((b_deg - a_deg + 180.0) % 360.0 - 180.0)) + 0.0  # (no "-0")


def joystick_run(world: str = "one-room", start: tuple[float, float] = (0.5, 1.25), heading_deg: float = 90.0,
                 cycles: int = 160, seed: int = 1, params: ModelParams | None = None) -> dict:
    from sim_backend.world import World

    from .errors import UsageError
    from .experiments import SimRun

    here = np.array([start], float)
    wd = World.load(world)
    if not (0 < start[0] < wd.size[0] and 0 < start[1] < wd.size[1]) or wd.inside_obstacle(here)[0] \
            or wd.clearance(here)[0] < 0.2:
        raise UsageError(f"joystick: start {start} is not free space of {world} ({wd.size[0]} x {wd.size[1]} m, "
                         "at least 0.2 m from walls and obstacles)")
    theta = math.radians(90.0 - heading_deg)  # compass (clockwise from north) -> the simulator's (from east)
    run = SimRun(world, seed=seed, pose=(start[0], start[1], theta), vision=False, params=params)
    w = run.sim.world
    fields, peaks, ir_max, heads = [], [], [], []
    for c in range(cycles):
        obs, d = run.step([Command(mode="joystick", heading_deg=heading_deg)] if c == 0 else ())
        fields.append(run.agent.field.u.copy())
        peaks.append(d.target_deg)
        ir_max.append(float(max(obs.ir)) if obs.ir is not None and len(obs.ir) else 0.0)
        heads.append(float(obs.heading_deg))
    traj = np.array(run.trajectory)
    clear = w.clearance(traj[:, :2])
    offs = np.array([_off(p, heading_deg) if p is not None else np.nan for p in peaks])
    # nothing in IR range: every reading under a tenth of the one at which the field counts an obstacle fully
    quiet = np.array(ir_max) < run.agent.params.field_.obstacle_ir_scale / 10
    # A: the quiet cycle furthest from every wall and obstacle, once the field has settled (after 20 cycles)
    settled = np.arange(cycles) >= 20
    a_pool = np.nonzero(quiet & settled)[0]
    a = int(a_pool[np.argmax(clear[a_pool])]) if len(a_pool) else None
    b_pool = np.nonzero(~quiet & np.isfinite(offs))[0]
    b = int(b_pool[np.argmax(np.abs(offs[b_pool]))]) if len(b_pool) else None
    free_heads = np.array([abs(_off(h, heading_deg)) for h, q in zip(heads, quiet, strict=True) if q])[20:]
    free_peaks = np.abs(offs[quiet])[20:]  # the same cycles: the field's peak (Fig. 8's claim), not the body

    def point(i: int | None) -> dict | None:
        if i is None:
            return None
        return {"cycle": i, "x": float(traj[i, 0]), "y": float(traj[i, 1]), "peak_deg": peaks[i],
                "peak_off_joystick_deg": float(offs[i]), "ir_max": ir_max[i], "clearance_m": float(clear[i]),
                "bubble": bool(fields[i].max() > 0),  # a peak above 0 (else the robot follows the slope)
                "field": [float(v) for v in fields[i]]}

    return {
        "experiment": "joystick", "world": world, "joystick_deg": heading_deg, "cycles": cycles,
        "start": list(start), "trajectory": traj[:, :2].round(4).tolist(),
        "A": point(a), "B": point(b),
        "collisions": int(run.sim.animats.collisions[0]), "min_clearance_m": float(clear.min()),
        "travelled_m": float(np.hypot(*np.diff(traj[:, :2], axis=0).T).sum()),
        "quiet_on_heading_within_10deg": float(np.mean(free_heads <= 10.0)) if len(free_heads) else None,
        "quiet_peak_within_10deg": float(np.mean(free_peaks <= 10.0)) if len(free_peaks) else None,
    }


def format_joystick_run(r: dict) -> str:
    lines = [f"joystick in {r['world']}: 'go straight' at {r['joystick_deg']:.0f} deg for {r['cycles']} cycles "
             f"from ({r['start'][0]}, {r['start'][1]}): travelled {r['travelled_m']:.2f} m, "
             f"{r['collisions']} collisions, closest approach {r['min_clearance_m']:.2f} m"]
    for name in ("A", "B"):
        p = r[name]
        if p is None:
            lines.append(f"  {name}: none")
            continue
        lines.append(f"  {name} (cycle {p['cycle']}, at {p['x']:.2f}, {p['y']:.2f}, IR max {p['ir_max']:.0f}): "
                     f"field peak {p['peak_deg']:.0f} deg, {p['peak_off_joystick_deg']:+.0f} deg off the joystick"
                     + ("" if p["bubble"] else " (no bubble above 0: the obstacle holds the field down ahead, the "
                                               "robot turns along its slope)"))
    q, qp = r["quiet_on_heading_within_10deg"], r.get("quiet_peak_within_10deg")
    lines.append("  with nothing in IR range " + (
        f"the field's peak was within 10 deg of the joystick's {100 * qp:.0f} % of the cycles, the robot's heading "
        f"{100 * q:.0f} % (the body lags while it turns back)" if q is not None and qp is not None else
        "(never free)"))
    return "\n".join(lines)


def draw_joystick_run(r: dict, path: str) -> str:
    """The trajectory in the world with A and B marked, beside the field's activity at A and at B."""
    import cv2

    from sim_backend.render import Canvas
    from sim_backend.world import World

    from .plot import Plot, write_png

    canvas = Canvas(World.load(r["world"]), px_per_m=110).draw_world()
    canvas.draw_trajectory(np.array(r["trajectory"]), colour=(0, 140, 0), thickness=2)
    for name, colour in (("A", (200, 80, 0)), ("B", (0, 0, 210))):
        p = r[name]
        if p is not None:
            c = tuple(int(v) for v in canvas.px([p["x"], p["y"]]))
            cv2.circle(canvas.image, c, 6, colour, 2, cv2.LINE_AA)
            cv2.putText(canvas.image, name, (c[0] + 8, c[1] - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 2,
                        cv2.LINE_AA)
    canvas.draw_scale_bar()
    us = [np.array(r[n]["field"]) for n in ("A", "B") if r[n] is not None]
    lo = math.floor(min([u.min() for u in us] + [-4.0])) - 1
    hi = math.ceil(max([u.max() for u in us] + [2.0])) + 1
    plot = Plot((-180.0, 180.0), (float(lo), float(hi)),
                "Fig. 8 (measured): the joystick says 'go straight'; the obstacle reflex turns the field",
                f"{r['collisions']} collisions, closest approach {r['min_clearance_m']:.2f} m; "
                f"trajectory (green) on the left, field activity at A and B on the right",
                "azimuth relative to the joystick direction (deg)", "field activity u", size=(760, 440))
    plot.ticks(range(-180, 181, 60), range(lo - lo % 4, hi + 1, 4))
    n = len(us[0]) if us else 360
    az = np.arange(n) * 360.0 / n  # the field's neurons: azimuths from north
    rel = (az - r["joystick_deg"] + 180.0) % 360.0 - 180.0
    order = np.argsort(rel)
    plot.line([-180, 180], [0, 0], (170, 170, 170))
    for name, colour in (("A", (200, 80, 0)), ("B", (0, 0, 210))):
        p = r[name]
        if p is not None:
            u = np.array(p["field"])
            plot.line(rel[order], u[order], colour,
                      f"{name}: peak {p['peak_off_joystick_deg']:+.0f} deg, IR max {p['ir_max']:.0f}", thickness=2)
    right = plot.finish()
    left = canvas.image
    h = max(left.shape[0], right.shape[0])
    pad = lambda im: cv2.copyMakeBorder(im, 0, h - im.shape[0], 0, 0, cv2.BORDER_CONSTANT,  # noqa: E731
                                        value=(255, 255, 255))
    return write_png(path, np.hstack([pad(left), pad(right)]))
