"""The one error type of the scenarios package.

Two message styles, both one line:

- a value given in Python (constructing a dataclass) uses the project template::

      the 'speed_mps' parameter of EgoSpec must be a float in [0, 60]; got 80

- a value read from a scenario file names the file and the dotted path of the key::

      lead.toml: ego.speed_mps = 80 is outside [0, 60]
      lead.toml: unknown key 'spead_mps' in [ego]; did you mean 'speed_mps'?
"""

from __future__ import annotations

__all__ = ["ScenarioError"]


class ScenarioError(ValueError):
    """A scenario (file or object) is invalid. The message is a single line that names the
    field, the value and what was expected (and, for files, the file)."""
