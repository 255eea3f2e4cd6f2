"""The shipped classification schemes against a fleet with trailers and combinations, and the
scheme file format's validation (a user's own scheme by path)."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest
from classify_fleet import FLEET, sample

from protocols.errors import ConfigError
from protocols.site_config import load_site_config
from station.classify.scheme import load_scheme, scheme_from_text
from station.pipeline import Station

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def fhwa():
    return load_scheme(ROOT / "configs/classification/fhwa13.toml")


@pytest.fixture(scope="module")
def tls():
    return load_scheme(ROOT / "configs/classification/tls8p1.toml")


@pytest.fixture(scope="module")
def vehicles():
    return sample(4000)


@pytest.mark.parametrize("t", FLEET, ids=lambda t: t.name)
def test_every_type_at_the_middle_of_its_ranges(fhwa, tls, t):
    """The nominal vehicle of each type gets its FHWA and TLS class (the rules per type)."""
    sp = [0.5 * (lo + hi) for lo, hi in t.spacings_m]
    gvw = 0.5 * sum(t.gvw_kg)
    assert fhwa.classify(sp, gvw) == t.fhwa
    assert tls.classify(sp, gvw) == t.tls


def test_fhwa13_accuracy_on_a_mix_with_trailers_and_combinations(fhwa, vehicles):
    """>= 98 % right with measurement errors at ASTM Type I tolerances; each type >= 90 %."""
    ok = Counter()
    n = Counter()
    for v in vehicles:
        n[v.kind.name] += 1
        ok[v.kind.name] += fhwa.classify(v.spacings_m, v.gvw_kg) == v.kind.fhwa
    assert sum(ok.values()) / len(vehicles) >= 0.98
    worst = min(n, key=lambda k: ok[k] / n[k])
    assert ok[worst] / n[worst] >= 0.90, worst


def test_tls_accuracy_on_the_same_mix(tls, vehicles):
    """The second scheme: >= 96 % (two-unit trucks are split by the front spacing, which a
    short rigid towing a trailer defeats)."""
    right = sum(tls.classify(v.spacings_m, v.gvw_kg) == v.kind.tls for v in vehicles)
    assert right / len(vehicles) >= 0.96


def test_trailers_keep_the_towing_class_and_weight_splits_van_from_truck(fhwa):
    assert fhwa.classify([2.6, 3.5], 2200) == 2          # car + one-axle trailer
    assert fhwa.classify([3.4, 3.5], 3800) == 3          # van + one-axle trailer
    assert fhwa.classify([4.8, 5.0], 12000) == 8         # truck + one-axle trailer: two units
    assert fhwa.classify([3.4], 3000) == 3 and fhwa.classify([3.4], 6000) == 5


SCHEME = """
scheme = "mine"
unclassified = 0
[names]
0 = "other"
1 = "short"
2 = "long"
[[rules]]
class = 1
axles = 2
spacings_m = [[0.0, 3.0]]
[[rules]]
class = 2
axles = 3
spacings_m = []
open_ended = true
"""


def test_a_user_scheme_by_path_classifies(tmp_path):
    (tmp_path / "mine.toml").write_text(SCHEME)
    site_text = (ROOT / "configs/sites/default.toml").read_text().replace(
        'classification = "fhwa13"', 'classification = "mine.toml"')
    (tmp_path / "site.toml").write_text(site_text)
    site = load_site_config(tmp_path / "site.toml")
    st = Station(site)
    scheme = st.lanes[1].builder.scheme
    assert scheme.scheme == "mine" and scheme.classify([2.5], 1000) == 1 and scheme.classify([4.0], 1000) == 0
    assert scheme.classify([4.0, 1.3, 6.0], 30000) == 2 and scheme.name(2) == "long"


@pytest.mark.parametrize("edit,message", [
    (("[[0.0, 3.0]]", "[[3.0, 1.0]]"), "needs 0 <= min < max"),
    (("[[0.0, 3.0]]", "[[0.0, 3.0], [1.0, 2.0]]"), "needs 1 ranges for 2 axles"),
    (('2 = "long"\n', ""), "class 2 has no entry in [names]"),
    (("spacings_m = []", "spacings_m = [[1.0, 2.0]]"), "must be empty for an open_ended rule"),
    (('scheme = "mine"', 'scheme = "mine"\ncolour = "red"'), "colour"),
    (("class = 2\naxles = 3", "class = 2\naxles = 2\n"), "can never match"),
])
def test_bad_schemes_are_refused_with_one_line(edit, message):
    text = SCHEME.replace(*edit)
    if "can never match" in message:      # a second rule hidden by the first
        text = SCHEME + '[[rules]]\nclass = 2\naxles = 2\nspacings_m = [[1.0, 2.0]]\n'
    with pytest.raises(ConfigError) as exc:
        scheme_from_text(text, "mine.toml")
    assert message in str(exc.value) and "mine.toml" in str(exc.value) and "\n" not in str(exc.value)


def _emulator_types():
    from sim_hw.traffic.fleet import load_fleet
    return sorted(load_fleet(ROOT / "configs/fleets/default.toml").types.items())


@pytest.mark.parametrize("name,t", _emulator_types(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_emulator_type_gets_its_truth_class(fhwa, name, t):
    """The emulator's own fleet (whose truth class the scenario tables judge the station by),
    nominal vehicle, axles down and, for a liftable type, lifted.  The 4S3 ``semi7`` once fell
    through to class 13: no rule had its L T T L T T pattern."""
    sp = [0.5 * (lo + hi) for lo, hi in t.spacings_m]
    loads = [0.5 * (lo + hi) for lo, hi in t.axle_loads_kg]
    assert fhwa.classify(sp, sum(loads)) == t.class_, name
    if t.liftable and any(t.liftable):
        down = [i for i, lifted in enumerate(t.liftable) if not lifted]
        pos = [0.0]
        for s in sp:
            pos.append(pos[-1] + s)
        kept = [pos[i] for i in down]
        sp_up = [b - a for a, b in zip(kept, kept[1:])]
        assert fhwa.classify(sp_up, sum(loads[i] for i in down)) == t.class_lifted, f"{name} lifted"


@pytest.mark.parametrize("name,t", _emulator_types(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_emulator_type_gets_its_tls_class(tls, name, t):
    """The second scheme against the TLS truth of each emulator type (metrology.tls_truth):
    the scenario table's TLS figure is judged by it.  The 4S3 once fell through to 1 (nk)."""
    from metrology.tls_truth import TLS_OF_TYPE
    sp = [0.5 * (lo + hi) for lo, hi in t.spacings_m]
    assert tls.classify(sp, sum(0.5 * (lo + hi) for lo, hi in t.axle_loads_kg)) == TLS_OF_TYPE[name], name


def test_every_emulator_type_has_a_tls_truth():
    from metrology.tls_truth import TLS_OF_TYPE
    assert {name for name, _ in _emulator_types()} == set(TLS_OF_TYPE)
