"""acc-harness study: a tiny study end to end through the CLI (files, JSON, tables, PNGs,
numbers against the stored runs), serial = --workers 2 bit for bit, --resume, report DIR
re-renders it, bad input in one line, threshold grids, and verdicts that say what the numbers
say (hand-built result documents)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from harness.cli import main
from harness.reports.stats import paired_stats
from harness.reports.study import (
    TABLE_METRICS,
    detectable,
    study_markdown,
    study_summary,
)
from harness.sweeps.grid import GridError, curve_family, parse_grid
from harness.sweeps.suites import SuiteError, load_suite

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY = ["study", "--scenarios", "twin-adjacent-v1,masked-lead-v1", "--seeds", "2",
        "--max-frames", "60", "--policies", "off,always", "--grid", "verify:t1=15,25",
        "--no-progress"]
POLICIES = ["off", "always", "verify", "verify+t1=15", "verify+t1=25"]


def _without_timing(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k != "timing"}


def _runs(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study") / "tiny"
    assert main([*TINY, "--out", str(out)]) == 0
    return out


def test_the_tiny_study_writes_its_files(tiny):
    for name in ("manifest.json", "study.md", "study.json", "operating_curves.png",
                 "compute.png", "summary.md", "summary.json", "runs.csv"):
        assert (tiny / name).is_file(), name
    for png in ("operating_curves.png", "compute.png"):
        assert (tiny / png).read_bytes()[:8] == PNG_MAGIC
    runs = _runs(tiny)
    assert len(runs) == 2 * 2 * 5 and {r["status"] for r in runs} == {"ok"}
    assert sorted({r["policy"] for r in runs}) == sorted(POLICIES)
    design = json.loads((tiny / "manifest.json").read_text())["config"]["study"]
    assert design["policies"] == POLICIES  # the list, then the grid's shipped point and points
    assert design["grids"][0]["points"] == ["verify+t1=15", "verify+t1=25"]


def test_study_json_structure_and_its_numbers_come_from_the_runs(tiny):
    s = json.loads((tiny / "study.json").read_text())
    assert s["scenarios"] == ["masked-lead-v1", "twin-adjacent-v1"]
    assert s["seeds"] == [0, 1] and s["ok"] == s["runs"] == 20 and s["failed"] == []
    # the operating curve of the patent gate: three points ordered by T1, the shipped one marked
    curve = s["curves"]["verify"]
    assert [p["policy"] for p in curve] == ["verify+t1=15", "verify", "verify+t1=25"]
    assert [p["shipped"] for p in curve] == [False, True, False]
    assert curve[0]["label"] == "t1=15 dB" and curve[1]["label"].startswith("t1=18.")
    # the rates are the runs' totals over their driven hours
    runs = _runs(tiny)
    for pol, pt in [*((p["policy"], p) for p in curve), *s["reference_points"].items()]:
        mine = [r for r in runs if r["policy"] == pol]
        hours = sum(r["frames"] * r["dt_s"] for r in mine) / 3600
        assert pt["hours"] == pytest.approx(hours, rel=1e-12)
        assert pt["phantom_per_h"]["value"] == pytest.approx(
            sum(r["metrics"]["phantom_brake_events"] for r in mine) / hours, rel=1e-12)
        assert pt["missed_lead_s_per_h"]["value"] == pytest.approx(
            sum(r["metrics"]["missed_lead_s"] for r in mine) / hours, rel=1e-12)
        lo, hi = pt["phantom_per_h"]["ci95"]
        assert lo <= pt["phantom_per_h"]["value"] <= hi
        assert pt["collision_runs"] == sum(r["metrics"]["collisions"] > 0 for r in mine)
    # compute: always is the reference, off never calls the resolver
    assert s["compute"]["always"]["resolver_share_of_always"]["value"] == 1.0
    assert s["compute"]["off"]["resolver_calls_per_detection"]["value"] == 0.0
    v = [r for r in runs if r["policy"] == "verify"]
    a = [r for r in runs if r["policy"] == "always"]
    calls = sum(r["metrics"]["resolver_calls"] for r in v) / sum(r["metrics"]["detections"]
                                                                 for r in v)
    ref = sum(r["metrics"]["resolver_calls"] for r in a) / sum(r["metrics"]["detections"]
                                                               for r in a)
    assert s["compute"]["verify"]["resolver_share_of_always"]["value"] == pytest.approx(
        calls / ref, rel=1e-12)
    assert 0 < s["timing"]["verify"]["angle_chain_ms_per_frame"]["value"]
    # per scenario: every policy, paired against off and always over both seeds
    for scen, entry in s["per_scenario"].items():
        assert entry["n_seeds"] == 2 and sorted(entry["policies"]) == sorted(POLICIES)
        for pol, p in entry["policies"].items():
            assert set(p["metrics"]) == {k for k, _, _ in TABLE_METRICS}
            assert (p["vs_off"] == {}) == (pol == "off")
            assert (p["vs_always"] == {}) == (pol == "always")
            for st in (*p["vs_off"].values(), *p["vs_always"].values()):
                assert st["n"] == 2 and set(st) >= {"delta", "ci95", "p_value"}
        mine = {r["policy"]: r for r in runs if r["scenario"] == scen and r["seed"] == 0}
        other = {r["policy"]: r for r in runs if r["scenario"] == scen and r["seed"] == 1}
        st = entry["policies"]["verify"]["vs_off"]["missed_lead_s"]
        want = ((mine["verify"]["metrics"]["missed_lead_s"] - mine["off"]["metrics"]
                 ["missed_lead_s"]) + (other["verify"]["metrics"]["missed_lead_s"]
                                       - other["off"]["metrics"]["missed_lead_s"])) / 2
        assert st["delta"] == pytest.approx(want, abs=1e-12)
        assert entry["verdict"].startswith(f"{scen} (2 seeds)")


def test_the_markdown_has_the_tables_and_the_verdicts(tiny):
    md = (tiny / "study.md").read_text()
    s = json.loads((tiny / "study.json").read_text())
    assert md.startswith("# Verifier study: 2 scenarios x 2 seeds x 5 policies")
    for head in ("## Verdict", "## Operating curves (pooled over the suite)",
                 "## Compute (pooled over the suite; share of always)",
                 "## Per-scenario verdicts", "### masked-lead-v1 (2 seeds)",
                 "### twin-adjacent-v1 (2 seeds)", "![operating curves](operating_curves.png)"):
        assert head in md, head
    for line in s["verdict"]["suite"]:
        assert f"- {line}" in md
    header = "| policy | n | " + " | ".join(h for _, h, _ in TABLE_METRICS) + " |"
    assert md.count(header) == 2 * 3  # per scenario: means, against off, against always
    for pol in POLICIES:
        assert md.count(f"\n| {pol} | 2 | ") >= 2 * 2  # its rows in both scenarios' tables
    # with two seeds no Wilcoxon p is below 0.05: nothing is detectable, and it says so
    assert "**" not in md.split("## Per scenario", 1)[1]
    assert "no difference from off detectable with 2 seeds" in md


def test_serial_and_two_workers_give_the_same_study_bit_for_bit(tmp_path):
    argv = ["study", "--scenarios", "twin-adjacent-v1", "--seeds", "2", "--max-frames", "60",
            "--policies", "off,always", "--grid", "verify:t1=15,25", "--no-progress",
            "--no-plots"]
    assert main([*argv, "--out", str(tmp_path / "serial")]) == 0
    assert main([*argv, "--workers", "2", "--out", str(tmp_path / "w2")]) == 0
    a, b = ([_without_timing(r) for r in _runs(tmp_path / d)] for d in ("serial", "w2"))
    assert a == b and len(a) == 10
    sa, sb = (_without_timing(json.loads((tmp_path / d / "study.json").read_text()))
              for d in ("serial", "w2"))
    assert json.dumps(sa, sort_keys=True) == json.dumps(sb, sort_keys=True)


def test_resume_runs_only_the_missing_run_and_report_rerenders(tiny, tmp_path, capsys):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(tiny, out)
    before = json.loads((out / "study.json").read_text())
    (out / "runs" / "twin-adjacent-v1__verify+t1=25__seed000001.json").unlink()
    (out / "study.json").unlink()
    (out / "study.md").unlink()
    capsys.readouterr()
    assert main([*TINY, "--resume", "--out", str(out)]) == 0
    assert "20 runs (2 scenarios x 2 seeds x 5 policies), 1 to run" in capsys.readouterr().out
    after = json.loads((out / "study.json").read_text())
    assert _without_timing(after) == _without_timing(before)
    # report DIR re-renders the study from the stored runs and the manifest's design
    (out / "study.json").unlink()
    (out / "compute.png").unlink()
    assert main(["report", str(out)]) == 0
    assert json.loads((out / "study.json").read_text()) == after
    assert (out / "compute.png").read_bytes()[:8] == PNG_MAGIC
    # a study folder is not resumed with another design
    assert main([*TINY[:-3], "--grid", "verify:t1=15,26", "--no-progress", "--resume",
                 "--out", str(out)]) == 2
    assert "another config" in capsys.readouterr().err


BASE = ["study", "--scenarios", "twin-adjacent-v1", "--seeds", "2", "--max-frames", "5",
        "--no-progress"]


@pytest.mark.parametrize("extra, message", [
    (["--policies", "off,verify+gat=glrt,always"],
     "argument --policies: policy 'verify+gat=glrt': unknown key 'gat'; the keys are gate, "
     "t1, t2, pfa, react, order, merge, memory, clear, trigger, probation; did you mean 'gate'?"),
    (["--policies", "off,always", "--grid", "verify:t1=abc"],
     "argument --grid: grid 'verify:t1=abc': point 'verify+t1=abc': t1 must be a number > 0 "
     "(K threshold [dB]); got 'abc'"),
    (["--policies", "off,always", "--grid", "verify"],
     "argument --grid: grid 'verify': expected BASE:KEY=V1,V2,... such as "
     "'verify:t1=17,18.87,21'"),
    (["--policies", "off,always", "--grid", "off:t1=17"],
     "argument --grid: grid 'off:t1=17': the base 'off' must be a verify policy (only verify "
     "has thresholds)"),
    (["--policies", "off,always", "--grid", "verify+t1=17:t1=18"],
     "argument --grid: grid 'verify+t1=17:t1=18': key 't1' is given twice (in the base or "
     "another axis)"),
    (["--policies", "off,always", "--grid", "verify:t1=17,17.0"],
     "argument --grid: grid 'verify:t1=17,17.0': the point 'verify+t1=17' appears twice"),
    (["--policies", "off,always", "--grid", "verify+gate=glrt:t1=17"],
     "argument --grid: grid 'verify+gate=glrt:t1=17': point 'verify+gate=glrt+t1=17': t1 does "
     "not apply to gate=glrt (it applies to gate=patent, k-only)"),
    (["--policies", "off,verify"],
     "argument --policies: the study needs off and always (the references of its paired "
     "deltas and compute shares); always missing from off,verify"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, extra, message):
    out = tmp_path / "o"
    assert main([*BASE, *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"acc-harness: error: {message}\n"
    assert not out.exists()


def test_an_unknown_suite_and_one_seed_are_refused(tmp_path, capsys):
    assert main(["study", "--suite", "acc-cor", "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err == (
        "acc-harness: error: unknown suite 'acc-cor' (did you mean 'acc-core'?): the built-in "
        "suites are acc-core, ci; or give the path of a suite file (.toml)\n")
    assert main(["study", "--scenarios", "twin-adjacent-v1", "--seeds", "1", "--policies",
                 "off,always", "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err == (
        "acc-harness: error: argument --seeds: the study needs at least 2 seeds (its intervals "
        "are over seeds); got 1\n")
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------------
# Grids


def test_a_grid_is_the_product_of_its_axes_as_canonical_tokens():
    g = parse_grid("verify+memory=on:t1=17,19.50:t2=1.5,2")
    assert g.base == "verify+memory=on"
    assert g.tokens == ("verify+t1=17+t2=1.5+memory=on", "verify+t1=17+t2=2+memory=on",
                        "verify+t1=19.5+t2=1.5+memory=on", "verify+t1=19.5+t2=2+memory=on")
    assert parse_grid("verify+gate=glrt:pfa=0.001,0.1").tokens == (
        "verify+gate=glrt+pfa=0.001", "verify+gate=glrt+pfa=0.1")
    assert curve_family("verify+t1=17+t2=2+memory=on") == "verify+memory=on"
    assert curve_family("verify+gate=glrt+pfa=0.1") == "verify+gate=glrt"
    assert curve_family("always") is None
    with pytest.raises(GridError, match="at most 64"):
        parse_grid("verify:t1=" + ",".join(str(10 + i) for i in range(9))
                   + ":t2=" + ",".join(str(1 + i / 10) for i in range(9)))


def test_a_suite_file_takes_a_grid_and_a_bad_one_is_one_line(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text('name = "g"\ndescription = "d"\nscenarios = ["twin-adjacent-v1"]\n'
                    'seeds = 2\npolicies = ["off", "always"]\ngrid = ["verify:t1=17,21"]\n')
    assert load_suite(good).grid == ("verify:t1=17,21",)
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "g"\ndescription = "d"\nscenarios = ["twin-adjacent-v1"]\n'
                   'seeds = 2\npolicies = ["off", "always"]\ngrid = ["verify:t1=x"]\n')
    with pytest.raises(SuiteError) as exc:
        load_suite(bad)
    assert str(exc.value) == (f"{bad}: grid[0] = 'verify:t1=x': point 'verify+t1=x': t1 must "
                              f"be a number > 0 (K threshold [dB]); got 'x'")


def test_the_shipped_example_suite_loads():
    suite = load_suite(Path(__file__).parents[2] / "examples" / "verifier-study.toml")
    assert "verify+memory=on" in suite.policies and suite.grid == ("verify:t1=17,21",)


# --------------------------------------------------------------------------------------------
# Verdicts from hand-built result documents


def _doc(scenario: str, policy: str, seed: int, **metrics) -> dict:
    base = {k: 0 for k, _, _ in TABLE_METRICS}
    base.update(min_ttc_s=100.0, gospa_mean=1.0, resolver_calls=0, detections=100)
    base.update(metrics)
    return {"key": f"{scenario}__{policy}__seed{seed:06d}", "scenario": scenario, "seed": seed,
            "policy": policy, "status": "ok", "frames": 600, "dt_s": 0.05, "metrics": base,
            "timing": {"estimator_ms_per_frame": 1.0, "verifier_ms_per_frame": 0.1,
                       "resolver_ms_per_frame": 2.0 if policy == "always" else 0.3}}


DESIGN = {"policies": ["off", "verify", "always"], "references": ["off", "always"],
          "curves": {"verify": [{"policy": "verify", "label": "t1=18.87 dB", "shipped": True,
                                 "thresholds": {"t1": 18.87}}]}}


def _summary(off: list[dict], verify: list[dict], always: list[dict] | None = None) -> dict:
    n = len(off)
    always = always or [{}] * n
    docs = []
    for s in range(n):
        docs.append(_doc("twin", "off", s, **off[s]))
        docs.append(_doc("twin", "verify", s, resolver_calls=20, **verify[s]))
        docs.append(_doc("twin", "always", s, resolver_calls=100, **always[s]))
    return study_summary(docs, DESIGN)


def test_the_verdict_says_verify_removes_phantom_brakes_when_the_numbers_do():
    off = [{"phantom_brake_events": 1}] * 8
    verify = [{"phantom_brake_events": 0}] * 7 + [{"phantom_brake_events": 1}]
    s = _summary(off, verify)
    st = s["per_scenario"]["twin"]["policies"]["verify"]["vs_off"]["phantom_brake_events"]
    assert detectable(st) and st["total"] == 1 and st["ref_total"] == 8
    verdict = s["per_scenario"]["twin"]["verdict"]
    assert verdict.startswith("twin (8 seeds): off has 8 phantom brakes, 0 collisions")
    assert "verify: removes 7 of 8 phantom brakes (-0.875 per run [" in verdict
    assert "resolver calls 20 % of always's" in verdict
    assert "verify: no difference" not in verdict
    line = next(v for v in s["verdict"]["suite"] if v.startswith("verify:"))
    assert line.startswith("verify: removes a net 7 of off's 8 phantom brakes over 1 scenarios "
                           "x 8 seeds, "
                           "at 20 % of always's resolver calls per detection")
    assert line.endswith("detectably better than off in 1 scenario; no scenario gets "
                         "detectably worse.")
    # and the markdown bolds the detectable delta
    assert "**-0.875 [" in study_markdown(s)


def test_the_verdict_says_no_difference_when_the_intervals_include_zero():
    off = [{"phantom_brake_events": v} for v in (1, 0, 1, 0, 1, 0)]
    verify = [{"phantom_brake_events": v} for v in (0, 1, 0, 1, 1, 0)]
    s = _summary(off, verify)
    st = s["per_scenario"]["twin"]["policies"]["verify"]["vs_off"]["phantom_brake_events"]
    assert st["ci95"][0] < 0 < st["ci95"][1] and not detectable(st)
    verdict = s["per_scenario"]["twin"]["verdict"]
    assert "verify: no difference from off detectable with 6 seeds" in verdict
    assert "removes" not in verdict.split("verify:", 1)[1].split("always:", 1)[0]


def test_the_verdict_names_what_gets_worse():
    off = [{"false_tracks": 0}] * 8
    verify = [{"false_tracks": 2 + s % 2} for s in range(8)]
    s = _summary(off, verify)
    verdict = s["per_scenario"]["twin"]["verdict"]
    assert "verify: worse: more false tracks (+2.5 per run [" in verdict
    assert "against always: more false tracks" in verdict
    line = next(v for v in s["verdict"]["suite"] if v.startswith("verify:"))
    assert line.endswith("detectably worse in 1: twin (more false tracks).")


def test_two_seeds_never_make_a_difference_detectable():
    # every difference of the same sign: the bootstrap interval excludes 0, but a two-sided
    # Wilcoxon test on 2 pairs cannot go below p = 0.5
    st = paired_stats([0.0, 0.0], [1.0, 1.0], seed=1)
    assert st["ci95"] == [-1.0, -1.0] and math.isclose(st["p_value"], 0.5)
    assert not detectable(st)


def test_a_reference_point_is_drawn_above_a_shipped_star_on_the_same_spot(tmp_path,
                                                                            monkeypatch):
    """A gate whose shipped point coincides with always's must not hide always's marker."""
    import harness.reports.study as study_module
    from harness.reports.study import plot_operating_curves
    from harness.reports.style import pyplot

    figures = []
    monkeypatch.setattr(study_module, "save_figure", lambda fig, path, **kw: figures.append(fig))
    point = {"value": 10.0, "ci95": [8.0, 12.0]}
    summary = {
        "policies": ["off", "always", "verify+gate=glrt"],
        "curves": {"verify+gate=glrt": [{"label": "shipped", "shipped": True,
                                         "phantom_per_h": point, "missed_lead_s_per_h": point,
                                         "collision_runs": 0}]},
        "reference_points": {"always": {"phantom_per_h": point, "missed_lead_s_per_h": point,
                                        "collision_runs": 2}},
        "scenarios": ["twin-adjacent-v1"], "seeds": [0, 1],
    }
    plot_operating_curves(tmp_path / "curves.png", summary)
    (ax,) = figures[0].axes
    star = max((line for line in ax.lines if line.get_marker() == "*" and len(line.get_xdata())),
               key=lambda line: line.get_zorder())
    triangle = next(line for line in ax.lines if line.get_marker() == "^")
    ring = next(line for line in ax.lines if line.get_marker() == "o"
                and line.get_markeredgecolor() == "red")
    pyplot().close(figures[0])
    assert triangle.get_zorder() > star.get_zorder()
    assert ring.get_zorder() > star.get_zorder()  # always's collision mark is not hidden either


def test_point_labels_never_overlap_and_stay_by_their_points():
    from harness.reports.study import _spread

    ys = [0.0, 1.0, 2.0, 50.0, 51.0, 100.0]
    placed = _spread(ys, 10.0)
    assert all(b - a >= 10.0 - 1e-9 for a, b in zip(placed, placed[1:], strict=False))
    # each crowded block is centred on its own points; an isolated label does not move
    assert placed[:3] == [-9.0, 1.0, 11.0] and placed[3:5] == [45.5, 55.5]
    assert placed[5] == 100.0


def _crowded_summary(spread: float) -> dict:
    def pt(v: float) -> dict:
        return {"value": v, "ci95": [v - spread, v + spread]}
    curve = [{"label": f"t1={t} dB", "shipped": t == 19, "phantom_per_h": pt(15.0 + 0.5 * k),
              "missed_lead_s_per_h": pt(330.0 - 2 * k), "collision_runs": 29}
             for k, t in enumerate((17, 19, 21))]
    return {"policies": ["off", "always", "verify"], "curves": {"verify": curve},
            "reference_points": {"off": {"phantom_per_h": pt(46.0),
                                         "missed_lead_s_per_h": pt(714.0),
                                         "collision_runs": 61},
                                 # inside the crowded points' box: labelled in the panel
                                 "always": {"phantom_per_h": pt(15.6),
                                            "missed_lead_s_per_h": pt(328.0),
                                            "collision_runs": 40}},
            "scenarios": ["a", "b"], "seeds": [0, 1, 2]}


@pytest.mark.parametrize(("spread", "panels"), [(2.0, 2), (200.0, 1)])
def test_crowded_operating_points_get_an_enlarged_panel(tmp_path, monkeypatch, spread, panels):
    """Three thresholds within a few s/h of each other: their labels would print over each
    other in the full view, so a second panel shows them enlarged (not when they are spread)."""
    import harness.reports.study as study_module
    from harness.reports.style import pyplot

    figures = []
    monkeypatch.setattr(study_module, "save_figure", lambda fig, path, **kw: figures.append(fig))
    study_module.plot_operating_curves(tmp_path / "curves.png", _crowded_summary(spread))
    fig = figures[0]
    assert len(fig.axes) == panels
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    # every threshold labelled once, in the panel that shows it readably
    assert sorted(t for t in texts if t.startswith("t1=")) == [
        "t1=17 dB, 29 coll.", "t1=19 dB, 29 coll.", "t1=21 dB, 29 coll."]
    assert texts.count("always, 40 coll.") == 1 and texts.count("off, 61 coll.") == 1
    pyplot().close(fig)


def test_a_reference_beside_the_crowded_points_is_shown_whole_in_the_enlarged_panel(
        tmp_path, monkeypatch):
    """always just outside the box around the gates' points (within another margin): the
    panel takes it in whole and labels it, instead of cutting it at its edge."""
    import harness.reports.study as study_module
    from harness.reports.style import pyplot

    summary = _crowded_summary(2.0)
    beside = {"value": 370.0, "ci95": [355.0, 440.0]}
    summary["reference_points"]["always"]["missed_lead_s_per_h"] = beside
    summary["reference_points"]["always"]["phantom_per_h"] = {"value": 18.5,
                                                              "ci95": [15.2, 21.8]}
    figures = []
    monkeypatch.setattr(study_module, "save_figure", lambda fig, path, **kw: figures.append(fig))
    study_module.plot_operating_curves(tmp_path / "curves.png", summary)
    full, panel = figures[0].axes[:2]
    lo, hi = panel.get_xlim()
    assert lo < 370.0 < hi and hi - 370.0 > 5.0
    assert [t.get_text() for t in panel.texts].count("always, 40 coll.") == 1
    assert "always, 40 coll." not in [t.get_text() for t in full.texts]
    pyplot().close(figures[0])

