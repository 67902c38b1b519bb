"""The HyTL tasks: what each task is (:data:`TASKS`), and one module per task.

A task is a robosuite model (its scene, shaped reward, labels and keypoints) and a small
:class:`~hytl_envs.env.HyTLEnv` subclass over it, both in ``hytl_envs/tasks/<task>.py``; the
facts that describe it, which the registry, the learning side and the scripted policies read
without building it, are its :class:`TaskSpec` here. This package imports no robosuite (so
``import hytl_envs`` stays cheap); each task module does.

Adding a task: write ``hytl_envs/tasks/<task>.py`` (the model on
:class:`~hytl_envs.tasks.common.HyTLTaskModel` and the env class, whose ``task`` is its
entry of :data:`TASKS`), add its :class:`TaskSpec` below, and (optionally) a scripted policy
in :mod:`hytl_envs.scripted` named by ``scripted_policy``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hytl_envs.primitives import PrimitiveConfig

#: The camera every task model adds, the envs' default ``render_camera``: framed on the table top
#: and the space above it, where the primitives act (robosuite's ``frontview`` shows the whole
#: robot from 1.6 m, a cube a few pixels wide; its ``agentview`` cuts off what the gripper lifts).
WORKSPACE_CAMERA = "workspace"


@dataclass(frozen=True)
class TaskSpec:
    """The declaration of one HyTL task.

    Attributes:
        env_id: the Gymnasium id (``HyTL-<Task>-v<version>``).
        entry_point: the env class, ``"module:Class"`` (imported only by ``gymnasium.make``).
        propositions: the task's atomic propositions, in vocabulary order.
        default_ltl: the task's default sc-LTL formula (infix), over :attr:`propositions`.
        max_task_reward: the largest shaped task reward ``r_env`` (reward scale 5), used to
            normalise learning curves.
        primitive_config: geometry, thresholds and budgets of the primitives in this task.
        discrete_entropy_factor: MAPLE's per-task factor of the discrete target entropy, or
            ``None`` for the algorithm's default.
        scripted_policy: the name of the task's scripted policy in :mod:`hytl_envs.scripted`.
    """

    env_id: str
    entry_point: str
    propositions: tuple[str, ...]
    default_ltl: str
    max_task_reward: float
    primitive_config: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    discrete_entropy_factor: float | None = None
    scripted_policy: str | None = None


_TASKS = (
    TaskSpec(
        env_id="HyTL-Lift-v0",
        entry_point="hytl_envs.tasks.lift:LiftEnv",
        propositions=("cube_grasped", "cube_lifted"),
        default_ltl="F(cube_grasped & F cube_lifted)",
        max_task_reward=5.0,
        scripted_policy="LiftPolicy",
    ),
    TaskSpec(
        env_id="HyTL-Stack-v0",
        entry_point="hytl_envs.tasks.stack:StackEnv",
        propositions=("cube_grasped", "cube_stacked"),
        default_ltl="F(cube_grasped & F cube_stacked)",
        max_task_reward=7.5,
        scripted_policy="StackPolicy",
    ),
    TaskSpec(
        env_id="HyTL-NutAssembly-v0",
        entry_point="hytl_envs.tasks.nut_assembly:NutAssemblyEnv",
        propositions=("nut_reached", "nut_grasped", "nut_on_peg"),
        default_ltl="F(nut_reached & F(nut_grasped & F nut_on_peg))",
        max_task_reward=5.0,
        # MAPLE widened the grasp affordance box to 6 cm for the nut (default 3 cm).
        primitive_config=PrimitiveConfig().replace(
            affordance_thresholds={
                "reach": (0.06, 0.06, 0.06),
                "grasp": (0.06, 0.06, 0.06),
                "push": (0.12, 0.12, 0.04),
            }
        ),
        scripted_policy="NutAssemblyPolicy",
    ),
    TaskSpec(
        env_id="HyTL-Cleanup-v0",
        entry_point="hytl_envs.tasks.cleanup:CleanupEnv",
        propositions=("jello_pushed", "spam_in_bin"),
        default_ltl="F jello_pushed & F spam_in_bin",
        max_task_reward=10.0,
        scripted_policy="CleanupPolicy",
    ),
    TaskSpec(
        env_id="HyTL-PegInsertion-v0",
        entry_point="hytl_envs.tasks.peg_insertion:PegInsertionEnv",
        propositions=("peg_grasped", "hole_reached", "peg_inserted"),
        default_ltl="F(peg_grasped & F(hole_reached & F peg_inserted))",
        max_task_reward=5.0,
        # MAPLE's peg setting: controller goals clipped to z ≤ 1.00 (default 1.15).
        primitive_config=PrimitiveConfig().replace(goal_high=(0.15, 0.30, 1.00)),
        discrete_entropy_factor=0.375,
        scripted_policy="PegInsertionPolicy",
    ),
)

#: Every task of the suite, by Gymnasium id.
TASKS: dict[str, TaskSpec] = {task.env_id: task for task in _TASKS}

__all__ = ["TASKS", "TaskSpec"]
