"""Videos at the control rate: one captioned frame per low-level step and per reset."""

from __future__ import annotations

import inspect
import os
import re

import gymnasium
import numpy as np
import pytest
from PIL import Image

import hytl_envs  # noqa: F401
from hytl_envs import primitives
from hytl_envs.primitives import PrimitiveCommand
from hytl_envs.video import CAPTION_LINES, VideoRecorder, check_video_path, describe_command
from hytl_envs.wrappers import FlattenHybridAction

os.environ.setdefault("MUJOCO_GL", "egl")  # before robosuite is first imported

HEADER = re.compile(r"episode (\d+) · step (\d+)/150 · (failure|success at step \d+)$")


@pytest.fixture(scope="module")
def env(offscreen_rendering):
    """HyTL-Lift-v0 rendering small frames, behind FlattenHybridAction."""
    env = gymnasium.make("HyTL-Lift-v0", render_mode="rgb_array", seed=0, render_size=(48, 64))
    env.reset(seed=0)
    yield FlattenHybridAction(env)
    env.close()


def run_calls(env, calls):
    """Step the flattened env through hybrid actions made by ``calls`` (each from the base env)."""
    infos = []
    for make_action in calls:
        *_, info = env.step(env.flatten(make_action(env.unwrapped)))
        infos.append(info)
    return infos


CALLS = [
    lambda base: base.encode_action("atomic", delta=(0.0, 0.0, 0.02), gripper=1.0),
    lambda base: base.encode_action("reach", target=(-0.05, 0.0, 0.95)),
    lambda base: base.encode_action("release"),
]


def test_one_captioned_frame_per_low_level_step_and_reset(env, tmp_path):
    base = env.unwrapped
    with VideoRecorder(env) as recorder:  # attached through the wrapper
        assert base.low_level_observer is not None
        env.reset(seed=1)
        assert len(recorder.frames) == 1
        infos = run_calls(env, CALLS)
    assert base.low_level_observer is None and not recorder.attached

    steps = [info["low_level_steps"] for info in infos]
    assert steps[0] == 1 and steps[2] == base.primitive_config.release_steps
    assert len(recorder.frames) == len(recorder.captions) == 1 + sum(steps)
    # The step count runs 0 (the reset) … n, one frame per low-level step.
    headers = [HEADER.match(caption.splitlines()[0]) for caption in recorder.captions]
    assert [int(header.group(2)) for header in headers] == list(range(1 + sum(steps)))
    assert {(header.group(1), header.group(3)) for header in headers} == {("1", "failure")}
    # Frames are scaled up to a readable width, the band added below, all the same size.
    shapes = {frame.shape for frame in recorder.frames}
    assert len(shapes) == 1 and all(frame.dtype == np.uint8 for frame in recorder.frames)
    height, width, _ = shapes.pop()
    assert width == 256 and height > 48 * 4

    # The command line follows the primitive; a call's last frame shows the formula it reports.
    commands = [caption.splitlines()[1] for caption in recorder.captions]
    assert commands[0] == "reset"
    assert commands[1].startswith("atomic by (+0.00, +0.00, +0.02), yaw +0.00,")
    reach = slice(2, 2 + steps[1])
    assert all(command == "reach to (-0.05, 0.00, 0.95)" for command in commands[reach])
    assert all(command == "release" for command in commands[-steps[2] :])
    ends = np.cumsum(steps)
    for end, info in zip(ends, infos, strict=True):
        lines = recorder.captions[end].splitlines()
        assert f"LTL: {info['ltl']}" in lines
        labels = ", ".join(sorted(base.label_names(info["label_vector"]))) or "none"
        assert lines[-1] == f"labels: {labels}"
    assert recorder.captions[0].splitlines()[2] == f"LTL: {base.formula}"
    assert all(len(caption.splitlines()) == CAPTION_LINES for caption in recorder.captions)

    path = recorder.save(tmp_path / "lift.gif", fps=10)
    with Image.open(path) as gif:
        assert gif.n_frames == len(recorder.frames)
        assert gif.size == (width, height) and gif.info["duration"] == 100


