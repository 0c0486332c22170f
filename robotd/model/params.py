"""Every parameter of the model, in one place.

The paper gives the recognition threshold (RT = 0.97, Table 1), the forms of
f_s and g_d (Eq. 1), the form of the field (Eq. 2) and the sensors (32
landmarks per panorama, 12/16 IR). Everything else below was chosen for this
implementation; the comment on each says why. Units: angles in radians unless
named ``_deg``, times in cycles unless named ``_s``.

The vision measurements quoted below were made on the simulator's camera as it was
before its pixels integrated what they cover (nearest texels, hard edges, a circle
sampled without averaging; changed in sim_backend/camera.py, December 2026). The
parameters were not re-chosen on the new frames: re-measured with them, the same
choices give fewer place cells and steadier winners (README, "Place recognition from
images").
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace


@dataclass(frozen=True)
class MirrorParams:
    """Where the mirror's image sits in the camera frame, pixels (calibrate on the robot: ``[camera] mirror_*``);
    the defaults are the simulator's camera (sim_backend/camera.py, MirrorGeometry)."""

    width: int = 640
    height: int = 480
    cx: float = 320.0
    cy: float = 240.0
    r_inner: float = 40.0
    r_outer: float = 236.0


@dataclass(frozen=True)
class VisionParams:
    pano_width: int = 1500  # section 2: a 1500 x 240 panorama unwrapped from the 640 x 480 image
    pano_height: int = 240
    n_focal: int = 32  # section 2: 32 (landmark, azimuth) pairs per panorama. Section 2 also calls the number a
    # balance between robustness and speed ("taking a greater number is enough to guarantee the robustness"):
    # measured with 64 (recognition --cycles 10000, one room, seed 1; 32 -> 64, 2026-12-25): 54 -> 75 cells, the
    # same winner at two headings 75 -> 79.5 %, recognised 100 -> 98 %, P 50 cm away 0.925 -> 0.865 (smaller
    # fields), the person in view (--noise occluder=1) 107 -> 132 cells, x1.98 -> x1.76 of the clean run: no
    # nearer the goal (x1.5), more cells. Kept at the paper's 32
    snapshot: int = 32  # 32 x 32 local views, log-polar
    dog_sigma: tuple[float, float] = (3.0, 6.0)  # chosen: curvature points of the low-resolution gradient image,
    # in full-resolution pixels with sub-pixel peaks (at half resolution focal points sat on a 2-pixel grid, so a
    # real turn, always a fraction of a column, moved every snapshot centre: its own cell fell from 0.93 to 0.17).
    # Section 2: "robust focal points due to the low resolution". Measured on textured frames, a cell's P
    # 20 cm from its spot: sigma (2, 4) 0.953 median / 0.60 10th percentile, (3, 6) 0.962 / 0.80, (4, 8) 0.947 / 0.70.
    # Peaks found at half resolution and refined at full resolution (1.3 ms a frame less) were measured and not
    # taken: after a random real turn 79-81 % of focal points found again instead of 82 %, and over a 20,000-cycle
    # exploration the same winner at two headings 0.74 -> 0.67 (one room), 0.75 -> 0.675 (two rooms)
    pre_blur_px: float = 1.0  # chosen: the panorama is smoothed (Gaussian, this sigma) before its gradient.
    # The Sobel of raw pixels measures pixel-scale texture and noise, whose sampling phase changes with every
    # fractional turn (section 2 wants the gradient "at low resolution"). Measured on rendered panoramas, 25 spots,
    # each turned by a random real angle: focal points found again within 1.5 px 75 % -> 88 % (sigma 0.7, 1 and
    # 1.5 all 88 %); a cell's landmarks found again after the turn 0.68 -> 0.85 (median)
    contrast_norm_px: float = 40.0  # chosen: focal points are ranked by their DoG response over the mean gradient
    # around them (a Gaussian of this sigma, ~10 degrees: the point's surroundings, a snapshot's width and more),
    # not by the response alone. Light that varies across a room (a lamp, a window) scales every gradient under it,
    # and a ranking by raw response moved the 32 points into the bright part. Measured with one cell per reference
    # panorama (30 references a world, fresh landmark neurons, queries at random headings) and a smooth +-40 %
    # light gradient across the query: at the reference spot P >= RT 77 / 92 / 85 % -> 100 % in all three
    # worlds, 5-25 cm away the right reference wins 77 / 87 / 90 % -> 86 / 93 / 94 %; without it, over all
    # conditions, 85 % -> 87 % right. Sigma 20 / 40 / 80: 86.7 / 86.7 / 87.3 % (insensitive). It also favours
    # corners against plain surroundings (posts, furniture edges) over busy texture: a one-room exploration of
    # 10,000 cycles learns 402 landmark neurons instead of 961, 207 place cells instead of 321
    contrast_floor: float = 4.0  # chosen: added to that mean gradient, about twice the gradient of the camera's
    # noise (sd 2 grey levels: 1.9 after the pre-blur), so that flat dark surroundings do not rank noise first
    min_separation_px: int = 7  # chosen: focal points are at least this far apart (in x or in y); measured with 13,
    # a cell's P 10 cm from its spot fell from 0.826 to 0.687 at the 10th percentile (fewer points where it is busy)
    snapshot_r0_px: float = 2.0  # chosen: the innermost log-polar radius; at 1 px it samples one noisy pixel
    snapshot_blur_px: float = 1.5  # chosen: the gradient is smoothed before sampling the snapshots (measured on
    # textured frames: the same point, a new noise frame and a sub-pixel turn, matches its first view at
    # 0.94 median instead of 0.92, 0.88 instead of 0.84 at the 10th percentile)
    vigilance: float = 0.80  # chosen: a snapshot whose best landmark neuron matches less recruits a new neuron,
    # one for each such snapshot of a frame, even where two of them look alike (two posts, two panes): they are two
    # landmarks at two azimuths. Taught to one neuron (the second snapshot answering the neuron the first had just
    # made), the neuron held one azimuth, and later frames gave it either, as its best match went one way or the
    # other; with a neuron each, each has its own best match. Measured (robotd experiment recognition, vision,
    # 50,000 cycles; one neuron -> one each), one room / two rooms (seed 1) / four rooms (seeds 1 and 2): place cells
    # 85 / 155 / 256, 266 -> 69 / 148 / 282, 257; recruited in the second half 10.6 / 12.3 / 16.4, 16.9 -> 7.2 / 7.4 /
    # 19.9, 17.1 %; the same winner at two headings 70 / 67 / 81.5, 76.5 -> 68.5 / 73.5 / 77.5, 84 %; new poses
    # recognised 97.5 / 98.5 / 98.5, 98.5 -> 97 / 100 / 96, 98 %; the winner learned within 50 cm 93 / 80 / 98, 96 ->
    # 89 / 89.5 / 99.5, 98.5 %: a little better on the whole, not everywhere (200 poses: ~3 points of standard error)
    soft_margin: float = 0.05  # chosen: neurons within this of the best also respond (several interpretations).
    # Measured since (one room, 40 spots, a random turn): a snapshot matches its own point seen after the turn at
    # 0.977 (median; 10th percentile 0.92) and its best look-alike among ~1,000 snapshots of spots more than 1 m
    # away at 0.95, inside this margin: identities alone tell little, the azimuths (window, g_d) do the rest.
    # At recognition, 0.08 / 0.12 gave the same winner at two headings 80 / 83 % against 79 % (300 spots, n.s.)
    # Each interpretation counts in Eq. 1 as a landmark of its own, so a snapshot of a repeated texture, with more
    # of them, weighs more in l_k and in the sum than a distinct one. Tried (2026-12-23, scratch copy): each of a
    # cell's focal points counted once ("32 (landmark, azimuth) pairs", section 2), found when any of its
    # interpretations is found near its azimuth, l_k the number of focal points it learned (24 against 34
    # neurons, median). Explored anew (recognition --cycles 10000, seed 1; one room / two rooms): 44 / 91 cells
    # against 57 / 118, second half 6.8 / 36 % against 10.5 / 39 %, the same winner 81.5 / 82 % against 77.5 /
    # 83.5 %, but the winner learned within 50 cm 91 / 87 % against 96.5 / 89.5 % (P 50 cm away 0.97 against
    # 0.92 / 0.82: wider fields, fewer cells, as pruning gives); with the person in view 85 cells against 44
    # (x1.93; as it is x2.18). The photograph check (bench/compass.py, 20-40 cm, compass exact / 8 degrees off):
    # 68.75 / 72.5 / 77.5 % against 68.75 / 67.5 / 85 in one / two / four rooms, 66.25 / 71.25 / 76.25 against 62.5
    # / 67.5 / 81.25: no better on the whole. Not taken.
    # Tried (2026-12-25, scratch): the margin's outer edge graded (activity falling from 1 to 0 over its last 0.02 /
    # 0.05; P normalised by the found landmarks' summed activity), since a neuron at the edge flickers in and out
    # between two frames of one pose (16 % of the points found again have another neuron set, with 0.6 % of their
    # bits changed). One room, 10,000 cycles, seed 1, 200 poses: 54 -> 65 / 78 cells (less activity reaches the
    # quorum), the same winner at two headings 78 -> 80 / 81 % (n.s.), at one heading twice 82 -> 83 / 83 %. Not taken
    # (as the graded match of the README's "It is the frame, not the heading" before it; 40-64 focal points at
    # recall only, tried again on that map, 77 / 79 / 77 / 73 % for 32 / 40 / 48 / 64, as there)
    max_landmarks: int = 4096
    exposure_ms: float = 0.0  # the camera's exposure time ([camera] exposure_ms); 0: not known, every frame is
    # taken as a still one. A frame is exposed while the robot moves, and a turn at w rad/s smears it along the
    # panorama by w * exposure * pano_width / (2 pi) columns (the simulator renders it: PanoramicCamera.exposure_s)
    max_blur_columns: float = 3.0  # chosen: with the exposure known, nothing is learned from a frame taken while
    # the robot turned fast enough (its own last wheel command) to smear it by more than this: no landmark
    # neuron, no prototype moved, no place cell, and it does not count towards recruit_after; it still
    # recognises places. Measured (scratch probe, one / two rooms, 30 spots, a frame smeared by a turn against
    # one taken standing still; of the still frame's 32 focal points, those found again within 1.5 px): 0.91 /
    # 0.93 still (a new frame's noise), 0.91 / 0.93 at 1 column, 0.86 / 0.88 at 2, 0.83 / 0.85 at 3, 0.67 /
    # 0.69 at 5, 0.35 / 0.41 at 8, while the snapshots taken stay known landmarks (97-100 %): up to 3 columns a
    # smeared frame keeps nearly what noise keeps, beyond it the focal points go fast. (Exploring with 20 ms,
    # |w| has a median of 0.21 rad/s, 0.63 at the 75th percentile: one frame in four is past 3 columns.)
    # Then measured (recognition --noise exposure_ms=20 --cycles 10000, seed 1; one / two / four rooms, against 57
    # / 118 / 169 cells clean): without this rule (max_blur_columns = 1e9, the control) 99 / 172 / 246 cells (x1.74
    # / x1.46 / x1.46), new poses recognised 98 / 95 / 88 %; with it 49 / 98 / 158 (x0.86 / x0.83 / x0.93),
    # recognised 97 / 91 / 80 % (clean 100 / 95.5 / 82; 100 poses, ~3 points of standard error; two and four rooms
    # still grow at 10,000 cycles): a quarter of the frames teach nothing, so the map grows more slowly than a
    # still camera's, not faster. One room, 50,000 cycles, 200 poses (experiment sweep --experiment recognition
    # --param vision.max_blur_columns=3,1e9 --noise exposure_ms=20): 154 cells against 68 clean without the rule
    # (x2.26, 16.2 % in the second half), 64 with it (x0.94, 9.4 %), recognised 99 / 97 %
    fixed_structure: bool = True  # chosen: focal points are not taken on what the camera sees of the robot itself
    # (its mirror's supports, a mast, cables: fixed_structure.py), found as the pixels whose gradient is strong in
    # nearly every frame while the world turns round the robot. Section 2's landmarks are the world's; a support's
    # edge, learned with the azimuth heading + bearing, turns with the robot; and the edge, moving across the world
    # as the robot turns, changes the snapshots and the contrast ranking (contrast_norm_px) of the world's points
    # near it. So there the gradient is also replaced by its row's mean elsewhere (vision.py: _neutralise).
    # Measured with three 2-degree supports drawn in (python bench/struts.py: one cell per reference panorama,
    # 60 references, 80 queries, an exact compass; one / two / four rooms): the nearest reference wins 20-40 cm
    # away 70 / 72.5 / 82.5 % with it, 52.5 / 70 / 80 % without (the control), 68.75 / 67.5 / 85 % with no
    # supports in view; ORB 48.75 / 73.75 / 83.75 % (60 / 81.25 / 88.75 without). Excluding the focal points
    # alone, the gradient left as it was: one room 52.5 % still. Exploring with them (robotd experiment
    # recognition --noise struts=3, one room, 10,000 cycles, against 55 cells clean): see the README. With no
    # supports in view nothing is masked (the mirror's rim, fixed all round, is left alone), so every figure
    # measured without them stands bit for bit
    fixed_gradient: int = 30  # chosen: a strong edge in the gradient image (8-bit L1 magnitude, halved): a dark
    # support in front of the simulator's darkest surface (the floor, ~35 grey levels brighter) exceeds it in every
    # frame; the camera's noise (sd 2) gives ~2. With 90 % of 30 frames, no pixel of the world qualified (below)
    fixed_share: float = 0.9  # chosen: strong in this share of the frames counted. Measured (one and four rooms,
    # three 2-degree supports drawn in, frames at random spots and headings or along a turning walk): the supports'
    # edges are strong in 100 % of 20 or 60 frames in every row; the world's most often strong pixel in 85 % of 60
    # frames (a walk), 95 % of 20; 90 % of 60 frames: no pixel of the world
    fixed_min_frames: int = 30  # chosen: frames counted before the mask is used (see fixed_share: 20 are too few)
    fixed_min_turn_deg: float = 15.0  # chosen: a frame is counted only after the robot has turned this much since
    # the last one counted (a still robot sees the same world in every frame; 15 degrees move the world by 62
    # columns, beyond a snapshot's width)
    fixed_max_resultant: float = 0.5  # chosen: and only once the counted frames' headings spread round the circle
    # (their mean resultant length at most this; one heading gives 1, headings all round 0): a robot driving up
    # and down a corridor sees its walls at the same columns
    fixed_memory_frames: int = 250  # chosen: past this many frames counted, the older half is forgotten (a camera
    # moved or re-mounted is learned again within a hundred turns; the counts fit in 8 bits: 360 kB in a model file)
    # A neuron answering several snapshots of one frame takes the azimuth of its best match (measured against
    # dropping such look-alikes: P of a cell 10 cm from its spot 0.970 median vs 0.933, at 20 cm 0.945 vs 0.767).


