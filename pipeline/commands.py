"""Sub-commands of the CLI beyond ``bench``: perceive, imitate, batch, follow, score.

Each handler receives the argparse namespace, calls the Python API and prints.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .errors import FluidhandError

SCORE_ROWS = ("iou", "iou_ceiling", "coverage", "precision", "chamfer", "hausdorff95", "hu_distance", "uniformity",
              "finger_count_target", "finger_count_colony", "preshape_target", "preshape_colony", "particles",
              "steps", "wall_s")


def _table(scores: dict) -> str:
    lines = []
    for k in SCORE_ROWS:
        if k in scores:
            v = scores[k]
            lines.append(f"  {k:<20} {v:.4f}" if isinstance(v, float) else f"  {k:<20} {v}")
    return "\n".join(lines)


def _perceive(args: argparse.Namespace) -> int:
    from .outputs import draw_hand
    from .render import atomic_write_json, write_png
    from .vision import load_image, perceive

    image = load_image(args.image)
    hand = perceive(image)
    info = hand.to_json()
    out = args.out if args.out is not None else Path("out") / Path(args.image).stem
    atomic_write_json(out / "hand.json", info)
    write_png(out / "overlay.png", draw_hand(image, hand))
    if args.json:
        print(json.dumps(info))
    else:
        print(f"{Path(args.image).name}: {hand.preshape}, {hand.finger_count} fingers "
              f"(confidence {hand.confidence:.2f}) -> {out}/hand.json, overlay.png")
    return 0


def _control_kwargs(control: str | None) -> dict:
    """``{'control': control}`` when asked for and :func:`~pipeline.imitation.imitate` takes it."""
    if control is None:
        return {}
    import inspect

    from .imitation import imitate

    if "control" not in inspect.signature(imitate).parameters:
        raise FluidhandError(f"--control {control}: this version of the pipeline has no control choice")
    return {"control": control}


def _imitate(args: argparse.Namespace) -> int:
    from .imitation import imitate
    from .limits import check_memory
    from .outputs import check_out, sweep_stale

    out = check_out(args.out if args.out is not None else Path("out") / Path(args.image).stem)
    if args.particles is not None:
        check_memory(args.particles, "imitate")
    sweep_stale(out.parent, only=out.name)
    try:
        result = imitate(args.image, preset=args.preset, seed=args.seed, particles=args.particles,
                         steps=args.steps, out=out, progress=not args.quiet, **_control_kwargs(args.control))
    except FluidhandError:
        raise
    except ValueError as e:  # a setting the mapper refuses (e.g. too few particles)
        raise FluidhandError(str(e).splitlines()[0] if str(e) else type(e).__name__) from None
    for note in result.plan.notes:
        print(f"note: {note}")
    print(f"{Path(args.image).name}: {result.hand.preshape}, {result.hand.finger_count} fingers; "
          f"{result.plan.n} particles, {result.scores['steps']} steps")
    print(_table(result.scores))
    print(f"results in {out}/ (colony.png, imitation.gif, scores.json, colony.npz, run.json, target.png)")
    return 0


def _score(args: argparse.Namespace) -> int:
    from .render import strict_json
    from .scoring import Colony, score

    colony = Colony.load(args.colony)
    scores = score(args.image, colony)
    print(strict_json(scores) if args.json else _table(scores))
    return 0


def _batch(args: argparse.Namespace) -> int:
    from .batch import batch
    from .summary import table

    out = args.out if args.out is not None else Path("out") / "batch" / Path(args.folder).resolve().name
    _control_kwargs(args.control)  # refused up front where the pipeline has no control choice
    rows = batch(args.folder, out=out, preset=args.preset, workers=args.workers, scheduler=args.scheduler,
                 resume=args.resume, pattern=args.glob, seed=args.seed, progress=not args.quiet,
                 control=args.control, follow_links=args.follow_links)
    print(table(rows))
    for r in rows:
        if r["status"] != "ok":
            print(f"  failed: {r['file']}: {r['error']}")
    notes = getattr(rows, "notes", [])
    for note in notes:
        print(f"  note: {note}")
    print(f"results in {out}/ (summary.csv, summary.json, index.html)")
    return 0


def _follow(args: argparse.Namespace) -> int:
    from .outputs import check_out, sweep_stale
    from .sequence import follow

    out = check_out(args.out if args.out is not None else Path("out") / "follow" / Path(args.source).stem)
    sweep_stale(out.parent, only=out.name)
    try:
        r = follow(args.source, preset=args.preset, control=args.control, every=args.every, fps=args.fps,
                   time_per_frame=args.time_per_frame, particles=args.particles, size_from=args.size_from,
                   move_with_hand=args.move_with_hand, seed=args.seed, ceiling=args.ceiling, out=out,
                   progress=not args.quiet)
    except FluidhandError:
        raise
    except ValueError as e:  # a setting the mapper refuses
        raise FluidhandError(str(e).splitlines()[0] if str(e) else type(e).__name__) from None
    s = r.summary
    for note in s["notes"]:
        print(f"note: {note}")
    lag = "n/a" if s["median_lag"] is None else f"{s['median_lag']:g}"
    print(f"{Path(args.source).name}: {s['frames']} frames ({s['held']} held), {s['particles']} particles, "
          f"{s['control']}; median IoU {s['median_iou']:.3f} (settled {s['median_iou_settled']:.3f}), "
          f"median lag {lag} frames, count followed on {100 * s['count_follow_settled']:.0f}% of settled frames, "
          f"{s['frames_per_s'] or 0:.1f} frames/s")
    print(f"results in {out}/ (follow.gif, follow.mp4, frames.csv, summary.json, run.json, colony.npz)")
    return 0


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return v


PRESET_NAMES = ("fast", "balanced", "accurate")  # pipeline.presets.PRESETS, without importing OpenCV here


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1, with a one-line error otherwise."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def seed_int(text: str) -> int:
    """argparse type: a seed, 0 <= seed < 2**32."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if not 0 <= v < 2**32:
        raise argparse.ArgumentTypeError(f"expected a seed from 0 to {2**32 - 1}, got {v}")
    return v