def test_the_caption_numbers_the_episodes_and_gives_each_its_outcome(env, tmp_path):
    from hytl_envs.scripted import make_policy

    base = env.unwrapped
    policy = make_policy(base)
    with VideoRecorder(env) as recorder:
        observation, _ = env.reset(seed=0)
        while True:  # the scripted Lift: a success within a few calls
            observation, _, terminated, truncated, info = base.step(policy(observation))
            if info["is_success"] or terminated or truncated:
                break
        assert info["is_success"]
        success_at = info["episode_low_level_steps"]
        env.reset(seed=1)
        run_calls(env, CALLS[2:])  # a release: no success
    assert recorder.episodes == {1: success_at, 2: None}
    headers = [caption.splitlines()[0] for caption in recorder.captions]
    first = [header for header in headers if header.startswith("episode 1 ")]
    assert first[0] == f"episode 1 · step 0/150 · success at step {success_at}"  # known from the start
    assert len(first) == success_at + 1 and headers[len(first)] == "episode 2 · step 0/150 · failure"
    # The outcome is coloured: green on a success, red on a failure, in the band's first row.
    height = 256 * 48 // 64  # the 48 x 64 render, scaled up to 256 wide; the band below

    def green(frame):  # the header row's green pixels
        pixels = frame[height : height + 20].reshape(-1, 3).astype(int)
        return int(((pixels[:, 1] > 150) & (pixels[:, 0] < 150)).sum())

    assert green(recorder.frames[0]) > 20 and green(recorder.frames[-1]) == 0
    path = recorder.save(tmp_path / "two.gif")
    with Image.open(path) as gif:
        assert gif.n_frames == len(recorder.frames)
    recorder.keep_episodes(1)  # e.g. a vector env's reset after the last episode asked for
    assert recorder.episodes == {1: success_at} and len(recorder.frames) == success_at + 1
    with pytest.raises(ValueError, match="count must be 0 or more"):
        recorder.keep_episodes(-1)


def test_chosen_frames_of_every_episode_are_written_as_one_picture(env, tmp_path):
    with VideoRecorder(env) as recorder:
        env.reset(seed=4)
        infos = run_calls(env, CALLS)  # 1 + reach + release steps
        env.reset(seed=5)
        run_calls(env, CALLS[:1])  # one atomic step
    first = 1 + sum(info["low_level_steps"] for info in infos)
    assert len(recorder.frames) == first + 2
    # Steps from the start (0 is the reset), from the end, and past the episode's end.
    assert np.array_equal(recorder.frame_at(1, 0), recorder.frames[0])
    assert np.array_equal(recorder.frame_at(1, 1), recorder.frames[1])
    assert np.array_equal(recorder.frame_at(1, -1), recorder.frames[first - 1])
    assert np.array_equal(recorder.frame_at(2, 0), recorder.frames[first])
    assert np.array_equal(recorder.frame_at(2, 500), recorder.frames[-1])
    assert np.array_equal(recorder.frame_at(2, -9), recorder.frames[first])  # clipped to the reset

    path = recorder.save_frames(tmp_path / "sheet" / "frames.png", [0, 1, -1])
    height, width, _ = recorder.frames[0].shape
    with Image.open(path) as image:
        sheet = np.asarray(image.convert("RGB"))
    assert sheet.shape == (2 * height + 4, 3 * width + 8, 3)  # 2 episodes x 3 steps, 4 px apart
    cell = sheet[height + 4 :, 2 * (width + 4) :]  # episode 2, its last frame
    assert np.array_equal(cell, recorder.frames[-1])
    small = recorder.save_frames(tmp_path / "small.png", [-1], width=128)
    with Image.open(small) as image:
        assert image.size == (128, 2 * round(height * 128 / width) + 4)

    with pytest.raises(ValueError, match=r"no episode 3 recorded; recorded: \[1, 2\]"):
        recorder.frame_at(3, 0)
    with pytest.raises(ValueError, match=r"does not end in \.png"):
        recorder.save_frames(tmp_path / "frames.gif", [0])
    with pytest.raises(ValueError, match="no steps given"):
        recorder.save_frames(tmp_path / "frames.png", [])
    with pytest.raises(ValueError, match="at least 64 pixels"):
        recorder.save_frames(tmp_path / "frames.png", [0], width=10)


