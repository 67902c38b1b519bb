"""Videos of HyTL episodes at the control rate, one captioned frame per low-level step.

A :class:`VideoRecorder` attaches to a HyTL env (through
:attr:`~hytl_envs.env.HyTLEnv.low_level_observer`) and, while attached, renders one frame at
every :meth:`~hytl_envs.env.HyTLEnv.reset` and one after every low-level control step of every
primitive, so an episode of ``n`` low-level steps gives ``n + 1`` frames. The envs render their
``workspace`` camera (framed on the table top and the space above it) at 480 × 640 by default;
``render_camera`` and ``render_size`` choose others. Each frame gets a dark caption band below
the rendered image, in Pillow's default font, with

- a header: ``episode k · step s/H · success at step t`` (in green) or ``· failure`` (in red):
  the episode's number in the recording, its low-level steps so far against its budget
  (``horizon``; the last primitive, which runs to its end past the budget, counts on as
  ``150+4/150``), and its outcome, the step at which the env judged it a success (the end of the
  first primitive call after which the formula is ``true``), shown on every frame of the episode;
- the primitive and its decoded command, in world coordinates (m, rad): ``reach to (x, y, z)``,
  ``grasp at (x, y, z), yaw 0.40``, ``push from (x, y, z) by (dx, dy, dz), yaw 0.40``,
  ``atomic by (dx, dy, dz), yaw +0.10, gripper close``, ``release`` (``reset`` at a reset);
- ``LTL:`` the task formula progressed through the labels of this frame, i.e. what it would
  be if the primitive ended here: at a primitive's last step it is the formula the env reports
  in ``info["ltl"]``; at a reset, the task formula;
- ``labels:`` the propositions that hold.

Usage::

    import os
    os.environ.setdefault("MUJOCO_GL", "egl")  # before robosuite is first imported

    import gymnasium
    import hytl_envs
    from hytl_envs.video import VideoRecorder, check_video_path

    path = check_video_path("runs/lift.mp4")  # ValueError now, not after the episodes
    env = gymnasium.make("HyTL-Lift-v0", render_mode="rgb_array")
    with VideoRecorder(env) as recorder:  # any wrapper of a HyTL env, or vec_env.envs[0]
        obs, info = env.reset(seed=0)
        ...  # env.step(...) until the episode ends; more episodes append to the same video
    recorder.save(path, fps=10)  # MP4 (ffmpeg on the PATH) or GIF (Pillow)

Lines too long for the band are wrapped, then shortened with ``…``. ``recorder.frames`` holds
the captioned frames (``uint8``, ``(height + band, width, 3)``, drawn when read: the recorder
keeps each render at one byte a pixel, in the palette of the first, about 45 MB a 150-step
episode at 480 × 640), ``recorder.captions`` their captions as text (the band's lines) and
``recorder.episodes`` each episode's success step; ``recorder.save_frames("frames.png", [0, 15,
-1])`` writes chosen frames of every episode as one picture (a row per episode; a negative step
counts back from the episode's last frame). Under an SB3 ``DummyVecEnv``
(``VideoRecorder(vec_env.envs[0])``) the automatic resets are recorded like any other. The env
must be made with ``render_mode="rgb_array"``; frames narrower than ``min_width`` pixels are scaled up so that
the captions stay readable. A recorder records until :meth:`VideoRecorder.detach` (or the end
of the ``with`` block); an env has at most one recorder attached at a time. Without one the
env renders nothing and the primitive loop pays one ``None`` check per low-level step.

Sizes at 480 × 640 (the scripted Stack, two 150-step episodes): about 0.7 MB an episode as a
GIF, 0.2 MB as an MP4 (a 256 × 256 ``frontview`` GIF was 6.5 MB an episode).
Only numpy and Pillow are needed (and the ``ffmpeg`` program for MP4).
"""

from __future__ import annotations

import itertools
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from hytl_envs.ltl import TRUE, Formula, progress
from hytl_envs.primitives import PrimitiveCommand

#: File suffixes :meth:`VideoRecorder.save` writes, and what each needs.
VIDEO_FORMATS = {".gif": "Pillow", ".mp4": "the ffmpeg program on the PATH"}

#: Number of text lines of the caption band: the header (episode, step, outcome), the command
#: (up to 2), the formula (what is left but one) and the labels.
CAPTION_LINES = 6

_BAND_COLOUR = (20, 20, 20)
_TEXT_COLOUR = (235, 235, 235)
_SUCCESS_COLOUR = (110, 220, 110)
_FAILURE_COLOUR = (240, 120, 100)
_ELLIPSIS = "…"
# A command's line breaks fall between its parts, never inside "(x, y, z)", "yaw 0.40" or
# "gripper close".
_COMMAND_WORDS = r"\([^)]*\)\S*|(?:yaw|gripper) \S+|\S+"