@dataclass(frozen=True)
class PlaceParams:
    rt: float = 0.97  # recognition threshold (Table 1)
    s: float = 0.0  # f_s threshold; 0: landmark activities used as they are (abstract landmarks are 0 or 1)
    d: float = 1.0  # chosen: g_d falls to 0 at d*pi = 180 degrees, linear over the whole circle (every azimuth
    # error counts in proportion), so RT = 0.97 tolerates a mean error of about 5 degrees. Kept from robotd 0.1,
    # where it was picked with Table 1's count in view; measured since on what the place cells are for (vision,
    # robotd experiment recognition, 20,000 cycles, one / two rooms): d = 2 halves the cells (249 -> 108,
    # 441 -> 217: wider fields, the paper's one-room count) but the winner is learned within 50 cm less often
    # (0.965 -> 0.91, 0.974 -> 0.915) and the same spot at two headings has the same winner less often
    # (0.74 -> 0.68, 0.75 -> 0.705): with tolerance doubled the 15-degree window decides instead of g_d.
    # Narrower is no steadier (with the compass tolerance, one room, 10,000 cycles, d = 0.5 / 0.7 / 1): 242 / 127 /
    # 66 cells, the same winner at two headings 63 / 68.5 / 70.5 %, new poses recognised 82 / 95 / 98.5 %
    recruit_after: int = 3  # chosen: a new cell is recruited after this many cycles in a row with no cell at RT,
    # not on the first. A camera frame is one noisy sample of the place (sensor noise, exposure, a landmark missed
    # this frame); a place really new stays new as the robot moves on. If a frame fails with probability q by
    # noise alone, q^3 of such failures recruit instead of q. The cost is the delay: two cycles, 5 cm at the
    # exploration speed (0.25 m/s, 10 Hz), a tenth of a place field's half-width (P stays >= RT out to ~25 cm):
    # in abstract mode, where there is no noise, this delay alone gives 11 % fewer cells (one room, 50,000 cycles:
    # 139 -> 124; abstract mode keeps the paper's rule: abstract_frame_rules). Measured (vision, one room, 10,000
    # cycles, seed 1), 1 / 2 / 3 / 5 cycles: 148 / 113 / 99 / 81 cells; all four perturbations of ``robotd
    # experiment recognition --noise`` at once: 468 -> 236 cells with 3
    # (x3.2 -> x2.4 over the clean run). At visited spots seen again at random headings no frame fails when clean;
    # with the perturbations 13 % fail, 40 % of those below the quorum and the rest with a mean azimuth error just
    # over RT's 5.4 degrees: those failures last several frames (the same spot, a persistent occluder), so they
    # are not all filtered out. With both rules (this and keep_margin), robotd experiment recognition, 50,000
    # cycles, one / two / four rooms: 194 / 354 / 500 -> 126 / 223 / 346 cells, second half recruited 12.4 / 13.6 /
    # 14.2 -> 11.1 / 7.2 / 13.3 %, new poses recognised 99.5 / 99.5 / 100 -> 98.5 / 99.0 / 97.5 %
    keep_margin: float = 0.005  # chosen: the place the agent is in stays the winner while it is at RT and within
    # this of the winner (in the competition's activity: E with eq1_competition, else P). Measured on P, before
    # eq1_competition: between two neighbouring cells the frame decides which is the more active: at a spot seen
    # in 10 frames at random headings the difference of the two most active cells' P varies from frame to frame
    # with sd 0.0033 (median of 30 spots; one room, vision), while the mean difference is under 0.0084 at
    # half the spots. Without a margin the winner alternates between them as the noise goes, and every alternation
    # is a transition of the map (section 4): 15 % of the transitions of a one-room exploration (vision, 10,000
    # cycles, 529 -> 451, the same 99 cells). A challenger must beat the current place by more than that noise
    # (1.5 sd). Abstract landmarks have no noise: there the margin only delays a change of winner by a few cm
    enter_after: int = 3  # chosen: the agent enters another place when that cell has won this many cycles in a
    # row; until then it is in the place it was in (and the I.V. of section 6 goes on adding up). As recruit_after
    # for a new place: a frame is one noisy sample, and a neighbouring cell that wins one frame has not been
    # entered. Measured (vision, one room, 4,000 cycles of exploration, seed 1), without it: 550 changes of
    # place, the median stay 2 cycles (abstract: 13), 61 % of the stays 2 cycles or less, 266 returns A -> B -> A
    # within 5 cycles (abstract: 0); each change is a transition whose movement is the few cm since the last one
    # (15,000 cycles: the median learned movement 4.4 cm, 54 % of them under 5 cm, 70 % within 90 degrees of the
    # way between the places where the two cells were learned; abstract: 23.5 cm, 100 %). With it (the same
    # runs): 148 changes of place, the median stay 24 cycles, 1 return; the learned movements median 36 cm, 1 %
    # under 5 cm, 97 % within 90 degrees; 234 transitions instead of 300, 60 cells instead of 55. Goal reaching
    # from images (one room, 5 starts a need, soft): 0 / 0 / 5 -> 5 / 5 / 5 of 5 (README). Table 1 from images
    # (one animat, 50,000 cycles): the same nbp, nbt/nbp 8.08 / 6.75 / 5.41 -> 6.05 / 5.01 / 4.50
    eq1_competition: bool = True  # chosen: among the cells at RT the winner is the one of highest Eq. 1 activity
    # as the paper writes it, over l_k (every learned landmark counts, a missed one as 0); the quorum's P decides
    # only who is at RT (places.py). Two neighbouring cells at RT differ in P by less than a frame's noise, while
    # the share of its landmarks a cell finds falls with the distance from where it learned (quorum, below).
    # False: the most active cell by P (the control). Measured (robotd experiment recognition, vision, 50,000
    # cycles, seed 1, the same views scored both ways; one / two / four rooms): the same winner at two headings
    # 68.5 / 73.5 / 77.5 -> 76 / 81 / 86.5 %, the winner learned within 50 cm of the query 89 / 89.5 / 99.5 ->
    # 94 / 94.5 / 100 %; the same 69 / 148 / 282 place cells (who is at RT is unchanged, so is recruitment), and
    # transitions 520 / 1051 / 1476 -> 480 / 972 / 1475 (fewer trades between neighbours). Re-scored on 10,000-cycle
    # explorations (one / two rooms, 300 spots): P x found^0.5, x found^0.25 or found alone do as well (79-81 %),
    # none better; Eq. 1 is the paper's
    min_landmarks: int = 3  # chosen: fewer recognised landmarks than this is no place (dark, occluded); section 2:
    # "if all landmarks were fully recognized, only three of them will be needed"
    quorum: float = 1 / 3  # chosen: a place stays recognised while a third of its landmarks are found where it
    # learned them (places.py). Measured on textured frames (one- and two-room worlds, 15 spots): the fraction of a
    # cell's landmarks found within the window is 0.81 (5th percentile) at its own spot in a new frame, 0.57 after a
    # turn in place, 0.49 10 cm away, and at most 0.21 from anywhere more than 1 m away: a third keeps every turn and
    # rejects every far place. With Eq. 1's 1/l_k (quorum 1) the cell's own P was 0.85 at its spot and 0.74 after a
    # turn, never RT; at 0.5 some turns fell to 0.84. In abstract mode, 10% missed landmarks recruited x60 cells.
    # The cost: 20-40 cm from where it learned, a cell finds ~40 % of its landmarks, just above the quorum, and one
    # more missed drops its P by ~0.1: the heavy tail of the frame-to-frame noise between neighbouring cells (README,
    # the same winner). Re-scored on the same views (one room, 100 spots x 6 headings), the same winner 75 % as it
    # is, 64 % with a quorum of 1/4, 73 % with P falling as (found / quorum)^0.25 below it: softening it does not help
    window_deg: float = 15.0  # chosen: a landmark found further than this from its learned azimuth is a look-alike,
    # not this landmark displaced. RT = 0.97 with d = 1 tolerates a mean error of (1 - RT) * d * 180 = 5.4 degrees
    # over a cell's landmarks, so one landmark 3x as far off as that average is already no part of a recognised
    # place. Measured (vision, one room, a cell's own spot seen in a new frame at a new heading): 86 % of its
    # matched landmarks are within 1 degree, 9 % are 10-30 degrees off (a second mode: look-alike snapshots), and
    # those few set P's noise. 10,000-cycle explorations, window 30 / 15 / 10: 705 / 372 / 355 place cells, new
    # poses recognised 94.5 / 98.5 / 98.5 %, the same winner at two headings 55.5 / 75.5 / 75.5 %, P 20 cm away
    # 0.957 / 0.970 / 0.971 and 50 cm away 0.83 / 0.60 / 0.53 (a place field with a plateau and an edge).
    # The same rule holds in abstract mode, where there are no look-alikes: there it only widens the fields
    # (Table 1, abstract, 10 x 50,000 cycles: nbp 123 / 212 / 292 with 30 degrees, 83 / 131 / 147 with 15;
    # nbt/nbp 5.27 / 4.71 / 4.66 -> 6.22 / 6.55 / 8.70, the paper's 5.49 / 5.59 / 5.09). That was a mistake
    # for abstract landmarks: see ``abstract_window_deg``
    compass_tolerance_deg: float = 8.0  # chosen: the compass error the place cells take out. Eq. 1 compares
    # azimuths "relative to the north given by a compass" (section 2), so a heading error shifts every landmark of
    # the view by the same angle, and g_d charges it to every one: with d = 1, RT = 0.97 is lost at 5.4 degrees,
    # the whole budget. A magnetic compass is not that good indoors: the CMPS03's maker states 3-4 degrees of
    # accuracy and warns that a building's field "can vary hugely" (robot-electronics.co.uk, CMPS03 FAQ), and the
    # heading a cell was learned with and the one it is recognised with are two readings: 8 degrees apart at that
    # accuracy. So each cell takes the median signed difference of its found landmarks (at most this much) as the
    # compass's error and takes it out before the window and g_d (the median: g_d is linear in the error, so it
    # is the common rotation that maximises the cell's sum, and a look-alike far off does not pull it): a common
    # rotation is no evidence of another place, a move is (the landmarks on either side turn opposite ways).
    # 0: Eq. 1's azimuths as they are (abstract landmarks, whose simulated compass is exact: for_abstract_landmarks).
    # Measured (vision, one cell per reference panorama as a photograph check learns them, two rooms, queries at
    # the references' spots at random headings; 0 -> 8): 60 references 0.5 m apart, the compass 4 / 8 degrees
    # off: the right reference wins 93 / 49 % -> 100 / 100 %, P >= RT 100 / 0 % -> 100 / 100 %; no compass
    # error: 100 % either way, and 68 -> 65 % right 20-40 cm from a reference. The cost, where the compass is
    # exact (robotd experiment recognition, one room, 10,000 cycles, seed 1): wider place fields, 99 -> 66 cells,
    # recognised 95.5 -> 98.5 %, the same winner at two headings 76 -> 70.5 %, the winner learned within 50 cm
    # 97 -> 85 % (a cell's far landmarks, turned together as the robot moves, pass for a compass error; two rooms
    # 97 -> 85 % too). At 50,000 cycles, one / two / four rooms: 126 / 223 / 346 -> 85 / 155 / 256 cells, the same
    # winner at two headings 81 / 80.5 / 85 -> 70 / 67 / 81.5 %, recognised 98.5 / 99 / 97.5 -> 97.5 / 98.5 / 98.5 %.
    # Tried and not kept, same runs: a fit of the rotation beside a move's sine of the bearing
    # (77 cells, same winner 71.5 %, within 50 cm 78 %); the smallest of the view's four quarters' medians where
    # they agree in sign (a move turns the two sides opposite ways): within 50 cm 90 / 85 % in one / two rooms,
    # and where opposite quarters must both be seen 75-90 % of the compass-off views kept RT (many views have
    # their landmarks on one side); a dead zone (only the median's part beyond 2 degrees taken out): 70 cells, the
    # same winner 73 %, within 50 cm 85 %. The median alone is the simplest rule that keeps every compass-off view
    # at RT. Past the tolerance recognition fell off a cliff before the search (compass_search_deg; python
    # bench/compass.py --errors 8,12,16,24, one / two rooms, 60 references, the query's compass off by E): the
    # right reference at its spot 100 / 100 % up to
    # 12 degrees, 21 / 39 % at 16, 0 / 0 % at 24 (P >= RT 0 % from 16). A larger tolerance moves the cliff:
    # with 24, 100 % at the spot up to 24 degrees off, 20-40 cm away 65 / 63.8 % with an exact compass against
    # 68.8 / 67.5 (80 queries: ~5 points of standard error); exploring (recognition --cycles 10000, seed 1, 200
    # poses; 8 -> 24) one room 57 -> 51 cells, the same winner 77.5 % either way, the winner learned within
    # 50 cm 96.5 -> 88.9 %; two rooms 118 -> 109, 83.5 -> 85 %, 89.5 -> 90.6 %; with the compass erring by
    # 10 degrees times the sine of the heading (compass_deg=10; one room) 73 -> 51 cells (x1.28 -> x1.0 over
    # the clean run), the same winner 53 -> 78 %, P turned in place at its 5th percentile 0.944 -> 0.991. Kept
    # at 8: the error that depends on the heading is measured and taken out by the camera
    # (CompassCalibrationParams), and a wider tolerance widens every place field where the compass is right.
    # Beyond it, the view's own rotation is looked for (compass_search_deg).
    compass_search_deg: float = 45.0  # chosen: how far a compass error beyond the tolerance is looked for, as
    # the view's rotation (places.py, _view_rotation): the mode of the azimuth differences of the pairs of the
    # cells near the place, one estimate for the whole view (a compass error turns every landmark alike; a move
    # turns each by its own parallax), and where it is past the tolerance the view turned by it is scored too,
    # the better recognised reading taken. Indoors a magnetic compass errs by 10-30 degrees near steel (a cabinet,
    # the building's frame: a position-dependent error the calibration by heading does not take out), and each
    # photograph of a check carries its own reading. 45: the calibration's own bound (a curve over 45 degrees is
    # taken for wrong pairs); past 90 the window of a look-alike reaches half the circle. 0: off. A turned reading
    # is taken only where its winner finds half its landmarks (compass_search_share). Measured (python
    # bench/compass.py --errors 0,16,24,32, 60 references, the right reference at its spot, one / two / four
    # rooms): the compass 16 degrees off 21 / 39 / 86 % -> 96 / 99 / 100 %, P at RT there 0 -> 96 / 99 / 100 %;
    # 24 and 32 degrees off 0 -> 99-100 %; 20-40 cm from a reference at 24 degrees 12.5 / 13.8 / 32.5 -> 46 / 36 /
    # 35 %; with an exact compass the same figures (and a one-room exploration of 10,000 cycles the same to the
    # last digit). README: the table and the variant without the share, which widened the place fields
    compass_search_share: float = 0.5  # chosen: a turned reading is taken only where its winner finds at least
    # this share of its landmarks (Eq. 1's E): the place seen from near its own spot. A cell finds 0.81 of its
    # landmarks at its spot (5th percentile), 0.57 after a turn in place, 0.49 10 cm away and a third at its
    # field's edge (quorum), where a move's parallax turns the near side's landmarks together and would pass for a
    # compass error. Without it (0) the photograph check between the references did better with the compass off,
    # but an exploration with an exact compass took field edges for compass errors: one room, 10,000 cycles, 52
    # cells against 57, the winner learned within 50 cm 90.4 against 96.5 %, 17.3 against 10.5 % of the cells
    # recruited in the second half (README)
    compass_search_mode_deg: int = 7  # chosen: the view's rotation is the mode of the pairs' azimuth differences,
    # their counts per degree summed over this many degrees: wider than the spread of a cell's landmarks found at
    # its spot (86 % within 1 degree), narrower than the tolerance (8)
    compass_search_median_deg: float = 5.0  # chosen: and then the median of the differences within this many
    # degrees of the mode's peak (a look-alike's difference far off does not pull it)
    abstract_window_deg: float = 180.0  # chosen: the window with abstract landmarks, whose identities are exact.
    # There is no look-alike to reject, so a landmark seen far from its learned azimuth is this landmark displaced
    # and counts with its error (g_d, Eq. 1). With the vision window, a third of a cell's landmarks (the far ones,
    # whose azimuths change little) was enough for P >= RT wherever the near ones had moved out of the window: a
    # cell recruited at one spot won again in islands 1-1.7 m away (two rooms, 30,000 cycles: at 11 % of the
    # winner changes the new place was recruited more than 1 m from the robot; 39 of 546 transitions longer than
    # 1.5 m), the map learned those jumps as transitions, and goal planning, which counts transitions, sent the
    # robot to them: every goal trial starting in the far room failed (eat, seed 1: 3 / 10). With 180 degrees:
    # 0 of 913 transitions longer than 1.5 m, the winner within 0.22 m of the robot (90th percentile) everywhere

    abstract_quorum: float = 0.7  # chosen: the quorum with abstract landmarks. There it answers only a detector's
    # misses (no look-alikes, no frame noise): at a cell's spot each of its ~15 landmarks is found unless missed.
    # A lower share is landmarks out of sight (walls, a door's edge), and with a third a cell was recognised from
    # the few it shares with a place beyond them (a scratch probe, four rooms, seed 1, 30,000 cycles, 400 random
    # poses: winners learned over 0.5 m away 6 / 3 / 1 with a third / 0.5 / 0.7; 311 / 313 / 319 cells). With the
    # 10 % miss rate of the robustness check the share found is binomial: below 0.7 in 1.3 % of the frames, so a
    # new cell waits for two such frames in a row (abstract_recruit_after). Measured (robotd experiment sweep
    # --experiment goals --landmarks abstract --param place.abstract_quorum=V ..., 3 seeds x 10 starts a need,
    # 30,000 cycles; reached of 90 and the seeds' median path/geodesic averaged, eat / drink / rest):
    #   a third, a new cell on the first frame (before): one room soft 90, 1.10 / 1.16 / 1.14, strict 90, 1.22 /
    #            1.25 / 1.16; two rooms soft 90, 1.73 / 1.21 / 1.23, strict 90, 2.09 / 1.28 / 1.23; four rooms
    #            soft 86, 1.56 / 1.60 / 1.58, strict 84, 1.44 / 1.75 / 1.76
    #   0.5, first frame: two rooms soft 90, 1.53 / 1.24 / 1.92, strict 85, 2.28 / 1.41 / 1.69; four rooms
    #            soft 86, 1.46 / 1.58 / 1.66, strict 84, 1.48 / 1.77 / 1.97
    #   0.7, first frame: two rooms soft 90, 1.12 / 1.25 / 1.23, strict 90, 1.18 / 1.34 / 1.61; four rooms soft
    #            89, 1.15 / 1.48 / 1.57, strict 90, 1.27 / 1.53 / 1.29; but with 10 % of the landmarks missed and
    #            2 degrees of azimuth noise (recognition --landmarks abstract --noise miss=0.1,azimuth_deg=2,
    #            50,000 cycles, one room) 371 cells against 139 clean, x2.67 (a third x1.40; 0.5 x1.40 / 1.41 /
    #            1.42 in one / two / four rooms)
    #   0.7, two frames (this): one room soft 90, 1.19 / 1.14 / 1.15, strict 90, 1.50 / 1.29 / 1.18; two rooms
    #            soft 90, 1.20 / 1.19 / 1.18, strict 90, 1.23 / 1.41 / 1.31; four rooms soft 90, 1.26 / 1.25 /
    #            1.26, strict 90, 1.33 / 1.22 / 1.43; with the misses and noise 158 / 279 / 413 cells against 128
    #            / 226 / 310 clean in one / two / four rooms (x1.23 / 1.23 / 1.33)
    abstract_recruit_after: int = 2  # chosen: with abstract landmarks a new cell after this many frames in a row
    # with no cell at RT (abstract_quorum: one frame below the quorum in 1.3 % of the frames with 10 % missed, two
    # in a row in 0.02 %). The place the robot is in and the one it enters change frame by frame, as the paper's
    # (keep_margin 0, enter_after 1): measured before (abstract_frame_rules), recruit_after 3 with the vision's
    # rules cost goal reaching in two rooms
    abstract_eq1_competition: bool = False  # measured: with abstract landmarks the most active cell wins (P), not
    # Eq. 1 over l_k (``eq1_competition``, which answers a camera frame's noise; abstract azimuths have none, and
    # a cell's share of landmarks seen changes in steps at the walls and doors). Goal reaching, abstract, two
    # rooms, seed 1, 10 starts a need, 50,000 exploration cycles, soft / strict: with Eq. 1 success 100 / 100 %
    # (rest soft 90 %) and median path/geodesic 1.27-1.72 against 100 % and 1.05-1.37 with P; four rooms, mixed:
    # success 100 % in all six need x competition cells against 70-100 % (eat soft 70, strict 90), path medians
    # 1.11-2.19 against 1.06-1.97. Not enough to change the abstract mode's measured goal reaching (README)
    prune_below: float = 0.0  # off (experimental, not the paper's: its cells learn once). With it on, a cell drops
    # the landmarks it has found in fewer than this fraction of its wins near its spot (E >= prune_near_e), checked
    # every prune_every such wins, never below 8 landmarks: a cell learned with a passer-by in view, or from one
    # frame's chance focal points, keeps what is there to be found. Measured in a scratch copy with 0.2 / 10 / 0.5
    # (robotd experiment recognition, vision, seed 1): one room, 10,000 cycles, 55 -> 44 cells, second half 9.1 ->
    # 4.5 %, the same winner 78.5 -> 80 %, the winner learned within 50 cm 97 -> 92.5 % (wider fields); four rooms,
    # 50,000 cycles, 282 -> 206 cells, second half 19.9 -> 11.2 %, recognised 96 -> 99 %, the same winner 86.5 ->
    # 83 %, within 50 cm 100 -> 99 %; with a person beside the robot (4,000 cycles) 69 -> 60 cells, but 47 -> 38
    # clean. Two rooms (robotd experiment sweep --experiment recognition --param place.prune_below=0,0.2, 50,000
    # cycles): 148 -> 115 cells, second half 7.4 -> 3.5 %, the same winner 81 % both, but the winner learned within
    # 50 cm 94.5 -> 87.9 % (one room 94.3 -> 93.4): fewer cells for wider fields, four rooms still above 10 % in
    # the second half; off. The tallies are not saved with the model: after a load they start again
    prune_every: int = 10
    prune_near_e: float = 0.5
    abstract_frame_rules: bool = True  # chosen: with abstract landmarks, the paper's rule frame by frame
    # (keep_margin 0, enter_after 1; recruit_after is abstract_recruit_after, 1 until abstract_quorum was raised).
    # The rules in time answer a camera frame's noise; abstract identities and azimuths are exact, and there the
    # rules only moved the map's places by a few cm, which goal
    # reaching through a door does not forgive. Measured (robotd experiment sweep --experiment goals --landmarks
    # abstract --worlds two-rooms --seeds 1, 30 trials a competition): soft / strict success 100 / 100 % with the
    # paper's rule, 57 / 57 % with recruit_after 3 alone, 60 / 67 % with keep_margin 0.005 alone (one and four
    # rooms, both rules: 100 / 100 %). False: the vision parameters in abstract mode too

    def for_abstract_landmarks(self) -> PlaceParams:
        """These parameters for a front end whose landmark identities are exact: the window is
        ``abstract_window_deg``, the competition ``abstract_eq1_competition``, the quorum ``abstract_quorum``,
        and (``abstract_frame_rules``) recognition is the paper's, frame by frame, but for a new cell, which
        waits ``abstract_recruit_after`` frames."""
        if not 0.0 < self.abstract_quorum <= 1.0:
            raise ValueError(f"place.abstract_quorum={self.abstract_quorum} must be in (0, 1]")
        if self.abstract_recruit_after < 1:
            raise ValueError(f"place.abstract_recruit_after={self.abstract_recruit_after} must be at least 1 cycle")
        p = replace(self, window_deg=self.abstract_window_deg, compass_tolerance_deg=0.0, compass_search_deg=0.0,
                    eq1_competition=self.abstract_eq1_competition, quorum=self.abstract_quorum)
        if not self.abstract_frame_rules:
            return p
        return replace(p, recruit_after=self.abstract_recruit_after, keep_margin=0.0, enter_after=1)


