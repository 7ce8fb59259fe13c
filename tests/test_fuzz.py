"""Property-based tests (hypothesis): hostile bytes, headers and arrays into ``load_image``, the ``.npz``
reader and ``score``. The property: a :class:`~pipeline.errors.FluidhandError` or a valid result, never
another exception."""

import io
import os
import tempfile
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

from pipeline.errors import FluidhandError  # noqa: E402
from pipeline.scoring import Colony, score  # noqa: E402
from pipeline.vision import load_image, perceive  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
HEADERS = [b"", b"\x89PNG\r\n\x1a\n", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", b"\xff\xd8\xff\xe0", b"\xff\xd8\xff\xe1",
           b"GIF89a", b"GIF87a", b"BM", b"II*\x00", b"MM\x00*", b"RIFF\x00\x00\x00\x00WEBPVP8 ", b"PK\x03\x04",
           b"\x93NUMPY\x01\x00"]


def _file(data: bytes, suffix: str) -> str:
    fd, path = tempfile.mkstemp(suffix=suffix)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    return path


@FUZZ
@given(header=st.sampled_from(HEADERS), body=st.binary(max_size=4096),
       suffix=st.sampled_from([".png", ".jpg", ".gif", ".bmp", ".tif", ".webp", ""]))
def test_load_image_gives_an_image_or_a_fluidhand_error(header, body, suffix):
    path = _file(header + body, suffix)
    try:
        img = load_image(path)
    except FluidhandError as e:
        assert str(e) and "\n" not in str(e)
    else:
        assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and min(img.shape[:2]) >= 16
    finally:
        os.unlink(path)


@FUZZ
@given(st.sampled_from([p for p in (ROOT / "data" / "hands").iterdir() if p.suffix in (".jpg", ".png")]),
       st.integers(0, 10_000), st.binary(min_size=1, max_size=64))
def test_load_image_of_a_damaged_real_photo(photo, at, junk):
    data = bytearray(photo.read_bytes())
    at %= len(data)
    data[at:at + len(junk)] = junk
    path = _file(bytes(data), photo.suffix)
    try:
        img = load_image(path)
        assert img.dtype == np.uint8 and img.shape[2] == 3
    except FluidhandError:
        pass
    finally:
        os.unlink(path)


dtypes = st.sampled_from(["float64", "float32", "int32", "int64", "uint8", "bool", "float16", "complex128", "U3",
                          "S2"])
arrays = dtypes.flatmap(lambda dt: hnp.arrays(dt, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6)))
KEYS = ["positions", "velocities", "densities", "masses", "h", "dx", "kernel", "frames_t", "other"]


@FUZZ
@given(st.dictionaries(st.sampled_from(KEYS), arrays, max_size=len(KEYS)), st.booleans())
def test_the_npz_reader_gives_a_colony_or_a_fluidhand_error(members, compressed):
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **members)
    path = _file(buf.getvalue(), ".npz")
    try:
        c = Colony.load(path)
    except FluidhandError as e:
        assert str(e) and "\n" not in str(e)
    else:
        assert c.n >= 1 and np.isfinite(c.positions).all() and c.h > 0 and c.dx > 0
    finally:
        os.unlink(path)


@FUZZ
@given(st.binary(max_size=2048), st.booleans())
def test_the_npz_reader_survives_random_zip_bytes(body, as_zip):
    if as_zip:
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            z.writestr("positions.npy", b"\x93NUMPY\x01\x00" + body)
            z.writestr("h.npy", body[:40])
        data = buf.getvalue()
    else:
        data = b"PK\x03\x04" + body
    path = _file(data, ".npz")
    try:
        Colony.load(path)
    except FluidhandError:
        pass
    finally:
        os.unlink(path)


@lru_cache(maxsize=1)
def _hand():
    return perceive(ROOT / "data" / "hands" / "asl_2_v.jpg")


finite = st.floats(-1e6, 1e6, allow_nan=False)
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)


@FUZZ
@given(n=st.integers(0, 40), pos=st.one_of(finite, anything), vel=anything, rho=anything, m=anything,
       h=anything, dx=anything, kernel=st.sampled_from(["gaussian", "cubic_spline", "wendland_c2", "quintic", ""]),
       spread=st.floats(0, 200), seed=st.integers(0, 2**16))
def test_score_gives_scores_or_a_fluidhand_error(n, pos, vel, rho, m, h, dx, kernel, spread, seed):
    rng = np.random.default_rng(seed)
    positions = pos + spread * rng.random((n, 2))
    colony = Colony(positions, np.full((n, 2), vel), np.full(n, rho), np.full(n, m), h, dx, kernel)
    try:
        s = score(_hand(), colony, ceiling=False)
    except FluidhandError as e:
        assert str(e) and "\n" not in str(e)
    else:
        assert 0.0 <= s["iou"] <= 1.0 and s["particles"] == n >= 1
