"""The six shared hand datasets as one list of labelled photos, each with its dataset and group.

``items(root)`` reads ``root/<dataset>/labels.csv`` for every dataset present and
gives one :class:`Item` per photo: its finger count (``None``: not labelled for a
count; ``-1``: no hand in view), gesture, hand boxes, mask file and group (the
capture session, person or set that must never be split). The groups are the
datasets' own: ``session`` (hands-indoor), ``group`` (the others; hands-scenes'
photos are one group each), the digit folder for sign-language-digits (its
photos carry no person), the HDF5 array for the silhouettes.

Caveats the datasets' SOURCE.md files state are applied here: finger-counting's
``pasted`` photos are Set1's hands and its ``background`` photos its offices, so
the three are one group.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "hands"
#: The datasets, in the order tables print them.
DATASETS = ("sign-language-digits", "hands-indoor", "finger-counting", "gestures-lab", "hands-scenes",
            "binary-silhouettes")


@dataclass
class Item:
    """One labelled photo of a shared dataset."""

    dataset: str
    path: Path
    group: str
    count: int | None  # 0-5; -1: no hand in view; None: not labelled for a count
    gesture: str = ""
    boxes: list = field(default_factory=list)  # (x0, y0, x1, y1) per labelled hand
    mask: Path | None = None
    hands: int = 1

    @property
    def key(self) -> str:
        """A name unique across the datasets."""
        return f"{self.dataset}/{self.path.relative_to(self.path.parents[1]).as_posix()}"


def _group(dataset: str, r: dict) -> str:
    if dataset == "hands-indoor":
        return r.get("session", "")
    if dataset == "sign-language-digits":
        return r["file"].split("/")[1]
    if dataset == "binary-silhouettes":
        return r.get("hdf5_array", "")
    g = r.get("group", "")
    if dataset == "finger-counting" and g in ("pasted", "background"):
        return "Set1"
    return g


def _count(dataset: str, r: dict) -> int | None:
    fc = (r.get("finger_count") or "").strip()
    gesture = (r.get("gesture") or "").strip()
    if fc == "none" or gesture == "no_hand" or (r.get("hands_in_image") or "").strip() == "0":
        return -1
    if dataset == "gestures-lab" and gesture == "no_class":
        return None
    return int(fc) if fc else None


def items(root: Path = SHARED, datasets: tuple[str, ...] = DATASETS) -> list[Item]:
    """Every photo of every dataset under ``root`` that has a ``labels.csv``."""
    out: list[Item] = []
    for name in datasets:
        labels = root / name / "labels.csv"
        if not labels.exists():
            continue
        by_file: dict[str, Item] = {}
        for r in csv.DictReader(labels.open(encoding="utf-8")):
            it = by_file.get(r["file"])
            if it is None:
                mask = (r.get("mask") or "").strip()
                it = by_file[r["file"]] = Item(name, root / name / r["file"], _group(name, r), _count(name, r),
                                                (r.get("gesture") or r.get("label") or "").strip(),
                                                mask=root / name / mask if mask else None, hands=0)
            it.hands += 1
            if all((r.get(k) or "").strip() for k in ("xmin", "ymin", "xmax", "ymax")):
                it.boxes.append([float(r[k]) for k in ("xmin", "ymin", "xmax", "ymax")])
        for it in by_file.values():
            if it.hands > 1 and it.count is not None and it.count >= 0:
                it.count = None  # a count is scored on one-hand photos only
            out.append(it)
    return out