def _run_options(p: argparse.ArgumentParser, out_help: str, seed_help: str) -> None:
    """Options shared by ``imitate`` and ``batch``."""
    p.add_argument("--out", type=Path, default=None, help=out_help)
    p.add_argument("--preset", choices=PRESET_NAMES, default="balanced")
    p.add_argument("--seed", type=seed_int, default=0, help=seed_help)
    p.add_argument("--control", choices=("field", "targets"), default=None,
                   help="how the colony is steered (default: the preset's choice)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the stage commands to the ``fluidhand`` parser."""
    p = sub.add_parser("perceive", help="find the hand in an image: hand.json and overlay.png")
    p.add_argument("image", type=str)
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/<image stem>/)")
    p.add_argument("--json", action="store_true", help="also print hand.json to stdout")
    p.set_defaults(func=_perceive)

    m = sub.add_parser("imitate", help="make a fluid colony imitate the hand in an image")
    m.add_argument("image", type=str)
    _run_options(m, "output folder (default out/<image stem>/)", "seed of the random start")
    m.add_argument("--particles", type=positive_int, default=None, help="particle budget (default: the preset's)")
    m.add_argument("--steps", type=positive_int, default=None, help="stop after this many steps")
    m.set_defaults(func=_imitate)

    b = sub.add_parser("batch", help="imitate every image in a folder tree (resumable)")
    b.add_argument("folder", type=str)
    _run_options(b, "output folder (default out/batch/<folder name>/)",
                 "base seed (each image's derives from its path)")
    b.add_argument("--workers", type=positive_int, default=None, help="local worker processes (default: cores)")
    b.add_argument("--scheduler", default=None, help="tcp://HOST:PORT of a running Dask scheduler")
    b.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="skip images already done (default) or redo all")
    b.add_argument("--glob", default="*", help="only file names matching this pattern")
    b.add_argument("--follow-links", action=argparse.BooleanOptionalAction, default=True,
                   help="follow symbolic links (default; links leaving FOLDER are counted in the summary)")
    b.set_defaults(func=_batch)

    f = sub.add_parser("follow", help="one colony follows a moving hand: a video, an animated GIF or a frame folder")
    f.add_argument("source", type=str)
    _run_options(f, "output folder (default out/follow/<source name>/)", "seed of the random start")
    f.add_argument("--every", type=positive_int, default=1, help="take every K-th frame (default 1)")
    f.add_argument("--fps", type=positive_float, default=None,
                   help="input frames per second (default: the video's or GIF's own, 10 for a folder)")
    f.add_argument("--time-per-frame", type=positive_float, default=2.0,
                   help="simulated time the colony gets per frame (default 2.0)")
    f.add_argument("--particles", type=positive_int, default=None, help="particle budget (default: the preset's)")
    f.add_argument("--size-from", choices=("median", "first", "largest"), default="median",
                   help="the hand that fixes the budget and world unit (default: the one of median area)")
    f.add_argument("--move-with-hand", action=argparse.BooleanOptionalAction, default=True,
                   help="move the colony with the palm between frames (default), or let the fluid flow there")
    f.add_argument("--ceiling", action=argparse.BooleanOptionalAction, default=True,
                   help="also score the ideal placement per frame (default on)")
    f.set_defaults(func=_follow)

    s = sub.add_parser("score", help="score a saved colony.npz against an image or mask")
    s.add_argument("image", type=str)
    s.add_argument("colony", type=str)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_score)
