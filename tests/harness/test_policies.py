"""Policies as specs: parsing, the canonical token, aliases, one-line errors, the chain built."""

from __future__ import annotations

import pytest

from harness.cli import main
from harness.loop.policies import (
    DEFAULT_CLEAR,
    NAMES,
    PolicyError,
    PolicySpec,
    build_angle_processor,
    parse_policy,
    with_gate,
)
from harness.loop.records import RunSpec
from radar.config import RadarConfig
from radar.detectors import (
    DetectorVerifier,
    GlrtDetector,
    KOnlyDetector,
    PatentSnrDetector,
    StdOnlyDetector,
)
from radar.resolve import DropResolver, InflateResolver, TwoSourceResolver
from radar.verify import AngleVerifier


@pytest.mark.parametrize(("token", "canonical"), [
    ("off", "off"), ("verify", "verify"), ("always", "always"), ("oracle", "oracle"),
    ("verify-drop", "verify+react=drop"),
    ("verify+react=drop", "verify+react=drop"),
    ("verify+gate=patent", "verify"),  # defaults are left out
    ("verify+react=recompute+memory=off", "verify"),
    ("verify+t1=19.50+gate=patent+t2=2.0", "verify+t1=19.5+t2=2"),
    ("verify+t2=2+t1=19.5", "verify+t1=19.5+t2=2"),  # keys in the fixed order
    ("verify+gate=glrt+pfa=0.0100", "verify+gate=glrt"),  # pfa=0.01 is the default
    ("verify+gate=glrt+pfa=1e-3", "verify+gate=glrt+pfa=0.001"),
    ("verify+memory=on+clear=5", "verify+memory=on"),
    ("verify+memory=on+clear=07", "verify+memory=on+clear=7"),
    ("verify+memory=on+gate=patent-snr", "verify+gate=patent-snr+memory=on"),
    ("verify-drop+memory=on", "verify+react=drop+memory=on"),
    ("verify+trigger=split+memory=on", "verify+memory=on"),  # the default is left out
    ("verify+memory=on+trigger=flag", "verify+memory=on+trigger=flag"),
    ("verify+trigger=flag+clear=3+memory=on", "verify+memory=on+clear=3+trigger=flag"),
    ("verify+probation=on+memory=on", "verify+memory=on"),
    ("verify+memory=on+probation=off", "verify+memory=on+probation=off"),
    ("verify+probation=off+trigger=flag+memory=on",
     "verify+memory=on+trigger=flag+probation=off"),
    # with another reaction the default trigger is flag (only recompute decides model order)
    ("verify-drop+memory=on+trigger=flag", "verify+react=drop+memory=on"),
    ("verify+react=inflate+memory=on+probation=on", "verify+react=inflate+memory=on"),
    ("verify+gate=std-only+t2=0.5+react=inflate", "verify+gate=std-only+t2=0.5+react=inflate"),
    ("verify+order=glrt", "verify"),  # the default model order is left out
    ("always+order=glrt", "always"),
    ("always+order=vehicle", "always+order=vehicle"),
    ("verify+memory=on+order=vehicle+gate=glrt", "verify+gate=glrt+order=vehicle+memory=on"),
])
def test_canonical_token(token, canonical):
    spec = parse_policy(token)
    assert spec.canonical == canonical
    assert parse_policy(canonical) == spec  # the round trip
    assert parse_policy(spec.canonical).canonical == canonical
    assert RunSpec(policy=token, seed=0).policy == canonical


def test_the_old_names_are_their_own_canonical_tokens():
    # the goldens are keyed by these: they must not move
    assert [parse_policy(n).canonical for n in NAMES] == list(NAMES)