@dataclass(frozen=True)
class CompassCalibrationParams:
    """The compass's deviation curve learned from the landmarks' azimuths (compass_calibration.py).

    Measured before choosing (scratch probes, vision, one room, the views of a 4,000-cycle exploration, seed 1,
    the simulated compass erring by 10 degrees times the sine of the heading, as ``recognition --noise
    compass_deg=10``): 836 pairs of frames with these values; the median absolute spread of a pair's azimuth
    changes 0.26 degrees; the curve applied after 200 pairs (frame 1,157), and what is left of the error after
    it, across all headings (max - min), 1.0 degrees at 200 pairs, 0.39 at 400, 0.36 at the end (uncorrected:
    20). With an exact compass 946 pairs and a fit of 1.26 / 0.84 / 0.35 degrees at 200 / 400 / 946 pairs,
    below apply_deg: never applied. Pairs up to 10 cm apart: 923 pairs, 0.35 left; turns of 10 degrees or
    more up to 20 frames apart: 385 pairs, applied only at frame 2,283, 0.36 left."""
    calibrate: bool = True  # learn the curve and correct the compass with it once it is known and large
    min_turn_deg: float = 5.0  # chosen: a pair's headings at least this far apart (a 10-degree curve changes
    # by up to 0.9 degrees over 5, three times a pair's spread)
    max_move_m: float = 0.05  # chosen: and the frames at most this far apart (odometry): the move's parallax
    # for a landmark 2 m away stays under 1.5 degrees, and cancels in the median
    history_frames: int = 10  # chosen: the older frame at most this many frames back (a second at 10 Hz)
    min_common: int = 8  # chosen: landmark neurons active in both frames, for a median worth the name
    max_spread_deg: float = 2.0  # chosen: a pair whose changes spread more (median absolute deviation) is
    # dropped: look-alikes answered in one frame and not the other (the spread's median is 0.26)
    min_pairs: int = 200  # chosen: pairs counted before a curve is applied (see above: 1 degree left then)
    max_resultant: float = 0.5  # chosen: and only once their headings spread round the circle (the mean
    # resultant of the headings, and of twice the headings, at most this: FixedStructure's criterion)
    apply_deg: float = 2.0  # chosen: a curve smaller than this is not applied (the place cells' compass
    # tolerance takes it out, and an exact compass stays exact: every figure measured with one stands)
    max_deg: float = 45.0  # a curve larger than this is taken for wrong pairs, not applied
    memory_pairs: int = 2000  # chosen: the fit is over the last this many pairs (a compass re-mounted, or a
    # new payload, is learned again in a few thousand pairs; 48 kB in a model file)


