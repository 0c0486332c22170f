"""The vision stage (section 2) on frames from the simulator's camera model."""

import math

import numpy as np
import pytest

from robotd.experiments import body_of
from robotd.model.agent import Agent, Observation
from robotd.model.vision import LandmarkVision
from sim_backend.camera import PanoramicCamera
from sim_backend.world import World


@pytest.fixture(scope="module")
def cam():
    return PanoramicCamera(World.load("one-room"), noise_sd=0)


def test_unwrap_agrees_with_the_camera_model(cam):
    v = LandmarkVision()
    pano = cam.panorama(1.2, 2.3, 0.4)
    back = v.unwrap(cam.render(1.2, 2.3, 0.4))
    # the inner rows are sampled from a small circle: compare where the mirror has resolution
    assert np.abs(back[:150].astype(int) - pano[:150]).mean() < 8
    assert back.shape == (240, 1500)


def test_focal_points_are_the_strongest_and_apart(cam):
    v = LandmarkVision()
    grad = v.gradient(cam.panorama(2.0, 2.0, 0.0))
    cols, rows, resp = v.focal_points(grad)
    assert len(cols) == 32 and (cols >= 0).all() and (cols < 1500).all()
    pts = np.column_stack([cols, rows]).astype(float)
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1)) + np.eye(len(pts)) * 1e9
    assert d.min() >= v.p.min_separation_px - 2
    views = v.snapshots(grad, cols, rows)
    assert views.shape == (32, 1024) and np.allclose(np.linalg.norm(views, axis=1), 1.0)


def test_same_frame_same_neurons_and_new_views_recruit(cam):
    v = LandmarkVision()
    f = cam.render(1.5, 1.5, 0.2)
    L1, t1 = v.process(f, 30.0)
    n = v.n
    assert 10 < n <= 32
    L2, t2 = v.process(f, 30.0, learn=False)
    assert v.n == n and (L2 > 0).sum() >= 0.9 * (L1 > 0).sum()
    v.process(cam.render(3.2, 3.0, 2.0), 30.0)
    assert v.n > n  # another place: other snapshots, new landmark neurons


def test_soft_competition_gives_several_interpretations():
    v = LandmarkVision()
    a = np.zeros(1024, np.float32)
    a[:512] = 1
    b = a.copy()
    b[500:520] = 0
    for p in (a, b):
        v._add(p / np.linalg.norm(p))
    pairs, acts, _ = v.recognise((a / np.linalg.norm(a))[None], learn=False)
    assert sorted(pairs[:, 1].tolist()) == [0, 1] and acts.max() == pytest.approx(1.0)


def test_azimuths_are_relative_to_north_not_to_the_robot(cam):
    """Turn the robot on the spot and tell the vision stage the new compass heading: the same landmark
    neurons answer, at the same azimuths."""
    v = LandmarkVision()
    x, y, th = 2.2, 1.8, 0.3
    L0, a0 = v.process(cam.render(x, y, th), heading_deg=math.degrees(math.pi / 2 - th))
    turn = 2 * math.pi * 150 / 1500  # 36 degrees to the left
    L1, a1 = v.process(cam.render(x, y, th + turn), heading_deg=math.degrees(math.pi / 2 - th - turn), learn=False)
    both = (L0[: len(L1)] > 0) & (L1 > 0)
    assert both.sum() >= 0.6 * (L0 > 0).sum()
    err = np.degrees(np.abs((a1[both] - a0[: len(L1)][both] + math.pi) % (2 * math.pi) - math.pi))
    assert np.median(err) < 1.0


def test_an_agent_with_vision_learns_places_from_frames(cam, tmp_path):
    from firmware_protocol.profiles import KOALA

    agent = Agent(body_of(KOALA), vision=LandmarkVision())
    for i in range(20):
        x = 1.0 + 0.05 * i
        agent.step(Observation(i, 90.0, (i * 100, i * 100), np.zeros(16), frame=cam.render(x, 2.0, 0.0)))
    assert agent.places.count[0] >= 1 and agent.vision.n > 10
    agent.save(tmp_path / "v.npz")
    other = Agent(body_of(KOALA), vision=LandmarkVision())
    other.load(tmp_path / "v.npz")
    assert other.vision.n == agent.vision.n and np.array_equal(other.vision.prototypes, agent.vision.prototypes)