def test_a_spec_built_in_python_is_validated_and_normalised():
    assert PolicySpec(name="verify", gate="glrt", pfa=0.01) == parse_policy("verify+gate=glrt")
    assert PolicySpec(name="verify", t1_db=19) == parse_policy("verify+t1=19.0")
    assert PolicySpec(name="verify", memory=True, clear=DEFAULT_CLEAR).clear is None
    with pytest.raises(PolicyError, match="off takes no keys"):
        PolicySpec(name="off", gate="glrt")
    with pytest.raises(PolicyError, match="clear applies only with memory=on"):
        PolicySpec(name="verify", clear=3)
    assert PolicySpec(name="verify", memory=True, trigger="split", probation=True).canonical \
        == "verify+memory=on"
    assert PolicySpec(name="verify", memory=True, trigger="flag").canonical \
        == "verify+memory=on+trigger=flag"
    default = parse_policy("verify+memory=on")
    assert (default.memory_trigger, default.memory_probation) == ("split", True)
    drop = parse_policy("verify-drop+memory=on")
    assert (drop.memory_trigger, drop.memory_probation) == ("flag", True)
    with pytest.raises(PolicyError, match="probation applies only with memory=on"):
        PolicySpec(name="verify", probation=True)
    with pytest.raises(PolicyError, match="trigger must be one of flag, split; got 'x'"):
        PolicySpec(name="verify", memory=True, trigger="x")
    with pytest.raises(PolicyError, match="trigger=split needs react=recompute"):
        PolicySpec(name="verify", memory=True, trigger="split", react="inflate")
    with pytest.raises(PolicyError, match="t1 must be a number > 0"):
        PolicySpec(name="verify", t1_db=float("nan"))


NO_KEYS = "takes no keys (only verify takes keys; always takes order and merge); got"
BAD = [
    ("verfy", "unknown name 'verfy'; expected one of off, verify, always, oracle (aliases: "
              "verify-drop); did you mean 'verify'?"),
    ("fast", "unknown name 'fast'; expected one of off, verify, always, oracle (aliases: "
             "verify-drop)"),
    ("off+gate=glrt", f"off {NO_KEYS} gate"),
    ("always+react=drop", "always takes only the keys order and merge; got react"),
    ("oracle+memory=on", f"oracle {NO_KEYS} memory"),
    ("verify+gat=glrt", "unknown key 'gat'; the keys are gate, t1, t2, pfa, react, order, "
                        "merge, memory, clear, trigger, probation; did you mean 'gate'?"),
    ("verify+gate=mdl", "gate must be one of patent, k-only, std-only, glrt, patent-snr; "
                        "got 'mdl'"),
    ("verify+react=inflat", "react must be one of recompute, drop, inflate; got 'inflat'; "
                            "did you mean 'inflate'?"),
    ("verify+memory=yes", "memory must be one of off, on; got 'yes'"),
    ("verify+t1=abc", "t1 must be a number > 0 (K threshold [dB]); got 'abc'"),
    ("verify+t1=-1", "t1 must be a number > 0 (K threshold [dB]); got '-1'"),
    ("verify+t2=inf", "t2 must be a number > 0 (pair-angle std threshold [deg]); got 'inf'"),
    ("verify+gate=glrt+pfa=0.7", "pfa must be a number in (0, 0.5] (false-alarm rate); "
                                 "got '0.7'"),
    ("verify+memory=on+clear=0", "clear must be an int in [1, 1000] (reliable verdicts in a "
                                 "row); got '0'"),
    ("verify+memory=on+clear=2.5", "clear must be an int in [1, 1000] (reliable verdicts in "
                                   "a row); got '2.5'"),
    ("verify+gate=glrt+t1=19", "t1 does not apply to gate=glrt (it applies to gate=patent, "
                               "k-only)"),
    ("verify+gate=patent-snr+t1=19", "t1 does not apply to gate=patent-snr (it applies to "
                                     "gate=patent, k-only)"),
    ("verify+gate=k-only+t2=2", "t2 does not apply to gate=k-only (it applies to "
                                "gate=patent, std-only, patent-snr)"),
    ("verify+pfa=0.01", "pfa does not apply to gate=patent (it applies to gate=glrt)"),
    ("verify+clear=3", "clear applies only with memory=on"),
    ("verify+trigger=split", "trigger applies only with memory=on"),
    ("verify+memory=on+trigger=splt", "trigger must be one of flag, split; got 'splt'; did "
                                      "you mean 'split'?"),
    ("verify+memory=on+trigger=gate", "trigger must be one of flag, split; got 'gate'"),
    ("verify-drop+memory=on+trigger=split", "trigger=split needs react=recompute (only the "
                                            "two-source resolver decides the model order); "
                                            "got react=drop"),
    ("off+trigger=split", f"off {NO_KEYS} trigger"),
    ("off+react=recompute", f"off {NO_KEYS} react"),  # a key at its default value is still a key
    ("off+gate=patent", f"off {NO_KEYS} gate"),
    ("oracle+order=glrt", f"oracle {NO_KEYS} order"),
    ("always+memory=off", "always takes only the keys order and merge; got memory"),
    ("off+order=vehicle", f"off {NO_KEYS} order"),
    ("always+order=vehicle+memory=on", "always takes only the keys order and merge; got memory"),
    ("verify+order=vehicel", "order must be one of glrt, vehicle; got 'vehicel'; did you "
                             "mean 'vehicle'?"),
    ("verify-drop+order=vehicle", "order=vehicle needs react=recompute (only the two-source "
                                  "resolver splits a detection); got react=drop"),
    ("verify+merge=dominant", "merge applies only with order=vehicle (only the vehicle model "
                              "order merges a split); got order=glrt"),
    ("always+merge=dominant", "merge applies only with order=vehicle (only the vehicle model "
                              "order merges a split); got order=glrt"),
    ("verify+merge=ml", "merge applies only with order=vehicle (only the vehicle model order "
                        "merges a split); got order=glrt"),  # a key given is a key
    ("verify+order=vehicle+merge=strong", "merge must be one of ml, dominant; got 'strong'"),
    ("off+merge=ml", f"off {NO_KEYS} merge"),
    ("verify+probation=on", "probation applies only with memory=on"),
    ("verify+trigger=flag", "trigger applies only with memory=on"),
    ("verify+memory=on+probation=yes", "probation must be one of off, on; got 'yes'"),
    ("verify+gate", "expected key=value after '+'; got 'gate'"),
    ("verify+", "expected key=value after '+'; got ''"),
    ("verify+gate=glrt+gate=glrt", "key 'gate' given twice"),
    ("verify-drop+react=inflate", "key 'react' given twice"),
]


