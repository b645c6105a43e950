"""Every scenario as a gymnasium environment ``acc_harness/<name>``: the ACC's view of the loop.

- Action: the ego's longitudinal acceleration [m/s^2], ``Box(-10, 5, (1,))`` (the world's
  physical range).
- Observation: the radar's tracks, ``(MAX_TRACKS, 6)`` float32, one row per track sorted by
  range: [x_m, y_m, vx_mps, vy_mps, confirmed (0/1), present (0/1)], zero rows after the last
  track; plus nothing from the truth.
- Reward: v / v_set - 1 per step (progress toward the set speed), -100 on a collision, so that
  an agent is paid for speed and charged for crashing; the harness's metrics, not this
  reward, are what the project reports.
- Episode: terminated on a collision, truncated at the scenario's duration.

The perception ``policy`` (default ``verify``) is an ``gymnasium.make`` keyword. Seeding only
through ``reset(seed=)``; without a seed one is drawn from gymnasium's generator.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from harness.loop import _radar_objects, to_measurements
from harness.policies import POLICIES, build_angle_processor
from radar.config import RadarConfig
from radar.sensor import RadarSensor
from scenarios.registry import load_scenario, scenario_names
from scenarios.world import World
from tracker.multitarget import MultiTargetTracker
from tracker.types import EgoMotion

__all__ = ["AccHarnessEnv", "register_envs", "ENV_PREFIX", "MAX_TRACKS"]

ENV_PREFIX = "acc_harness/"
MAX_TRACKS = 32  # rows of the observation
COLLISION_PENALTY = 100.0
ACCEL_LOW_MPS2, ACCEL_HIGH_MPS2 = -10.0, 5.0  # [m/s^2] the world's physical clamp


class AccHarnessEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, scenario: str, policy: str = "verify") -> None:
        if policy == "oracle" or policy not in POLICIES:
            raise ValueError(f"the 'policy' parameter of AccHarnessEnv must be one of "
                             f"{', '.join(p for p in POLICIES if p != 'oracle')}; "
                             f"got {policy!r}")
        self.scenario = load_scenario(scenario)
        self.policy = policy
        self.radar_config = RadarConfig()
        self.action_space = spaces.Box(ACCEL_LOW_MPS2, ACCEL_HIGH_MPS2, (1,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (MAX_TRACKS, 6), np.float32)
        self._world: World | None = None

    def _observe(self, tracks) -> np.ndarray:
        obs = np.zeros((MAX_TRACKS, 6), dtype=np.float32)
        rows = sorted(tracks, key=lambda t: (float(np.hypot(t.state[0], t.state[1])), t.id))
        for i, t in enumerate(rows[:MAX_TRACKS]):
            obs[i] = (t.state[0], t.state[1], t.state[2], t.state[3], float(t.is_confirmed),
                      1.0)
        return obs

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                                 or seed < 0):
            raise ValueError(f"the 'seed' parameter of AccHarnessEnv.reset must be an int >= 0 "
                             f"or None; got {seed!r}")
        super().reset(seed=seed)
        run_seed = int(self.np_random.integers(0, 2**31 - 1)) if seed is None else seed
        world_ss, radar_ss = np.random.SeedSequence(run_seed).spawn(2)
        if self._world is not None:
            self._world.close()
        self._world = World(self.scenario)
        self._state = self._world.reset(int(world_ss.generate_state(1)[0]))
        self._radar_rng = np.random.default_rng(radar_ss)
        self._sensor = RadarSensor(self.radar_config)
        self._processor = build_angle_processor(self.policy, self.radar_config)
        self._tracker = MultiTargetTracker()
        obs, info = self._perceive()
        return obs, info

    def _perceive(self):
        st = self._state
        frame = self._sensor.observe(_radar_objects(st), time_s=st.time_s, rng=self._radar_rng)
        processed = self._processor.process(frame)
        step = self._tracker.step(to_measurements(processed, st.time_s), st.time_s,
                                  EgoMotion(speed_mps=st.ego.speed_mps,
                                            yaw_rate_rps=st.ego.yaw_rate_radps))
        info = {"time_s": st.time_s, "ego_speed_mps": st.ego.speed_mps,
                "detections": len(processed.reports), "resolver_calls": processed.resolver_calls,
                "collisions": st.collisions}
        return self._observe(step.tracks), info

    def step(self, action):
        if self._world is None:
            raise RuntimeError("AccHarnessEnv.step called before reset()")
        accel = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], ACCEL_LOW_MPS2,
                              ACCEL_HIGH_MPS2))
        self._state = self._world.step(accel)
        obs, info = self._perceive()
        crashed = bool(self._state.collisions)
        v_set = self._world.episode.ego.set_speed_mps
        reward = self._state.ego.speed_mps / v_set - 1.0 - (COLLISION_PENALTY if crashed else 0)
        return obs, float(reward), crashed, bool(self._state.done and not crashed), info

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None


def register_envs() -> list[str]:
    """Register ``acc_harness/<name>`` for every library scenario; returns the ids."""
    ids = []
    for name in scenario_names():
        env_id = f"{ENV_PREFIX}{name}"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="harness.gym_env:AccHarnessEnv",
                         kwargs={"scenario": name})
        ids.append(env_id)
    return ids