def test_frames_taken_while_turning_fast_teach_nothing(cam):
    # with the camera's exposure known, a frame exposed during a fast turn (the agent's own last wheel command)
    # learns no landmark neuron and recruits no place, yet still recognises one; the control: the same frames
    # with the exposure not known, or driven straight, teach as ever
    from dataclasses import replace

    from firmware_protocol.profiles import KOALA
    from robotd.model.params import ModelParams

    mp = ModelParams()
    exposed = replace(mp, vision=replace(mp.vision, exposure_ms=20.0))

    def run(params, velocity, frames=8, agent=None):
        agent = agent or Agent(body_of(KOALA), params=params, vision=LandmarkVision(params.vision))
        agent.set_mode("velocity", velocity=velocity)
        # turned 0.3 rad counter-clockwise a frame, the compass (clockwise from north) reads it
        decs = [agent.step(Observation(i, (90.0 - math.degrees(0.3 * i)) % 360.0, (0, 0), np.zeros(16),
                                       frame=cam.render(1.5, 2.0, 0.3 * i))) for i in range(frames)]
        return agent, decs

    spin = (0.0, 2.0)  # rad/s: 9.5 panorama columns in 20 ms, past max_blur_columns
    fast, _ = run(exposed, spin)
    assert fast.frame_blur_columns() == pytest.approx(2.0 * 0.02 / (2 * math.pi) * 1500, rel=0.05)
    first = Agent(body_of(KOALA), vision=LandmarkVision())
    first.step(Observation(0, 90.0, (0, 0), np.zeros(16), frame=cam.render(1.5, 2.0, 0.0)))
    assert fast.blurred_frames == 7 and fast.places.count[0] == 0  # the first frame, before any turn: learned
    assert np.array_equal(fast.vision.prototypes, first.vision.prototypes)  # no neuron added, none moved
    assert np.array_equal(fast.vision.uses, first.vision.uses)
    for control in (run(mp, spin)[0], run(exposed, (0.1, 0.0))[0]):  # exposure not known; driving straight
        assert control.blurred_frames == 0 and control.places.count[0] >= 1
        assert control.vision.uses.sum() > first.vision.uses.sum()
    # a place learned standing still is still recognised while spinning on it, and nothing is added
    still, _ = run(exposed, (0.0, 0.0), frames=5)
    run(exposed, spin, frames=1, agent=still)  # (exposed while it still stood: learned; then it spins)
    cells, uses = int(still.places.count[0]), still.vision.uses.copy()
    _, decs = run(exposed, spin, frames=6, agent=still)
    assert cells >= 1 and still.places.count[0] == cells and np.array_equal(still.vision.uses, uses)
    assert still.blurred_frames == 6 and sum(d.place >= 0 for d in decs) >= 4
    for key, bad in (("exposure_ms", -1.0), ("max_blur_columns", float("nan"))):
        with pytest.raises(ValueError, match=f"vision.{key}"):
            Agent(body_of(KOALA), params=replace(mp, vision=replace(mp.vision, **{key: bad})), vision=LandmarkVision())


def test_bad_images_are_refused_by_what_is_wrong_with_them():
    v = LandmarkVision()
    for bad, said in ((np.full((240, 1500), np.nan, np.float32), "NaN"),
                      (np.full((240, 1500), -1.0), r"\[-1, -1\]"),
                      (np.full((240, 1500), 300.0), r"\[300, 300\]"),
                      (np.full((240, 1500), 1000, np.int32), r"int32 image.*\[1000, 1000\]"),
                      (np.zeros((2, 240, 1500, 3), np.uint8), "shape"),
                      (np.zeros((240, 1500), complex), "complex")):
        with pytest.raises(ValueError, match=said):
            v.process(bad, 0.0, is_panorama=True)
    assert v.n == 0  # nothing was learned from them
    with pytest.raises(ValueError, match="too small"):
        v.process(np.zeros((20, 1500), np.uint8), 0.0, is_panorama=True)
    with pytest.raises(ValueError, match="channels"):
        v.process(np.zeros((240, 1500, 2), np.uint8), 0.0, is_panorama=True)
    L, th = v.process(np.zeros((240, 1500, 4), np.uint8), 0.0, is_panorama=True)  # BGRA is fine; blank: no landmarks
    assert len(L) == len(th) == v.n


