"""Place recognition from camera images (issue: the paper's vision must form stable place cells).

Frames come from the simulator's photo-textured camera model; the vision stage and the place cells are used through
the API a real-photograph check uses: ``LandmarkVision().process(image, heading_deg, learn=..., is_panorama=...)``
and ``PlaceCells(n).grow_landmarks / learn_cell / activity``.
"""

import math

import numpy as np
import pytest

from robotd.model.params import ModelParams
from robotd.model.places import PlaceCells
from robotd.model.vision import LandmarkVision
from sim_backend.camera import PanoramicCamera
from sim_backend.world import World

RT = ModelParams().place.rt


def heading(theta: float) -> float:
    return math.degrees(math.pi / 2 - theta) % 360.0


@pytest.fixture(scope="module")
def world():
    return World.load("two-rooms")


def learned(world, cam, x, y, th, vocabulary=60, seed=0):
    """A vision stage that has seen ``vocabulary`` frames of the world, and one cell learned at (x, y, th)."""
    v = LandmarkVision()
    rng = np.random.default_rng(seed)
    free = world.free_cells(0.3)
    for k in range(vocabulary):
        px, py = free[rng.integers(len(free))]
        v.process(cam.render(px, py, rng.uniform(-3, 3), frame=k), 0.0)
    L, t = v.process(cam.render(x, y, th, frame=100), heading(th))
    pc = PlaceCells(len(L))
    return v, pc, pc.learn_cell(L, t)


def p_at(v, pc, k, cam, x, y, th, frame):
    L, t = v.process(cam.render(x, y, th, frame=frame), heading(th), learn=False)
    return float(pc.activity(L, t)[k])


def test_a_turn_by_any_real_angle_keeps_the_place(world):
    cam = PanoramicCamera(world, seed=1)
    x, y, th = 2.1, 1.6, 0.4
    v, pc, k = learned(world, cam, x, y, th)
    rng = np.random.default_rng(2)
    turns = [2 * math.pi * 0.5 / 1500, 2 * math.pi * 37.3 / 1500] + list(rng.uniform(0, 2 * math.pi, 6))
    ps = [p_at(v, pc, k, cam, x, y, th + turn, frame=200 + i) for i, turn in enumerate(turns)]
    assert min(ps) >= RT, ps


def test_a_revisit_from_another_heading_recruits_nothing(world):
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry, Observation

    cam = PanoramicCamera(world, seed=3)
    agent = Agent(BodyGeometry.of(KOALA), vision=LandmarkVision())
    x, y = 5.2, 2.4
    for i, th in enumerate([0.3, 2.0, -1.4, 2.9, 0.31]):
        agent.step(Observation(i, heading(th), (0, 0), [0] * 16, frame=cam.render(x, y, th, frame=i)))
    assert agent.places.count[0] == 1


@pytest.mark.parametrize("what", ["darker", "brighter", "noisier", "occluded"])
def test_the_place_survives_lighting_noise_and_occlusion(world, what):
    options = {"darker": {"gain": 0.7}, "brighter": {"gain": 1.3}, "noisier": {"noise_sd": 6.0}, "occluded": {}}
    cam = PanoramicCamera(world, seed=4)
    x, y, th = 1.5, 2.5, -0.7
    v, pc, k = learned(world, cam, x, y, th, seed=1)
    other = PanoramicCamera(world, seed=4, **options[what])
    occluder = (1.0, math.radians(20.0)) if what == "occluded" else None  # a person 0.4 m away, 40 degrees wide
    L, t = v.process(other.render(x, y, th + 1.0, frame=300, occluder=occluder), heading(th + 1.0), learn=False)
    assert pc.activity(L, t)[k] >= RT


def test_the_place_survives_light_from_one_side(world):
    """A lamp or a window brightens one side of the view and darkens the other (+-50 %), from any direction:
    the curvature points are ranked by contrast against their surroundings, so they stay where they were
    (ranked by raw DoG response, 6 of these 12 views fell below RT, down to P = 0.26)."""
    cam = PanoramicCamera(world, seed=4)
    ps = []
    for x, y, th in ((2.1, 1.6, 0.4), (5.5, 2.5, 1.0)):
        v, pc, k = learned(world, cam, x, y, th, seed=3)
        for i in range(6):
            lit = PanoramicCamera(world, seed=4, lamp=(i * math.pi / 3, 0.5))
            L, t = v.process(lit.render(x, y, th - 0.5 * i, frame=500 + i), heading(th - 0.5 * i), learn=False)
            ps.append(float(pc.activity(L, t)[k]))
    assert min(ps) >= RT, ps