@pytest.mark.parametrize(("token", "problem"), BAD, ids=[b[0] for b in BAD])
def test_a_bad_token_is_one_line_naming_it(token, problem):
    with pytest.raises(PolicyError) as err:
        parse_policy(token)
    assert str(err.value) == f"policy {token!r}: {problem}"


@pytest.mark.parametrize(("token", "problem"), BAD[:8], ids=[b[0] for b in BAD[:8]])
def test_a_bad_token_on_the_command_line_is_exit_2(token, problem, capsys, tmp_path):
    assert main(["run", "--scenario", "cut-in-v1", "--policy", token, "--out",
                 str(tmp_path)]) == 2
    assert capsys.readouterr().err == (f"acc-harness: error: argument --policy: policy "
                                       f"{token!r}: {problem}\n")
    assert not any(tmp_path.iterdir())


def test_the_policies_command_lists_names_aliases_and_keys(capsys):
    assert main(["policies"]) == 0
    out = capsys.readouterr().out
    assert "off, verify, always, oracle" in out and "verify-drop = verify+react=drop" in out
    for line in ("gate       patent | k-only | std-only | glrt | patent-snr; default patent",
                 "react      recompute | drop | inflate; default recompute",
                 "memory     off | on; default off",
                 f"clear      an int in [1, 1000] (reliable verdicts in a row); default "
                 f"{DEFAULT_CLEAR}; for verify, memory=on",
                 "pfa        a number in (0, 0.5] (false-alarm rate); default 0.01; for verify, "
                 "gate=glrt",
                 "trigger    flag | split; default split with react=recompute, flag with the "
                 "others; for verify, memory=on (split: react=recompute)",
                 "probation  off | on; default on; for verify, memory=on",
                 "order      glrt | vehicle; default glrt; for verify (react=recompute), "
                 "always",
                 "merge      ml | dominant; default ml; for verify and always, order=vehicle"):
        assert line in out
    assert main(["policies", "verify-drop", "verify+t1=19.50"]) == 0
    assert capsys.readouterr().out == "verify+react=drop\nverify+t1=19.5\n"
    assert main(["policies", "off+gate=glrt"]) == 2
    assert capsys.readouterr().err == ("acc-harness: error: argument SPEC: policy "
                                       "'off+gate=glrt': off takes no keys (only verify takes "
                                       "keys; always takes order and merge); got gate\n")


