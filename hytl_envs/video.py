"""Videos of HyTL episodes at the control rate, one captioned frame per low-level step.

A :class:`VideoRecorder` attaches to a HyTL env (through
:attr:`~hytl_envs.env.HyTLEnv.low_level_observer`) and, while attached, renders one frame at
every :meth:`~hytl_envs.env.HyTLEnv.reset` and one after every low-level control step of every
primitive, so an episode of ``n`` low-level steps gives ``n + 1`` frames. Each frame gets a
dark caption band below the rendered image, in Pillow's default font, with

- the primitive and its decoded command, in world coordinates (m, rad): ``reach to (x, y, z)``,
  ``grasp at (x, y, z), yaw 0.40``, ``push from (x, y, z) by (dx, dy, dz), yaw 0.40``,
  ``atomic by (dx, dy, dz), yaw +0.10, gripper close``, ``release`` (``reset`` at a reset);
- ``LTL:`` the task formula progressed through the labels of this frame, i.e. what it would
  be if the primitive ended here: at a primitive's last step it is the formula the env reports
  in ``info["ltl"]``; at a reset, the task formula;
- ``labels:`` the propositions that hold;

and, in a dark box at the image's top left, ``step k/H``: the episode's low-level steps so far
against its budget (``horizon``).

Usage::

    import os
    os.environ.setdefault("MUJOCO_GL", "egl")  # before robosuite is first imported

    import gymnasium
    import hytl_envs
    from hytl_envs.video import VideoRecorder, check_video_path

    path = check_video_path("lift.gif")  # ValueError now, not after the episodes
    env = gymnasium.make("HyTL-Lift-v0", render_mode="rgb_array")
    with VideoRecorder(env) as recorder:  # any wrapper of a HyTL env, or vec_env.envs[0]
        obs, info = env.reset(seed=0)
        ...  # env.step(...) until the episode ends; more episodes append to the same video
    recorder.save(path, fps=10)  # GIF (Pillow) or MP4 (ffmpeg on the PATH)

Lines too long for the band are wrapped, then shortened with ``…``. ``recorder.frames`` holds
the captioned frames (``uint8``, ``(height + band, width, 3)``) and ``recorder.captions`` their
captions as text (``"step k/H"``, then the band's lines). Under an SB3 ``DummyVecEnv``
(``VideoRecorder(vec_env.envs[0])``) the automatic resets are recorded like any other. The env
must be made with ``render_mode="rgb_array"``; frames narrower than ``min_width`` pixels are scaled up so that
the captions stay readable. A recorder records until :meth:`VideoRecorder.detach` (or the end
of the ``with`` block); an env has at most one recorder attached at a time. Without one the
env renders nothing and the primitive loop pays one ``None`` check per low-level step.

Only numpy and Pillow are needed (and the ``ffmpeg`` program for MP4).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from hytl_envs.ltl import progress
from hytl_envs.primitives import PrimitiveCommand

#: File suffixes :meth:`VideoRecorder.save` writes, and what each needs.
VIDEO_FORMATS = {".gif": "Pillow", ".mp4": "the ffmpeg program on the PATH"}

#: Number of text lines of the caption band: the command (up to 2), the formula (what is left
#: but one) and the labels.
CAPTION_LINES = 5

_BAND_COLOUR = (20, 20, 20)
_TEXT_COLOUR = (235, 235, 235)
_ELLIPSIS = "…"
# A command's line breaks fall between its parts, never inside "(x, y, z)", "yaw 0.40" or
# "gripper close".
_COMMAND_WORDS = r"\([^)]*\)\S*|(?:yaw|gripper) \S+|\S+"


def check_video_path(path: str | Path) -> Path:
    """``path`` as a :class:`~pathlib.Path` if a video can be written there, else ``ValueError``.

    Call it before running episodes: it refuses a suffix other than ``.gif`` or ``.mp4``, an
    ``.mp4`` when the ``ffmpeg`` program is not on the PATH, and a folder that does not exist.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_FORMATS:
        known = ", ".join(VIDEO_FORMATS)
        raise ValueError(f"cannot write a video to {str(path)!r}: the file name must end in {known}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(
            f"cannot write {str(path)!r}: an MP4 needs the ffmpeg program on the PATH; ask for a .gif instead"
        )
    if not path.parent.is_dir():
        raise ValueError(f"cannot write {str(path)!r}: the folder {str(path.parent)!r} does not exist")
    return path


