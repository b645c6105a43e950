"""GOSPA against an independent brute force, and the track-level metrics on known cases."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tracker.metrics import MetricsConfig, evaluate_tracks, gospa


def _brute_force_gospa(x: np.ndarray, y: np.ndarray, c: float, p: float):
    """min over *all* partial assignments g of sum_g d^p + c^p/2 (m + n - 2|g|), straight
    from the definition (no cut-off applied to the distances); returns (value^(1/p),
    localisation, missed, false) of the best assignment."""
    m, n = len(x), len(y)
    best = None
    for k in range(min(m, n) + 1):
        for rows in itertools.combinations(range(m), k):
            for cols in itertools.permutations(range(n), k):
                loc = sum(float(np.linalg.norm(x[i] - y[j])) ** p
                          for i, j in zip(rows, cols, strict=True))
                total = loc + c**p / 2 * (m + n - 2 * k)
                if best is None or total < best[0]:
                    best = (total, loc, c**p / 2 * (m - k), c**p / 2 * (n - k))
    total, loc, missed, false = best
    return total ** (1 / p), loc, missed, false


@pytest.mark.parametrize("p", [1.0, 2.0, 3.0])
@pytest.mark.parametrize("c", [1.0, 5.0])
def test_gospa_equals_brute_force_on_small_random_sets(c, p):
    rng = np.random.default_rng(int(10 * c + p))
    for _ in range(150):
        m, n = rng.integers(0, 5, size=2)
        x = rng.uniform(0, 8, size=(m, 2))
        y = rng.uniform(0, 8, size=(n, 2))
        res = gospa({f"o{i}": tuple(v) for i, v in enumerate(x)},
                    {i: tuple(v) for i, v in enumerate(y)}, cutoff_m=c, order_p=p)
        value, loc, missed, false = _brute_force_gospa(x, y, c, p)
        assert res.gospa_m == pytest.approx(value, rel=1e-12, abs=1e-12)
        assert res.localisation == pytest.approx(loc, rel=1e-12, abs=1e-12)
        assert res.missed == pytest.approx(missed, rel=1e-12, abs=1e-12)
        assert res.false == pytest.approx(false, rel=1e-12, abs=1e-12)
        assert res.n_assigned + res.n_missed == m and res.n_assigned + res.n_false == n
        for obj, est in res.assignment:
            assert np.linalg.norm(x[int(obj[1:])] - y[est]) < c


@pytest.mark.parametrize(
    "truth,est,expected",
    [
        ({}, {}, 0.0),
        ({"a": (0.0, 0.0)}, {}, math.sqrt(25 / 2)),            # one miss: (c^p / 2)^(1/p)
        ({}, {1: (0.0, 0.0)}, math.sqrt(25 / 2)),              # one false
        ({"a": (0.0, 0.0)}, {1: (3.0, 4.0)}, math.sqrt(25.0)),  # d = c: miss + false
        ({"a": (0.0, 0.0)}, {1: (0.0, 2.0)}, 2.0),              # pure localisation
        ({"a": (0.0, 0.0), "b": (10.0, 0.0)}, {1: (0.0, 1.0)}, math.sqrt(1 + 12.5)),
    ],
)
def test_gospa_known_values(truth, est, expected):
    assert gospa(truth, est, cutoff_m=5.0, order_p=2.0).gospa_m == pytest.approx(expected)


def test_gospa_matches_stone_soup():
    """Independent reference, only where the bench extra is installed."""
    pytest.importorskip("stonesoup")
    from datetime import datetime

    from stonesoup.metricgenerator.ospametric import GOSPAMetric
    from stonesoup.types.state import State

    rng = np.random.default_rng(3)
    now = datetime(2024, 1, 1)
    metric = GOSPAMetric(c=5.0, p=2.0)
    for _ in range(50):
        m, n = rng.integers(0, 6, size=2)
        if m + n == 0:
            continue  # Stone Soup needs at least one state for the time stamp
        x = rng.uniform(0, 12, size=(m, 2))
        y = rng.uniform(0, 12, size=(n, 2))
        single, _ = metric.compute_gospa_metric(
            [State(v.reshape(2, 1), timestamp=now) for v in y],
            [State(v.reshape(2, 1), timestamp=now) for v in x],
        )
        ss = single.value
        ours = gospa(dict(enumerate(map(tuple, x))), dict(enumerate(map(tuple, y))),
                     cutoff_m=5.0, order_p=2.0)
        assert ours.gospa_m == pytest.approx(ss["distance"], rel=1e-9, abs=1e-9)
        assert ours.localisation == pytest.approx(ss["localisation"], rel=1e-9, abs=1e-9)
        assert ours.missed == pytest.approx(ss["missed"], rel=1e-9, abs=1e-9)
        assert ours.false == pytest.approx(ss["false"], rel=1e-9, abs=1e-9)


def _frames(spec: str, obj_y: float = 0.0):
    """Truth 'a' at (x=k, y=obj_y); spec per frame: '1'/'2' = track 1/2 on the object,
    '.' = no track, 'x' = object absent from the truth, 'f' = track 9 far away."""
    truth, est = [], []
    for k, ch in enumerate(spec):
        pos = (float(k), obj_y)
        truth.append({} if ch == "x" else {"a": pos})
        if ch in "12":
            est.append({int(ch): (pos[0] + 0.3, pos[1])})
        elif ch == "f":
            est.append({9: (pos[0], obj_y + 50.0)})
        else:
            est.append({})
    return truth, est


@pytest.mark.parametrize(
    "spec,switches,fragments",
    [
        ("1111111111", 0, 0),
        ("1111122222", 1, 0),
        ("1111122211", 2, 0),
        ("1111..1111", 0, 1),
        ("1111..2222", 1, 1),
        ("11.1.1.111", 0, 3),
        ("1111xx1111", 0, 0),   # absent from the truth: not a gap
        ("....111111", 0, 0),   # late start: not a fragmentation
        ("111111....", 0, 0),   # lost at the end: not a fragmentation
    ],
)
def test_id_switches_and_fragmentations(spec, switches, fragments):
    metrics = evaluate_tracks(*_frames(spec))
    assert metrics.id_switches == switches
    assert metrics.fragmentations == fragments


@pytest.mark.parametrize(
    "spec,false_tracks",
    [
        ("1111111111", ()),
        ("ffffffffff", (9,)),
        # track 9 is the only track; it is far in 6 of its 10 frames: unmatched most of its
        # life
        ("9999ffffff", (9,)),
        ("999999ffff", ()),      # unmatched in 4 of 10: not false
        ("99999fffff", ()),      # exactly half: not "most"
    ],
)
def test_false_tracks(spec, false_tracks):
    truth, est = _frames(spec.replace("9", "1"))
    # relabel track 1 as 9 so one id lives through the whole spec
    est = [{(9 if k == 1 else k): v for k, v in e.items()} for e in est]
    metrics = evaluate_tracks(truth, est)
    assert metrics.false_tracks == false_tracks
    assert metrics.n_tracks == 1


def test_evaluate_tracks_averages_gospa_parts():
    truth, est = _frames("11..")
    metrics = evaluate_tracks(truth, est, MetricsConfig(cutoff_m=5.0, order_p=2.0))
    assert metrics.mean_localisation == pytest.approx((0.09 + 0.09) / 4)
    assert metrics.mean_missed == pytest.approx(12.5 * 2 / 4)
    assert metrics.mean_false == 0.0
    assert metrics.mean_gospa_m == pytest.approx((0.3 + 0.3 + 2 * math.sqrt(12.5)) / 4)
