"""A tiny fake hybrid LTL environment for the ``hytl_sb3`` tests (no robosuite, microseconds a step).

Same interface as the HyTL envs after ``FlattenHybridAction``: a Dict observation with ``"state"``
(``state[:3]`` the end-effector position) and ``"ltl"`` (prefix-order token ids, 0 = pad,
``int16``), and a ``Box(-1, 1, (K + P,))`` action whose first ``K`` entries are primitive scores.

One primitive call per episode. The formula is ``F a`` or ``F b`` (each with probability 1/2);
``F a`` is satisfied by primitive :data:`PRIMITIVE_FOR_A`, ``F b`` by :data:`PRIMITIVE_FOR_B`. The
first parameter must match ``state[3]``, a target drawn uniformly from ``[-0.8, 0.8]``:

    reward = 1[k = k*(φ)] + 1 − |x_0 − state[3]|      (optimum 2)

So the primitive depends on the formula only (a policy blind to it is right half the time) and
the parameter on the state only.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

PRIMITIVE_NAMES = ("atomic", "reach", "grasp", "push", "release")
NUM_PRIMITIVES = len(PRIMITIVE_NAMES)
#: Low-level steps each primitive reports in ``info["low_level_steps"]``, as the real envs do.
LOW_LEVEL_STEPS = (1, 15, 25, 20, 10)
PARAMETER_DIM = 8
MAX_LEN = 32
#: token ids: 0 pad, then operators and propositions.
TOKENS = ("<pad>", "eventually", "always", "not", "and", "or", "until", "a", "b", "True", "False")
TOKEN_ARITY = (0, 1, 1, 1, 2, 2, 2, 0, 0, 0, 0)
FORMULA_A = (1, 7)  # F a
FORMULA_B = (1, 8)  # F b
PRIMITIVE_FOR_A = 1
PRIMITIVE_FOR_B = 2
OPTIMAL_RETURN = 2.0


class FakeVocabulary:
    """The slice of ``hytl_envs.ltl.Vocabulary`` the learning side uses: size and token arities."""

    tokens = TOKENS

    def __len__(self) -> int:
        return len(TOKENS)

    def arity(self, token_id: int) -> int:
        return TOKEN_ARITY[token_id]


class FakeHybridLTLEnv(gymnasium.Env):
    """See the module docstring."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012
    primitive_names = PRIMITIVE_NAMES

    def __init__(self, state_dim: int = 10) -> None:
        self.vocabulary = FakeVocabulary()
        self.observation_space = spaces.Dict(
            {
                "state": spaces.Box(-np.inf, np.inf, (state_dim,), np.float32),
                "ltl": spaces.Box(0, len(TOKENS) - 1, (MAX_LEN,), np.int16),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (len(PRIMITIVE_NAMES) + PARAMETER_DIM,), np.float32)
        self._state = np.zeros(state_dim, np.float32)
        self._formula_is_a = True

    def _observation(self) -> dict[str, np.ndarray]:
        ltl = np.zeros(MAX_LEN, np.int16)
        formula = FORMULA_A if self._formula_is_a else FORMULA_B
        ltl[: len(formula)] = formula
        return {"state": self._state.copy(), "ltl": ltl}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._state = self.np_random.uniform(-0.1, 0.1, self._state.shape).astype(np.float32)
        self._state[3] = self.np_random.uniform(-0.8, 0.8)
        self._formula_is_a = bool(self.np_random.integers(2))
        return self._observation(), {}

    def step(self, action: np.ndarray):
        primitive = int(np.argmax(action[:NUM_PRIMITIVES]))
        right_primitive = PRIMITIVE_FOR_A if self._formula_is_a else PRIMITIVE_FOR_B
        correct = primitive == right_primitive
        parameter_error = abs(float(action[NUM_PRIMITIVES]) - float(self._state[3]))
        reward = float(correct) + 1.0 - parameter_error
        info = {
            "is_success": correct and parameter_error < 0.1,
            "primitive_correct": correct,
            "low_level_steps": LOW_LEVEL_STEPS[primitive],
        }
        return self._observation(), reward, True, False, info


def make_fake_env() -> FakeHybridLTLEnv:
    """Importable factory (SubprocVecEnv pickles it)."""
    return FakeHybridLTLEnv()


def test_fake_env_passes_gymnasium_checker() -> None:
    check_env(FakeHybridLTLEnv(), skip_render_check=True)


def test_fake_env_rewards_the_formula_primitive_and_the_state_parameter() -> None:
    env = FakeHybridLTLEnv()
    observation, _ = env.reset(seed=0)
    right = PRIMITIVE_FOR_A if observation["ltl"][1] == 7 else PRIMITIVE_FOR_B
    action = -np.ones(env.action_space.shape, np.float32)
    action[right] = 1.0
    action[NUM_PRIMITIVES] = observation["state"][3]
    _, reward, terminated, _, info = env.step(action)
    assert reward == OPTIMAL_RETURN and terminated and info["is_success"]