def test_mp4_frames_are_piped_to_ffmpeg(env, tmp_path, monkeypatch):
    """With a stand-in ffmpeg that stores its input: every frame's RGB bytes reach it, in order."""
    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    fake.write_text('#!/bin/sh\nfor last; do :; done\ncat > "$last"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake.parent}{os.pathsep}{os.environ['PATH']}")
    with VideoRecorder(env) as recorder:
        env.reset(seed=3)
        run_calls(env, CALLS[:1])
    path = recorder.save(tmp_path / "lift.mp4", fps=10)
    assert path.read_bytes() == b"".join(frame.tobytes() for frame in recorder.frames)


def test_nothing_is_rendered_without_a_recorder(env, monkeypatch):
    base = env.unwrapped
    recorder = VideoRecorder(env)
    recorder.detach()
    renders = []
    monkeypatch.setattr(base, "render", lambda: renders.append(1))
    env.reset(seed=2)
    run_calls(env, CALLS[:1])
    assert renders == [] and len(recorder.frames) == 0 and base.low_level_observer is None
    with pytest.raises(ValueError, match="no frames recorded"):
        recorder.save("video.gif")


def test_recorder_refuses_a_second_recorder_and_envs_that_do_not_render(env, fake_env_class):
    with VideoRecorder(env), pytest.raises(RuntimeError, match="already has a low-level observer"):
        VideoRecorder(env.unwrapped)
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        VideoRecorder(fake_env_class())
    with pytest.raises(ValueError, match="needs a HyTL env"):
        VideoRecorder(gymnasium.make("CartPole-v1"))


def test_check_video_path(monkeypatch, tmp_path):
    monkeypatch.setattr("shutil.which", lambda name: None)
    with pytest.raises(ValueError, match="ffmpeg"):
        check_video_path(tmp_path / "run.mp4")
    assert check_video_path(tmp_path / "run.GIF") == tmp_path / "run.GIF"
    monkeypatch.setattr("shutil.which", lambda name: f"/usr/bin/{name}")
    assert check_video_path(str(tmp_path / "run.mp4")) == tmp_path / "run.mp4"
    for name in ("run.avi", "run", "run.gif.txt"):
        with pytest.raises(ValueError, match=r"must end in \.gif, \.mp4"):
            check_video_path(tmp_path / name)
    with pytest.raises(ValueError, match="does not exist"):
        check_video_path(tmp_path / "missing" / "run.gif")
    # make_folder creates the folder, only once the name and ffmpeg have passed
    for name in ("run.avi", "run.mp4"):
        monkeypatch.setattr("shutil.which", lambda name: None)
        with pytest.raises(ValueError):
            check_video_path(tmp_path / "new" / name, make_folder=True)
    assert not (tmp_path / "new").exists()
    assert check_video_path(tmp_path / "new" / "run.gif", make_folder=True).parent.is_dir()


@pytest.mark.slow
def test_the_steps_of_a_call_past_the_budget_count_on_from_it(env):
    with VideoRecorder(env) as recorder:
        env.reset(seed=0)
        # 14 releases (10 steps each) and 8 atomic steps: 148 of 150; a last release runs to 158
        calls = [CALLS[2]] * 14 + [CALLS[0]] * 8 + [CALLS[2]]
        infos = run_calls(env, calls)
    assert infos[-2]["episode_low_level_steps"] == 148 and infos[-1]["episode_low_level_steps"] == 158
    counts = [caption.splitlines()[0].split(" · ")[1] for caption in recorder.captions[-11:]]
    past_the_budget = [f"step 150+{k}/150" for k in range(1, 9)]
    assert counts == ["step 148/150", "step 149/150", "step 150/150", *past_the_budget]


@pytest.mark.parametrize(
    ("command", "words"),
    [
        (None, "reset"),
        (PrimitiveCommand("reach", target=np.array([0.02, -0.1, 0.83])), "reach to (0.02, -0.10, 0.83)"),
        (
            PrimitiveCommand("grasp", target=np.array([0.02, -0.1, 0.83]), yaw=-1.2),
            "grasp at (0.02, -0.10, 0.83), yaw -1.20",
        ),
        (
            PrimitiveCommand(
                "push", target=np.array([0.0, 0.1, 0.82]), yaw=-0.4, delta=np.array([0.2, 0, 0])
            ),
            "push from (0.00, 0.10, 0.82) by (+0.20, +0.00, +0.00), yaw -0.40",
        ),
        (
            primitives.decode(
                primitives.ATOMIC, np.array([1, -0.4, 0, 0.2, 1, 0, 0, 0]), primitives.PrimitiveConfig()
            ),
            "atomic by (+0.05, -0.02, +0.00), yaw +0.10, gripper close",
        ),
        (PrimitiveCommand("release"), "release"),
    ],
)
def test_commands_in_words(command, words):
    assert describe_command(command) == words


def test_the_workspace_camera_frames_the_table_top(env):
    """The default camera is a task camera close on the table: the cube is large in its frames."""
    base = env.unwrapped
    defaults = inspect.signature(type(base).__init__).parameters
    assert defaults["render_camera"].default == "workspace" and defaults["render_size"].default == (480, 640)
    env.reset(seed=0)
    settings = base.render_camera, base.render_size

    def cube_pixels(camera):  # the red cube's pixels in a 240 x 320 render
        base.render_camera, base.render_size = camera, (240, 320)
        frame = env.render().astype(int)
        return int(((frame[..., 0] > frame[..., 1] + 50) & (frame[..., 0] > frame[..., 2] + 50)).sum())

    try:
        workspace, frontview = cube_pixels("workspace"), cube_pixels("frontview")
    finally:
        base.render_camera, base.render_size = settings
    assert workspace > 100 and workspace > 2 * frontview  # 150 against 60 at this reset