@dataclass(frozen=True)
class MapParams:
    link_init: float = 0.9  # section 5: links start with a fixed value below one
    reinforce: float = 0.1  # chosen: a used link moves this fraction of the way to 1
    decay: float = 1e-5  # chosen: per cycle, an unused link relaxes towards link_floor (lazily, exactly)
    link_floor: float = 0.5
    max_neighbours: int = 16  # the N of the M x N transition store (grows if a place ever needs more)
    max_jump_m: float = 2.5  # on (0: off; measured with source_cells). A place that wins farther than this from where
    # it was learned, by the movement integrated since the last place entered (look_alike_gate.py), is a look-alike: not
    # entered, and while learning a new place is learned there instead. 2.5 m: twice the largest distance measured for a
    # place rightly entered (two rooms, vision, seed 1, the gate watching only: 1.28 m, 99 % within 1.06 m; a place
    # field from images is ~0.5 m and the robot enters it anywhere on its edge); 1.5 m was measured too tight (166 cells
    # against 144, 25 "look-alikes" at 1.5-2.1 m, all rightful). The look-alikes traced were 5 m off. With source_cells
    # (seed 1, 30,000 cycles), without -> with 2.5 m: two rooms 144 -> 145 cells, transitions between places learned
    # more than 2 m apart 2 of 553 (40 -> 4 -> 41, 5.1 m each) -> none of 563 (1.43 m at most); one room 64 cells with
    # it (a transition's places 0.53 m apart, median; 1.37 m at most). Goals: README (the protocol with source_cells and
    # source_homing in every world: see source_cells; on with them).


