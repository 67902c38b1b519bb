"""The TL-PAMDP environment base class shared by every HyTL task.

:class:`HyTLEnv` is a :class:`gymnasium.Env` that owns a robosuite environment, the task's
model (:class:`~hytl_envs.tasks.common.HyTLTaskModel`), rather than wrapping robosuite's
``GymWrapper``, whose flat observations and step loop do not fit a hybrid action. One :meth:`HyTLEnv.step` executes one
behaviour primitive (:mod:`hytl_envs.primitives`) as a loop of low-level controller steps,
labels the new state, progresses the sc-LTL task formula (:mod:`hytl_envs.ltl`) and returns

    reward = r_env + r_aff + r_phi

with ``r_env`` the task's shaped reward at the primitive's last low-level step, ``r_aff =
-affordance_penalty · (1 - affordance)`` and ``r_phi = +reward_phi`` at every call at which the
progressed formula is true, ``-reward_phi`` when it becomes false (the paper's Eq. 1 for an
episode that runs its whole budget, as MAPLE's episodes do: see ``docs/performance.md``). A task
subclass names its :class:`~hytl_envs.tasks.TaskSpec` and its robosuite model, which supplies
the object observation, the labels, the affordance keypoints and the shaped reward.

robosuite is imported lazily (inside methods), so importing this module stays cheap.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any, ClassVar, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces

from hytl_envs import primitives
from hytl_envs.actions import ActionForm, flat_action_space, hybrid_action_space, unflatten_action
from hytl_envs.ltl import FALSE, TRUE, Formula, Vocabulary, check_co_safe, parse, progress, to_nnf
from hytl_envs.primitives import NUM_PRIMITIVES, PARAM_DIM, PRIMITIVE_NAMES, PrimitiveCommand, PrimitiveConfig
from hytl_envs.simulation import snapshot
from hytl_envs.simulation.arm import RobosuiteArm, controller_config
from hytl_envs.simulation.rendering import OffscreenRenderer
from hytl_envs.tasks import WORKSPACE_CAMERA, TaskSpec
from hytl_envs.validation import check_settings, real_array

# The layout of the ``"state"`` observation of every HyTL task: the robot part, then the task's
# object state. Scripted policies and the learning side read the state through these slices.
#: Grip-site position (x, y, z) in the world frame, in m.
EEF_POS = slice(0, 3)
#: Hand orientation, a unit quaternion in xyzw order.
EEF_QUAT = slice(3, 7)
#: Positions of the two gripper finger joints.
GRIPPER_QPOS = slice(7, 9)
#: Velocities of the two gripper finger joints.
GRIPPER_QVEL = slice(9, 11)
#: The robot part of the state.
ROBOT_STATE = slice(0, 11)
#: The task's object state (its layout is in each task's docstring).
OBJECT_STATE = slice(11, None)
#: Dimensions of the robot part of the state.
ROBOT_STATE_DIM = ROBOT_STATE.stop
#: Bound of every state value (positions in m, quaternions, gripper joints): never reached in
#: practice; the state is clipped to it so that ``observation_space.contains(obs)`` always holds.
STATE_BOUND = 10.0

#: The dtype of each ``info`` value, at :meth:`HyTLEnv.reset` and at every :meth:`HyTLEnv.step`
#: (arrays or numpy scalars of that dtype; ``str`` for the text ones; what each holds:
#: :data:`hytl_envs.tasks.docstring.INFO`).
INFO_DTYPES: dict[str, type] = {
    "r_env": np.float64,
    "r_aff": np.float64,
    "r_phi": np.float64,
    "affordance": np.float64,
    "label_vector": np.bool_,
    "ltl": str,
    "primitive": str,
    "primitive_reached": np.bool_,
    "low_level_steps": np.int64,
    "episode_low_level_steps": np.int64,
    "is_success": np.bool_,
    "eef_pos": np.float64,
}
#: The keys of ``info``, the same at :meth:`HyTLEnv.reset` and at every step.
INFO_KEYS = tuple(INFO_DTYPES)

#: What :attr:`HyTLEnv.low_level_observer` is called with: the command being executed (``None``
#: at reset) and the episode's low-level steps so far.
LowLevelObserver = Callable[[PrimitiveCommand | None, int], None]


class HyTLEnv(gymnasium.Env, gymnasium.utils.EzPickle):
    """Base class of the HyTL tasks: a TL-PAMDP over MAPLE's primitives on robosuite 1.5.

    A task subclass sets :attr:`task` (its :class:`~hytl_envs.tasks.TaskSpec`: propositions,
    default formula, primitive settings) and :attr:`model_class` (its robosuite model, a
    :class:`~hytl_envs.tasks.common.HyTLTaskModel`, built with the model's defaults and the
    arguments below); labels, keypoints, the object observation and the shaped reward are the
    model's.

    Episodes are MAPLE's: a budget of ``horizon`` low-level steps that success does not end.
    Once the formula has progressed to true it stays true (its tokens say so), ``r_phi =
    +reward_phi`` is paid at that call and at every later one, and ``info["is_success"]``
    stays ``True``; a formula that progresses to false terminates the episode with
    ``r_phi = -reward_phi``. A primitive runs to its own end even where it overruns the
    episode budget (as in MAPLE), and the episode is then truncated. Every primitive takes at
    least one low-level step. ``info`` has the same keys (:data:`INFO_KEYS`) at :meth:`reset`
    and at every step, each value an array or a numpy scalar of one dtype (a vector env merges
    them into typed arrays, a Minari ``DataCollector`` records them), except ``ltl`` and
    ``primitive``, which are text; the task's docstring lists them (section *Info*). The
    propositions that hold are ``info["label_vector"]``, booleans in :attr:`propositions`'
    order (:meth:`label_names` turns one into names). The state vector is clipped to
    ±:data:`STATE_BOUND` (never reached in practice).

    Every argument is checked by type before the robosuite model is built: ``reward_phi``,
    ``affordance_penalty`` and ``control_freq`` must be finite real numbers (``control_freq``
    above 0), ``horizon``, ``max_len`` and the ``render_size`` entries positive integers,
    ``terminate_on_success`` and ``fast`` ``True`` or ``False``, ``robot`` and ``render_camera``
    text, ``seed`` ``None`` or a non-negative integer, ``render_mode`` and ``action_space`` one of
    their values; anything else raises a one-line ``ValueError`` naming the argument, what it
    must be and the value (``ltl`` is checked as a formula). After :meth:`close`, :meth:`reset`,
    :meth:`step` and :meth:`render` raise ``RuntimeError``.

    ``copy.deepcopy(env)`` and ``pickle`` give an env that continues bit-identically, mid-episode
    (:meth:`__setstate__`): it is rebuilt from the constructor arguments (Gymnasium's
    ``EzPickle``), then the simulator state, formula, counters and random generators are written
    back.

    :attr:`low_level_observer`, when set, is called at the end of :meth:`reset` as
    ``observer(None, 0)`` and after every low-level control step of a primitive as
    ``observer(command, episode_low_level_steps)``, ``command`` being the decoded
    :class:`~hytl_envs.primitives.PrimitiveCommand`; the video recorder of
    :mod:`hytl_envs.video` renders its frames there. Unset (``None``, the default), it costs one
    ``None`` check per low-level step.

    Args:
        ltl: the task formula, sc-LTL infix text (``"F(a & F b)"``) or a
            :class:`~hytl_envs.ltl.Formula` over the task's :attr:`propositions`; ``None``
            uses :attr:`default_ltl`. Unknown propositions, a formula that is not co-safe or
            one longer than ``max_len`` tokens raise ``ValueError``.
        reward_phi: ``r_phi`` magnitude: ``+reward_phi`` at every call at which the progressed
            formula is true, ``-reward_phi`` when it progresses to false.
        terminate_on_success: end the episode (terminated) when the formula becomes true, the
            early stop of the paper's Algorithm 1; ``r_phi`` is then paid once. Measured
            pitfall: with the shaped ``r_env`` paying at every call, ending on success stops
            that stream, so postponing success pays and a learner can settle on holding the
            object without finishing the task (``docs/performance.md``). Off by default.
        time_feature: append the share of the episode's low-level budget still left,
            ``max(0, 1 − steps/horizon)`` (1 at reset, 0 once the budget is spent), as the last
            value of ``"state"``: with it the time limit is part of the state, and a learner
            may treat the truncation as the end it is (Pardo et al., 2018, "Time Limits in
            Reinforcement Learning"; ``HybridSAC(bootstrap_time_limits=False)``). Off by
            default: the state is the robot's and the objects' only.
        control_freq: low-level control frequency in Hz (MAPLE: 10).
        horizon: episode budget in low-level control steps (MAPLE: 150); using it up
            truncates the episode.
        robot: robosuite robot name (the primitives are tuned for ``"Panda"``).
        seed: seed of the model-level randomisation (object sizes drawn when the model is
            built) and of the first :meth:`reset` if that is called without a seed.
        render_mode: ``None`` or ``"rgb_array"`` (offscreen rendering: set ``MUJOCO_GL``,
            e.g. ``egl`` or ``osmesa``, before the first robosuite import). Each env renders
            in a GL context of its own, made at its first frame
            (:class:`~hytl_envs.simulation.rendering.OffscreenRenderer`), so that envs render side
            by side and in the forked workers of an async vector env; robosuite's own
            offscreen renderer is off (render with :meth:`render`, not ``sim.render``).
        max_len: length the formula's token ids are padded to in the observation.
        affordance_penalty: weight of the affordance term, ``r_aff = -affordance_penalty ·
            (1 - affordance)`` (MAPLE: 15).
        render_camera: camera rendered by :meth:`render`: ``"workspace"``
            (:data:`hytl_envs.tasks.WORKSPACE_CAMERA`, framed on the table top and the space
            above it) or any robosuite camera of the task (``"frontview"``, ``"agentview"``, ...).
        render_size: ``(height, width)`` of rendered frames (at most MuJoCo's offscreen buffer,
            480 × 640 unless the model says otherwise).
        fast: execute primitives with the compiled low-level loop
            (:class:`hytl_envs.simulation.FastController`, the same physics as robosuite's
            ``env.step`` several times faster); ``False`` steps with robosuite's ``env.step``.
        action_space: the form of the action (:mod:`hytl_envs.actions`): ``"hybrid"``, the
            ``Tuple(Discrete(5), Box(-1, 1, (8,)))`` of the ``HyTL-<Task>-v0`` ids, or ``"flat"``,
            the ``Box(-1, 1, (13,))`` of the ``HyTL-<Task>-Flat-v0`` ids (five primitive scores,
            whose argmax picks the primitive, then the eight parameters). The env itself then
            has that action space, so a library that reads ``env.unwrapped.action_space`` sees
            what ``gymnasium.make`` returned. :meth:`encode_action` gives the hybrid form either
            way (:func:`hytl_envs.actions.flatten_action` makes it flat).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    #: What the task is (see :mod:`hytl_envs.tasks`).
    task: ClassVar[TaskSpec]
    #: The task's robosuite model (a :class:`~hytl_envs.tasks.common.HyTLTaskModel` subclass).
    model_class: ClassVar[type[Any]]
    #: Names of the primitives, in the order of the discrete action.
    primitive_names: ClassVar[tuple[str, ...]] = PRIMITIVE_NAMES
    #: Called at reset and after every low-level control step while set (see above).
    low_level_observer: LowLevelObserver | None = None

    def __init__(
        self,
        ltl: str | Formula | None = None,
        *,
        reward_phi: float = 1.0,
        terminate_on_success: bool = False,
        time_feature: bool = False,
        control_freq: float = 10,
        horizon: int = 150,
        robot: str = "Panda",
        seed: int | None = None,
        render_mode: str | None = None,
        max_len: int = 32,
        affordance_penalty: float = 15.0,
        render_camera: str = WORKSPACE_CAMERA,
        render_size: tuple[int, int] = (480, 640),
        fast: bool = True,
        action_space: ActionForm = "hybrid",
    ) -> None:
        # What a copy or an unpickled env is rebuilt from (Gymnasium's EzPickle), before its state
        # is written back (__setstate__).
        gymnasium.utils.EzPickle.__init__(
            self,
            ltl,
            reward_phi=reward_phi,
            terminate_on_success=terminate_on_success,
            time_feature=time_feature,
            control_freq=control_freq,
            horizon=horizon,
            robot=robot,
            seed=seed,
            render_mode=render_mode,
            max_len=max_len,
            affordance_penalty=affordance_penalty,
            render_camera=render_camera,
            render_size=render_size,
            fast=fast,
            action_space=action_space,
        )
        try:
            height, width = render_size
        except (TypeError, ValueError):
            raise ValueError(f"render_size must be a (height, width) pair, got {render_size!r}") from None
        # Checked before the robosuite model is built: a NaN weight would turn every reward NaN.
        check_settings(
            finite={"reward_phi": reward_phi, "affordance_penalty": affordance_penalty},
            positive={"control_freq": control_freq},
            counts={
                "horizon": horizon,
                "max_len": max_len,
                "render_size[0]": height,
                "render_size[1]": width,
            },
            flags={"terminate_on_success": terminate_on_success, "time_feature": time_feature, "fast": fast},
            texts={"robot": robot, "render_camera": render_camera},
            seeds={"seed": seed},
            choices={
                "render_mode": (render_mode, (None, *self.metadata["render_modes"])),
                "action_space": (action_space, ("hybrid", "flat")),
            },
        )
        self.render_mode = render_mode
        self.reward_phi = float(reward_phi)
        self.terminate_on_success = bool(terminate_on_success)
        self.time_feature = bool(time_feature)
        self.control_freq = control_freq
        self.horizon = int(horizon)
        self.max_len = int(max_len)
        self.affordance_penalty = float(affordance_penalty)
        self.render_camera = render_camera
        self.render_size = (int(height), int(width))
        self.metadata = {**self.metadata, "render_fps": control_freq}

        self.vocabulary = Vocabulary(self.propositions)
        self.formula = self._check_formula(self.default_ltl if ltl is None else ltl)

        # The model's defaults do the rest: reward scale 5, no cameras, hard_reset=False and a
        # robosuite horizon never reached (the budget is counted here).
        self._sim_env = self.model_class(
            robots=robot,
            controller_configs=controller_config(robot),
            # Frames come from this env's own renderer (hytl_envs.simulation.rendering), not robosuite's.
            has_offscreen_renderer=False,
            control_freq=control_freq,
            # Model-level randomness (e.g. Lift's cube size) is drawn when the model is built: a
            # fixed seed makes every instance the same model, so reset(seed=...) alone decides.
            seed=0 if seed is None else seed,
        )
        # Observations are built here from the simulator state, once per primitive call:
        # robosuite's observables would otherwise be sampled at every control step.
        for name in list(self._sim_env._observables):
            self._sim_env.modify_observable(name, "enabled", False)
        self._arm = RobosuiteArm(self._sim_env, fast=fast)
        self._renderer = OffscreenRenderer(self._sim_env) if render_mode == "rgb_array" else None
        self._pending_seed = seed

        state_dim = ROBOT_STATE_DIM + self._object_state().shape[0] + int(self.time_feature)
        self.observation_space = spaces.Dict(
            {
                "state": spaces.Box(-STATE_BOUND, STATE_BOUND, (state_dim,), np.float32),
                "ltl": spaces.Box(0, len(self.vocabulary) - 1, (self.max_len,), np.int16),
            }
        )
        self._flat_action = action_space == "flat"
        self.action_space = flat_action_space() if self._flat_action else hybrid_action_space()

        self._progressed = self.formula
        self._episode_steps = 0
        self._needs_reset = True
        self._closed = False

    # ------------------------------------------------------------------ the task

    @property
    def propositions(self) -> tuple[str, ...]:
        """The task's atomic propositions, in vocabulary order."""
        return self.task.propositions

    @property
    def default_ltl(self) -> str:
        """The task's default formula (infix)."""
        return self.task.default_ltl

    @property
    def primitive_config(self) -> PrimitiveConfig:
        """Geometry, thresholds and budgets of the primitives in this task."""
        return self.task.primitive_config

    @property
    def discrete_entropy_factor(self) -> float | None:
        """MAPLE's per-task factor of the discrete target entropy (``None``: the algorithm's default)."""
        return self.task.discrete_entropy_factor

    def time_left(self) -> float:
        """The share of the episode's low-level budget still left, ``max(0, 1 − steps/horizon)``
        (the last value of ``"state"`` with ``time_feature=True``)."""
        return max(0.0, 1.0 - self._episode_steps / self.horizon)

    def labels(self) -> set[str]:
        """The set of the task's propositions that hold in the current state."""
        return self._sim_env.labels()

    def label_vector(self, labels: Collection[str]) -> np.ndarray:
        """``labels`` as a ``bool`` array over :attr:`propositions`, in their order: what
        ``info["label_vector"]`` holds.

        Raises:
            ValueError: for a name that is not one of the task's propositions.
        """
        unknown = sorted(set(labels) - set(self.propositions))
        if unknown:
            raise ValueError(f"unknown proposition(s) {unknown}; the task's are {list(self.propositions)}")
        return np.array([name in labels for name in self.propositions], dtype=np.bool_)

    def label_names(self, label_vector: Sequence[bool] | np.ndarray) -> set[str]:
        """The names of the propositions that a :meth:`label_vector` (``info["label_vector"]``,
        or a row of a recorded dataset's) marks true.

        Raises:
            ValueError: for a vector that is not one value per proposition.
        """
        values = np.asarray(label_vector)
        if values.shape != (len(self.propositions),):
            raise ValueError(
                f"a label vector has one value per proposition {list(self.propositions)}, got shape {values.shape}"
            )
        return {name for name, holds in zip(self.propositions, values.tolist(), strict=True) if holds}

    def keypoints(self) -> dict[str, list[np.ndarray]]:
        """Affordance keypoints, ``{"reach": [...], "grasp": [...], "push": [...]}`` (world)."""
        return as_keypoint_lists(self._sim_env.keypoints())

    def _object_state(self) -> np.ndarray:
        return np.asarray(self._sim_env.object_observation(), dtype=np.float64)

    # ------------------------------------------------------------------ public helpers

    @property
    def sim_env(self) -> Any:
        """The robosuite environment this env owns."""
        return self._sim_env

    @property
    def progressed_formula(self) -> Formula:
        """The formula progressed over the episode so far."""
        return self._progressed

    def gripper_yaw(self) -> float:
        """The grip site's current yaw in the ``euler(π, 0, yaw)`` convention of the yaw parameters."""
        return self._arm.eef_yaw()

    def encode_action(
        self,
        primitive: str | int,
        target: Sequence[float] | None = None,
        yaw: float | None = None,
        delta: Sequence[float] | None = None,
        gripper: float | None = None,
        symmetry: float | None = None,
    ) -> tuple[int, np.ndarray]:
        """The hybrid action making ``primitive`` aim at world-frame values.

        The inverse of the parameter mapping, for scripted policies, demos and tests:

        - ``atomic``: ``delta`` Δxyz in metres (≤ 5 cm per axis), ``yaw`` Δyaw in radians
          (≤ 0.5), ``gripper`` in [-1, 1] (−1 opens, +1 closes, 0 holds);
        - ``reach``: ``target``;
        - ``grasp``: ``target`` and ``yaw`` (``None``: the gripper's current yaw);
        - ``push``: ``target`` (start point), ``yaw`` (``None``: current) and ``delta``, the
          push displacement (≤ 0.25, 0.25, 0.05 m);
        - ``release``: nothing.

        ``symmetry`` (radians, grasp and push) is the yaw period of the object aimed at, e.g.
        ``π/2`` for a cube: of the yaws equivalent to ``yaw`` under it, the one nearest the
        gripper's current yaw is used (the gripper's own half-turn symmetry always applies).
        Values beyond a primitive's range (a target outside the workspace, say) are clipped.
        """
        index = self._primitive_index(primitive)
        if PRIMITIVE_NAMES[index] in ("grasp", "push"):
            if yaw is None:
                yaw = self.gripper_yaw()
            elif symmetry is not None:
                yaw = primitives.nearest_symmetric_yaw(yaw, self.gripper_yaw(), symmetry)
        params = primitives.encode(index, self.primitive_config, target, yaw, delta, gripper)
        return index, params

    # ------------------------------------------------------------------ gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._check_open()
        super().reset(seed=seed)
        if seed is None and self._pending_seed is not None:
            seed = self._pending_seed
        self._pending_seed = None
        if seed is not None:
            self._sim_env.reseed(seed)
        self._sim_env.reset()
        self._progressed = self.formula
        self._episode_steps = 0
        self._needs_reset = False
        # Neutral values for what only a primitive call gives, so that reset and step infos have
        # one structure (a vector env's merged arrays, a Minari dataset's recorded infos).
        info = self._info(labels=self.labels(), primitive="", success=False)
        if self.low_level_observer is not None:
            self.low_level_observer(None, 0)
        return self._observation(), info

    def step(
        self, action: tuple[int, np.ndarray] | np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        """Execute one primitive.

        Args:
            action: ``(primitive index, 8 parameters)``, or with ``action_space="flat"`` the 13
                values of the flat action. Parameters outside [-1, 1] are clipped; NaN or
                infinite values raise ``ValueError``, as do a wrong shape or index and values
                that are not real numbers (strings, complex numbers, ``None``...).
        """
        self._check_open()
        if self._needs_reset:
            raise RuntimeError("call reset() before step(): the episode has not started or has ended")
        if self._flat_action:
            action = unflatten_action(action)
        primitive, params = self._validate_action(action)
        command = primitives.decode(primitive, params, self.primitive_config)
        affordance = primitives.affordance(command, self.keypoints(), self.primitive_config)

        # A primitive runs to its end even past the episode budget (MAPLE), never cut midway.
        budget = self.primitive_config.max_steps[command.name]
        observer, on_step = self.low_level_observer, None
        if observer is not None:
            steps_before = self._episode_steps

            def on_step(steps: int) -> None:
                observer(command, steps_before + steps)

        result = primitives.execute(command, self._arm, self.primitive_config, budget, on_step)
        self._episode_steps += result.low_level_steps

        labels = self.labels()
        self._progressed = progress(self._progressed, labels)
        success = self._progressed == TRUE  # true stays true: progress(TRUE, labels) is TRUE
        violated = self._progressed == FALSE
        terminated = violated or (success and self.terminate_on_success)
        truncated = not terminated and self._episode_steps >= self.horizon
        self._needs_reset = terminated or truncated

        r_env = float(self._sim_env.reward())  # the model's shaped reward (reward scale 5)
        r_aff = -self.affordance_penalty * (1.0 - affordance)
        r_phi = self.reward_phi if success else (-self.reward_phi if violated else 0.0)
        info = self._info(
            labels=labels,
            primitive=command.name,
            success=success,
            reached=result.reached,
            low_level_steps=result.low_level_steps,
            r_env=r_env,
            r_aff=r_aff,
            r_phi=r_phi,
            affordance=affordance,
        )
        return self._observation(), r_env + r_aff + r_phi, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        self._check_open()
        assert self._renderer is not None  # made with render_mode="rgb_array"
        return self._renderer.render(self.render_camera, *self.render_size)

    def close(self) -> None:
        """Free the simulator; a second call does nothing, and :meth:`reset`, :meth:`step` and
        :meth:`render` refuse a closed env."""
        if not self._closed:
            if self._renderer is not None:
                self._renderer.close()  # in its own GL context, before robosuite frees the simulator
            self._sim_env.close()
            self._closed = True

    # ------------------------------------------------------------------ copies and pickling

    def __getstate__(self) -> dict[str, Any]:
        """The constructor arguments (Gymnasium's ``EzPickle``) and everything an episode changed.

        Plain data only, so that ``pickle`` works where robosuite's own objects (whose
        observables are local functions) cannot be pickled; ``copy.deepcopy`` goes through it
        too. See :meth:`__setstate__`.
        """
        state = gymnasium.utils.EzPickle.__getstate__(self)
        state["episode"] = {
            "formula": self.formula,
            "progressed": self._progressed,
            "episode_steps": self._episode_steps,
            "needs_reset": self._needs_reset,
            "pending_seed": self._pending_seed,
            "closed": self._closed,
            "np_random": self._np_random,
            "np_random_seed": self._np_random_seed,
            "arm": None if self._closed else self._arm.state(),
            "simulator": None if self._closed else snapshot.capture(self._sim_env),
        }
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild the env from its constructor arguments, then write back the episode's state.

        The copy continues bit-identically: the same simulator state (MuJoCo's data and
        robosuite's controllers, gripper and counters), progressed formula, step counters and
        random generators (Gymnasium's ``np_random`` and robosuite's ``rng``, which the placement
        samplers share). :attr:`low_level_observer` is not copied (it is ``None`` in the copy):
        a video recorder, say, records the env it was attached to. A closed env's copy is closed.
        """
        gymnasium.utils.EzPickle.__setstate__(self, state)
        episode = state["episode"]
        self.formula = episode["formula"]
        self._progressed = episode["progressed"]
        self._episode_steps = episode["episode_steps"]
        self._needs_reset = episode["needs_reset"]
        self._pending_seed = episode["pending_seed"]
        self._np_random = episode["np_random"]
        self._np_random_seed = episode["np_random_seed"]
        if episode["closed"]:
            self.close()
            return
        snapshot.restore(self._sim_env, episode["simulator"])
        self._arm.set_state(episode["arm"])

    # ------------------------------------------------------------------ internals

    def _check_open(self) -> None:
        # robosuite frees the simulator on close: stepping on would fail far from the cause.
        if self._closed:
            raise RuntimeError("the env is closed; make a new one")

    def _check_formula(self, ltl: str | Formula) -> Formula:
        known = ", ".join(self.propositions)
        if isinstance(ltl, Formula):
            try:
                formula = check_co_safe(to_nnf(ltl))
            except ValueError as error:
                raise ValueError(f"invalid ltl={str(ltl)!r}: {error} (task propositions: {known})") from None
        elif isinstance(ltl, str):
            try:
                formula = parse(ltl)
            except ValueError as error:
                raise ValueError(f"invalid ltl={ltl!r}: {error} (task propositions: {known})") from None
        else:
            raise ValueError(f"ltl must be infix text, a Formula or None, got {ltl!r}")
        unknown = sorted(formula.propositions - set(self.propositions))
        if unknown:
            raise ValueError(
                f"ltl={str(formula)!r} uses unknown proposition(s) {', '.join(unknown)}; "
                f"the task's propositions are: {known}"
            )
        self.vocabulary.encode(formula, self.max_len)  # raises if longer than max_len
        return formula

    def _info(
        self,
        *,
        labels: Collection[str],
        primitive: str,
        success: bool,
        reached: bool = False,
        low_level_steps: int = 0,
        r_env: float = 0.0,
        r_aff: float = 0.0,
        r_phi: float = 0.0,
        affordance: float = 0.0,
    ) -> dict[str, Any]:
        """The ``info`` of a reset (the defaults) or a step, in :data:`INFO_KEYS`' order.

        Numbers are numpy scalars (``float64``, ``int64``), which Gymnasium's vector envs keep
        as typed arrays and torchrl's info reader needs (it reads ``value.dtype``); the flags
        are 0-d ``bool`` arrays, because Gymnasium's info merge turns a ``numpy.bool_`` into an
        object array and torchrl's reader refuses a Python ``bool``.
        """
        return {
            "r_env": np.float64(r_env),
            "r_aff": np.float64(r_aff),
            "r_phi": np.float64(r_phi),
            "affordance": np.float64(affordance),
            "label_vector": self.label_vector(labels),
            "ltl": str(self._progressed),
            "primitive": primitive,
            "primitive_reached": np.array(bool(reached)),
            "low_level_steps": np.int64(low_level_steps),
            "episode_low_level_steps": np.int64(self._episode_steps),
            "is_success": np.array(bool(success)),
            "eef_pos": self._eef_pos(),
        }

    def _eef_pos(self) -> np.ndarray:
        return self._arm.eef_pos()

    def _observation(self) -> dict[str, np.ndarray]:
        state = np.concatenate([self._sim_env.robot_observation(), self._object_state()])
        state = np.clip(state, -STATE_BOUND, STATE_BOUND).astype(np.float32)
        if self.time_feature:
            state = np.append(state, np.float32(self.time_left()))
        return {"state": state, "ltl": self.vocabulary.encode(self._progressed, self.max_len)}

    def _primitive_index(self, primitive: str | int | np.integer) -> int:
        if isinstance(primitive, str):
            if primitive not in PRIMITIVE_NAMES:
                raise ValueError(f"unknown primitive {primitive!r}; expected one of {PRIMITIVE_NAMES}")
            return PRIMITIVE_NAMES.index(primitive)
        if not _is_integer(primitive):
            raise ValueError(f"primitive must be a name or an index, got {primitive!r}")
        if not 0 <= int(primitive) < NUM_PRIMITIVES:
            raise ValueError(f"primitive index {primitive} out of range; expected one of {PRIMITIVE_NAMES}")
        return int(primitive)

    def _validate_action(self, action: Any) -> tuple[int, np.ndarray]:
        def refuse(problem: str) -> ValueError:  # built only when an action is refused
            return ValueError(
                f"{problem}: expected a (primitive, parameters) pair in {self.action_space}, got {action!r}"
            )

        if not isinstance(action, (tuple, list)) or len(action) != 2:
            raise refuse("bad action")
        primitive, params = action
        if isinstance(primitive, np.ndarray) and primitive.shape == ():
            primitive = primitive.item()
        if not _is_integer(primitive) or not 0 <= int(primitive) < NUM_PRIMITIVES:
            raise refuse(f"bad primitive index {primitive!r}")
        values = real_array(params)
        if values is None:
            raise refuse("action parameters are not real numbers")
        if values.shape != (PARAM_DIM,):
            raise refuse(f"bad parameter shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"action parameters must be finite, got {values}")
        return int(primitive), np.clip(values, -1.0, 1.0)


def _is_integer(value: Any) -> bool:
    """A Python or numpy integer, not a boolean."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def as_keypoint_lists(keypoints: Mapping[str, Sequence[np.ndarray]]) -> dict[str, list[np.ndarray]]:
    """Copy keypoints into fresh float64 arrays, with every primitive key present."""
    return {
        name: [np.array(point, dtype=np.float64) for point in keypoints.get(name, ())]
        for name in ("reach", "grasp", "push")
    }
