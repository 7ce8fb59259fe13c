"""Sub-commands of the CLI beyond ``bench``: perceive, imitate, form, batch, follow, score, tradeoff.

Each handler receives the argparse namespace, calls the Python API and prints.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
from pathlib import Path

from ..errors import FluidhandError


@contextlib.contextmanager
def _one_line_refusals():
    """A ``ValueError`` the pipeline raises for a setting it refuses (e.g. too few particles), as one line."""
    try:
        yield
    except FluidhandError:
        raise
    except ValueError as e:
        raise FluidhandError(str(e).splitlines()[0] if str(e) else type(e).__name__) from None


def _table(scores: dict) -> str:
    from ..files.summary import SCORE_KEYS

    lines = []
    for k in (*SCORE_KEYS, "wall_s"):
        if k in scores:
            v = scores[k]
            lines.append(f"  {k:<22} {v:.4f}" if isinstance(v, float) else f"  {k:<22} {v}")
    return "\n".join(lines)


def _perceive(args: argparse.Namespace) -> int:
    from ..files.outputs import draw_hand
    from ..files.render import atomic_write_json, write_png
    from ..files.summary import shown
    from ..vision import load_image, perceive

    image = load_image(args.image)
    hand = perceive(image)
    info = hand.to_json()
    out = args.out if args.out is not None else Path("out") / Path(args.image).stem
    atomic_write_json(out / "hand.json", info)
    write_png(out / "overlay.png", draw_hand(image, hand))
    if args.json:
        print(json.dumps(info))
    else:
        print(shown(f"{Path(args.image).name}: {hand.preshape}, {hand.finger_count} fingers "
                    f"(confidence {hand.confidence:.2f}) -> {out}/hand.json, overlay.png"))
    return 0


def spec_of(args: argparse.Namespace):
    """The :class:`~pipeline.run.spec.RunSpec` of a command's flags (each flag is its parameter, dashed)."""
    from .spec import RunSpec

    try:
        return RunSpec.of(args.preset, particles=getattr(args, "particles", None), control=args.control,
                          seed=args.seed, steps=getattr(args, "steps", None),
                          speed_cap=getattr(args, "speed_cap", None), accel_cap=getattr(args, "accel_cap", None),
                          min_separation=getattr(args, "min_separation", None))
    except FluidhandError as e:  # the library names its parameter; the command line names the flag
        name, _, rest = str(e).partition(" ")
        if name in ("preset", "particles", "control", "seed", "steps"):
            raise FluidhandError(f"--{name} {rest}") from None
        for setting in ("speed_cap", "accel_cap", "min_separation"):
            if str(e).startswith(f"mapper setting {setting!r} "):
                flag = "--" + setting.replace("_", "-")
                raise FluidhandError(flag + str(e)[len(f"mapper setting {setting!r}"):]
                                     .replace("'speed_cap'", "--speed-cap")) from None
        raise


def _imitate(args: argparse.Namespace) -> int:
    from .imitate import imitate

    return _one_run(args, imitate, lambda r: f"{r.hand.preshape}, {r.hand.finger_count} fingers")


def _form(args: argparse.Namespace) -> int:
    from functools import partial

    from .imitate import form

    run = partial(form, obstacle=args.obstacle, start=args.start)
    return _one_run(args, run, lambda r: f"a bare shape of {int(r.hand.area)} px")


def _one_run(args: argparse.Namespace, run, what) -> int:
    """``imitate`` or ``form``: one image, one colony, the score table and the result files."""
    from ..files.outputs import check_out, sweep_stale
    from ..files.summary import shown

    spec = spec_of(args)
    out = check_out(args.out if args.out is not None else Path("out") / Path(args.image).stem)
    spec.check_memory("imitate")  # form is the same run, less perception
    sweep_stale(out.parent, only=out.name)
    with _one_line_refusals():
        result = run(args.image, spec=spec, out=out, progress=not args.quiet, trajectories=args.trajectories)
    for note in result.plan.notes:
        print(f"note: {note}")
    print(shown(f"{Path(args.image).name}: {what(result)}; {result.plan.n} particles, {result.scores['steps']} steps"))
    print(_table(result.scores))
    extra = ", trajectories.csv, trajectories.npz" if args.trajectories else ""
    print(shown(f"results in {out}/ (colony.png, imitation.gif, scores.json, colony.npz, run.json, target.png"
                f"{extra})"))
    return 0


def _score(args: argparse.Namespace) -> int:
    from ..files.render import strict_json
    from ..scoring import Colony, score

    colony = Colony.load(args.colony)
    scores = score(args.image, colony)
    print(strict_json(scores) if args.json else _table(scores))
    return 0


def _batch(args: argparse.Namespace) -> int:
    from ..files.summary import shown, table
    from .batch import batch

    out = args.out if args.out is not None else Path("out") / "batch" / Path(args.folder).resolve().name
    rows = batch(args.folder, out=out, spec=spec_of(args), workers=args.workers, scheduler=args.scheduler,
                 resume=args.resume, pattern=args.glob, progress=not args.quiet, follow_links=args.follow_links)
    print(table(rows))
    for r in rows:
        if r["status"] != "ok":
            print(shown(f"  failed: {r['file']}: {r['error']}"))
    notes = getattr(rows, "notes", [])
    for note in notes:
        print(shown(f"  note: {note}"))
    print(shown(f"results in {out}/ (summary.csv, summary.json, index.html)"))
    return 0