def check_video_path(path: str | Path, make_folder: bool = False) -> Path:
    """``path`` as a :class:`~pathlib.Path` if a video can be written there, else ``ValueError``.

    Call it before running episodes: it refuses a suffix other than ``.gif`` or ``.mp4``, an
    ``.mp4`` when the ``ffmpeg`` program is not on the PATH, and a folder that does not exist.
    With ``make_folder``, a missing folder is created instead, once the name and ffmpeg have
    passed (a refused video leaves no folder behind).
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
    if make_folder:
        path.parent.mkdir(parents=True, exist_ok=True)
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


@dataclass(frozen=True)
class _Record:
    """What one frame shows, kept until the video is drawn (:meth:`VideoRecorder._draw`)."""

    render: Image.Image  # the rendered image, scaled, in the video's palette (one byte a pixel)
    episode: int  # 1 for the first episode recorded
    call: int  # which primitive call of the recording (0 for a reset)
    steps: int  # the episode's low-level steps so far
    horizon: int
    formula: Formula  # the formula progressed through this frame's labels
    lines: tuple[str, ...]  # the command, formula and labels lines of the band


class _Frames(Sequence[np.ndarray]):
    """The captioned frames of a recorder, drawn when read (see :attr:`VideoRecorder.frames`)."""

    def __init__(self, recorder: VideoRecorder) -> None:
        self._recorder = recorder

    def __len__(self) -> int:
        return len(self._recorder._records)

    def __getitem__(self, index: int) -> np.ndarray:  # type: ignore[override]
        if not isinstance(index, int | np.integer):
            raise TypeError("frames are read one at a time: frames[i]")
        records = self._recorder._records
        index = range(len(records))[index]  # negative indices, and IndexError
        outcomes = self._recorder._outcomes()
        return np.asarray(self._recorder._draw(records[index], outcomes[records[index].episode]))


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
        self._records: list[_Record] = []
        self._font: Any = None
        self._palette: Image.Image | None = None
        self._episode = 0
        self._call = 0
        self._command: PrimitiveCommand | None = None
        self._attached = True
        base.low_level_observer = self._record

    @property
    def frames(self) -> Sequence[np.ndarray]:
        """The captioned frames, in order (``uint8``, ``(height + band, width, 3)``), each drawn
        when it is read: a recorder keeps one byte a pixel of every render, not the frames."""
        return _Frames(self)

    @property
    def captions(self) -> list[str]:
        """The caption of every frame: the band's lines joined by newlines."""
        outcomes = self._outcomes()
        return ["\n".join(self._band_lines(record, outcomes[record.episode])[0]) for record in self._records]

    @property
    def episodes(self) -> dict[int, int | None]:
        """Each recorded episode's number and the low-level step of its success (``None``: none).

        An episode succeeds where the env judges it: at the end of the first primitive call after
        which its progressed formula is ``true``.
        """
        return dict(self._outcomes())

    @property
    def attached(self) -> bool:
        """Whether the recorder still records the env's frames."""
        return self._attached

    def detach(self) -> None:
        """Stop recording; the frames stay, ready to :meth:`save`. A second call does nothing."""
        if self._attached and self.env.low_level_observer == self._record:
            self.env.low_level_observer = None
        self._attached = False

    def keep_episodes(self, count: int) -> None:
        """Keep the frames of the first ``count`` recorded episodes only.

        A vector env resets an episode as soon as it ends, so after the last episode it has
        already started the next one: ``keep_episodes(n)`` after ``n`` episodes drops that
        reset's frame (and anything recorded after it).
        """
        if count < 0:
            raise ValueError(f"count must be 0 or more, got {count}")
        self._records = [record for record in self._records if record.episode <= count]

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.detach()

    def save(self, path: str | Path, fps: float = 10) -> Path:
        """Write the frames as a GIF (Pillow) or an MP4 (ffmpeg), chosen by the suffix.

        ``fps`` is the frame rate; the env's control frequency (``env.metadata["render_fps"]``,
        10 Hz by default) plays the episode in real time. A GIF has one palette for every frame
        and no dithering, so that what does not move compresses (about 0.7 MB a 150-step episode
        at 480 × 640); an MP4 (H.264) is about 0.2 MB.

        :raises ValueError: as :func:`check_video_path` does, or when no frame was recorded.
        """
        path = check_video_path(path)
        if not self._records:
            raise ValueError("no frames recorded: attach the recorder before reset() and step()")
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        outcomes = self._outcomes()
        frames = (self._draw(record, outcomes[record.episode]) for record in self._records)
        if path.suffix.lower() == ".gif":
            # The renders are in the palette already, and the band's colours are in it too.
            images = [frame.quantize(palette=self._palette, dither=Image.Dither.NONE) for frame in frames]
            # GIF delays are in 10 ms units; every frame differs (the step count), none is merged.
            images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
        else:
            _write_mp4(frames, path, fps)
        return path

    def frame_at(self, episode: int, step: int) -> np.ndarray:
        """The captioned frame of a recorded episode at a low-level step.

        :param episode: the episode's number in the recording (1 for the first)
        :param step: ``s >= 0``: the frame at the episode's low-level step ``s`` (0 is the reset;
            its last frame if the episode ended sooner); ``s < 0`` counts back from its last
            frame (``-1`` is the last)
        :raises ValueError: for an episode that was not recorded
        """
        records = [record for record in self._records if record.episode == episode]
        if not records:
            raise ValueError(f"no episode {episode} recorded; recorded: {sorted(self._outcomes()) or 'none'}")
        if step < 0:
            record = records[max(len(records) + step, 0)]
        else:
            record = [candidate for candidate in records if candidate.steps <= step][-1]
        return np.asarray(self._draw(record, self._outcomes()[episode]))

    def save_frames(self, path: str | Path, steps: Sequence[int], width: int | None = None) -> Path:
        """Write chosen frames of every recorded episode as one PNG: a row per episode, a
        column per entry of ``steps`` (:meth:`frame_at`), each frame with its caption band.

        :param width: scale each frame to this many pixels wide (aspect kept); ``None``: as rendered
        :raises ValueError: for a path that is not ``.png``, no steps, no frames recorded or a
            width below 64
        """
        path = Path(path)
        if path.suffix.lower() != ".png":
            raise ValueError(f"frames are written as a PNG: {path} does not end in .png")
        steps = [int(step) for step in steps]
        if not steps:
            raise ValueError("no steps given: name at least one low-level step (0 is the reset, -1 the last)")
        if not self._records:
            raise ValueError("no frames recorded: attach the recorder before reset() and step()")
        if width is not None and width < 64:
            raise ValueError(f"width must be at least 64 pixels, got {width}")
        rows = []
        for episode in sorted(self._outcomes()):
            frames = [Image.fromarray(self.frame_at(episode, step)) for step in steps]
            if width is not None:
                height = round(frames[0].height * width / frames[0].width)
                frames = [frame.resize((width, height), Image.Resampling.LANCZOS) for frame in frames]
            rows.append(frames)
        gap = 4
        frame_width, frame_height = rows[0][0].size
        sheet = Image.new(
            "RGB",
            (len(steps) * (frame_width + gap) - gap, len(rows) * (frame_height + gap) - gap),
            (255, 255, 255),
        )
        for row, frames in enumerate(rows):
            for column, frame in enumerate(frames):
                sheet.paste(frame, (column * (frame_width + gap), row * (frame_height + gap)))
        path.parent.mkdir(parents=True, exist_ok=True)
        sheet.save(path)
        return path

    # ------------------------------------------------------------------ recording

    def _record(self, command: PrimitiveCommand | None, episode_steps: int) -> None:
        env = self.env
        if command is None:
            self._episode += 1
        if command is None or command is not self._command:
            self._call += 1
        self._command = command
        labels = env.labels()
        formula = env.progressed_formula if command is None else progress(env.progressed_formula, labels)
        image = Image.fromarray(np.asarray(env.render(), dtype=np.uint8))
        if image.width < self.min_width:
            height = round(image.height * self.min_width / image.width)
            image = image.resize((self.min_width, height), Image.Resampling.BILINEAR)
        if self._palette is None:  # the first render's colours: the scene every later one shows
            self._palette = _video_palette(image)
        label_text = "labels: " + (", ".join(sorted(labels)) if labels else "none")
        lines = self._layout(describe_command(command), f"LTL: {formula}", label_text, image.width)
        self._records.append(
            _Record(
                render=image.quantize(palette=self._palette, dither=Image.Dither.NONE),
                episode=self._episode,
                call=0 if command is None else self._call,
                steps=episode_steps,
                horizon=env.horizon,
                formula=formula,
                lines=tuple(lines),
            )
        )

    def _outcomes(self) -> dict[int, int | None]:
        """Each episode's success step: the first call that ends with the formula ``true``.

        A call ends at its last frame (the next frame belongs to another call or episode); the
        formula there is the one the env progressed at that call's end.
        """
        outcomes: dict[int, int | None] = {}
        for record, following in zip(self._records, [*self._records[1:], None], strict=True):
            outcomes.setdefault(record.episode, None)
            ends_call = following is None or following.call != record.call
            if ends_call and record.call and record.formula == TRUE and outcomes[record.episode] is None:
                outcomes[record.episode] = record.steps
        return outcomes

    def _band_lines(self, record: _Record, success_at: int | None) -> tuple[list[str], str]:
        """The band's lines (the header first) and the header's outcome part."""
        outcome = "failure" if success_at is None else f"success at step {success_at}"
        header = f"episode {record.episode} · step {_step_count(record.steps, record.horizon)} · "
        return [header + outcome, *record.lines], outcome

    def _font_for(self, width: int) -> Any:
        if self._font is None:
            # Pillow's scalable default font (pillow>=10.1): 12 px up to 384 px wide, 20 px at 640.
            self._font = ImageFont.load_default(size=max(12, round(width / 32)))
        return self._font

    def _layout(self, command: str, formula: str, labels: str, width: int) -> list[str]:
        """The lines below the header: the command (up to 2), the formula (up to the rest), the labels."""
        font = self._font_for(width)
        usable = width - 2 * _margin(font)
        lines = _wrap(command, font, usable, 2, words=_COMMAND_WORDS)
        lines += _wrap(formula, font, usable, CAPTION_LINES - len(lines) - 2)
        lines += [""] * (CAPTION_LINES - 2 - len(lines))
        return [*lines, _shorten(labels, font, usable)]

    def _draw(self, record: _Record, success_at: int | None) -> Image.Image:
        """The frame: the render above a dark band with the header and the caption lines."""
        image = record.render.convert("RGB")
        font = self._font_for(image.width)
        margin = _margin(font)
        line_height = _line_height(font)
        band = CAPTION_LINES * line_height + 2 * margin
        canvas = Image.new("RGB", (image.width, image.height + band), _BAND_COLOUR)
        canvas.paste(image, (0, 0))
        draw = ImageDraw.Draw(canvas)
        lines, outcome = self._band_lines(record, success_at)
        top = image.height + margin
        header = lines[0].removesuffix(outcome)
        draw.text((margin, top), header, fill=_TEXT_COLOUR, font=font)
        colour = _FAILURE_COLOUR if success_at is None else _SUCCESS_COLOUR
        draw.text((margin + font.getlength(header), top), outcome, fill=colour, font=font)
        for index, line in enumerate(lines[1:], start=1):
            draw.text((margin, top + index * line_height), line, fill=_TEXT_COLOUR, font=font)
        return canvas


