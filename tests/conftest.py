"""Shared fixtures: a tiny fake HyTL env for the learning-side tests (no robosuite, microseconds a step).

:class:`FakeHyTLEnv` is a :class:`hytl_envs.env.HyTLEnv` with the same public interface as the
real tasks (``tests/sb3/test_fake_env.py`` compares it, attribute by attribute, with
``HyTL-Lift-v0``): what ``get_attr`` reads from a real env it offers, and nothing more, so a test
cannot pass on an attribute the real envs lack. Its state follows the real layout
(:data:`hytl_envs.env.EEF_POS` first, the object state after the robot state) and its formula is
tokenised by a real :class:`hytl_envs.ltl.Vocabulary`.

One primitive call per episode. The formula is ``F a`` or ``F b`` (each with probability 1/2);
primitive ``reach`` makes ``a`` true, ``grasp`` makes ``b`` true. The first parameter must match
the object state, a target drawn uniformly from ``[-0.8, 0.8]``:

    reward = r_phi + r_env,  r_phi = 1[the formula became true],  r_env = 1 − |x_0 − target|

so the primitive depends on the formula only (a policy blind to it is right half the time) and
the parameter on the state only; the optimum is ``reward_phi + task.max_task_reward`` (2).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium
import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from hytl_envs.env import EEF_POS, OBJECT_STATE, ROBOT_STATE_DIM, STATE_BOUND, HyTLEnv
from hytl_envs.ltl import TRUE, Vocabulary, parse, progress
from hytl_envs.primitives import NUM_PRIMITIVES, PARAM_DIM, PRIMITIVE_NAMES
from hytl_envs.tasks import TaskSpec
from hytl_envs.wrappers import FlattenHybridAction

#: Low-level steps each primitive reports in ``info["low_level_steps"]``, as the real envs do.
LOW_LEVEL_STEPS = {"atomic": 1, "reach": 15, "grasp": 25, "push": 20, "release": 10}
#: Constructor arguments of :class:`hytl_envs.env.HyTLEnv` that it keeps as attributes.
STORED_SETTINGS = (
    "render_mode",
    "reward_phi",
    "terminate_on_success",
    "time_feature",
    "control_freq",
    "horizon",
    "max_len",
    "affordance_penalty",
    "render_camera",
    "render_size",
)
#: The proposition each primitive makes true.
LABELS = {"reach": "a", "grasp": "b"}


class FakeHyTLEnv(HyTLEnv):
    """See the module docstring; the constructor takes the real envs' settings that they keep."""

    task = TaskSpec(
        env_id="HyTL-Fake-v0",
        entry_point="conftest:FakeHyTLEnv",
        propositions=("a", "b"),
        default_ltl="F a",
        max_task_reward=1.0,
    )
    model_class = type(None)  # no robosuite model: reset and step are computed here

    def __init__(self, ltl: str | None = None, **settings: Any) -> None:
        # The settings the real envs keep as attributes, with the real constructor's defaults.
        defaults = inspect.signature(HyTLEnv.__init__).parameters
        for name in STORED_SETTINGS:
            setattr(self, name, settings.pop(name, defaults[name].default))
        if settings:
            raise TypeError(f"FakeHyTLEnv takes no setting(s) {sorted(settings)}")
        self.vocabulary = Vocabulary(self.propositions)
        self.formula = parse(self.default_ltl if ltl is None else ltl)
        self.observation_space = spaces.Dict(
            {
                "state": spaces.Box(-STATE_BOUND, STATE_BOUND, (ROBOT_STATE_DIM + 1,), np.float32),
                "ltl": spaces.Box(0, len(self.vocabulary) - 1, (self.max_len,), np.int16),
            }
        )
        self.action_space = spaces.Tuple(
            (spaces.Discrete(NUM_PRIMITIVES), spaces.Box(-1.0, 1.0, (PARAM_DIM,), np.float32))
        )
        self._state = np.zeros(ROBOT_STATE_DIM + 1, np.float32)
        self._progressed = self.formula
        self._episode_steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        gymnasium.Env.reset(self, seed=seed)
        self._state = self.np_random.uniform(-0.1, 0.1, self._state.shape).astype(np.float32)
        self._state[OBJECT_STATE] = self.np_random.uniform(-0.8, 0.8)
        self.formula = parse("F a" if self.np_random.integers(2) else "F b")
        self._progressed = self.formula
        self._episode_steps = 0
        info = self._info(labels=set(), primitive="", success=False)
        return self._observe(), info

    def step(
        self, action: tuple[int, np.ndarray]
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        primitive, params = action
        name = PRIMITIVE_NAMES[int(primitive)]
        labels = {LABELS[name]} if name in LABELS else set()
        self._progressed = progress(self._progressed, labels)
        success = self._progressed == TRUE
        r_env = 1.0 - abs(float(params[0]) - float(self._state[OBJECT_STATE][0]))
        r_phi = self.reward_phi if success else 0.0
        self._episode_steps = LOW_LEVEL_STEPS[name]  # one call per episode
        info = self._info(
            labels=labels,
            primitive=name,
            success=success,
            reached=True,
            low_level_steps=LOW_LEVEL_STEPS[name],
            r_env=r_env,
            r_phi=r_phi,
            affordance=1.0,
        )
        return self._observe(), r_env + r_phi, True, False, info

    def _eef_pos(self) -> np.ndarray:
        return self._state[EEF_POS].astype(np.float64)

    def _observe(self) -> dict[str, np.ndarray]:
        return {"state": self._state.copy(), "ltl": self.vocabulary.encode(self._progressed, self.max_len)}

    def labels(self) -> set[str]:
        return set()

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        return {"reach": [], "grasp": [], "push": []}

    def _object_state(self) -> np.ndarray:
        return self._state[OBJECT_STATE].astype(np.float64)

    def render(self) -> None:
        return None

    def close(self) -> None:
        pass


def make_fake_env() -> gymnasium.Env:
    """A fake env with the flattened hybrid action, as the learners see the real ones."""
    return FlattenHybridAction(FakeHyTLEnv())


@pytest.fixture(scope="session")
def fake_env_class() -> type[FakeHyTLEnv]:
    """The fake HyTL env class (Tuple hybrid action, like the real tasks)."""
    return FakeHyTLEnv


@pytest.fixture(scope="session")
def make_env() -> Callable[[], gymnasium.Env]:
    """Factory of flattened fake envs (picklable: ``SubprocVecEnv`` takes it)."""
    return make_fake_env


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """Small networks run faster on one thread, and much faster on a loaded 2-core machine."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)


@pytest.fixture(scope="session")
def tiny() -> list[str]:
    """hytl-train options for small networks and budgets: the tests check the plumbing, not learning."""
    return [
        "--learning-starts", "10",
        "--batch-size", "32",
        "--buffer-size", "5000",
        "--net-arch", "32,32",
        "--transformer-kwargs", "{d_model: 16, n_heads: 2, n_layers: 1, dim_feedforward: 32}",
        "--eval-episodes", "1",
        "--no-progress",
    ]  # fmt: skip
