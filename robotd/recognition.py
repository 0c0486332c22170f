"""The recognition experiment: do the place cells of an explored world recognise places (section 3, Fig. 2-3)?

One robot explores a world through the daemon's own cycle kernel (:class:`robotd.experiments.SimRig`),
in vision mode (rendered camera frames -> :mod:`robotd.model.vision`) or in abstract mode. Then, with
learning off, the learned model is asked about poses it was not given:

- ``rotation_p_median`` / ``rotation_p_p5``: at random spots a fresh cell is learned at one heading;
  its P when the robot is turned in place to 36 headings (10 degrees apart plus a random fraction)
  and to 100 random real-valued headings;
- ``p_by_distance_cm``: the same cell's P at 0 (another camera frame, another heading), 5, 10, 20
  and 50 cm away in a random direction (median over spots: Fig. 2's profile);
- ``recognised``: the fraction of random poses (random position not on the path, random heading)
  where some cell reaches RT; ``same_winner``: the fraction where two random headings at the same
  spot give the same winner (``places.compete``: Eq. 1 decides among the cells at RT; beside it,
  ``same_most_active``, the most active cell's, and ``same_winner_one_heading``, the same heading seen again
  in another frame: what the camera's noise alone leaves of it); the control: how far from the query the
  winning cell was learned (``winner_learned_m_median``, ``winner_learned_within_50cm``) beside a cell taken at random
  (``chance_learned_m_median``): a recognition by a look-alike far away is no recognition;
- ``place_cells`` and ``second_half_recruited`` (the fraction of the cells recruited in the second
  half of the exploration: saturation); its control, ``second_half_on_covered_ground``: those of them
  recruited within ``COVERED_M`` of where the robot had been in the first half (a cell for new ground is
  exploration, not a failure to recognise), beside ``coverage_first_half`` / ``coverage_end`` (the share
  of the free floor within ``COVERED_M`` of the path by then).

A :class:`Perturbation` runs the exploration under degraded sensing; with one, the clean run is made
too and ``growth_over_clean`` is the ratio of the place-cell counts.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from .model.agent import Observation
from .model.params import ModelParams
from .model.places import best_guess
from .sweep import changed_line


@dataclass(frozen=True)
class Perturbation:
    """Degraded sensing. Vision: ``miss`` hides each landmark post from a frame with this probability,
    ``gain`` varies each frame's exposure by up to this fraction, ``sensor_sd`` is the camera noise
    (grey levels), ``occluder`` puts a person beside the robot (moving to a new side every 100 cycles),
    ``lamp`` lights the room from one side, this much brighter there and darker opposite (the side changes
    every 500 cycles: the light of another time of day), ``struts`` draws that many supports of the camera's
    mirror in every frame (evenly spaced; what a real omnidirectional camera sees of itself), ``exposure_ms``
    is the camera's exposure time: a frame taken while the robot turns is smeared along the panorama by the
    angle turned meanwhile (a camera indoors exposes for 10-30 ms).
    Abstract: ``miss`` is the chance a visible landmark is not recognised, ``azimuth_deg`` the noise
    on its azimuth. Both: ``compass_deg``, the compass errs by up to this much depending on the heading
    (its deviation curve: this amplitude times the sine of the true heading), in the exploration and in
    the questions asked after it alike."""

    miss: float = 0.0
    gain: float = 0.0
    sensor_sd: float = 2.0
    occluder: bool = False
    azimuth_deg: float = 0.0
    lamp: float = 0.0
    compass_deg: float = 0.0
    struts: int = 0
    exposure_ms: float = 0.0

    @property
    def clean(self) -> bool:
        return self == Perturbation()

    # what each mode simulates: the camera's keys mean nothing to abstract landmarks, azimuth noise nothing to
    # the vision stage (its azimuths come from the images)
    VISION_ONLY = ("gain", "sensor_sd", "occluder", "lamp", "struts", "exposure_ms")
    ABSTRACT_ONLY = ("azimuth_deg",)

    def check_mode(self, landmarks: str) -> None:
        """A UsageError naming the keys ``landmarks`` mode would ignore: a run that silently left them out would
        report a growth over the clean run of about 1, as if the model were robust to them."""
        from .errors import UsageError

        default = Perturbation()
        keys = self.VISION_ONLY if landmarks == "abstract" else self.ABSTRACT_ONLY
        unused = [k for k in keys if getattr(self, k) != getattr(default, k)]
        if unused:
            raise UsageError(f"--noise: {', '.join(unused)} with {landmarks} landmarks: that mode does not simulate "
                             f"{'it' if len(unused) == 1 else 'them'} (use --landmarks "
                             f"{'vision' if landmarks == 'abstract' else 'abstract'})")

    @classmethod
    def parse(cls, text: str | None) -> Perturbation:
        """``miss=0.1,gain=0.3,sensor_sd=6,occluder=1,azimuth_deg=2,lamp=0.4,compass_deg=5,struts=3,exposure_ms=20``
        (any subset)."""
        from .errors import UsageError

        if not text:
            return cls()
        values: dict = {}
        for part in text.split(","):
            key, _, val = part.partition("=")
            key = key.strip()
            if key not in cls.__dataclass_fields__:
                raise UsageError(f"--noise: unknown key {key!r}; known: {sorted(cls.__dataclass_fields__)}")
            try:
                x = float(val)
            except ValueError:
                raise UsageError(f"--noise: {key}={val!r} is not a number") from None
            limits = {"miss": (0.0, 0.99), "gain": (0.0, 0.9), "sensor_sd": (0.0, 100.0), "occluder": (0.0, 1.0),
                      "azimuth_deg": (0.0, 180.0), "lamp": (0.0, 0.9), "compass_deg": (0.0, 90.0),
                      "struts": (0.0, 8.0), "exposure_ms": (0.0, 500.0)}[key]
            if not limits[0] <= x <= limits[1]:
                raise UsageError(f"--noise: {key}={x:g} is outside [{limits[0]:g}, {limits[1]:g}]")
            if key == "struts" and x != int(x):
                raise UsageError(f"--noise: struts={x:g} is not a whole number of supports")
            values[key] = bool(x) if key == "occluder" else int(x) if key == "struts" else x
        return cls(**values)


COVERED_M = 0.25  # a place field's radius: P stays at RT out to ~25 cm from where a cell was learned (Fig. 2)


def saturation(cells_xy: np.ndarray, traj: np.ndarray, n_half: int, free: np.ndarray,
               radius: float = COVERED_M) -> dict:
    """The saturation figure and its control. ``cells_xy``: where each cell was recruited, in order;
    ``traj``: the path, one point a cycle; ``n_half``: the cells there were at half time; ``free``: points of
    the free floor. Returns, as fractions of all the cells, those recruited in the second half and those of
    them recruited within ``radius`` of the first half's path (ground covered already); and the share of
    ``free`` within ``radius`` of the first half's path and of the whole path."""
    from scipy.spatial import cKDTree

    n = len(cells_xy)
    first = cKDTree(traj[: len(traj) // 2])
    late = np.asarray(cells_xy[n_half:], float).reshape(-1, 2)
    covered = first.query(late)[0] <= radius if len(late) else np.zeros(0, bool)
    return {"second_half_recruited": (n - n_half) / max(1, n),
            "second_half_on_covered_ground": float(covered.sum()) / max(1, n),
            "coverage_first_half": float(np.mean(first.query(free)[0] <= radius)),
            "coverage_end": float(np.mean(cKDTree(traj).query(free)[0] <= radius))}


def strut_bearings(n: int) -> tuple[float, ...]:
    """``n`` mirror supports evenly spaced, the first 30 degrees right of the robot's front."""
    return tuple(30.0 + k * 360.0 / n for k in range(n)) if n else ()


def _rig(world: str, vision: bool, seed: int, noise: Perturbation, params: ModelParams):
    from sim_backend.body import BodyNoise

    from .experiments import SimRig, exploring

    if vision and noise.exposure_ms:  # the model knows its camera's exposure (VisionParams.max_blur_columns)
        params = replace(params, vision=replace(params.vision, exposure_ms=noise.exposure_ms))
    camera = {"noise_sd": noise.sensor_sd, "gain_jitter": noise.gain, "post_miss": noise.miss,
              "struts": strut_bearings(noise.struts), "exposure_s": noise.exposure_ms / 1000.0} if vision else None
    body = (BodyNoise(compass_deviation_deg=noise.compass_deg) if vision else
            BodyNoise(detect_probability=1.0 - noise.miss, azimuth_noise_deg=noise.azimuth_deg,
                      compass_deviation_deg=noise.compass_deg))
    return SimRig(world, 1, seed=seed, params=exploring(params), vision=vision, noise=body, camera=camera)


def explore(world: str, vision: bool, cycles: int, seed: int, noise: Perturbation = Perturbation(),
            params: ModelParams | None = None, progress=None):
    """Explore ``world`` for ``cycles``; returns the rig, the trajectory and the count at half time.
    ``rig.recruited_at`` keeps the true position where each place cell was recruited (the control of
    ``measure``: is the winning cell one learned near here?)."""
    rig = _rig(world, vision, seed, noise, params or ModelParams())
    cam = rig.backends[0].camera
    rng = np.random.default_rng(seed + 7)
    traj = np.zeros((cycles, 2))
    half = 0
    places = rig.kernels[0].agent.places
    rig.recruited_at = []
    for c in range(cycles):
        if noise.occluder and cam is not None and c % 100 == 0:
            cam.occluder = (float(rng.uniform(0, 2 * math.pi)), math.radians(20.0))
        if noise.lamp and vision and c % 500 == 0:
            rig.sim.camera_model().lamp = (float(rng.uniform(0, 2 * math.pi)), noise.lamp)
        before, here = int(places.count[0]), rig.sim.animats.pose[0, :2].copy()  # sensed here, this cycle
        rig.step()
        rig.recruited_at += [here] * (int(places.count[0]) - before)
        traj[c] = rig.sim.animats.pose[0, :2]
        if c + 1 == cycles // 2:
            half = int(rig.kernels[0].agent.places.count[0])
        if progress is not None and (c + 1) % 5000 == 0:
            progress(c + 1, int(rig.kernels[0].agent.places.count[0]))
    return rig, traj, half


class Probe:
    """The learned model asked about arbitrary poses (learning off; nothing it sees changes it)."""

    def __init__(self, rig) -> None:
        self.rig = rig
        self.agent = copy.deepcopy(rig.kernels[0].agent)
        self.agent.learning = False
        self.vision = self.agent.vision is not None
        self.world = rig.sim.world
        self.frame = 10_000  # camera noise frames not used by the exploration's first frames
        self.compass = rig.noise  # its questions read the exploration's compass
        # abstract mode: the questions see the landmarks as the exploration did (missed ones, azimuth noise), as
        # the vision probe's frames carry the camera's perturbation; its own generator, so the exploration's
        # random stream is not read
        self.rng = np.random.default_rng(20261221)

    def view(self, x: float, y: float, theta: float):
        true = math.degrees(math.pi / 2 - theta) % 360.0
        err = float(self.compass.compass_error_deg(np.array(true))) if self.compass is not None else 0.0
        heading = (true + err) % 360.0
        if self.vision:
            self.frame += 1
            img = self.rig.sim.camera_model().render(x, y, theta, frame=self.frame)
            obs = Observation(0, heading, (0, 0), None, frame=img)
        else:
            vis, bearing, _ = self.world.landmark_view(np.array([[x, y]]))
            seen = vis[0]
            az = np.degrees(np.mod(math.pi / 2 - bearing[0], 2 * math.pi)) + err
            nz = self.compass
            if nz is not None and nz.detect_probability < 1.0:
                seen = seen & (self.rng.random(seen.shape) < nz.detect_probability)
            if nz is not None and nz.azimuth_noise_deg:
                az = az + self.rng.normal(0.0, nz.azimuth_noise_deg, az.shape)
            obs = Observation(0, heading, (0, 0), None,
                              landmark_ids=(self.world.landmark_ids[seen], np.mod(az[seen], 360.0)))
        v = self.agent.perceive(obs)
        assert v is not None
        return v

    def winner(self, x: float, y: float, theta: float) -> tuple[int, int, float]:
        """(the winner by the model's rule, the most active cell, the best P) for one frame here: the
        winner is the cell of highest Eq. 1 activity among those at RT (``places.compete``), where none is
        at RT the most active (the model's best guess); -1, -1, 0 with no cell at all."""
        L, th = self.view(x, y, theta)
        p, e = self.agent.places.scores(L, th)
        if len(p) == 0:
            return -1, -1, 0.0
        most = int(np.argmax(p))
        return best_guess(p, e, self.agent.places.p.rt), most, float(p[most])


def measure(rig, traj: np.ndarray, seed: int, poses: int = 200, spots: int = 20) -> dict:
    probe = Probe(rig)
    world, rt = probe.world, probe.agent.params.place.rt
    rng = np.random.default_rng(seed + 1)
    free = world.free_cells(0.02)
    free = free[world.clearance(free) >= 0.25]
    # random positions not on the exploration path (at least 2 cm from every visited point)
    from scipy.spatial import cKDTree

    far = cKDTree(traj).query(free)[0] >= 0.02
    pool = free[far] if far.sum() >= poses else free
    pts = pool[rng.choice(len(pool), poses, replace=len(pool) < poses)] + rng.uniform(-0.01, 0.01, (poses, 2))
    recognised, same, same_most, near, near_most, chance = [], [], [], [], [], []
    cells_xy = np.asarray(getattr(rig, "recruited_at", []), float).reshape(-1, 2)
    n_cells = int(probe.agent.places.count[0])
    first_views = []
    for x, y in pts:
        th1 = rng.uniform(-math.pi, math.pi)
        w1, m1, p1 = probe.winner(x, y, th1)
        first_views.append((x, y, th1, w1))
        w2, m2, _ = probe.winner(x, y, rng.uniform(-math.pi, math.pi))
        recognised.append(p1 >= rt)
        same.append(w1 >= 0 and w1 == w2)
        same_most.append(m1 >= 0 and m1 == m2)  # the control: the most active cell, the rule before
        if recognised[-1] and len(cells_xy) == n_cells:
            # the control: where the winning cell was learned, against where a cell taken at random was
            near.append(float(np.hypot(*(cells_xy[w1] - (x, y)))))
            near_most.append(float(np.hypot(*(cells_xy[m1] - (x, y)))))
            chance.append(float(np.hypot(*(cells_xy[int(rng.integers(len(cells_xy)))] - (x, y)))))
    # a fresh cell per spot: its P under rotation and with distance
    rot36, rot100 = [], []
    dist: dict[int, list[float]] = {0: [], 5: [], 10: [], 20: [], 50: []}
    for i in range(spots):
        x, y = free[rng.integers(len(free))]
        th0 = rng.uniform(-math.pi, math.pi)
        L, th = probe.view(x, y, th0)
        places = copy.deepcopy(probe.agent.places)
        k = places.learn_cell(L, th)

        def P(xx, yy, tt, places=places, k=k):
            L2, t2 = probe.view(xx, yy, tt)
            return float(places.scores(L2, t2)[0][k])

        for j in range(36):
            rot36.append(P(x, y, th0 + math.radians(10.0 * j + rng.uniform(0, 10.0))))
        for _ in range(100 // spots + (1 if i < 100 % spots else 0)):
            rot100.append(P(x, y, th0 + rng.uniform(0, 2 * math.pi)))
        for d in dist:
            for _ in range(20):  # a direction that stays in the free space
                ang = rng.uniform(0, 2 * math.pi)
                xx, yy = x + d / 100 * math.cos(ang), y + d / 100 * math.sin(ang)
                if world.clearance(np.array([[xx, yy]]))[0] >= 0.2 and not world.inside_obstacle(
                        np.array([[xx, yy]]))[0]:
                    dist[d].append(P(xx, yy, rng.uniform(-math.pi, math.pi)))
                    break
    # the control of the same winner: the first heading seen again, another frame of the same view (the camera's
    # noise alone); asked last, so every figure above comes from the same frames as without it
    again = [w1 >= 0 and probe.winner(x, y, th1)[0] == w1 for x, y, th1, w1 in first_views]
    rotation = np.array(rot36 + rot100)
    return {
        "recognised": float(np.mean(recognised)), "same_winner": float(np.mean(same)),
        "same_most_active": float(np.mean(same_most)), "same_winner_one_heading": float(np.mean(again)),
        "winner_learned_m_median": float(np.median(near)) if near else None,
        "winner_learned_within_50cm": float(np.mean(np.array(near) <= 0.5)) if near else None,
        "most_active_learned_within_50cm": float(np.mean(np.array(near_most) <= 0.5)) if near_most else None,
        "chance_learned_m_median": float(np.median(chance)) if chance else None,
        "p_by_distance_cm": {str(d): float(np.median(v)) if v else None for d, v in dist.items()},
        "rotation_p_median": float(np.median(rotation)), "rotation_p_p5": float(np.percentile(rotation, 5)),
        "rotation_36_p5": float(np.percentile(rot36, 5)), "rotation_random_p5": float(np.percentile(rot100, 5)),
        "poses": poses, "spots": spots,
    }


def recognition(world: str = "one-room", landmarks: str = "vision", cycles: int = 50_000, seed: int = 1,
                noise: Perturbation = Perturbation(), params: ModelParams | None = None, poses: int = 200,
                progress=None) -> dict:
    noise.check_mode(landmarks)
    t0 = time.perf_counter()
    vision = landmarks == "vision"
    rig, traj, half = explore(world, vision, cycles, seed, noise, params, progress)
    agent = rig.kernels[0].agent
    n = int(agent.places.count[0])
    from .sweep import changed_params

    out = {"world": world, "landmarks": landmarks, "cycles": cycles, "seed": seed, "noise": asdict(noise),
           "params": changed_params(params or ModelParams()), "place_cells": n,
           "transitions": int(agent.transitions.count[0]),
           "landmark_neurons": agent.vision.n if agent.vision is not None else agent.abstract.n}
    out.update(saturation(np.asarray(rig.recruited_at), traj, half, rig.sim.world.free_cells(0.05)))
    out.update(measure(rig, traj, seed, poses=poses))
    if not noise.clean:
        clean, _, _ = explore(world, vision, cycles, seed, Perturbation(), params)
        c = int(clean.kernels[0].agent.places.count[0])
        out["clean_place_cells"] = c
        out["growth_over_clean"] = n / max(1, c)
    out["seconds"] = time.perf_counter() - t0
    return out


def _f(v, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def format_recognition(r: dict) -> str:
    d = r["p_by_distance_cm"]
    lines = [f"recognition in {r['world']} ({r['landmarks']} landmarks), {r['cycles']} exploration cycles, "
             f"seed {r['seed']}, {r['seconds']:.0f} s",
             *changed_line(r.get("params", {}), "  "),
             f"  place cells {r['place_cells']} "
             f"({100 * r['second_half_recruited']:.1f}% recruited in the second half), "
             f"transitions {r['transitions']}, landmark neurons {r['landmark_neurons']}",
             f"  control: {_f(r.get('second_half_on_covered_ground'), '.1%')} recruited in the second half "
             f"within {100 * COVERED_M:.0f} cm of the first half's path; the path covered "
             f"{_f(r.get('coverage_first_half'), '.0%')} of the free floor at half time, "
             f"{_f(r.get('coverage_end'), '.0%')} at the end",
             f"  recognised {100 * r['recognised']:.1f}% of {r['poses']} new poses, same winner at two headings "
             f"{100 * r['same_winner']:.1f}% (control, the most active cell: "
             f"{_f(r.get('same_most_active'), '.1%')}; at one heading, a second frame: "
             f"{_f(r.get('same_winner_one_heading'), '.1%')})",
             f"  control: the winning cell was learned {_f(r['winner_learned_m_median'], '.2f')} m away (median; "
             f"{_f(r['winner_learned_within_50cm'], '.0%')} within 50 cm), a cell taken at random "
             f"{_f(r['chance_learned_m_median'], '.2f')} m",
             "  P by distance: " + "  ".join(f"{k} cm {v:.3f}" for k, v in d.items() if v is not None),
             f"  turned in place: P median {r['rotation_p_median']:.3f}, 5th percentile {r['rotation_p_p5']:.3f}"]
    if "growth_over_clean" in r:
        lines.append(f"  under {r['noise']}: {r['place_cells']} cells vs {r['clean_place_cells']} clean "
                     f"(x{r['growth_over_clean']:.2f})")
    return "\n".join(lines)
