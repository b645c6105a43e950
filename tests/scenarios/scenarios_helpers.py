"""Helpers for the scenarios tests: a small valid scenario file and Python-built scenarios."""

from __future__ import annotations

from pathlib import Path

from scenarios.schema import ActorSpec, EgoSpec, IdmBehaviour, RoadSpec, Scenario

BASE_TOML = """\
name = "test-v1"
description = "A test scenario"
duration_s = 20.0

[road]
lanes = 3
length_m = 1500.0

[ego]
lane = 1
speed_mps = 25.0
set_speed_mps = 27.0
time_gap_s = 1.8

[[actors]]
id = "lead"
lane = 1
offset_m = 50.0
speed_mps = 24.0
behaviour = { type = "idm" }
"""


def write(tmp_path: Path, text: str, name: str = "test-v1.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def make_scenario(*actors: ActorSpec, lanes: int = 3, length_m: float = 2000.0,
                  ego_lane: int = 1, ego_speed_mps: float = 25.0, duration_s: float = 20.0,
                  **kwargs: object) -> Scenario:
    """A straight-road scenario built in Python (``kwargs`` go to Scenario; ``road=`` may
    replace the road)."""
    road = kwargs.pop("road", RoadSpec(lanes=lanes, length_m=length_m))
    return Scenario(name="test-v1", description="A test scenario", duration_s=duration_s,
                    road=road,
                    ego=EgoSpec(lane=ego_lane, speed_mps=ego_speed_mps,
                                set_speed_mps=ego_speed_mps, time_gap_s=1.8),
                    actors=actors, **kwargs)


def idm(actor_id: str, lane: int, offset_m: float, speed_mps: float, **kwargs: object
        ) -> ActorSpec:
    return ActorSpec(id=actor_id, lane=lane, offset_m=offset_m, speed_mps=speed_mps,
                     behaviour=IdmBehaviour(), **kwargs)


def run(world, accel_mps2: float, frames: int) -> list:
    """Step ``frames`` times with a constant ego acceleration; the states, reset state first
    excluded."""
    return [world.step(accel_mps2) for _ in range(frames)]