def _follow(args: argparse.Namespace) -> int:
    from ..files.outputs import check_out, sweep_stale
    from ..files.summary import shown
    from .follow import follow

    out = check_out(args.out if args.out is not None else Path("out") / "follow" / Path(args.source).stem)
    sweep_stale(out.parent, only=out.name)
    caps = {k: v for k, v in (("max_frames", args.max_frames), ("max_seconds", args.max_seconds),
                              ("lookahead", args.lookahead)) if v is not None}
    with _one_line_refusals():
        r = follow(args.source, spec=spec_of(args), every=args.every, fps=args.fps,
                   time_per_frame=args.time_per_frame, size_from=args.size_from,
                   move_with_hand=args.move_with_hand, rescale=args.rescale, ceiling=args.ceiling,
                   out=out, progress=not args.quiet, keep_positions=False, **caps)
    s = r.summary
    for note in s["notes"]:
        print(shown(f"note: {note}"))
    lag = "n/a" if s["median_lag"] is None else f"{s['median_lag']:g}"
    print(shown(f"{Path(args.source).name}: {s['frames']} frames ({s['held']} held), {s['particles']} "
                f"particles, {s['control']}; median IoU {s['median_iou']:.3f} (settled {s['median_iou_settled']:.3f}), "
                f"median lag {lag} frames, count followed on {100 * s['count_follow_settled']:.0f}% of settled "
                f"frames, {s['frames_per_s'] or 0:.1f} frames/s"))
    print(shown(f"results in {out}/ (follow.gif, follow.mp4, frames.csv, summary.json, run.json, colony.npz)"))
    return 0


def _tradeoff(args: argparse.Namespace) -> int:
    from ..limits import check_memory
    from .tradeoff import configs, particle_ladder, tradeoff

    settings = particle_ladder(args.preset, args.particles) if args.particles else configs(args.sweep)
    check_memory(max(s.settings.particles for s in settings), "imitate")
    with _one_line_refusals():
        r = tradeoff(args.folder, out=args.out, limit=args.limit, settings=settings, steps=args.steps,
                     seed=args.seed, progress=not args.quiet)
    print(r.markdown, end="")
    print(f"results in {r.out}/ (tradeoff.csv, pareto.png, tradeoff.md)")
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


class LazyChoices:
    """argparse ``choices`` read from their one home only when argparse needs them.

    argparse asks for them when a value is given (to check it) or to print help
    and errors, never for a default; so a run without the option imports nothing
    at parse time (the homes import OpenCV or numba). Give the option a
    ``metavar`` (see :func:`choice_option`): argparse formats a metavar from the
    choices when the option is added.

    >>> c = LazyChoices(lambda: ("a", "b"))
    >>> "a" in c, "z" in c, list(c)
    (True, False, ['a', 'b'])
    """

    def __init__(self, load):
        self._load = load

    def __contains__(self, value) -> bool:
        return value in self._load()

    def __iter__(self):
        return iter(self._load())


def _preset_names() -> tuple[str, ...]:
    from .presets import PRESETS

    return tuple(PRESETS)


def _control_names() -> tuple[str, ...]:
    from ..mapper import CONTROLS

    return CONTROLS


def _sweep_names() -> tuple[str, ...]:
    from .tradeoff import SWEEPS

    return SWEEPS


def _kernel_names() -> tuple[str, ...]:
    from ..sph.kernels import KERNELS

    return KERNELS


PRESET_NAMES = LazyChoices(_preset_names)  # pipeline.run.presets.PRESETS
CONTROL_NAMES = LazyChoices(_control_names)  # pipeline.mapper.control.CONTROLLERS
KERNEL_NAMES = LazyChoices(_kernel_names)  # pipeline.sph.kernels.KERNELS
SWEEP_NAMES = LazyChoices(_sweep_names)  # pipeline.run.tradeoff.SWEEPS


def choice_option(p: argparse.ArgumentParser, flag: str, choices: LazyChoices, help: str, **kw) -> None:
    """An option whose values are ``choices`` (listed in its help when the help is printed)."""
    p.add_argument(flag, choices=choices, metavar=flag.lstrip("-").upper(), help=f"{help}: %(choices)s", **kw)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1, with a one-line error otherwise."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def count_list(text: str) -> tuple[int, ...]:
    """argparse type: comma-separated integers >= 1 (``400,1000,2000``), each once, in the order given."""
    try:
        values = tuple(dict.fromkeys(positive_int(t.strip()) for t in text.split(",") if t.strip()))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}")
    return values


