"""The schedule grows with the distance the fluid must travel (issue 44, part 5), and thin parts count as covered."""

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from benchmark_scripts import load_benchmark
from pipeline.mapper import MapperSettings
from pipeline.mapper.build import plan_for_mask
from pipeline.mapper.field import FieldController
from pipeline.mapper.travel import stretch, travel
from pipeline.run.imitate import simulate
from pipeline.run.presets import PRESETS
from pipeline.scoring import Colony, score
from pipeline.vision import HandShape

DX = 10.0  # pixels per spacing in the drawn corridors


def corridor_l() -> np.ndarray:
    """An L-shaped corridor 20 px wide: 300 px to the right along the top, then 300 px down."""
    m = np.zeros((340, 340), np.uint8)
    m[10:30, 10:320] = 1
    m[10:320, 300:320] = 1
    return m


def spiral() -> np.ndarray:
    """The thin spiral of ``benchmarks/shape_assembly.py`` (9 pixels wide, 2.5 turns on 300 pixels)."""
    return load_benchmark("shape_assembly").spiral()


def disc(side: int = 300) -> np.ndarray:
    m = np.zeros((side, side), np.uint8)
    cv2.circle(m, (side // 2, side // 2), side // 3, 1, -1)
    return m


def test_the_travel_of_an_l_shaped_corridor_from_one_end_is_its_centre_line_length():
    # start at the left end's centre (x, y = 10, 20 px); the centre line runs to x = 310, then down to y = 320
    start = np.array([[10.0, 20.0]]) / DX
    centre_line = ((310 - 10) + (320 - 20)) / DX  # 60 spacings
    assert travel(corridor_l(), DX, start) == pytest.approx(centre_line, abs=1.0)  # within a spacing
    # from the corner the farther arm is half as far
    corner = np.array([[310.0, 20.0]]) / DX
    assert travel(corridor_l(), DX, corner) == pytest.approx(30.0, abs=1.0)


def test_a_start_outside_the_shape_adds_the_way_in():
    m = np.zeros((100, 400), np.uint8)
    m[40:60, 200:300] = 1  # a bar 100 px long, its left end 150 px right of the start
    start = np.array([[50.0, 50.0]]) / DX
    inside_only = travel(m, DX, np.array([[200.0, 50.0]]) / DX)
    assert inside_only == pytest.approx(10.0, abs=0.5)
    assert travel(m, DX, start, outside=True) == pytest.approx(15.0 + inside_only, abs=0.5)
    # an obstacle across the straight way: the way in goes round its end at y = 80 px,
    # 76.2 + 10 + 76.2 px (the chamfer metric measures a slanted line up to 8 % long)
    wall = np.zeros_like(m)
    wall[0:80, 120:130] = 1
    way_in = (2 * math.hypot(70.0, 30.0) + 10.0) / DX
    assert way_in <= travel(m, DX, start, obstacle=wall, outside=True) - inside_only <= 1.09 * way_in


def test_stretch_is_the_travel_over_what_branch_and_extend_cover():
    assert stretch(30.0, 1.5, 9.0, 8.0) == 1.0
    assert stretch(120.0, 1.5, 9.0, 8.0) == pytest.approx(2.0)
    assert stretch(30.0, 1.5, 9.0, 8.0, speed_cap=2.0) == pytest.approx(2.0)
    assert stretch(1e6, 1.5, 9.0, None) == 1.0


def test_a_spiral_plan_s_schedule_is_stretched_and_a_disc_s_is_not():
    s = replace(PRESETS["balanced"], particles=2000)
    p = plan_for_mask(spiral(), s)
    k = p.t_end / s.t_end
    span = p.phase("extend").end - p.phase("gather").end
    far = travel(p.mask, p.dx, p.start)
    assert k > 2.0 and span * s.travel_speed == pytest.approx(far, rel=1e-9)
    assert [ph.end for ph in p.schedule] == pytest.approx([k * t for t in (s.t_gather, s.t_branch, s.t_extend,
                                                                          s.t_end)])
    assert p.settings.t_end == pytest.approx(p.t_end) and any("stretched" in note for note in p.notes)
    q = plan_for_mask(disc(), s)
    assert q.t_end == s.t_end and q.settings == s and not any("stretched" in note for note in q.notes)
    assert plan_for_mask(spiral(), replace(s, travel_speed=None)).t_end == s.t_end  # switched off


def test_a_capped_plan_s_schedule_covers_the_travel_at_the_cap():
    m = np.zeros((200, 500), np.uint8)
    cv2.circle(m, (400, 100), 60, 1, -1)
    s = replace(PRESETS["balanced"], particles=200, speed_cap=2.0)
    p = plan_for_mask(m, s, start=(60.0, 100.0))
    far = travel(p.mask, p.dx, p.start, outside=True)
    span = p.phase("extend").end - p.phase("gather").end
    assert far > 25.0 and span * 2.0 == pytest.approx(far, rel=1e-9)
    assert any("(the speed cap)" in note and "the way in included" in note for note in p.notes)
    uncapped = plan_for_mask(m, replace(s, speed_cap=None), start=(60.0, 100.0))
    assert uncapped.t_end == s.t_end  # at the fluid's own speed the schedule covers it


def test_a_thin_channel_counts_as_covered_from_half_the_colour_and_a_wide_shape_is_unchanged():
    s = replace(PRESETS["balanced"], particles=200)
    m = np.zeros((300, 400), np.uint8)
    cv2.circle(m, (120, 150), 90, 1, -1)
    m[140:160, 200:390] = 1  # a tail 20 px wide: 1.5 spacings at 200 particles
    c = FieldController(plan_for_mask(m, s))
    want, level = c._want[c._box], c._cover
    gx, _ = c.grid.centres_px(c.plan.dx)
    tail = want & (gx[c._box] > 240)
    bulk = want & (gx[c._box] < 150)
    assert tail.sum() > 20 and (level[tail] == 0.5).all() and (level[bulk] == s.cover).all()
    assert FieldController(plan_for_mask(disc(), s))._cover == s.cover  # a plain number: as before


def _coverage(mask: np.ndarray, s: MapperSettings) -> float:
    plan = plan_for_mask(mask, s)
    st = simulate(plan)[0].state
    colony = Colony(st.positions, st.velocities, st.rho.copy(), st.m.copy(), plan.scene.h, plan.dx, plan.scene.kernel)
    return score(HandShape.from_mask(mask), colony, ceiling=False)["coverage_rate"]


def test_with_the_thin_cover_and_the_channel_wall_the_fluid_fills_a_spiral_one_file_wide():
    # at 200 particles the spiral is 1.5 spacings wide: with one cover level the fill drive chases the dips in
    # colour between the particles of the file, and with the thin-finger wall the file splits into two
    # half-empty files along the edges; the fluid stalls with a third of the spiral empty. Measured on the
    # fluid they were chosen on (B 4, p_b = B, Courant 1.0) and at the lattice's spacing (rest_area None; the
    # colony's own spacing, 1.3 times as wide here, and the kernel's wall stepped out of the arms narrower than a
    # spacing, wall_clear, fill the spiral even without them): balanced's stiffer fluid stalls less without them
    # (0.88 of the spiral covered), and fills it with them too
    stiff = replace(PRESETS["balanced"], particles=200)
    s = replace(stiff, B=4.0, background=1.0, cfl=1.0, rest_area=None, wall_clear=0.0)
    before = _coverage(spiral(), replace(s, thin_cover=0.0, channel_inset=0.35))
    cover_only = _coverage(spiral(), replace(s, channel_inset=0.35))
    now = _coverage(spiral(), s)
    assert before < 0.75 and cover_only > before + 0.1 and now > cover_only + 0.03 and now > 0.95, \
        (before, cover_only, now)
    assert _coverage(spiral(), stiff) > 0.95


def test_the_wall_of_a_one_file_channel_holds_the_file_round_its_centre_line():
    from scipy import ndimage

    from pipeline.mapper.thin import CHANNEL, THIN, half_width, wall_inset

    inside = np.zeros((60, 40), bool)
    inside[8:12] = True  # a channel 4 cells (2 spacings) wide
    inside[30:] = True  # a wide part
    phi = np.where(inside, -0.5 * ndimage.distance_transform_edt(inside), 1.0)
    w = half_width(phi, 1.3)
    channel = (w < CHANNEL) & (phi < 0)
    assert channel[8:12, 5:35].all() and not channel[40:].any()
    got = wall_inset(phi, 1.3, 0.6)
    assert np.array_equal(got[channel], 0.6 * w[channel])
    assert np.array_equal(got[~channel], wall_inset(phi, 1.3)[~channel])  # elsewhere the thin-finger rule
    assert np.array_equal(wall_inset(phi, 1.3), np.minimum(1.3, THIN * w))
