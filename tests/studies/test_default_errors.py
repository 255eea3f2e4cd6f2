"""The default-site error study (docs/traffic.md): on constant-speed traffic the station's speed
and spacing errors are what its sub-sample pulse timing leaves (20 s of site time)."""
from __future__ import annotations

import pytest

from protocols.errors import UserInputError
from sim_hw.studies.default_errors import errors, main


def test_default_site_errors_are_small_and_counted():
    res = errors("configs/sites/default.toml", 20.0, 1)
    assert res["truth"] >= 5 and res["matched"] == res["truth"]
    assert res["speed_error_pct"]["n"] == res["matched"]
    assert res["speed_error_pct"]["p95"] < 0.1          # %, against ~1 % in the field
    assert res["spacing_error_m"]["p95"] < 0.01         # m, against ~0.1 m in the field
    assert res["spacing_error_m"]["n"] > res["matched"]  # trucks give several spacings each


def test_bad_duration_is_named():
    with pytest.raises(UserInputError, match="--duration"):
        main(["--duration", "-5"])