def point_xy(text: str) -> tuple[float, float]:
    """``X,Y``: two finite numbers (pixels)."""
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y (two numbers), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected two finite numbers, got {text!r}")
    return x, y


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
    choice_option(p, "--preset", PRESET_NAMES, "speed/accuracy preset (default balanced)", default="balanced")
    p.add_argument("--seed", type=seed_int, default=0, help=seed_help)
    choice_option(p, "--control", CONTROL_NAMES, "how the colony is steered (default: the preset's choice)",
                  default=None)
    p.add_argument("--speed-cap", type=positive_float, default=None, dest="speed_cap",
                   help="a robot's top speed, spacings per time unit: no particle moves faster at any step")
    p.add_argument("--accel-cap", type=positive_float, default=None, dest="accel_cap",
                   help="a robot's top acceleration, spacings per time unit squared")
    p.add_argument("--min-separation", type=positive_float, default=None, dest="min_separation", metavar="S",
                   help="a robot's least distance to any other, spacings (at most 1; needs --speed-cap): a "
                        "repulsive core keeps every pair this far apart at every step, from a lattice start")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


TRAJECTORIES_HELP = "also write every particle's path, every step (trajectories.csv, trajectories.npz; pixels)"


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
    m.add_argument("--trajectories", action="store_true", help=TRAJECTORIES_HELP)
    m.set_defaults(func=_imitate)

    s = sub.add_parser("form", help="make a fluid colony form any binary shape in an image (perception skipped)")
    s.add_argument("image", type=str, help="a picture of one shape: dark on light or light on dark")
    _run_options(s, "output folder (default out/<image stem>/)", "seed of the random start")
    s.add_argument("--particles", type=positive_int, default=None, help="particle budget (default: the preset's)")
    s.add_argument("--steps", type=positive_int, default=None, help="stop after this many steps")
    s.add_argument("--trajectories", action="store_true", help=TRAJECTORIES_HELP)
    s.add_argument("--obstacle", type=str, default=None,
                   help="a picture of the shape's size: a region the colony flows round and never enters")
    s.add_argument("--start", type=point_xy, default=None, metavar="X,Y",
                   help="where the colony starts, in pixels (default: the shape's deepest point)")
    s.set_defaults(func=_form)

    b = sub.add_parser("batch", help="imitate every image in a folder tree (resumable)")
    b.add_argument("folder", type=str)
    _run_options(b, "output folder (default out/batch/<folder name>/)",
                 "base seed (each image's derives from its path)")
    b.add_argument("--particles", type=positive_int, default=None, help="particle budget (default: the preset's)")
    b.add_argument("--steps", type=positive_int, default=None, help="stop each run after this many steps")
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
    f.add_argument("--time-per-frame", type=positive_float, default=None,
                   help="simulated time the colony gets per frame (default 4 for the field controller, 3 for targets)")
    f.add_argument("--particles", type=positive_int, default=None, help="particle budget (default: the preset's)")
    f.add_argument("--size-from", choices=("median", "first", "largest"), default="median",
                   help="the hand that fixes the budget and world unit (default: the one of median area)")
    f.add_argument("--move-with-hand", action=argparse.BooleanOptionalAction, default=True,
                   help="move the colony with the palm between frames (default), or let the fluid flow there")
    f.add_argument("--rescale", action=argparse.BooleanOptionalAction, default=True,
                   help="show the colony every hand at the budget hand's area, palm on palm (default), or as filmed")
    f.add_argument("--ceiling", action=argparse.BooleanOptionalAction, default=True,
                   help="also score the ideal placement per frame (default on)")
    f.add_argument("--max-frames", type=positive_int, default=None,
                   help="stop after this many followed frames (default 20000; a note says so)")
    f.add_argument("--max-seconds", type=positive_float, default=None,
                   help="stop after this many seconds of input (default 3600; a note says so)")
    f.add_argument("--lookahead", type=positive_int, default=None,
                   help="frames perceived before the first is simulated, the budget hand chosen among them "
                        "(default 24; 1: the first frame's result comes soonest)")
    f.set_defaults(func=_follow)

    t = sub.add_parser("tradeoff", help="the speed/accuracy trade on your images: tradeoff.csv, pareto.png, "
                                        "tradeoff.md")
    t.add_argument("folder", type=str)
    t.add_argument("--out", type=Path, default=None, help="output folder (default out/tradeoff/<folder name>/)")
    t.add_argument("--limit", type=positive_int, default=20, help="images used, evenly spaced (default 20)")
    choice_option(t, "--sweep", SWEEP_NAMES, "the settings swept (default presets)", default="presets")
    t.add_argument("--particles", type=count_list, default=None,
                   help="sweep only these particle budgets (comma-separated) at --preset")
    choice_option(t, "--preset", PRESET_NAMES, "the preset --particles varies (default balanced)", default="balanced")
    t.add_argument("--steps", type=positive_int, default=None,
                   help="stop each run after this many steps (a quick look: not the full schedule's times)")
    t.add_argument("--seed", type=seed_int, default=0, help="seed of every run's random start")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=_tradeoff)

    s = sub.add_parser("score", help="score a saved colony.npz against an image or mask")
    s.add_argument("image", type=str)
    s.add_argument("colony", type=str)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_score)
