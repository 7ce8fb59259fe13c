"""``fluidhand tradeoff``: the speed/accuracy sweep as a user runs it (two bundled photos, a tiny sweep)."""

import csv
import statistics
from pathlib import Path

import cv2
import pytest
from test_cli import fluidhand  # the CLI in a subprocess, as a user runs it

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "hands"
COLUMNS = ["setting", "image", "status", "wall_s", "iou", "rerecognised", "hausdorff95", "steps", "particles", "error"]
BUDGETS = (60, 120, 200)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("tradeoff") / "res"
    r = fluidhand("tradeoff", DATA, "--out", out, "--limit", "2", "--preset", "fast",
                  "--particles", ",".join(map(str, BUDGETS)), "--steps", "15", "--quiet")
    assert r.returncode == 0, r.stderr
    with (out / "tradeoff.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    return out, r, rows


def _settings(rows):
    """Per setting, recomputed from the CSV alone: (median s/image, mean IoU, the rest of the table's cells)."""
    out = {}
    for name in dict.fromkeys(r["setting"] for r in rows):
        mine = [r for r in rows if r["setting"] == name]
        ok = [r for r in mine if r["status"] == "ok"]
        t = statistics.median(float(r["wall_s"]) for r in mine if r["status"] != "failed")
        iou = sum(float(r["iou"]) for r in ok) / len(ok)
        cells = [name, str(len(mine)), f"{t:.3f}", f"{iou:.4f}",
                 f"{sum(int(r['rerecognised']) for r in ok) / len(ok):.2f}",
                 f"{sum(float(r['hausdorff95']) for r in ok) / len(ok):.4f}",
                 f"{statistics.median(int(r['steps']) for r in ok):g}",
                 str(sum(r["status"] == "diverged" for r in mine)), str(sum(r["status"] == "failed" for r in mine))]
        out[name] = (t, iou, cells)
    return out


def _table(md: str) -> dict:
    lines = [line for line in md.splitlines() if line.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header[0] == "setting" and header[-1] == "on the front"
    return {cells[0]: cells for cells in ([c.strip() for c in line.strip("|").split("|")] for line in lines[1:])}


def test_the_three_files_are_written(swept):
    out, r, _ = swept
    for name in ("tradeoff.csv", "pareto.png", "tradeoff.md"):
        assert (out / name).stat().st_size > 0, name
    png = cv2.imread(str(out / "pareto.png"))
    assert png is not None and png.shape == (560, 900, 3) and (png < 250).any()  # something is drawn
    assert not list(out.glob(".*.tmp"))  # written atomically, nothing left behind
    assert "results in" in r.stdout and "| setting |" in r.stdout


def test_one_csv_row_per_image_and_setting(swept):
    _, _, rows = swept
    assert rows and list(rows[0]) == COLUMNS
    images = sorted({r["image"] for r in rows})
    settings = [f"fast n{n}" for n in BUDGETS]
    assert len(images) == 2 and all((DATA / i).is_file() for i in images)
    assert sorted((r["image"], r["setting"]) for r in rows) == sorted((i, s) for i in images for s in settings)
    for r in rows:
        assert r["status"] == "ok", r
        assert 0.0 < float(r["iou"]) <= 1.0 and float(r["wall_s"]) > 0 and int(r["steps"]) == 15
    for n in BUDGETS:  # the lattice holds about the budget
        got = [int(r["particles"]) for r in rows if r["setting"] == f"fast n{n}"]
        assert all(abs(g - n) <= 0.1 * n + 2 for g in got), (n, got)


def test_the_front_is_really_non_dominated(swept):
    out, _, rows = swept
    agg = _settings(rows)
    table = _table((out / "tradeoff.md").read_text())

    def dominates(a, b):
        return a[0] <= b[0] and a[1] >= b[1] and (a[0] < b[0] or a[1] > b[1])

    front = [name for name, cells in table.items() if cells[-1] == "yes"]
    assert front, table
    for name, cells in table.items():
        beaten = [o for o in agg if o != name and dominates(agg[o], agg[name])]
        if cells[-1] == "yes":
            assert not beaten, (name, beaten, agg)
        else:
            assert cells[-1] in ("within noise", "no") and beaten, (name, cells, agg)


def test_the_markdown_table_matches_the_csv(swept):
    out, r, rows = swept
    md = (out / "tradeoff.md").read_text()
    table = _table(md)
    agg = _settings(rows)
    assert set(table) == set(agg)
    for name, (_, _, cells) in agg.items():
        assert table[name][:-1] == cells, (name, table[name], cells)
    assert md in r.stdout  # the same table on the console


@pytest.mark.parametrize("kind, message", [("missing", "not a folder"), ("file", "not a folder"),
                                           ("empty", "no images")])
def test_a_bad_folder_is_one_line(tmp_path, kind, message):
    folder = tmp_path / "in"
    if kind == "file":
        folder.write_text("not a folder")
    elif kind == "empty":
        folder.mkdir()
        (folder / "notes.txt").write_text("no pictures here")
    r = fluidhand("tradeoff", folder, "--out", tmp_path / "res", "--quiet")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("fluidhand: error: ") and message in lines[0], lines
    assert not (tmp_path / "res").exists()
