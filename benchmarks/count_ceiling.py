"""How often can a colony's re-recognised finger count equal the perceived one at all?

Usage::

    python benchmarks/count_ceiling.py ../shared/data/hands/hands-indoor --session 55 [--sizes 400,2000]

For each frame of the session (file-name order) the hand is perceived, the ideal placement of N
particles (a lattice clipped to the mask, :func:`pipeline.geometry.ideal_lattice`) is rendered as a
footprint and perceived again (:func:`pipeline.scoring.metrics.rerecognise`). The share of frames
where that count equals the perceived one caps ``follow``'s "count followed".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench_follow import frames_of  # noqa: E402
from pipeline.errors import FluidhandError  # noqa: E402
from pipeline.geometry import ideal_lattice  # noqa: E402
from pipeline.scoring.footprint import footprint  # noqa: E402
from pipeline.scoring.metrics import rerecognise  # noqa: E402
from pipeline.vision import load_image, perceive  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--session", default=None)
    ap.add_argument("--sizes", default="400,2000")
    ap.add_argument("--h", type=float, default=1.3, help="smoothing length in spacings (the presets' 1.3)")
    a = ap.parse_args()
    files, name, _ = frames_of(a.folder, a.session, None)
    hands = []
    for f in files:
        try:
            hands.append(perceive(load_image(f)))
        except FluidhandError:
            pass
    for n in (int(s) for s in a.sizes.split(",")):
        same = 0
        for h in hands:
            pts, dx = ideal_lattice(h.mask, n)
            count, _ = rerecognise(footprint(pts / dx, np.ones(len(pts)), a.h, h.mask.shape, dx))
            same += count == h.finger_count
        print(f"{name}: N = {n}: the ideal lattice is re-recognised with the perceived count on "
              f"{same}/{len(hands)} = {same / max(len(hands), 1):.0%} of the frames with a hand")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