def test_snapshots_won_in_one_frame_are_averaged_into_their_prototype():
    v = LandmarkVision()
    a = np.ones(1024, np.float32) / 32.0
    v._add(a)
    b, c = a.copy(), a.copy()
    b[:40], c[40:80] = -b[:40], -c[40:80]  # two views of it, each a little off, in the same frame
    b, c = b / np.linalg.norm(b), c / np.linalg.norm(c)
    v.recognise(np.stack([b, c]), learn=True)
    mean = (a + b + c) / 3
    assert v.uses[0] == 3 and np.allclose(v.prototypes[0], mean / np.linalg.norm(mean), atol=1e-6)


def test_a_full_landmark_vocabulary_is_said_once_and_stays_at_its_bound(cam):
    """max_landmarks bounds memory; reaching it is an event (new views are no longer learned), not silence."""
    from robotd.model.params import ModelParams, VisionParams

    params = ModelParams(vision=VisionParams(max_landmarks=20))
    from firmware_protocol.profiles import KOALA

    agent = Agent(body_of(KOALA), params, vision=LandmarkVision(params.vision))
    said = []
    for i in range(6):
        x, y = 0.6 + 0.4 * i, 1.0 + 0.2 * i
        d = agent.step(Observation(i, 10.0 * i, (100 * i, 100 * i), [0] * 16, frame=cam.render(x, y, 0.3 * i)))
        said += [e for e in d.events if "landmark neurons full" in e]
    assert agent.vision.n == 20 and agent.vision.dropped > 0
    assert len(said) == 1


@pytest.mark.parametrize("width", [1024, 1023, 2])
def test_the_snapshots_row_median_is_numpys_bit_for_bit(width):
    from robotd.model.vision import _row_median

    rng = np.random.default_rng(width)
    for dtype in (np.float32, np.float64):
        a = rng.random((32, width)).astype(dtype)
        ties = np.round(a * 4).astype(dtype)  # many equal values at the middle
        for x in (a, ties, -a):
            want = np.median(x, axis=1, keepdims=True)
            got = _row_median(x)
            assert got.dtype == want.dtype and np.array_equal(got, want)


def test_the_winners_sums_are_numpys_add_at_bit_for_bit():
    """A prototype learns the running mean of the snapshots it won; their sum per winner is np.add.at's,
    in the same order of addition, for groups of one, of many, and none repeated."""
    from robotd.model.vision import _sum_by_group

    rng = np.random.default_rng(11)
    for n, k in [(1, 1), (32, 32), (32, 5), (40, 1), (17, 9)]:
        group = np.unique(rng.integers(0, k, n), return_inverse=True)[1]
        counts = np.bincount(group)
        values = rng.standard_normal((n, 64)).astype(np.float32)
        want = np.zeros((len(counts), 64), np.float32)
        np.add.at(want, group, values)
        assert np.array_equal(_sum_by_group(values, group, counts), want)


def test_look_alike_snapshots_of_one_frame_are_two_landmarks_each_keeping_its_own_view():
    """Two unknown snapshots of one frame that look alike (two posts) get a neuron each; seen again, each
    neuron's best match is its own snapshot, so each keeps its own azimuth (process: the best match wins)."""
    rng = np.random.default_rng(3)
    a = np.sign(rng.standard_normal(1024)).astype(np.float32)
    b = a.copy()
    b[:40] = -b[:40]  # 92 % alike: above vigilance
    a, b = a / 32.0, b / np.linalg.norm(b)
    v = LandmarkVision()
    assert float(a @ b) >= v.p.vigilance
    pairs, _, _ = v.recognise(np.stack([a, b]), learn=True)
    assert v.n == 2 and sorted(map(tuple, pairs.tolist())) == [(0, 0), (1, 1)]
    a2, b2 = a.copy(), b.copy()
    a2[500:510], b2[600:610] = -a2[500:510], -b2[600:610]  # the next frame's noise
    pairs, _, match = v.recognise(np.stack([a2, b2]), learn=False)
    best = {int(j): int(pairs[np.flatnonzero(pairs[:, 1] == j)][np.argmax(match[pairs[:, 1] == j]), 0])
            for j in set(pairs[:, 1].tolist())}
    assert best == {0: 0, 1: 1}