@dataclass(frozen=True)
class MotivationParams:
    kinds: tuple[str, ...] = ("eat", "drink", "rest")  # section 5
    fall: float = 2e-4  # chosen: satisfaction lost per cycle (from 1 to the threshold in ~3,500 cycles)
    rise: float = 0.05  # chosen: satisfaction gained per cycle on the matching source
    threshold: float = 0.3  # chosen: below this the motivation triggers and its source becomes the goal
    sated: float = 0.95  # chosen: goal-directed behaviour ends when the need is this satisfied
    source_cells: bool = True  # measured, on: a source gets a place cell of its own, learned from the
    # view on it the first time the robot stands on it and no cell learned on it is at RT (section 5: "the robot has to
    # reach a place allowing to satisfy this need. Hence this place becomes the goal to reach"). Without it the source,
    # a disc of 0.25 m, lies somewhere in a place learned wherever the robot happened to recruit one (from images ~0.5 m
    # apart), and the only transitions linked to it are those completed while on the disc, between the places either
    # side of it: their movements cross the disc where the robot once crossed it, and followed from wherever the robot
    # entered the place they cross beside it (traced: README, "The last metre"; two rooms, seed 1, soft drink: 2.0 m
    # median from within a metre of the source onto it, 0.75 m at best). With it the source is a place, entered on the
    # disc. Measured (goals, vision, seed 1, 30 starts, two rooms; path/geodesic, before -> with): soft 1.08 / 1.94 /
    # 2.29 -> 1.06 / 1.24 / 1.56 (eat / drink / rest), strict 1.10 / 1.59 / 2.26 -> 1.10 / 2.69 / 1.76 and drink reached
    # 30 -> 28 of 30; one room soft 1.13 / 1.62 / 1.09 -> 1.11 / 1.15 / 1.11, strict 1.49 / 1.45 / 1.10 -> 2.20 / 1.47 /
    # 1.11 (eat's last metre 3.9 m). Soft gains nearly every need; strict does not: the drink source got three cells
    # (0.14-0.28 m from its centre: a new one wherever no cell of the source was at RT in a frame), the transitions
    # between them are linked, and the strict choice follows one out of the disc and the other back (traced), as it did
    # between the places before. With it, only a transition into one of the source's cells is linked to the need (the
    # source's place is the goal), and a cell learned on the source however it was recruited is one of them: traced
    # on seed 2 (two rooms), a way completed on the disc's edge into a place beside it (116 -> 68) carried the goal
    # back and forth between the two (soft drink 2.07; those links left out afterwards, 1.62). The figures above were
    # measured before this. With it, source_homing and map.max_jump_m = 2.5, two rooms' protocol (30 starts x 3 seeds,
    # vision): 540 of 540 reached, path/geodesic soft 1.12 / 1.21 / 1.36, strict 1.24 / 1.21 / 1.33 against the
    # defaults' 1.14 / 1.53 / 1.72 and 1.19 / 1.52 / 1.40 (README). One room the same way: 540 of 540, soft 1.08 /
    # 1.30 / 1.10, strict 1.18 / 1.28 / 1.12 (defaults 1.08 / 1.34 / 1.09, 1.19 / 1.30 / 1.11); four rooms: eat and
    # rest shorter (soft 1.16 / 1.34, strict 1.23 / 1.33; defaults 1.39 / 1.40, 1.40 / 1.36), drink 84 / 83 of 90 at
    # 1.57 / 1.60 (defaults 88 / 90 at 1.37 / 1.29). Met in one and two rooms, not in four: off (the defaults
    # meet one and four rooms, not two). After the paper's 50,000 exploration cycles (section 4: "high enough to be
    # sure that the animat has learned a complete cognitive map"; README, 2026-12-25), the three together: four rooms
    # soft 90 / 86 / 89, strict 90 / 89 / 88 of 90 at 1.13 / 1.18 / 1.26 and 1.18 / 1.24 / 1.27; two rooms 540 of 540 at
    # 1.11 / 1.16 / 1.12 and 1.17 / 1.18 / 1.08; one room 540 of 540 at
    # 1.09 / 1.11 / 1.06 and 1.22 / 1.19 / 1.12: met in every world, so on (with source_homing and the gate) since
    # 2026-12-25; the goals experiment explores 50,000 cycles by default for the same reason.
    source_homing: bool = True  # (with source_cells) in a cell learned on the active need's source, the robot homes
    # on that cell's view (homing.py: the landmarks' azimuths then and now) instead of following a transition out of
    # it: section 5 makes the source's place the goal and leaves open how the disc is found inside it. Traced without
    # it (README, "A place of its own for each source"): strict follows a linked transition from one of the source's
    # cells to another, out of the disc and back. Measured (two rooms, vision, seed 1, 30 starts, one map explored
    # with source_cells, trials without -> with; path/geodesic, last metre): soft drink 1.82 (1.7 m) -> 1.60 (0.8 m),
    # rest 1.45 -> 1.35, strict rest 1.87 (2.8 m, 28 of 30 reached) -> 1.43 (0.8 m, 30 of 30), drink 1.37 -> 1.43,
    # eat unchanged; every last metre 0.7-0.9 m with it (0.75 m is the straight line). The protocol in two rooms with
    # source_cells and the gate, and in one and four rooms: see source_cells. On.
    homing_max_shift_deg: float = 45.0  # chosen: a landmark further than this from its learned azimuth is a
    # look-alike for homing; from 0.5 m (a place field from images) a landmark 1 m away shifts by at most ~30 deg
    homing_min_pairs: int = 3  # chosen: fewer shared landmarks than this give no direction (two leave it ambiguous)
    source_places: bool = False  # measured, off: section 5 links a motivation to a transition "when a transition
    # leads to a place cell where a source can be found". True: a place is one where a source can be found once the
    # robot has been on the source while in it, and every transition into it, then or later, is linked. False
    # (the default): only a transition completed while the robot stands on the source (a disc of 0.25 m, so
    # rarely); in one room from images (seed 2, 30,000 cycles) that linked the drink source, in a corner, to one
    # transition of the map, and 8 of 10 soft trials went round until a detour took them there. Measured (the
    # same run with the rule): drink linked to 13 transitions, soft drink path/geodesic median 2.59 -> 1.07, all
    # 60 soft and strict trials reached either way; abstract, 3 seeds x 10 starts a need, one / two / four rooms:
    # reached 90 / 90 / 86 -> 90 / 90 / 87 of 90 (soft), 90 / 90 / 84 -> 90 / 90 / 87 (strict), soft paths
    # shorter in 7 / 5 / 5 of 9 need x seed cells (README: the table). But from images in two rooms (seed 1, 5
    # starts a need) the paths grew: soft 1.23 / 1.79 / 1.51 -> 1.10 / 2.32 / 3.45, strict 1.30 / 1.45 / 1.91 ->
    # 1.26 / 3.07 / 2.68 (eat / drink / rest; all 30 reached either way); with one room's that is 4 of the 12
    # vision medians shorter, 6 longer. Not traced; off (the old rule) until it is understood.