def _step_count(steps: int, horizon: int) -> str:
    """``steps`` against the episode budget: ``12/150``, and ``150+4/150`` for the steps of a last
    primitive that runs on past the budget (MAPLE's rule: a primitive is never cut midway)."""
    if steps <= horizon:
        return f"{steps}/{horizon}"
    return f"{horizon}+{steps - horizon}/{horizon}"


def _video_palette(render: Image.Image) -> Image.Image:
    """The palette of a recording: the first render's colours and the caption band's.

    An octree keeps the colours of small objects (a median cut turns a red cube brown); a
    palette for the whole video, without dithering, keeps what does not move identical from
    frame to frame, which is what lets a GIF compress it.
    """
    band = [_BAND_COLOUR]
    for colour in (_TEXT_COLOUR, _SUCCESS_COLOUR, _FAILURE_COLOUR):  # with the text's anti-aliasing
        band += [
            tuple(round(b + (c - b) * k / 4) for b, c in zip(_BAND_COLOUR, colour, strict=True))
            for k in range(1, 5)
        ]
    scene = render.convert("RGB").quantize(colors=256 - len(band), method=Image.Quantize.FASTOCTREE)
    colours = scene.getpalette()[: 3 * (256 - len(band))]
    palette = Image.new("P", (1, 1))
    palette.putpalette(colours + [value for colour in band for value in colour])
    return palette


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


def _write_mp4(frames: Iterable[Image.Image], path: Path, fps: float) -> None:
    """Stream raw RGB frames into ffmpeg (H.264, yuv420p: even sizes, so the frame is padded)."""
    frames = iter(frames)
    first = next(frames)
    command = [
        "ffmpeg", "-y", "-loglevel", "error",
        "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{first.width}x{first.height}", "-r", f"{fps}", "-i", "-",
        "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-c:v", "libx264", "-pix_fmt", "yuv420p", str(path),
    ]  # fmt: skip
    with tempfile.TemporaryFile() as errors:
        process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=errors)
        assert process.stdin is not None
        try:
            for frame in itertools.chain([first], frames):
                process.stdin.write(frame.tobytes())
        except BrokenPipeError:
            pass  # ffmpeg stopped early: its status and message say why
        finally:
            process.stdin.close()
        if process.wait() != 0:
            errors.seek(0)
            message = errors.read().decode(errors="replace").strip()
            raise RuntimeError(f"ffmpeg failed writing {str(path)!r}: {message}")


__all__ = ["CAPTION_LINES", "VIDEO_FORMATS", "VideoRecorder", "check_video_path", "describe_command"]
