"""The result store of a sweep: one JSON file per run, written atomically, and a manifest.

Layout of a sweep folder::

    manifest.json          command, package versions, the sweep's config and its hash
    runs/<key>.json        one run: status "ok" (metrics, timing) or "failed" (traceback)

A run's key (:func:`run_key`) is stable: ``<scenario>__<policy>__seed<seed>``. Every file is
written to a temporary file in the same folder and then ``os.replace``-d, so a sweep killed at
any instant leaves only whole result files (and perhaps a stray ``.*.tmp``, ignored).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path

from harness.report import json_ready, write_atomic

__all__ = ["run_key", "ResultStore", "package_versions", "config_hash", "MANIFEST_NAME",
           "TRACKED_PACKAGES"]

MANIFEST_NAME = "manifest.json"
# The distributions whose versions can change a run's numbers (plus the sweep executors).
TRACKED_PACKAGES = ("acc-harness", "numpy", "scipy", "highway-env", "gymnasium", "filterpy",
                    "matplotlib", "tqdm", "dask", "distributed")


def run_key(scenario: str, policy: str, seed: int) -> str:
    """The stable file stem of one run."""
    return f"{scenario}__{policy}__seed{seed:06d}"


def package_versions(names: Iterable[str] = TRACKED_PACKAGES) -> dict[str, str | None]:
    """Installed versions (None: not installed) and the Python version."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def config_hash(config: Mapping) -> str:
    """SHA-256 of the canonical JSON of a sweep's configuration (hex, 16 characters)."""
    text = json.dumps(json_ready(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class ResultStore:
    """A sweep folder: the manifest and one result file per run."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.runs_dir = self.root / "runs"

    def path(self, key: str) -> Path:
        return self.runs_dir / f"{key}.json"

    def write_manifest(self, *, command: str, config: Mapping) -> dict:
        """Write (or, on a resume, rewrite) the manifest; ``commands`` keeps every command
        that worked on the folder, ``versions`` are this command's."""
        old = self.read_manifest() or {}
        doc = {"command": command, "commands": [*old.get("commands", []), command],
               "argv": sys.argv, "versions": package_versions(),
               "config": json_ready(config), "config_hash": config_hash(config)}
        write_atomic(self.root / MANIFEST_NAME, json.dumps(doc, indent=2, sort_keys=True)
                     + "\n")
        return doc

    def read_manifest(self) -> dict | None:
        path = self.root / MANIFEST_NAME
        if not path.exists():
            return None
        return json.loads(path.read_text(encoding="utf-8"))

    def write_result(self, doc: Mapping) -> Path:
        path = self.path(doc["key"])
        write_atomic(path, json.dumps(json_ready(doc), indent=2, sort_keys=True) + "\n")
        return path

    def read_result(self, key: str) -> dict | None:
        path = self.path(key)
        if not path.exists():
            return None
        return json.loads(path.read_text(encoding="utf-8"))

    def status(self, key: str) -> str | None:
        """``"ok"``, ``"failed"`` or None (never run, or killed before its file was written)."""
        doc = self.read_result(key)
        return None if doc is None else doc.get("status")

    def results(self) -> list[dict]:
        """Every result file, sorted by key."""
        if not self.runs_dir.is_dir():
            return []
        return [json.loads(p.read_text(encoding="utf-8"))
                for p in sorted(self.runs_dir.glob("*.json"))]