@dataclass(frozen=True)
class PlanParams:
    soft_margin: float = 0.3  # chosen: candidates within this fraction of the best goal activity compete softly
    max_candidates: int = 6  # chosen
    near_place: float | None = None  # chosen: None, the recognition threshold (place.rt, 0.97), whatever it is
    # set to. Places at least this active are "the current places". Section 7 takes the transitions "starting
    # only from places really close to the current one": the places the robot is recognised to be in. Lower, the
    # far side of a place field counts: in abstract mode P falls slowly (about 0.955 still 1 m away), so at 0.93
    # places a metre off were "current", and their transitions (the way from there) won: at the door of two
    # rooms the strict choice started at the winning place in 3 % of the goal cycles, and the robot turned into
    # the wall beside the door. Measured (robotd experiment goals, abstract, 30,000 exploration cycles, 10 starts
    # x 3 needs, soft + strict, seeds 1-3, successes of 180): 0.93 -> 0.97: two rooms 111 -> 132, four rooms
    # 84 -> 110, one room 152 -> 177. (At 0.8, earlier: soft competition mixed in far transitions.)
    strict: bool = False  # True: strict competition (argmax only), for comparison
    habituate_after: int = 0  # chosen: a transition that has failed this many times in one goal episode is left
    # out of the choice until the goal changes or the robot is put down elsewhere (0: never). It failed when the
    # robot, following it out of its place (the first candidate from there), made the whole movement it learned
    # (section 6) and entered another place than its target. The map holds a few transitions learned from a
    # recognition across a wall or a door post (four rooms, abstract, seed 1, 30,000 cycles: 1.2 % of 941 lead
    # through a wall, 2.7 % have a movement more than 90 degrees off the way between the two places); on the
    # shortest way, one is chosen, leads elsewhere, the robot plans again from there and comes back to it: a loop
    # the "no nearer the goal" detour (ExploreParams) leaves only to fall back in. A place left early (the
    # robot flickering between two neighbouring places) is no failure, as the movement was not made. Measured
    # (robotd experiment sweep --experiment goals --landmarks abstract --param plan.habituate_after=0,2 --worlds
    # four-rooms --seeds 3, 10 starts x 3 needs): soft / strict successes 86 / 84 -> 84 / 87 of 90, path medians
    # no shorter: it fixes the loops it was made for (seed 1's three strict "eat" failures) and loses as many
    # trials elsewhere (the map explored with it differs too: goal episodes happen while exploring). Vision, two
    # rooms, seed 1, 5 starts, drink and rest, soft and strict, rerun on the same explored map: no trial changes
    # (the loop there, a cell recognised in both rooms, is left after 81-86 % of the movement); counting every
    # exit while following as a failure lost 2 of 5 soft drink trials. With motivation.source_places (four rooms,
    # abstract, 3 seeds): soft / strict 87 / 87 -> 86 / 85 of 90, path medians longer (averaged over the seeds,
    # soft 1.55 / 1.57 / 1.77 -> 1.44 / 2.10 / 2.08). Off.


