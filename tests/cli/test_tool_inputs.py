"""The tools check what they will write before any work: one ``error:`` line, exit status 2, nothing created."""

from __future__ import annotations

from pathlib import Path

import pytest

from hytl_sb3.cli import evaluate, explain, plot


def _error(tool, argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        tool.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err  # one line, no traceback
    return err


@pytest.mark.parametrize("tool", [explain, plot])
def test_a_figure_format_matplotlib_lacks_is_refused_first(
    tool, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the run folder does not exist: the name is checked before it is read
    for name in ("a.txt", "figure"):
        err = _error(tool, [str(tmp_path / "no-run"), "--out", str(tmp_path / "out" / name)], capsys)
        assert f"--out: cannot draw a figure to '{tmp_path / 'out' / name}'" in err
        assert ".pdf" in err and ".png" in err and ".svg" in err
    assert not (tmp_path / "out").exists()


def test_an_mp4_without_ffmpeg_is_refused_and_leaves_no_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no ffmpeg on it
    video = tmp_path / "eval" / "videos" / "x.mp4"
    err = _error(
        evaluate, [str(tmp_path / "no-run"), "--out", str(tmp_path / "eval"), "--video", str(video)], capsys
    )
    assert "an MP4 needs the ffmpeg program" in err
    assert not (tmp_path / "eval").exists()
    err = _error(
        evaluate,
        [str(tmp_path / "no-run"), "--out", str(tmp_path / "eval"), "--video", str(tmp_path / "e" / "x.avi")],
        capsys,
    )
    assert "must end in .gif, .mp4" in err and not (tmp_path / "e").exists()
