"""The detector's held-out table: printed by ``train_detector.py``, read back from its logs, spread over seeds.

Usage (no torch needed)::

    python training/detector_table.py LOG [LOG ...]

Each ``LOG`` is what one ``train_detector.py`` run printed (``... > LOG 2>&1``). The script prints one
markdown row per line of the held-out table (centre in a true box, box IoU, per count and session, the
changed photos, the 'no hand' thresholds), a column per log, then their mean, standard deviation and
range: how far the table moves from one training to the next (seeds, environments). The detector's
model card quotes it for four seeds.

:func:`table_lines` writes the table, :func:`read_table` reads it back, :func:`spread` sets logs side by
side. A log without the table gets a one-line error and exit status 2.
"""

from __future__ import annotations

import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

#: The 'no hand' thresholds the table lists.
THRESHOLDS = (0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5)


def table_lines(rows: list[tuple[str, int, bool, float, float]], empty_scores, variants: dict[str, list[bool]],
                what: dict[str, str], no_hand_below: float, armless_scores=None) -> list[str]:
    """The held-out table's lines.

    Parameters
    ----------
    rows : list of (session, count, centre inside, IoU, peak)
        One per held-out photo; ``count`` -1 for a photo of two hands.
    empty_scores : array_like
        The peak on each photo with its hands painted out.
    variants : dict
        Per changed photo (key), whether its centre lay in a true box with a peak of ``no_hand_below``.
    what : dict
        The words for each key of ``variants`` ("a quarter turn clockwise").
    no_hand_below : float
        The detector's 'no hand' threshold (:data:`pipeline.vision.detector.NO_HAND_BELOW`).
    armless_scores : array_like, optional
        The peak on each photo with its hands and their forearms painted out
        (:func:`detector_data.arm_boxes`): a fourth column of the threshold table.

    Examples
    --------
    >>> lines = table_lines([("55", 1, True, 0.8, 0.9), ("55", 0, False, 0.2, 0.3)], [0.1, 0.6],
    ...                     {"turned": [True, False]}, {"turned": "a quarter turn clockwise"}, 0.4)
    >>> lines[1]
    '  centre inside a true box    50.0 %'
    >>> read_table("\\n".join(lines))["a quarter turn clockwise"]
    50.0
    """
    inside = np.array([x[2] for x in rows])
    iou = np.array([x[3] for x in rows])
    score = np.array([x[4] for x in rows])
    empty = np.asarray(empty_scores, float)
    out = [f"\nheld-out sessions: {len(rows)} photos",
           f"  centre inside a true box  {100 * inside.mean():6.1f} %",
           f"  box IoU mean {iou.mean():.3f}, >= 0.5 on {100 * (iou >= 0.5).mean():.1f} %"]
    groups = defaultdict(list)
    for s, c, ins, io, _ in rows:
        groups[f"session {s}"].append((ins, io))
        groups[f"count {c}" if c >= 0 else "two hands"].append((ins, io))
    out.append("  | group | photos | centre in box | mean IoU |\n  |---|---|---|---|")
    for g in sorted(groups):
        v = np.array(groups[g], float)
        out.append(f"  | {g} | {len(v)} | {100 * v[:, 0].mean():.1f} % | {v[:, 1].mean():.3f} |")
    for kind, words in what.items():
        out.append(f"  the photo {words}: centre in box and peak >= {no_hand_below}: "
                   f"{100 * np.mean(variants[kind]):.1f} %")
    armless = None if armless_scores is None else np.asarray(armless_scores, float)
    out.append("  'no hand' threshold on the peak: | t | false 'no hand' on hand photos "
               "| 'no hand' on painted-out rooms |" + ("" if armless is None else " ... arms painted out too |"))
    for t in THRESHOLDS:
        out.append(f"    | {t:.2f} | {100 * (score < t).mean():.1f} % | {100 * (empty < t).mean():.1f} % |"
                   + ("" if armless is None else f" {100 * (armless < t).mean():.1f} % |"))
    return out


def read_table(text: str) -> dict[str, float]:
    """The held-out table in a log's ``text`` (the last one, if it holds several), row name -> value.

    Raises ``ValueError`` when ``text`` holds no table.
    """
    at = text.rfind("held-out sessions:")
    if at < 0:
        raise ValueError("no held-out table (a line 'held-out sessions: N photos')")
    text = text[at:]
    out: dict[str, float] = {}
    m = re.search(r"centre inside a true box\s+([\d.]+) %", text)
    b = re.search(r"box IoU mean ([\d.]+), >= 0\.5 on ([\d.]+) %", text)
    if m is None or b is None:
        raise ValueError("the held-out table is cut short")
    out["centre inside a true box, %"] = float(m.group(1))
    out["mean box IoU"], out["box IoU >= 0.5, %"] = float(b.group(1)), float(b.group(2))
    for g in re.finditer(r"\| (count \d+|session [^|]+?|two hands) \| \d+ \| ([\d.]+) % \| ([\d.]+) \|", text):
        out[f"{g.group(1)}: centre in box, %"], out[f"{g.group(1)}: mean IoU"] = float(g.group(2)), float(g.group(3))
    for g in re.finditer(r"the photo (.+?): centre in box and peak >= [\d.]+: ([\d.]+) %", text):
        out[g.group(1)] = float(g.group(2))
    for g in re.finditer(r"\| (\d\.\d\d) \| ([\d.]+) % \| ([\d.]+) % \|(?: ([\d.]+) % \|)?", text):
        out[f"false 'no hand' at {g.group(1)}, %"] = float(g.group(2))
        out[f"'no hand' on rooms at {g.group(1)}, %"] = float(g.group(3))
        if g.group(4) is not None:
            out[f"'no hand' on rooms without arms at {g.group(1)}, %"] = float(g.group(4))
    return out


def spread(tables: list[dict[str, float]], names: list[str]) -> list[str]:
    """A markdown table: a row per line of the held-out table, a column per log, mean, sd and range.

    A row some log lacks is left blank there and summarised over the others; the sd needs two values.
    """
    lines = ["| row | " + " | ".join(_cell(n) for n in names) + " | mean | sd | range |",
             "|---" * (len(names) + 4) + "|"]
    keys = list(dict.fromkeys(k for t in tables for k in t))
    for k in keys:
        v = [t.get(k) for t in tables]
        have = [x for x in v if x is not None]
        sd = f"{statistics.stdev(have):.3g}" if len(have) > 1 else ""
        lines.append(f"| {_cell(k)} | " + " | ".join("" if x is None else f"{x:g}" for x in v)
                     + f" | {statistics.mean(have):.4g} | {sd} | {min(have):g}-{max(have):g} |")
    return lines


def _cell(name: str) -> str:
    """A file or row name as one markdown cell: no bar, no control character can end the cell or the row."""
    return "".join(" " if ord(c) < 32 or ord(c) == 127 else c for c in name).replace("|", "\\|")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or any(a.startswith("-") for a in args):
        print("usage: python training/detector_table.py LOG [LOG ...]", file=sys.stderr)
        return 2
    tables = []
    for a in args:
        try:
            tables.append(read_table(Path(a).read_text(errors="replace")))
        except (OSError, ValueError) as e:
            print(f"detector_table: error: {_cell(a)}: {getattr(e, 'strerror', None) or e}", file=sys.stderr)
            return 2
    print("\n".join(spread(tables, [Path(a).name for a in args])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