def test_place_activity_falls_off_with_distance(world):
    cam = PanoramicCamera(world, seed=5)
    x, y, th = 2.0, 2.0, 0.0
    v, pc, k = learned(world, cam, x, y, th, seed=2)
    ps = {d: np.median([p_at(v, pc, k, cam, x + d / 100 * math.cos(a), y + d / 100 * math.sin(a), a, 400 + j)
                        for j, a in enumerate((0.3, 2.2, 4.4))]) for d in (0, 20, 60)}
    assert ps[0] >= RT and ps[0] > ps[20] > ps[60]  # Fig. 2's shape


def test_revisiting_a_path_saturates_the_place_cells(world):
    """Back and forth along 80 cm, six times, seeing new frames at new headings: the second to sixth passes add
    few cells to those of the first."""
    from firmware_protocol.profiles import KOALA
    from robotd.model.agent import Agent, BodyGeometry, Observation

    cam = PanoramicCamera(world, seed=6)
    agent = Agent(BodyGeometry.of(KOALA), vision=LandmarkVision())
    rng = np.random.default_rng(7)
    xs = np.linspace(1.2, 2.0, 25)
    counts, c = [], 0
    for p in range(6):
        for x in (xs if p % 2 == 0 else xs[::-1]):
            th = rng.uniform(-math.pi, math.pi)
            agent.step(Observation(c, heading(th), (c, c), [0] * 16, frame=cam.render(x, 2.0, th, frame=c)))
            c += 1
        counts.append(int(agent.places.count[0]))
    assert counts[-1] <= 1.5 * counts[0], counts


def test_abstract_landmarks_missed_ten_percent_of_the_time_do_not_multiply_cells():
    from robotd.recognition import Perturbation, explore

    clean, _, _ = explore("one-room", False, 4000, seed=3)
    noisy, _, _ = explore("one-room", False, 4000, seed=3, noise=Perturbation(miss=0.1))
    n0, n1 = clean.kernels[0].agent.places.count[0], noisy.kernels[0].agent.places.count[0]
    assert n1 <= 1.5 * n0, (n0, n1)


def test_the_lamp_perturbation_lights_the_room_from_a_side():
    from robotd.errors import UsageError
    from robotd.recognition import Perturbation, explore

    p = Perturbation.parse("lamp=0.4,occluder=1")
    assert p.lamp == 0.4 and p.occluder and not p.clean
    with pytest.raises(UsageError, match="lamp=2 is outside"):
        Perturbation.parse("lamp=2")
    rig, _, _ = explore("one-room", True, 1, seed=1, noise=Perturbation(lamp=0.4))
    direction, amplitude = rig.sim.camera_model().lamp
    assert amplitude == 0.4 and 0.0 <= direction < 2 * math.pi
    from sim_backend.camera import PanoramicCamera

    for bad in ((math.nan, 0.4), (0.0, 1.0), (1.0,)):
        with pytest.raises(ValueError, match="camera lamp"):
            PanoramicCamera(rig.sim.world, lamp=bad)


def test_the_exposure_perturbation_smears_the_frames_and_tells_the_model():
    from robotd.errors import UsageError
    from robotd.recognition import Perturbation, explore

    p = Perturbation.parse("exposure_ms=20")
    assert p.exposure_ms == 20.0 and not p.clean
    with pytest.raises(UsageError, match="exposure_ms=900 is outside"):
        Perturbation.parse("exposure_ms=900")
    rig, _, _ = explore("one-room", True, 30, seed=1, noise=p)
    agent = rig.kernels[0].agent
    assert rig.sim.camera_model().exposure_s == pytest.approx(0.02) and agent.params.vision.exposure_ms == 20.0
    clean, _, _ = explore("one-room", True, 1, seed=1)
    assert clean.sim.camera_model().exposure_s == 0.0 and clean.kernels[0].agent.params.vision.exposure_ms == 0.0


@pytest.mark.parametrize("compass_error_deg", [-6.0, 6.0])
def test_the_place_survives_a_compass_off_by_a_few_degrees(world, compass_error_deg):
    """A compass indoors errs by several degrees, and differently at another heading: the cell learned with one
    reading is recognised with another 6 degrees off (PlaceParams.compass_tolerance_deg); Eq. 1's azimuths as
    they are lose it (the control)."""
    from dataclasses import replace

    cam = PanoramicCamera(world, seed=8)
    x, y, th = 4.6, 1.2, 1.1
    v, pc, k = learned(world, cam, x, y, th, seed=3)
    L, t = v.process(cam.render(x, y, th - 2.0, frame=500), heading(th - 2.0) + compass_error_deg, learn=False)
    assert pc.activity(L, t)[k] >= RT
    literal = PlaceCells(pc.n_landmarks, replace(pc.p, compass_tolerance_deg=0.0))
    literal.load_state(pc.state())
    assert literal.activity(L, t)[k] < RT


