"""Shared plumbing of the paper-experiment demos: arguments, frames, outputs."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from pipeline.render import draw_colony, speed_colors, write_gif, write_png  # noqa: E402


def parse(description: str) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", type=Path, default=Path("out/demos"), help="output folder (default out/demos)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--particles", type=int, default=600)
    return ap.parse_args()


class Recorder:
    """Collect frames of a run in a window that follows the colony."""

    def __init__(self, half_width: float = 40.0, every: int = 10):
        self.frames: list[np.ndarray] = []
        self.half = half_width
        self.every = every

    def window(self, sim) -> tuple[float, float, float, float]:
        c = sim.state.centroid()
        return (c[0] - self.half, c[0] + self.half, c[1] - 0.75 * self.half, c[1] + 0.75 * self.half)

    def frame(self, sim, marks=()) -> np.ndarray:
        s = sim.state
        return draw_colony(s.positions, self.window(sim), size=(480, 360), radius=0.5,
                           colors=speed_colors(s.u, s.v), marks=marks)

    def __call__(self, sim, marks=()) -> None:
        if sim.steps % self.every == 0:
            self.frames.append(self.frame(sim, marks))


def finish(args: argparse.Namespace, name: str, rec: Recorder, outcome: dict) -> None:
    out = args.out
    write_png(out / f"{name}.png", rec.frames[-1])
    write_gif(out / f"{name}.gif", rec.frames[:: max(1, len(rec.frames) // 80)])
    outcome = {"demo": name, **outcome, "png": str(out / f"{name}.png"), "gif": str(out / f"{name}.gif")}
    print(json.dumps(outcome))