def test_a_camera_with_another_frame_size_is_unwrapped_by_its_own_mirror(cam):
    """The same view at twice the resolution, with the mirror placed accordingly ([camera] mirror_*), gives the
    same panorama; a frame of a size the mirror is not placed in is refused, not sampled wrongly."""
    import cv2

    from robotd.model.vision import MirrorParams

    frame = cam.render(1.4, 2.1, 0.7)
    big = cv2.resize(frame, (1280, 960), interpolation=cv2.INTER_LINEAR)
    m = MirrorParams()
    # (pixel centres: x_big = 2 x + 0.5)
    scaled = MirrorParams(1280, 960, 2 * m.cx + 0.5, 2 * m.cy + 0.5, 2 * m.r_inner, 2 * m.r_outer)
    small, large = LandmarkVision().unwrap(frame), LandmarkVision(mirror=scaled).unwrap(big)
    assert np.abs(small[:150].astype(int) - large[:150]).mean() < 3
    with pytest.raises(ValueError, match="1280x960 frame.*640x480"):
        LandmarkVision().process(big, 0.0)


def test_a_photograph_read_as_floats_or_16_bits_gives_the_landmarks_of_its_8_bit_pixels(cam):
    """A check on photographs may read or resize them with another library: floats in [0, 1] (scikit-image),
    floats in [0, 255], 16-bit pixels. The same picture gives the same landmarks at the same azimuths."""
    pano = cam.panorama(1.2, 2.0, 0.4, frame=3)
    forms = {"uint8": pano, "float [0, 1]": pano / 255.0, "float32 [0, 255]": pano.astype(np.float32),
             "uint16": pano.astype(np.uint16) * 257, "int64 [0, 255]": pano.astype(np.int64),
             "BGR float [0, 1]": np.dstack([pano] * 3) / 255.0}
    got = {}
    for name, img in forms.items():
        v = LandmarkVision()
        got[name] = v.process(img, 30.0, learn=True, is_panorama=True)
        assert v.n > 10, name
    for name, (L, th) in got.items():
        assert np.array_equal(L, got["uint8"][0]) and np.allclose(th, got["uint8"][1]), name


@pytest.mark.parametrize("width", [2250, 3000, 4000])
def test_a_panorama_wider_than_the_papers_is_read_at_the_papers_resolution(width):
    """The stage's sizes are pixels of the 1500-column panorama (angles): a wider panorama of the same place (a
    finer camera) is resampled to it, and the cell learned from the paper's resolution is that place's there too.
    (Read at its own resolution, as before, the same queries' own cells at 3000 columns read 0.21-0.92, below RT.)"""
    import cv2

    from robotd.model.places import PlaceCells

    cam = PanoramicCamera(World.load("one-room"), seed=5)
    spots = [(1.0, 1.0, 0.0), (3.0, 1.2, 0.3), (2.0, 3.0, 0.6), (1.2, 3.1, 0.9)]
    v = LandmarkVision()
    cells = PlaceCells(0)
    for k, (x, y, th) in enumerate(spots):
        L, t = v.process(cam.panorama(x, y, th, frame=k), 0.0, learn=True, is_panorama=True)
        cells.grow_landmarks(v.n)
        cells.learn_cell(L, t)
    for k, (x, y, th) in enumerate(spots):
        wide = cv2.resize(cam.panorama(x, y, th, frame=100 + k), (width, round(240 * width / 1500)),
                          interpolation=cv2.INTER_LINEAR)
        act = cells.activity(*v.process(wide, 0.0, learn=False, is_panorama=True))
        assert int(np.argmax(act)) == k and act[k] >= cells.p.rt, (width, k, act)
    with pytest.raises(ValueError, match=r"a panorama of 6000x100 \(1500x25 at the stage's 1500 columns\) is too"):
        v.process(np.zeros((100, 6000), np.uint8), 0.0, is_panorama=True)
