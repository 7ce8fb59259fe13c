"""The benchmarks' shared helpers: the rates' confidence intervals."""

import importlib.util
import math
from pathlib import Path

import pytest

TABLES = Path(__file__).resolve().parents[1] / "benchmarks" / "tables.py"
spec = importlib.util.spec_from_file_location("tables", TABLES)
tables = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tables)


@pytest.mark.parametrize("k, n, low, high", [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605),
                                             (0, 20, 0.0, 0.1611), (29, 29, 0.8830, 1.0)])
def test_wilson_interval_matches_newcombes_worked_examples(k, n, low, high):
    # Newcombe (1998), Stat. Med. 17:857, table I, method 3 (the score interval without continuity correction)
    lo, hi = tables.wilson(k, n)
    assert lo == pytest.approx(low, abs=6e-5) and hi == pytest.approx(high, abs=6e-5)


def test_a_rate_says_what_its_count_cannot_settle():
    # one miss in 27 photos cannot tell 96 % from 98 %: the interval reaches past both, and widens as n shrinks
    text = tables.rate(26, 27)
    assert text.startswith("96.3 % [")
    lo, hi = tables.wilson(26, 27)
    assert lo < 0.96 < 0.98 < hi
    assert tables.wilson(260, 270)[1] - tables.wilson(260, 270)[0] < hi - lo
    assert tables.rate(0, 0) == "-" and all(math.isnan(v) for v in tables.wilson(0, 0))