@dataclass(frozen=True)
class FieldParams:
    n: int = 360  # neurons over 2 pi (one per degree)
    tau: float = 5.0  # in units of dt (navigation.md: tau/dt of 5-10)
    h: float = -4.0  # negative resting level (Eq. 2; navigation.md: -4 to -5)
    # Kernel and gains chosen (see tests/test_field.py) so that: one input settles a peak on its angle;
    # inputs up to 50 degrees apart merge at their mean, 70 and more give two attractors of which the
    # occupied one holds (hysteresis); a peak dies without input (no memory of old goals).
    exc_sigma_deg: float = 12.0  # DoG kernel: local excitation ...
    exc_amp: float = 12.0
    inh_sigma_deg: float = 40.0  # ... wider inhibition (off: the global term does the selecting)
    inh_amp: float = 0.0
    global_inh: float = 6.0
    input_sigma_deg: float = 25.0  # section 8: Dirac-like inputs convolved with a Gaussian; wider merges more
    input_gain: float = 5.0
    obstacle_gain: float = 6.0  # Braitenberg reflex: negative input towards obstacles
    obstacle_sigma_deg: float = 20.0
    obstacle_ir_scale: float = 200.0  # IR reading at which an obstacle counts fully
    beta: float = 4.0  # logistic output function (navigation.md: beta = 4)
    readout_sigma_deg: float = 60.0  # chosen: the turn is read off a widely smoothed output (see field.py)
    settle_steps: int = 2  # field updates per control cycle
    turn_gain: float = 0.004  # rad/s of rotation per unit of field slope (per radian) at the current heading
    max_turn: float = 2.5  # rad/s
    speed: float = 0.25  # m/s forward speed in the open


