"""The CLI's demo and its one-line errors."""

import math
import subprocess
import sys

import pytest

from harness.cli import main
from harness.demo import run_demo


def test_demo_flags_the_twin_overlap_and_resolves_both_cars():
    result = run_demo(seed=7)
    overlaps = [(rep, result.frame.truths[rep.detection_index])
                for rep in result.processed.reports
                if result.frame.truths[rep.detection_index].overlap]
    assert len(overlaps) == 1
    rep, truth = overlaps[0]
    assert set(truth.object_ids) == {1, 2}
    assert abs(rep.ml_azimuth_rad) < math.radians(1.0)  # the phantom between the two cars
    assert rep.reliable is False and rep.resolver_called
    got = sorted(a.azimuth_rad for a in rep.angles)
    want = sorted(truth.azimuths_rad)
    assert got == pytest.approx(want, abs=math.radians(0.5))


def test_demo_command_prints_the_verdict(capsys):
    assert main(["demo", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "UNRELIABLE -> recompute" in out and "recomputed angles" in out


@pytest.mark.parametrize(("argv", "message"), [
    (["demo", "--seed", "-1"], "argument --seed: expected an int >= 0; got '-1'"),
    (["demo", "--range-m", "zero"], "argument --range-m: expected a number; got 'zero'"),
    (["demo", "--fidelity", "exact"],
     "argument --fidelity: invalid choice: 'exact' (choose from 'fast', 'cube')"),
    (["fly"], "argument command: invalid choice: 'fly' (choose from 'demo')"),
])
def test_bad_input_is_one_line_and_exit_code_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"acc-harness: error: {message}\n"


def test_module_entry_point_exits_2_without_traceback():
    proc = subprocess.run([sys.executable, "-m", "harness", "demo", "--seed", "x"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
