"""The paper's three experiments (demos/): each script runs and shows what the paper describes, measured.

Each demo runs as a subprocess at 300 particles and its one JSON line is checked:
Fig. 4 elongates along f, Figs. 5-7 make two finger-like branches, Fig. 8's
two tips meet at the one attractor point with the ring between them open.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_demo(name: str, out: Path, particles: int = 300) -> dict:
    proc = subprocess.run([sys.executable, str(ROOT / "demos" / f"{name}.py"), "--out", str(out),
                           "--particles", str(particles)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stdout
    outcome = json.loads(lines[0])
    assert outcome["demo"] == name
    for key in ("png", "gif"):
        assert Path(outcome[key]).stat().st_size > 1000
    return outcome


def test_fig4_colony_orients_and_stretches_along_f(tmp_path):
    o = run_demo("fig4_flow", tmp_path)
    assert o["escaped"] == 0
    assert o["elongation_initial"] < 1.2  # the random start is round
    assert o["elongation_along_f"] > 1.8, o  # measured 3.09 at 300 particles (2.18 at 600)
    assert o["aspect"] > 1.8
    assert abs(o["axis_angle_to_f_deg"]) < 10.0  # the long axis is f's direction
    assert o["uniform_control"]["elongation_along_f"] < 1.2  # a uniform f alone only translates
    assert o["centroid_displacement"][0] > 5.0 and abs(o["centroid_displacement"][1]) < 0.5


def test_fig5_7_two_finger_like_branches(tmp_path):
    o = run_demo("fig5_7_branch", tmp_path)
    assert o["branches"] == 2, o
    assert min(o["branch_sizes"]) > 0.35 * o["particles"]
    assert min(o["branch_aspect"]) > 2.5, o  # measured 4.65 / 4.35 at 300 particles (3.43 / 3.55 at 600)
    assert all(abs(a) < 15.0 for a in o["branch_angle_deg"])  # fingers along f
    assert o["branch_gap"] > 2 * max(o["branch_width"]) / 3


def test_fig8_tips_meet_at_the_one_attractor_point(tmp_path):
    o = run_demo("fig8_converge", tmp_path)
    assert o["escaped"] == 0
    assert o["tip_distance"] < 2.0, o  # measured 1.65 at 300 particles (1.14 at 600), spacing 1
    assert max(o["tip_to_point"]) < 1.5, o
    assert o["tips"][0][1] > o["tips"][1][1]  # one tip from each side of the split line
    assert o["ring_open"] > 1.0, o  # the ring between the branches stays open


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-v"]))