@dataclass(frozen=True)
class ExploreParams:
    hold_cycles: tuple[int, int] = (10, 40)  # chosen: how long one random exploration direction is kept
    turn_sd_deg: float = 60.0  # chosen: spread of the next random direction around the current heading
    # Being stuck: a goal behind a wall (the target and the obstacle reflex cancel: the robot turns on the spot
    # or stands facing the wall), a corner in exploration. Measured (two rooms, abstract, a failed goal run): the
    # robot spun on the spot for 2,600 cycles, its odometry wobbling by 8 cm, never leaving one place. Stuck:
    # less than ``stuck_progress_m`` of net travel (odometry) within ``stuck_cycles``: 5 s at the exploration
    # speed is 1.25 m of intended travel, and a fifth of it is no progress; a turn in place towards any new
    # direction takes under 1.3 s (pi at 2.5 rad/s). The way out is the model's own: a bout of random
    # exploration (section 4), away from where it faced, long enough (``detour_cycles``, 3-8 s: 0.75-2 m) to
    # leave the place and its neighbours, then planning again from where it got to.
    stuck_cycles: int = 50
    stuck_progress_m: float = 0.25
    goal_stuck_cycles: int = 150  # goal mode: going round without nearing the goal (measured: a one-room run
    # circled a spot for 500 cycles, so odometry saw progress). 15 s is 3.75 m of travel, several place fields
    # (~0.5 m): every place entered on the way to the goal has a higher goal activity (section 7).
    # Measured with both (robotd experiment goals --landmarks abstract, 10 starts x 3 needs, seed 1), soft + strict
    # successes before -> after: one room 18 -> 60 of 60, two rooms 9 -> 34, four rooms 3 -> 24; the paths are
    # long (path/geodesic medians 1.5-7 in one room): the way out is found, the way is not yet short
    detour_cycles: tuple[int, int] = (30, 80)


@dataclass(frozen=True)
class ModelParams:
    vision: VisionParams = field(default_factory=VisionParams)
    place: PlaceParams = field(default_factory=PlaceParams)
    map: MapParams = field(default_factory=MapParams)
    motivation: MotivationParams = field(default_factory=MotivationParams)
    plan: PlanParams = field(default_factory=PlanParams)
    field_: FieldParams = field(default_factory=FieldParams)
    explore: ExploreParams = field(default_factory=ExploreParams)
    compass: CompassCalibrationParams = field(default_factory=CompassCalibrationParams)
    dt_s: float = 0.1  # control cycle (10 Hz)

    def as_dict(self) -> dict:
        return asdict(self)


def wrap_angle(a):
    """Angles to [-pi, pi)."""
    import numpy as np

    return np.mod(np.asarray(a) + math.pi, 2 * math.pi) - math.pi
