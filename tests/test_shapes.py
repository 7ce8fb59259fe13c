"""Any shape: a bare mask goes through the mapper and the scores with no hand perception."""

import math

import cv2
import numpy as np
import pytest

from pipeline.errors import InvalidImage
from pipeline.geometry import binary_mask, ideal_lattice, thin_parts
from pipeline.run.imitate import simulate
from pipeline.mapper import MapperSettings
from pipeline.mapper.build import MIN_ACROSS, fill_budget, plan_for_mask
from pipeline.scoring import Colony, score
from pipeline.vision import HandShape, Preshape

from test_budget import annulus, letter, star


def square_with_finger(width: int) -> np.ndarray:
    """A 120-pixel square with one straight finger ``width`` pixels wide and 80 long above it."""
    m = np.zeros((260, 200), np.uint8)
    m[120:240, 40:160] = 1
    m[40:120, 100:100 + width] = 1
    return m


def test_a_mask_becomes_a_bare_shape_with_no_fingers_and_its_deepest_point_as_palm():
    m = annulus() * 255
    s = HandShape.from_mask(m)
    assert s.kind == "shape" and s.preshape is Preshape.SHAPE and s.finger_count == 0 and s.fingers == ()
    assert s.area == np.count_nonzero(m) and set(np.unique(s.mask)) == {0, 1}
    assert len(s.holes) == 1  # the annulus's inner outline
    depth = cv2.distanceTransform(s.mask, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    i, j = int(round(s.palm_center[1])), int(round(s.palm_center[0]))
    assert s.mask[i, j] == 1 and depth[i, j] == pytest.approx(depth.max(), abs=0.5)
    assert s.palm_radius == pytest.approx(10.0, abs=1.0)  # half the ring's 20-pixel width
    assert s.to_json()["preshape"] == "shape"


@pytest.mark.parametrize("bad, why", [(np.zeros((50, 50)), "holds no pixel"), (np.ones((5, 5, 3)), "2-D")])
def test_a_bad_mask_is_refused_in_one_line(bad, why):
    with pytest.raises(InvalidImage, match=why):
        HandShape.from_mask(bad)


@pytest.mark.parametrize("shape", ["star6", "R", "annulus"])
@pytest.mark.parametrize("n", [50, 200])
def test_the_bare_shape_plan_holds_the_budget_asked_for(shape, n):
    mask = {"star6": star(6), "R": letter(), "annulus": annulus()}[shape]
    plan = plan_for_mask(mask, MapperSettings(particles=n, control="targets"))
    assert abs(plan.n - n) <= max(3, 0.06 * n), (shape, n, plan.n)
    assert plan.paths == [] and plan.contact is None and plan.ring is None
    assert len(plan.targets) == plan.n and (plan.region == -1).all()  # no finger labels on a bare shape
    assert plan.start.shape == (plan.n, 2)


@pytest.mark.parametrize("control", ["field", "targets"])
def test_both_controllers_form_a_bare_letter_and_it_is_scored_against_the_true_mask(control):
    mask = letter()
    settings = MapperSettings(particles=200, control=control, cfl=1.0)
    plan = plan_for_mask(mask, settings)
    sim, _ = simulate(plan)
    st = sim.state
    colony = Colony(st.positions, st.velocities, st.rho.copy(), st.m.copy(), plan.scene.h, plan.dx, plan.scene.kernel)
    s = score(HandShape.from_mask(mask), colony)
    assert s["iou"] > 0.8 and s["entering_rate"] > 0.95 and s["coverage_rate"] > 0.9
    for key in ("finger_count_target", "finger_count_colony", "preshape_target", "preshape_colony",
                "fingertip_recall", "fingertip_recall_ceiling", "finger_count_ceiling"):
        assert s[key] is None, key


@pytest.mark.parametrize("width", [1, 2])
def test_a_finger_narrower_than_a_spacing_gets_a_note_with_the_budget_that_fills_it(width):
    mask = square_with_finger(width)
    plan = plan_for_mask(mask, MapperSettings(particles=200))
    finger = np.zeros_like(mask)
    finger[40:118, 100:100 + width] = 1
    pts, _ = ideal_lattice(mask, plan.n, inset=plan.settings.wall_inset)
    on_finger = finger[np.rint(pts[:, 1]).astype(int), np.rint(pts[:, 0]).astype(int)]
    assert not on_finger.any()  # the budget's lattice has no place on the finger ...
    thin = [n for n in plan.notes if "thin part" in n]
    assert len(thin) == 1, plan.notes  # ... and the plan says so
    parts = thin_parts(mask, plan.dx)
    assert len(parts) == 1 and parts[0].width == pytest.approx(width, abs=0.2) and parts[0].length > 70
    need = fill_budget(mask, parts[0].width)
    assert f"--particles {need}" in thin[0]
    # at the budget the note names, the lattice reaches the whole finger, and the note is gone
    pts, dx = ideal_lattice(mask, need, inset=plan.settings.wall_inset)
    assert dx == pytest.approx(parts[0].width / MIN_ACROSS, rel=0.05)
    rows = np.unique(np.rint(pts[finger[np.rint(pts[:, 1]).astype(int), np.rint(pts[:, 0]).astype(int)] > 0, 1]))
    assert len(rows) >= 0.9 * 78
    assert not thin_parts(mask, dx)


def test_a_wide_finger_and_round_corners_are_no_thin_parts():
    mask = square_with_finger(30)
    plan = plan_for_mask(mask, MapperSettings(particles=200))  # spacing ~ 11 px: the finger is ~3 spacings wide
    assert plan.dx < 15 and not [n for n in plan.notes if "thin part" in n]


def test_binary_mask_takes_the_shape_not_the_ground():
    img = np.full((60, 80, 3), 250, np.uint8)
    cv2.circle(img, (40, 30), 15, (20, 30, 200), -1)  # a red disc on white
    m = binary_mask(img)
    assert m[30, 40] == 1 and m[0, 0] == 0 and abs(int(m.sum()) - math.pi * 15 ** 2) < 40
    assert (binary_mask(255 - img) == m).all()  # the same disc, light on dark
    with pytest.raises(ValueError, match="one grey level"):
        binary_mask(np.zeros((10, 10), np.uint8))


def test_the_shape_assembly_benchmark_draws_its_shapes_and_runs_a_case(capsys, tmp_path):
    from benchmark_scripts import load_benchmark

    bench = load_benchmark("shape_assembly")
    masks = {name: make() for name, make in bench.SHAPES.items()}
    assert all(m.any() and set(np.unique(m)) <= {0, 1} for m in masks.values())
    assert len(HandShape.from_mask(masks["annulus"]).holes) == 1
    assert cv2.connectedComponents(masks["snowflake"])[0] == 2  # one piece (and the ground)
    assert masks["hand"].shape == (256, 256) and masks["hand64"].shape == (64, 64)
    assert bench.main(["--n", "50", "--controls", "targets", "--shapes", "star", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("star "))
    assert row.split()[1:3] == ["50", "targets"]
    assert "shapes meeting them" in out and (tmp_path / "shape_assembly.csv").read_text().count("\n") == 2
    assert bench.main(["--shapes", "circle"]) == 2


def test_form_makes_a_colony_of_a_drawn_shape_from_the_command_line(tmp_path):
    """``fluidhand form``: a picture of a star (black on white) is formed with no hand perception; a picture of
    one grey level is refused in one line with status 2, and leaves the earlier result folder as it was."""
    import json

    from test_reliability import cli

    img = np.full((300, 300), 255, np.uint8)
    img[star(24, arms=5) > 0] = 0  # a five-armed star, black on white
    cv2.imwrite(str(tmp_path / "star.png"), img)
    r = cli("form", tmp_path / "star.png", "--out", tmp_path / "res", "--preset", "fast", "--particles", "60",
            "--quiet")
    assert r.returncode == 0, r.stderr
    scores = json.loads((tmp_path / "res" / "scores.json").read_text())
    assert abs(scores["particles"] - 60) <= 3 and scores["iou"] > 0.5
    assert scores["finger_count_target"] is None and scores["fingertip_recall"] is None
    assert 0.0 <= scores["coverage_rate"] <= 1.0 and scores["entering_rate"] > 0.9
    before = (tmp_path / "res" / "scores.json").read_bytes()
    cv2.imwrite(str(tmp_path / "flat.png"), np.full((60, 60), 128, np.uint8))
    r = cli("form", tmp_path / "flat.png", "--out", tmp_path / "res")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "one grey level" in r.stderr
    assert (tmp_path / "res" / "scores.json").read_bytes() == before


@pytest.mark.parametrize("inset", [0.0, 0.5])
@pytest.mark.parametrize("shape", ["star", "annulus", "corner"])
def test_the_ideal_lattice_equals_the_whole_lattice_clipped_to_the_mask(shape, inset):
    """Reading only the lattice rows and columns near the mask drops no point: the lattice returned is
    the image-wide lattice at its spacing (some phase), clipped by the bilinear signed distance; and the
    signed distance it computes itself (on a crop round the mask) gives the same points."""
    from scipy import ndimage

    from pipeline.geometry import PHASES, signed_distance

    if shape == "corner":  # a hand cut by the frame's edge, in a wide frame
        mask = np.zeros((120, 200), np.uint8)
        mask[70:, :40] = 1
    else:
        mask = star(8) if shape == "star" else annulus()
    sdf = signed_distance(mask)
    pts, dx = ideal_lattice(mask, 150, inset=inset, sdf=sdf)
    h, w = mask.shape
    whole = []
    for phase in [(0.5, 0.5)] + [(px, py) for px in PHASES for py in PHASES]:
        gx, gy = np.meshgrid(np.arange(phase[0] * dx - 0.5, w - 0.5, dx), np.arange(phase[1] * dx - 0.5, h - 0.5, dx))
        cand = np.column_stack([gx.ravel(), gy.ravel()])
        d = ndimage.map_coordinates(sdf, [cand[:, 1], cand[:, 0]], order=1, mode="nearest")
        whole.append(cand[d < -inset * dx])
    assert 100 < len(pts) < 200
    assert any(len(q) == len(pts) and np.array_equal(q, pts) for q in whole)
    own, own_dx = ideal_lattice(mask, 150, inset=inset)  # its own signed distance, on a crop round the mask
    assert own_dx == dx and np.array_equal(own, pts)


def test_form_flows_round_an_obstacle_and_refuses_one_of_another_size(tmp_path):
    """``fluidhand form SHAPE --obstacle OBST``: the colony fills the square less a disc in its middle and no
    particle is inside the disc at any step; an obstacle picture of another size is refused in one line."""
    import json

    from test_reliability import cli

    sq = np.full((240, 240), 255, np.uint8)
    sq[40:200, 40:200] = 0
    disc = np.full((240, 240), 255, np.uint8)
    cv2.circle(disc, (120, 120), 25, 0, -1)
    cv2.imwrite(str(tmp_path / "sq.png"), sq)
    cv2.imwrite(str(tmp_path / "disc.png"), disc)
    cv2.imwrite(str(tmp_path / "small.png"), disc[:120])
    r = cli("form", tmp_path / "sq.png", "--obstacle", tmp_path / "disc.png", "--out", tmp_path / "res",
            "--particles", "200", "--quiet")
    assert r.returncode == 0, r.stderr
    scores = json.loads((tmp_path / "res" / "scores.json").read_text())
    assert scores["obstacle_hits"] == 0 and scores["obstacle_clearance"] > 0.0 and scores["iou"] > 0.85
    r = cli("form", tmp_path / "sq.png", "--obstacle", tmp_path / "small.png", "--out", tmp_path / "res2")
    assert r.returncode == 2 and "must be the shape's size" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_trajectories_are_every_particles_path_at_every_step(tmp_path):
    """``--trajectories``: trajectories.npz and .csv hold each particle at every step, in pixels, ending where
    colony.npz's particles end; without the flag neither file is written."""
    import csv

    from test_reliability import cli

    img = np.full((200, 200), 255, np.uint8)
    img[50:150, 60:140] = 0
    cv2.imwrite(str(tmp_path / "box.png"), img)
    r = cli("form", tmp_path / "box.png", "--out", tmp_path / "a", "--preset", "fast", "--particles", "40",
            "--trajectories", "--quiet")
    assert r.returncode == 0, r.stderr
    z, c = np.load(tmp_path / "a" / "trajectories.npz"), np.load(tmp_path / "a" / "colony.npz")
    scores = __import__("json").loads((tmp_path / "a" / "scores.json").read_text())
    k, n = z["xy_px"].shape[:2]
    assert k == scores["steps"] + 1 and n == len(c["positions"]) and np.all(np.diff(z["t"]) > 0)
    assert np.allclose(z["xy_px"][-1], c["positions"] * float(c["dx"]), atol=1e-3)
    with open(tmp_path / "a" / "trajectories.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == k * n and rows[-1]["particle"] == str(n - 1) and int(rows[-1]["step"]) == k - 1
    assert float(rows[-1]["x_px"]) == pytest.approx(float(z["xy_px"][-1, -1, 0]), rel=1e-5)
    r = cli("form", tmp_path / "box.png", "--out", tmp_path / "b", "--preset", "fast", "--particles", "40",
            "--quiet")
    assert r.returncode == 0 and not list((tmp_path / "b").glob("trajectories.*"))


def _balanced_run(mask: np.ndarray, n: int, **changes) -> tuple[dict, object]:
    """One bare-shape run at the balanced preset's physics and ``n`` particles (seed 0): its scores and plan."""
    from dataclasses import replace

    from pipeline.run.spec import RunSpec

    settings = replace(RunSpec.of("balanced", particles=n, control="field").settings, **changes)
    plan = plan_for_mask(mask, settings)
    sim, _ = simulate(plan)
    st = sim.state
    colony = Colony(st.positions, st.velocities, st.rho.copy(), st.m.copy(), plan.scene.h, plan.dx, plan.scene.kernel)
    return score(HandShape.from_mask(mask), colony), plan


def test_fifty_particles_on_a_ring_a_spacing_wide_reach_the_ideal_lattices_ceiling():
    # The budget's lattice keeps its places half a spacing inside the edge: on a ring 20 px wide at 50 particles
    # its spacing holds the particles' rest area to under 0.6 of the ring's, and the colony missed the ceiling by
    # 0.16. The field colony's spacing now covers rest_area of the shape at rest.
    mask = annulus()
    s, plan = _balanced_run(mask, 50)
    assert plan.n * plan.dx**2 >= 0.9 * np.count_nonzero(mask) * (1 - 1e-9)
    assert s["iou"] >= s["iou_ceiling"] - 0.01, (s["iou"], s["iou_ceiling"])
    assert s["coverage_rate"] >= 0.99 and s["entering_rate"] >= 0.99


def test_the_kernels_wall_steps_out_of_arms_narrower_than_a_spacing_and_the_file_stays_in_them():
    # Six straight arms 8 px wide at 50 particles (about half a spacing): at the edge, the wall's missing kernel
    # mass pushes each arm's one file of particles back toward the centre.
    mask = star(8)
    now, plan = _balanced_run(mask, 50)
    edge, _ = _balanced_run(mask, 50, wall_clear=0.0)
    assert plan.dx > 8
    assert now["iou"] > edge["iou"] + 0.1, (now["iou"], edge["iou"])
    assert now["coverage_rate"] >= 0.99 and now["entering_rate"] >= 0.99


def test_a_colony_at_a_grown_spacing_starts_on_the_lattice_and_a_wide_shape_at_random():
    # a random start pair a few hundredths of a spacing apart kicks one particle out of a shape a few spacings
    # across, where it met others far faster than the sound speed (the snowflake of benchmarks/shape_assembly.py
    # at 200 particles, seed 3, diverged); where the spacing is the lattice's the start stays as it was
    from dataclasses import replace

    from scipy.spatial import cKDTree

    from pipeline.run.spec import RunSpec

    def closest(plan):
        return float(cKDTree(plan.start).query(plan.start, 2)[0][:, 1].min())

    s = RunSpec.of("balanced", particles=50, control="field").settings
    thin = plan_for_mask(annulus(), s)
    assert closest(thin) > 1.39  # the start disc's hexagonal lattice, 1.40 spacings
    assert closest(plan_for_mask(annulus(), replace(s, rest_area=None))) < 0.5  # a random disc
    wide = np.zeros((300, 300), np.uint8)
    cv2.circle(wide, (150, 150), 120, 1, -1)
    assert closest(plan_for_mask(wide, replace(s, particles=2000))) < 0.5
