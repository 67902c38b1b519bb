"""Frames of several envs, of copies and of vector-env workers: each env renders its own scene.

The vector-env test runs in a subprocess with a deadline, so that a worker blocked in its GL
context fails the test instead of hanging the suite.
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import subprocess
import sys
import textwrap

import gymnasium
import numpy as np
import pytest

import hytl_envs  # noqa: F401  (registers the ids)

os.environ.setdefault("MUJOCO_GL", "egl")  # before robosuite is first imported

SIZE = (120, 160)  # large enough for robosuite's gripper markers to show, were they drawn
COPIERS = {"deepcopy": copy.deepcopy, "pickle": lambda env: pickle.loads(pickle.dumps(env))}


def rendering(env_id: str, seed: int = 0) -> gymnasium.Env:
    env = gymnasium.make(env_id, render_mode="rgb_array", render_size=SIZE)
    env.reset(seed=seed)
    return env


def test_each_env_renders_in_its_own_context_and_closing_one_spares_the_others(offscreen_rendering) -> None:
    lift = rendering("HyTL-Lift-v0")
    before = lift.render()
    stack = rendering("HyTL-Stack-v0")  # another scene, built and rendered after Lift's
    stack_frame = stack.render()
    try:
        np.testing.assert_array_equal(lift.render(), before)
        stack.close()
        np.testing.assert_array_equal(lift.render(), before)
        assert not np.array_equal(stack_frame, before)
        # the frame is the scene's, not a leftover: a fresh env in the same state renders it too
        fresh = rendering("HyTL-Lift-v0")
        np.testing.assert_array_equal(fresh.render(), before)
        fresh.close()
        np.testing.assert_array_equal(lift.render(), before)
    finally:
        lift.close()
        stack.close()


@pytest.mark.parametrize("how", sorted(COPIERS))
def test_a_copy_renders_exactly_what_its_original_renders(offscreen_rendering, how: str) -> None:
    env = rendering("HyTL-Lift-v0", seed=3)
    env.step(env.unwrapped.encode_action("reach", target=(-0.1, 0.05, 0.95)))
    twin = COPIERS[how](env)
    try:
        np.testing.assert_array_equal(twin.render(), env.render())  # no gripper markers in either
        np.testing.assert_array_equal(
            twin.unwrapped.sim_env.sim.model.site_rgba, env.unwrapped.sim_env.sim.model.site_rgba
        )
        release = env.unwrapped.encode_action("release")
        env.step(release)
        twin.step(release)
        np.testing.assert_array_equal(twin.render(), env.render())
    finally:
        twin.close()
        env.close()


VECTOR_SCRIPT = textwrap.dedent(
    """
    import json
    import gymnasium, numpy as np
    import hytl_envs

    def vector():  # forked workers, whatever Python's default start method
        return gymnasium.make_vec(
            "HyTL-Lift-Flat-v0", num_envs=2, vectorization_mode="async", render_mode="rgb_array",
            render_size=(48, 64), vector_kwargs={"context": "fork"},
        )

    result = {}
    envs = vector()
    envs.reset(seed=0)
    frames = envs.render()
    envs.close()
    result["shapes"] = [list(frame.shape) for frame in frames]
    # This process renders now (its EGL is initialised): the same scene as worker 0's.
    single = gymnasium.make("HyTL-Lift-Flat-v0", render_mode="rgb_array", render_size=(48, 64))
    single.reset(seed=0)
    result["worker_frame_is_the_scene"] = bool(np.array_equal(single.render(), frames[0]))
    envs = vector()  # workers forked from a process that has rendered
    envs.reset(seed=0)
    try:
        envs.render()
        result["refusal"] = None
    except RuntimeError as error:
        result["refusal"] = str(error)
    envs.close()
    single.close()
    print(json.dumps(result))
    """
)


def test_forked_vector_env_workers_render_or_refuse_and_never_hang(offscreen_rendering) -> None:
    completed = subprocess.run(
        [sys.executable, "-c", VECTOR_SCRIPT], capture_output=True, text=True, timeout=400, check=False
    )
    assert completed.returncode == 0, completed.stderr[-3000:]
    result = json.loads(completed.stdout.strip().splitlines()[-1])
    assert result["shapes"] == [[48, 64, 3], [48, 64, 3]]
    assert result["worker_frame_is_the_scene"]
    refusal = result["refusal"]
    if os.environ["MUJOCO_GL"] == "egl":  # a forked EGL process cannot render: one line says what to pass
        assert refusal is not None and "\n" not in refusal
        assert refusal.startswith("cannot render in this process: it was forked from a process")
        assert 'vector_kwargs={"context": "spawn"}' in refusal