def describe_command(command: PrimitiveCommand | None) -> str:
    """A primitive's decoded command in words (world frame, m and rad); ``reset`` for ``None``."""
    if command is None:
        return "reset"
    if command.name == "atomic":
        gripper = {-1.0: "open", 0.0: "hold", 1.0: "close"}.get(command.gripper, f"{command.gripper:+.2f}")
        return f"atomic by {_vector(command.delta, signed=True)}, yaw {command.yaw_delta:+.2f}, gripper {gripper}"
    if command.name == "release":
        return "release"
    if command.name == "reach":
        return f"reach to {_vector(command.target)}"
    if command.name == "grasp":
        return f"grasp at {_vector(command.target)}, yaw {command.yaw:.2f}"
    if command.name == "push":
        return (
            f"push from {_vector(command.target)} by {_vector(command.delta, signed=True)}, "
            f"yaw {command.yaw:.2f}"
        )
    return command.name


def _vector(values: Any, signed: bool = False) -> str:
    spec = "+.2f" if signed else ".2f"
    return "(" + ", ".join(format(float(value), spec) for value in values) + ")"


class VideoRecorder:
    """Records captioned frames of a HyTL env at the control rate (see the module docstring).

    Args:
        env: a HyTL env made with ``render_mode="rgb_array"``, or any wrapper of one (a
            ``FlattenHybridAction``, an SB3 ``Monitor``: ``vec_env.envs[0]`` of a
            ``DummyVecEnv``); the recorder attaches to ``env.unwrapped``.
        min_width: frames narrower than this many pixels are scaled up to it (aspect kept),
            so that the caption text fits.
    """

    def __init__(self, env: Any, min_width: int = 256) -> None:
        from hytl_envs.env import HyTLEnv  # here: importing this module stays free of the env

        base = getattr(env, "unwrapped", env)
        if not isinstance(base, HyTLEnv):
            raise ValueError(f"VideoRecorder needs a HyTL env, got {type(base).__name__}")
        if base.render_mode != "rgb_array":
            raise ValueError(
                f"VideoRecorder needs an env made with render_mode='rgb_array', got {base.render_mode!r}"
            )
        if base.low_level_observer is not None:
            raise RuntimeError("this env already has a low-level observer (another VideoRecorder?)")
        self.env = base
        self.min_width = int(min_width)
        #: The captioned frames, in order.
        self.frames: list[np.ndarray] = []
        #: The caption of every frame, its lines joined by newlines.
        self.captions: list[str] = []
        self._font: Any = None
        self._attached = True
        base.low_level_observer = self._record

    @property
    def attached(self) -> bool:
        """Whether the recorder still records the env's frames."""
        return self._attached

    def detach(self) -> None:
        """Stop recording; the frames stay, ready to :meth:`save`. A second call does nothing."""
        if self._attached and self.env.low_level_observer == self._record:
            self.env.low_level_observer = None
        self._attached = False

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.detach()

    def save(self, path: str | Path, fps: float = 10) -> Path:
        """Write the frames as a GIF (Pillow) or an MP4 (ffmpeg), chosen by the suffix.

        ``fps`` is the frame rate; the env's control frequency (``env.metadata["render_fps"]``,
        10 Hz by default) plays the episode in real time.

        :raises ValueError: as :func:`check_video_path` does, or when no frame was recorded.
        """
        path = check_video_path(path)
        if not self.frames:
            raise ValueError("no frames recorded: attach the recorder before reset() and step()")
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        if path.suffix.lower() == ".gif":
            images = [Image.fromarray(frame) for frame in self.frames]
            # GIF delays are in 10 ms units; every frame differs (the step count), none is merged.
            images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
        else:
            _write_mp4(self.frames, path, fps)
        return path

    # ------------------------------------------------------------------ recording

    def _record(self, command: PrimitiveCommand | None, episode_steps: int) -> None:
        env = self.env
        labels = env.labels()
        formula = env.progressed_formula if command is None else progress(env.progressed_formula, labels)
        frame = env.render()
        image = Image.fromarray(np.asarray(frame, dtype=np.uint8))
        if image.width < self.min_width:
            height = round(image.height * self.min_width / image.width)
            image = image.resize((self.min_width, height), Image.Resampling.BILINEAR)
        step = f"step {episode_steps}/{env.horizon}"
        label_text = "labels: " + (", ".join(sorted(labels)) if labels else "none")
        lines = self._layout(describe_command(command), f"LTL: {formula}", label_text, image.width)
        self.frames.append(self._draw(image, step, lines))
        self.captions.append("\n".join([step, *lines]))

    def _font_for(self, width: int) -> Any:
        if self._font is None:
            # Pillow's scalable default font (pillow>=10.1): 12 px at 256 px wide.
            self._font = ImageFont.load_default(size=max(10, round(width / 21)))
        return self._font

    def _layout(self, command: str, formula: str, labels: str, width: int) -> list[str]:
        """The band's lines: the command (up to 2), the formula (up to the rest), the labels."""
        font = self._font_for(width)
        usable = width - 2 * _margin(font)
        lines = _wrap(command, font, usable, 2, words=_COMMAND_WORDS)
        lines += _wrap(formula, font, usable, CAPTION_LINES - len(lines) - 1)
        lines += [""] * (CAPTION_LINES - 1 - len(lines))
        return [*lines, _shorten(labels, font, usable)]

    def _draw(self, image: Image.Image, step: str, lines: Sequence[str]) -> np.ndarray:
        """The frame with the step count in a dark box at its top left and the band below it."""
        font = self._font_for(image.width)
        margin = _margin(font)
        line_height = _line_height(font)
        band = CAPTION_LINES * line_height + 2 * margin
        canvas = Image.new("RGB", (image.width, image.height + band), _BAND_COLOUR)
        canvas.paste(image.convert("RGB"), (0, 0))
        draw = ImageDraw.Draw(canvas)
        draw.rectangle((0, 0, font.getlength(step) + 2 * margin, line_height + margin), fill=_BAND_COLOUR)
        draw.text((margin, margin // 2), step, fill=_TEXT_COLOUR, font=font)
        for index, line in enumerate(lines):
            draw.text(
                (margin, image.height + margin + index * line_height), line, fill=_TEXT_COLOUR, font=font
            )
        return np.asarray(canvas, dtype=np.uint8)


def _margin(font: Any) -> int:
    return max(2, round(_line_height(font) / 4))


def _line_height(font: Any) -> int:
    return font.getbbox("Ag|")[3] + 2


def _shorten(text: str, font: Any, width: float) -> str:
    """``text``, cut and ended with ``…`` where it is wider than ``width`` pixels."""
    if font.getlength(text) <= width:
        return text
    while text and font.getlength(text + _ELLIPSIS) > width:
        text = text[:-1]
    return text.rstrip() + _ELLIPSIS


def _wrap(text: str, font: Any, width: float, max_lines: int, words: str = r"\S+") -> list[str]:
    """``text`` broken between ``words`` (a regular expression; default: at spaces) into at most
    ``max_lines`` lines ``width`` pixels wide, the last one shortened with ``…`` if the text does
    not fit."""
    lines: list[str] = []
    current = ""
    for word in re.findall(words, text):
        candidate = f"{current} {word}" if current else word
        if font.getlength(candidate) <= width or not current:
            current = candidate
            continue
        lines.append(current)
        current = word
    lines.append(current)
    if len(lines) > max_lines:
        lines = [*lines[: max_lines - 1], " ".join(lines[max_lines - 1 :])]
    return [_shorten(line, font, width) for line in lines]


def _write_mp4(frames: Sequence[np.ndarray], path: Path, fps: float) -> None:
    """Pipe raw RGB frames into ffmpeg (H.264, yuv420p: even sizes, so the frame is padded)."""
    height, width = frames[0].shape[:2]
    command = [
        "ffmpeg", "-y", "-loglevel", "error",
        "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", f"{fps}", "-i", "-",
        "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-c:v", "libx264", "-pix_fmt", "yuv420p", str(path),
    ]  # fmt: skip
    result = subprocess.run(
        command,
        input=b"".join(np.ascontiguousarray(frame).tobytes() for frame in frames),
        capture_output=True,
    )
    if result.returncode != 0:
        raise RuntimeError(
            f"ffmpeg failed writing {str(path)!r}: {result.stderr.decode(errors='replace').strip()}"
        )


__all__ = ["CAPTION_LINES", "VIDEO_FORMATS", "VideoRecorder", "check_video_path", "describe_command"]