def test_verifier_option_is_sugar_for_the_gate_key():
    assert with_gate("verify", "glrt") == "verify+gate=glrt"
    assert with_gate("verify-drop", "k-only") == "verify+gate=k-only+react=drop"
    assert with_gate("off", "glrt") == "off"
    assert with_gate("verify+gate=glrt", "glrt") == "verify+gate=glrt"
    assert with_gate("verify", None) == "verify"
    with pytest.raises(PolicyError, match="names gate=glrt and --verifier says k-only"):
        with_gate("verify+gate=glrt", "k-only")
    with pytest.raises(PolicyError, match="names gate=patent and --verifier says glrt"):
        with_gate("verify+gate=patent", "glrt")
    with pytest.raises(PolicyError, match="t1 does not apply to gate=glrt"):
        with_gate("verify+t1=19", "glrt")


def test_compare_refuses_two_policies_that_verifier_makes_one(capsys, tmp_path):
    assert main(["compare", "--scenario", "cut-in-v1", "--seeds", "1", "--policies",
                 "verify,verify+gate=glrt", "--verifier", "glrt", "--out", str(tmp_path)]) == 2
    assert "makes two policies the same" in capsys.readouterr().err


RADAR = RadarConfig()


@pytest.mark.parametrize(("token", "gate", "reaction"), [
    ("verify", AngleVerifier, TwoSourceResolver),
    ("verify-drop", AngleVerifier, DropResolver),
    ("verify+react=inflate", AngleVerifier, InflateResolver),
    ("verify+gate=k-only", KOnlyDetector, TwoSourceResolver),
    ("verify+gate=std-only", StdOnlyDetector, TwoSourceResolver),
    ("verify+gate=glrt", GlrtDetector, TwoSourceResolver),
    ("verify+gate=patent-snr", PatentSnrDetector, TwoSourceResolver),
])
def test_each_spec_builds_its_chain(token, gate, reaction):
    proc = build_angle_processor(token, RADAR)
    inner = proc.verifier.detector if isinstance(proc.verifier, DetectorVerifier) \
        else proc.verifier
    assert type(inner) is gate and type(proc.resolver) is reaction


def test_thresholds_of_the_spec_reach_the_gate():
    proc = build_angle_processor("verify+t1=19.5+t2=2", RADAR)
    assert (proc.verifier.config.k_threshold_db, proc.verifier.config.std_threshold_deg) \
        == (19.5, 2.0)
    assert build_angle_processor("verify+gate=k-only+t1=7", RADAR).verifier.detector.threshold \
        == -7.0
    assert build_angle_processor("verify+gate=std-only+t2=0.4",
                                 RADAR).verifier.detector.threshold == 0.4
    glrt = build_angle_processor("verify+gate=glrt+pfa=0.001", RADAR).verifier.detector
    assert glrt.pfa == 0.001
    snr = build_angle_processor("verify+gate=patent-snr+t2=0.9", RADAR).verifier.detector
    assert snr.table.std_threshold_deg == 0.9
    assert build_angle_processor("oracle", RADAR) is None
    assert build_angle_processor("off", RADAR).verifier is None
    always = build_angle_processor("always", RADAR)
    assert always.verifier is None and type(always.resolver) is TwoSourceResolver
    assert always.order is None and build_angle_processor("verify", RADAR).order is None


@pytest.mark.parametrize("token", ["always+order=vehicle", "verify+order=vehicle",
                                   "verify+gate=glrt+order=vehicle+memory=on"])
def test_order_vehicle_puts_the_vehicle_model_order_in_the_chain(token):
    """(and merge=dominant its merge rule: test_merge_dominant_sets_the_orders_merge_rule)"""
    from radar.order import VehicleModelOrder, VehicleOrderConfig

    proc = build_angle_processor(token, RADAR)
    assert type(proc.order) is VehicleModelOrder and proc.order.config == VehicleOrderConfig()
    assert type(proc.resolver) is TwoSourceResolver


@pytest.mark.parametrize(("token", "canonical"), [
    ("verify+memory=on+merge=dominant+order=vehicle",
     "verify+order=vehicle+merge=dominant+memory=on"),
    ("always+merge=dominant+order=vehicle", "always+order=vehicle+merge=dominant"),
    ("verify+order=vehicle+merge=ml", "verify+order=vehicle"),  # the default is left out
])
def test_merge_dominant_sets_the_orders_merge_rule(token, canonical):
    from radar.order import VehicleOrderConfig

    spec = parse_policy(token)
    assert spec.canonical == canonical
    proc = build_angle_processor(token, RADAR)
    assert proc.order.config == VehicleOrderConfig(merge=spec.merge_rule)