@pytest.mark.parametrize("compass_error_deg", [-25.0, 25.0])
def test_a_compass_off_beyond_the_tolerance_is_found_as_the_views_rotation(world, compass_error_deg):
    """Near steel a compass errs by more than the tolerance: the view's rotation, estimated from the pairs of the
    cells near the place (PlaceParams.compass_search_deg), gives the place back at RT and says how far the
    reading was off; without the search (the control) the place is lost."""
    from dataclasses import replace

    cam = PanoramicCamera(world, seed=8)
    x, y, th = 4.6, 1.2, 1.1
    v, pc, k = learned(world, cam, x, y, th, seed=3)
    L, t = v.process(cam.render(x, y, th - 2.0, frame=500), heading(th - 2.0) + compass_error_deg, learn=False)
    assert pc.activity(L, t)[k] >= RT
    # the reading was compass_error_deg clockwise of the truth: the view is turned back by as much
    assert math.degrees(pc.last_rotation[0]) == pytest.approx(-compass_error_deg, abs=2.0)
    blind = PlaceCells(pc.n_landmarks, replace(pc.p, compass_search_deg=0.0))
    blind.load_state(pc.state())
    assert blind.activity(L, t)[k] < RT and blind.last_rotation[0] == 0.0


def test_the_abstract_probe_sees_the_landmarks_as_noisily_as_the_exploration_did():
    """The questions asked of an explored abstract model carry the exploration's perturbation (the vision probe's
    frames carry the camera's): missed landmarks and azimuth noise; a clean exploration's questions are exact."""
    from robotd.recognition import Perturbation, Probe, explore

    def views(noise):
        rig, _, _ = explore("one-room", False, 200, seed=3, noise=noise)
        probe = Probe(rig)
        return [probe.view(2.0, 2.0, 0.3) for _ in range(20)]

    clean, noisy = views(Perturbation()), views(Perturbation(miss=0.3, azimuth_deg=3))
    seen_clean = [int(np.count_nonzero(L)) for L, _ in clean]
    seen_noisy = [int(np.count_nonzero(L)) for L, _ in noisy]
    assert len(set(seen_clean)) == 1 and all(np.array_equal(clean[0][1], t) for _, t in clean)
    assert np.mean(seen_noisy) < 0.85 * seen_clean[0], (seen_clean[0], seen_noisy)
    both = (noisy[0][0] > 0) & (noisy[1][0] > 0)
    assert both.any() and not np.allclose(noisy[0][1][both], noisy[1][1][both])


def test_reference_panoramas_learned_one_cell_each_are_told_apart_as_a_photograph_check_does(world):
    """The check on real photographs, as the issue states it, on rendered panoramas: a fresh vision stage, one
    cell learned per reference panorama (``process(learn=True, is_panorama=True)``), queries 5-30 cm from a
    reference at another heading, each compass reading a few degrees off; the most active cell (``activity``)
    is taken for the answer and should be the nearest reference's, at RT."""
    cam = PanoramicCamera(world, seed=9)
    rng = np.random.default_rng(10)
    free = world.free_cells(0.3)
    refs = free[rng.choice(len(free), 24, replace=False)]
    v = LandmarkVision()
    pc = PlaceCells(1)
    for k, (x, y) in enumerate(refs):
        th = rng.uniform(-math.pi, math.pi)
        L, t = v.process(cam.panorama(x, y, th, frame=k), heading(th) + rng.normal(0.0, 3.0), is_panorama=True)
        pc.grow_landmarks(len(L))
        assert pc.learn_cell(L, t) == k
    right, at_rt = [], []
    for q in range(48):
        i = q % len(refs)
        for _ in range(50):  # a spot the robot could stand on
            r, a = rng.uniform(0.05, 0.3), rng.uniform(0, 2 * math.pi)
            x, y = refs[i, 0] + r * math.cos(a), refs[i, 1] + r * math.sin(a)
            if world.clearance(np.array([[x, y]]))[0] >= 0.2:
                break
        th = rng.uniform(-math.pi, math.pi)
        L, t = v.process(cam.panorama(x, y, th, frame=100 + q), heading(th) + rng.normal(0.0, 3.0), learn=False,
                         is_panorama=True)
        pc.grow_landmarks(len(L))
        act = pc.activity(L, t)
        nearest = int(np.argmin(np.hypot(refs[:, 0] - x, refs[:, 1] - y)))
        right.append(int(np.argmax(act)) == nearest)
        at_rt.append(act[nearest] >= RT)
    assert np.mean(right) >= 0.85 and np.mean(at_rt) >= 0.85, (right, at_rt)  # (measured: 46 and 47 of 48)
