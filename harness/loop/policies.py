"""The perception policies compared by the harness: one token names a whole angle chain.

A policy token is ``NAME`` or ``NAME+key=value+...`` (:func:`parse_policy`), the same on every
command (``run``, ``compare``, ``bench``, ``load``, ``regress``, ``policies``), in suite files
and in the gym env:

===========  ==================================================================================
name         angle chain
===========  ==================================================================================
``off``      the ML angle goes straight to the tracker
``verify``   a gate on every detection; its reaction on the detections it flags unreliable
``always``   the two-source resolver on every detection: the cost ceiling
``oracle``   no radar: the ACC follows the ground-truth lead
===========  ==================================================================================

Only ``verify`` takes keys, and ``always`` takes ``order`` and ``merge`` (``off+gate=glrt`` is
refused):

==========  ===============================================  ==========================
key         meaning                                          default
==========  ===============================================  ==========================
``gate``    patent (TW I470257 AND rule), k-only (K > T1),   patent
            std-only (pair-angle std < T2), glrt (single-
            source ML residual, chi-square), patent-snr
            (AND rule, T1 per SNR bin from the thresholds
            file's ``snr_gate`` table)
``t1``      K threshold [dB] (patent, k-only)                the thresholds file's
``t2``      pair-angle std threshold [deg] (patent,           the thresholds file's (for
            std-only, patent-snr)                            patent-snr: its table's)
``pfa``     single-target false-alarm rate (glrt)            0.01
``react``   recompute (two-source ML), drop (range and        recompute
            range rate only), inflate (ML angle, variance
            widened by one beamwidth / sqrt 12)
``order``   the model order of a split (react=recompute,       :data:`DEFAULT_ORDER`
            and always): glrt (the resolver's GLRT: two
            point sources against white noise), vehicle
            (then one vehicle unless the two sources are
            farther apart than one vehicle outline and the
            weaker has real power; :mod:`radar.order`)
``merge``   what a split the vehicle order merges hands   :data:`DEFAULT_MERGE`
            on (order=vehicle): ml (the single-source ML
            angle), dominant (the split's stronger source;
            :mod:`radar.order`)
``memory``  on: the verdict lives on the track               off
            (:mod:`harness.loop.perception`)
``clear``   reliable verdicts in a row that clear a track    :data:`DEFAULT_CLEAR`
            (memory=on)
``trigger`` what puts a track under memory (memory=on):      split with react=recompute,
            flag (a detection the gate flagged), split (a    flag with the others
            detection handed on as two angles by the chain's (:func:`default_trigger`)
            model order, ``order``; needs react=recompute)
``probation`` on: a new track starts under memory          on
            (memory=on)                                      (:data:`DEFAULT_PROBATION`)
==========  ===============================================  ==========================

Aliases (today's names): ``verify-drop`` is ``verify+react=drop``.

The canonical token (:attr:`PolicySpec.canonical`) is what outputs are keyed by (run folders,
summaries, bench jobs, goldens): keys in the order of the table, defaults left out, numbers in
their shortest form (``%.12g``: ``t1=19.50`` and ``t1=19.5`` are ``t1=19.5``). So ``off``,
``verify``, ``always`` and ``oracle`` are their own canonical tokens and the goldens keyed by
them keep their keys; ``verify-drop`` canonicalises to ``verify+react=drop``.

The ``--verifier X`` option of ``run`` and ``compare`` is sugar for ``+gate=X`` on every
``verify`` token that names no gate (:func:`with_gate`); one that names another gate is refused.

Every error is one line that names the token and lists the valid choices
(:class:`PolicyError`, exit code 2 on the command line).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, replace

from harness.errors import InputError
from radar.calibration import default_verifier_config, load_snr_gate_table
from radar.config import RadarConfig
from radar.detectors import (
    GLRT_DEFAULT_PFA,
    DetectorVerifier,
    GlrtDetector,
    KOnlyDetector,
    PatentSnrDetector,
    StdOnlyDetector,
)
from radar.estimate import MlAngleEstimator
from radar.order import DEFAULT_MERGE, MERGES, ORDERS, VehicleModelOrder, VehicleOrderConfig
from radar.pipeline import AngleProcessor
from radar.resolve import REACTIONS, DropResolver, InflateResolver, TwoSourceResolver
from radar.verify import AngleVerifier, VerifierConfig

__all__ = ["NAMES", "ALIASES", "POLICIES", "GATES", "VERIFIERS", "KEYS", "DEFAULT_CLEAR",
           "TRIGGERS", "default_trigger", "DEFAULT_PROBATION", "ORDERS", "DEFAULT_ORDER",
           "MERGES", "DEFAULT_MERGE",
           "PolicySpec", "PolicyError", "parse_policy", "canonical_policy", "with_gate",
           "policy_table", "build_angle_processor"]

NAMES = ("off", "verify", "always", "oracle")
ALIASES = {"verify-drop": "verify+react=drop"}
# every bare token accepted, in the project's table order (names and aliases)
POLICIES = ("off", "verify", "verify-drop", "always", "oracle")
GATES = ("patent", "k-only", "std-only", "glrt", "patent-snr")
VERIFIERS = GATES  # the choices of --verifier (sugar for +gate=)
MEMORY = ("off", "on")
KEYS = ("gate", "t1", "t2", "pfa", "react", "order", "merge", "memory", "clear", "trigger",
        "probation")
# the keys always takes (the resolver on every detection: its model order and what a merge
# hands on)
_ALWAYS_KEYS = ("order", "merge")
# The model order of a split (radar.order): "glrt" is the resolver's own decision.
DEFAULT_ORDER = "glrt"
# What puts a track under memory (harness.loop.perception.VerdictMemory): "flag", a detection
# the gate flagged; "split", a detection the chain hands on as two sources (the resolver's GLRT
# model order, radar.resolve, and with order=vehicle the vehicle test, radar.order), so that a
# single car the gate falsely flags, which the chain usually calls one source, does not hold
# its track under memory.
TRIGGERS = ("flag", "split")
# Whether a new track starts under memory (as if its birth detection were flagged): a track born
# on a merged cell the gate missed would otherwise take merged ML angles, whose spread with the
# two cars' relative phase makes a large lateral velocity, until the first flag.
PROBATION = ("off", "on")
# Defaults chosen on development seeds 100-109 of masked-lead-v1 and twin-adjacent-v1 (extended
# model; docs/angles.md, "Policies as specs and the verdict memory"): of flag / split x
# probation off / on, split + on is the only one whose ID switches on masked-lead-v1 match
# always's (paired difference -0.7 +- 2.8 per run, against +7.0 +- 5.9 for flag + off), at 84 %
# of always's resolver calls (flag + off: 74 %).
DEFAULT_PROBATION = True


def default_trigger(react: str) -> str:
    """The memory's trigger when the spec names none: ``split`` when the reaction is the
    two-source resolver (``recompute``, which decides the model order), ``flag`` otherwise."""
    return "split" if react == "recompute" else "flag"
# Reliable verdicts in a row that clear a track's memory. If the gate misses an overlap frame
# with probability m, independently, a track on a persistent overlap clears (and hands the
# merged ML angle on again) after k misses in a row: m^k per chance. In traffic the shipped
# patent gate flags 0.506 of overlap cells on the extended vehicle model (docs/angles.md,
# "Traffic", `acc-harness calibrate --traffic-seeds 4`), so m = 0.494: k = 4 leaves 0.060,
# k = 5 0.029 (point model: 0.530 flagged, m = 0.47, k = 4 leaves 0.049). k = 5 is the smallest
# length that leaves under 5 % on the extended model, the default the thresholds are for.
DEFAULT_CLEAR = 5
MAX_CLEAR = 1000  # frames of 0.05 s: 50 s; far beyond any sensible memory

_T1_GATES = ("patent", "k-only")
_T2_GATES = ("patent", "std-only", "patent-snr")
_PFA_GATES = ("glrt",)
_VALUE_HELP = {
    "gate": "one of " + ", ".join(GATES),
    "t1": "a number > 0 (K threshold [dB])",
    "t2": "a number > 0 (pair-angle std threshold [deg])",
    "pfa": "a number in (0, 0.5] (false-alarm rate)",
    "react": "one of " + ", ".join(REACTIONS),
    "order": "one of " + ", ".join(ORDERS),
    "merge": "one of " + ", ".join(MERGES),
    "memory": "one of " + ", ".join(MEMORY),
    "clear": f"an int in [1, {MAX_CLEAR}] (reliable verdicts in a row)",
    "trigger": "one of " + ", ".join(TRIGGERS),
    "probation": "one of " + ", ".join(PROBATION),
}


class PolicyError(InputError):
    """A policy token that names no valid angle chain (one line, exit code 2)."""


def _number(x: float) -> str:
    """The canonical text of a number: shortest of %.12g (19.50 -> 19.5, 0.0100 -> 0.01)."""
    return f"{x:.12g}"


def _no_keys(name: str, keys: list[str]) -> str:
    """The one wording for keys a name does not take."""
    if name == "always":
        return f"always takes only the keys order and merge; got {', '.join(keys)}"
    return f"{name} takes no keys (only verify takes keys; always takes order and merge); " \
        f"got " + ", ".join(keys)


def _problem(name: str, gate: str, t1, t2, pfa, react: str, memory: bool, clear,
             trigger: str | None = None, probation: bool | None = None,
             order: str = DEFAULT_ORDER, merge: str | None = None) -> str | None:
    """What is wrong with these values, in words (None: a valid spec)."""
    if name not in NAMES:
        return (f"unknown policy name {name!r}; expected one of {', '.join(NAMES)} "
                f"(aliases: {', '.join(ALIASES)})")
    given = [k for k, v in (("gate", gate != "patent"), ("t1", t1 is not None),
                            ("t2", t2 is not None), ("pfa", pfa is not None),
                            ("react", react != "recompute"), ("order", order != DEFAULT_ORDER),
                            ("merge", merge is not None),
                            ("memory", memory),
                            ("clear", clear is not None),
                            ("trigger", trigger is not None),
                            ("probation", probation is not None)) if v]
    if name == "always" and [k for k in given if k not in _ALWAYS_KEYS]:
        return _no_keys(name, [k for k in given if k not in _ALWAYS_KEYS])
    if name not in ("verify", "always") and given:
        return _no_keys(name, given)
    if gate not in GATES:
        return f"gate must be {_VALUE_HELP['gate']}; got {gate!r}"
    if react not in REACTIONS:
        return f"react must be {_VALUE_HELP['react']}; got {react!r}"
    if order not in ORDERS:
        return f"order must be {_VALUE_HELP['order']}; got {order!r}"
    if order != DEFAULT_ORDER and react != "recompute":
        return (f"order={order} needs react=recompute (only the two-source resolver splits "
                f"a detection); got react={react}")
    if merge is not None:
        if merge not in MERGES:
            return f"merge must be {_VALUE_HELP['merge']}; got {merge!r}"
        if order != "vehicle":  # as trigger without memory: a key given is a key
            return (f"merge applies only with order=vehicle (only the vehicle model order "
                    f"merges a split); got order={order}")
    for key, value, gates in (("t1", t1, _T1_GATES), ("t2", t2, _T2_GATES),
                              ("pfa", pfa, _PFA_GATES)):
        if value is not None and gate not in gates:
            return (f"{key} does not apply to gate={gate} (it applies to gate="
                    f"{', '.join(gates)})")
    for key, value in (("t1", t1), ("t2", t2)):
        if value is not None and not (isinstance(value, float) and math.isfinite(value)
                                      and value > 0):
            return f"{key} must be {_VALUE_HELP[key]}; got {value!r}"
    if pfa is not None and not (isinstance(pfa, float) and 0 < pfa <= 0.5):
        return f"pfa must be {_VALUE_HELP['pfa']}; got {pfa!r}"
    if not isinstance(memory, bool):
        return f"memory must be {_VALUE_HELP['memory']}; got {memory!r}"
    if clear is not None:
        if not memory:
            return "clear applies only with memory=on"
        if isinstance(clear, bool) or not isinstance(clear, int) or not 1 <= clear <= MAX_CLEAR:
            return f"clear must be {_VALUE_HELP['clear']}; got {clear!r}"
    if trigger is not None:
        if trigger not in TRIGGERS:
            return f"trigger must be {_VALUE_HELP['trigger']}; got {trigger!r}"
        if not memory:
            return "trigger applies only with memory=on"
        if trigger == "split" and react != "recompute":
            return (f"trigger=split needs react=recompute (only the two-source resolver "
                    f"decides the model order); got react={react}")
    if probation is not None:
        if not isinstance(probation, bool):
            return f"probation must be {_VALUE_HELP['probation']}; got {probation!r}"
        if not memory:
            return "probation applies only with memory=on"
    return None


@dataclass(frozen=True, kw_only=True)
class PolicySpec:
    """One angle chain, validated (see the module docstring for the keys).

    ``name``: one of :data:`NAMES`; ``gate``: one of :data:`GATES`; ``t1_db`` [dB],
    ``t2_deg`` [deg]: explicit thresholds (None: the thresholds file's); ``pfa``: the GLRT's
    false-alarm rate (None: :data:`radar.detectors.GLRT_DEFAULT_PFA`); ``react``: one of
    :data:`radar.resolve.REACTIONS`; ``memory``: the verdict lives on the track; ``clear``:
    reliable verdicts in a row that clear it (None: :data:`DEFAULT_CLEAR`); ``trigger``: one
    of :data:`TRIGGERS`, what puts a track under memory (None: :func:`default_trigger`);
    ``probation``: a new track starts under memory (None: :data:`DEFAULT_PROBATION`);
    ``order``: one of :data:`radar.order.ORDERS`, the model order of a split; ``merge``: one
    of :data:`radar.order.MERGES`, what a split the vehicle order merges hands on (None:
    :data:`DEFAULT_MERGE`).
    Defaults equal to the defaults are normalised away (``pfa=0.01`` is ``pfa=None``), so two
    specs of one chain compare equal and have one :attr:`canonical` token."""

    name: str
    gate: str = "patent"
    t1_db: float | None = None
    t2_deg: float | None = None
    pfa: float | None = None
    react: str = "recompute"
    memory: bool = False
    clear: int | None = None
    trigger: str | None = None
    probation: bool | None = None
    order: str = DEFAULT_ORDER
    merge: str | None = None

    def __post_init__(self) -> None:
        for f in ("t1_db", "t2_deg", "pfa"):  # ints are numbers too
            v = getattr(self, f)
            if isinstance(v, int) and not isinstance(v, bool):
                object.__setattr__(self, f, float(v))
        if self.pfa is not None and self.pfa == GLRT_DEFAULT_PFA:
            object.__setattr__(self, "pfa", None)
        if self.clear is not None and self.clear == DEFAULT_CLEAR \
                and not isinstance(self.clear, bool):
            object.__setattr__(self, "clear", None)
        if self.memory is True and self.trigger == default_trigger(self.react):
            object.__setattr__(self, "trigger", None)
        if self.memory is True and self.probation is DEFAULT_PROBATION:
            object.__setattr__(self, "probation", None)
        if self.order == "vehicle" and self.merge == DEFAULT_MERGE:
            object.__setattr__(self, "merge", None)
        problem = _problem(self.name, self.gate, self.t1_db, self.t2_deg, self.pfa, self.react,
                           self.memory, self.clear, self.trigger, self.probation, self.order,
                           self.merge)
        if problem is not None:
            raise PolicyError(f"invalid PolicySpec: {problem}")

    @property
    def canonical(self) -> str:
        """The token outputs are keyed by: keys in :data:`KEYS` order, defaults left out."""
        parts = [self.name]
        if self.gate != "patent":
            parts.append(f"gate={self.gate}")
        if self.t1_db is not None:
            parts.append(f"t1={_number(self.t1_db)}")
        if self.t2_deg is not None:
            parts.append(f"t2={_number(self.t2_deg)}")
        if self.pfa is not None:
            parts.append(f"pfa={_number(self.pfa)}")
        if self.react != "recompute":
            parts.append(f"react={self.react}")
        if self.order != DEFAULT_ORDER:
            parts.append(f"order={self.order}")
        if self.merge is not None:
            parts.append(f"merge={self.merge}")
        if self.memory:
            parts.append("memory=on")
        if self.clear is not None:
            parts.append(f"clear={self.clear}")
        if self.trigger is not None:
            parts.append(f"trigger={self.trigger}")
        if self.probation is not None:
            parts.append(f"probation={'on' if self.probation else 'off'}")
        return "+".join(parts)

    @property
    def has_radar(self) -> bool:
        """False for the oracle (no radar, no tracker)."""
        return self.name != "oracle"

    @property
    def verifies(self) -> bool:
        """Whether the chain runs a gate (the verify policies)."""
        return self.name == "verify"

    @property
    def clear_frames(self) -> int:
        """``clear`` with its default filled in."""
        return DEFAULT_CLEAR if self.clear is None else self.clear

    @property
    def memory_trigger(self) -> str:
        """``trigger`` with its default filled in (:func:`default_trigger`)."""
        return default_trigger(self.react) if self.trigger is None else self.trigger

    @property
    def memory_probation(self) -> bool:
        """``probation`` with its default filled in."""
        return DEFAULT_PROBATION if self.probation is None else self.probation

    @property
    def merge_rule(self) -> str:
        """``merge`` with its default filled in."""
        return DEFAULT_MERGE if self.merge is None else self.merge

    @property
    def glrt_pfa(self) -> float:
        """``pfa`` with its default filled in."""
        return GLRT_DEFAULT_PFA if self.pfa is None else self.pfa

    def __str__(self) -> str:
        return self.canonical


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _parse_value(key: str, text: str):
    """The typed value of ``key=text``, or raise ValueError with the wording of the problem."""
    bad = ValueError(f"{key} must be {_VALUE_HELP[key]}; got {text!r}")
    if key in ("gate", "react", "order", "merge", "memory", "trigger", "probation"):
        choices = {"gate": GATES, "react": REACTIONS, "order": ORDERS, "merge": MERGES,
                   "memory": MEMORY, "trigger": TRIGGERS, "probation": PROBATION}[key]
        if text not in choices:
            raise ValueError(f"{key} must be {_VALUE_HELP[key]}; got {text!r}"
                             + _suggest(text, choices))
        return text == "on" if key in ("memory", "probation") else text
    if key == "clear":
        try:
            value = int(text)
        except ValueError:
            raise bad from None
        if not 1 <= value <= MAX_CLEAR:
            raise bad
        return value
    try:
        value = float(text)
    except ValueError:
        raise bad from None
    ok = math.isfinite(value) and (0 < value <= 0.5 if key == "pfa" else value > 0)
    if not ok:
        raise bad
    return value


_FIELD = {"gate": "gate", "t1": "t1_db", "t2": "t2_deg", "pfa": "pfa", "react": "react",
          "order": "order", "merge": "merge",
          "memory": "memory", "clear": "clear", "trigger": "trigger",
          "probation": "probation"}


def parse_policy(token: str) -> PolicySpec:
    """The :class:`PolicySpec` of a token ``NAME`` or ``NAME+key=value+...`` (an alias
    expands first; keys in any order). Raises :class:`PolicyError`, one line:
    ``policy 'verify+gate=mdl': gate must be one of patent, k-only, ...; got 'mdl'``."""
    if isinstance(token, PolicySpec):
        return token
    if not isinstance(token, str):
        raise PolicyError(f"a policy must be a string such as 'verify+gate=glrt'; "
                          f"got {token!r}")
    text = token.strip()
    head, *rest = text.split("+")
    if head in ALIASES:
        head, *more = ALIASES[head].split("+")
        rest = more + rest
    where = f"policy {token!r}"
    if head not in NAMES:
        raise PolicyError(f"{where}: unknown name {head!r}; expected one of "
                          f"{', '.join(NAMES)} (aliases: {', '.join(ALIASES)})"
                          + _suggest(head, [*NAMES, *ALIASES]))
    values: dict[str, object] = {}
    for part in rest:
        key, eq, value = part.partition("=")
        if not eq or not key or not value:
            raise PolicyError(f"{where}: expected key=value after '+'; got {part!r}")
        if key not in KEYS:
            raise PolicyError(f"{where}: unknown key {key!r}; the keys are "
                              f"{', '.join(KEYS)}" + _suggest(key, KEYS))
        if key in values:
            raise PolicyError(f"{where}: key {key!r} given twice")
        try:
            values[key] = _parse_value(key, value)
        except ValueError as exc:
            raise PolicyError(f"{where}: {exc}") from None
    # the keys a name takes, by name (a key given at its default value is still a key)
    if head not in ("verify", "always") and values:
        raise PolicyError(f"{where}: {_no_keys(head, list(values))}")
    if head == "always" and set(values) - set(_ALWAYS_KEYS):
        raise PolicyError(f"{where}: "
                          f"{_no_keys(head, [k for k in values if k not in _ALWAYS_KEYS])}")
    kwargs = {_FIELD[k]: v for k, v in values.items()}
    problem = _problem(head, kwargs.get("gate", "patent"), kwargs.get("t1_db"),
                       kwargs.get("t2_deg"), kwargs.get("pfa"),
                       kwargs.get("react", "recompute"), kwargs.get("memory", False),
                       kwargs.get("clear"), kwargs.get("trigger"), kwargs.get("probation"),
                       kwargs.get("order", DEFAULT_ORDER), kwargs.get("merge"))
    if problem is not None:
        raise PolicyError(f"{where}: {problem}")
    return PolicySpec(name=head, **kwargs)


def canonical_policy(token: str | PolicySpec) -> str:
    """The canonical token of ``token`` (see :func:`parse_policy`)."""
    return parse_policy(token).canonical


def with_gate(token: str | PolicySpec, gate: str | None) -> str:
    """``--verifier`` as sugar: the canonical token of ``token`` with ``gate=`` set when it is
    a verify policy that names none. ``gate`` None leaves the token as it is; a verify token
    that already names another gate is refused."""
    spec = parse_policy(token)
    if gate is None or not spec.verifies:
        return spec.canonical
    if gate not in GATES:
        raise PolicyError(f"--verifier must be one of {', '.join(GATES)}; got {gate!r}")
    named = spec.gate != "patent" if isinstance(token, PolicySpec) else "gate=" in token
    if named and spec.gate != gate:
        raise PolicyError(f"policy {str(token)!r} names gate={spec.gate} and --verifier "
                          f"says {gate}; give the gate once (in the policy)")
    try:
        return replace(spec, gate=gate).canonical
    except PolicyError as exc:  # e.g. t1 given with --verifier glrt
        raise PolicyError(f"policy {str(token)!r} with --verifier {gate}: "
                          f"{str(exc).removeprefix('invalid PolicySpec: ')}") from None


def policy_table() -> dict:
    """What ``acc-harness policies`` prints: names, aliases, keys with choices and defaults."""
    return {
        "names": list(NAMES),
        "aliases": dict(ALIASES),
        "keys": {
            "gate": {"choices": list(GATES), "default": "patent", "applies": "verify"},
            "t1": {"choices": _VALUE_HELP["t1"], "default": "the thresholds file's",
                   "applies": "verify, gate=" + "|".join(_T1_GATES)},
            "t2": {"choices": _VALUE_HELP["t2"], "default": "the thresholds file's",
                   "applies": "verify, gate=" + "|".join(_T2_GATES)},
            "pfa": {"choices": _VALUE_HELP["pfa"], "default": _number(GLRT_DEFAULT_PFA),
                    "applies": "verify, gate=" + "|".join(_PFA_GATES)},
            "react": {"choices": list(REACTIONS), "default": "recompute", "applies": "verify"},
            "order": {"choices": list(ORDERS), "default": DEFAULT_ORDER,
                      "applies": "verify (react=recompute), always"},
            "merge": {"choices": list(MERGES), "default": DEFAULT_MERGE,
                      "applies": "verify and always, order=vehicle"},
            "memory": {"choices": list(MEMORY), "default": "off", "applies": "verify"},
            "clear": {"choices": _VALUE_HELP["clear"], "default": str(DEFAULT_CLEAR),
                      "applies": "verify, memory=on"},
            "trigger": {"choices": list(TRIGGERS),
                        "default": "split with react=recompute, flag with the others",
                        "applies": "verify, memory=on (split: react=recompute)"},
            "probation": {"choices": list(PROBATION), "default": "on",
                          "applies": "verify, memory=on"},
        },
    }


def build_angle_processor(policy: str | PolicySpec, radar: RadarConfig,
                          verifier_config: VerifierConfig | None = None) -> AngleProcessor | None:
    """The angle chain of ``policy`` (a token or a :class:`PolicySpec`); None for ``oracle``.
    ``verifier_config``: T1, T2 (and the ``snr_gate`` table) of a thresholds file (None: the
    shipped one); the spec's ``t1``, ``t2`` override them. ``memory`` is not part of the
    angle chain: :class:`harness.loop.perception.RadarPerception` keeps it."""
    spec = parse_policy(policy)
    if not spec.has_radar:
        return None
    array = radar.array
    estimator = MlAngleEstimator(array)
    common = dict(array=array, waveform=radar.waveform, estimator=estimator)
    if spec.name == "off":
        return AngleProcessor(**common)
    order = (VehicleModelOrder(array, VehicleOrderConfig(merge=spec.merge_rule))
             if spec.order == "vehicle" else None)
    if spec.name == "always":
        return AngleProcessor(**common, resolver=TwoSourceResolver(array), order=order)
    cfg = verifier_config or default_verifier_config()
    t1 = cfg.k_threshold_db if spec.t1_db is None else spec.t1_db
    t2 = cfg.std_threshold_deg if spec.t2_deg is None else spec.t2_deg
    if spec.gate == "glrt":
        verifier = DetectorVerifier(GlrtDetector(array, pfa=spec.glrt_pfa))
    elif spec.gate == "k-only":
        verifier = DetectorVerifier(KOnlyDetector(array, k_threshold_db=t1))
    elif spec.gate == "std-only":
        verifier = DetectorVerifier(StdOnlyDetector(array, std_threshold_deg=t2))
    elif spec.gate == "patent-snr":
        table = getattr(cfg, "snr_gate", None) or load_snr_gate_table()
        if spec.t2_deg is not None:
            table = replace(table, std_threshold_deg=spec.t2_deg)
        verifier = DetectorVerifier(PatentSnrDetector(array, table=table))
    else:
        verifier = AngleVerifier(array, replace(cfg, k_threshold_db=t1, std_threshold_deg=t2))
    resolver = {"recompute": TwoSourceResolver, "drop": DropResolver,
                "inflate": InflateResolver}[spec.react](array)
    return AngleProcessor(**common, verifier=verifier, resolver=resolver, order=order)
