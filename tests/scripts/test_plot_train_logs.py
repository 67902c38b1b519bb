"""``scripts/plot_train_logs.py``: logged training values of run folders, every session in order."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import pytest
from file_modules import load_file

SCRIPT = Path(__file__).parents[2] / "scripts" / "plot_train_logs.py"


@pytest.fixture(scope="module")
def plot_train_logs():
    return load_file(SCRIPT, "plot_train_logs")


def _session(run: Path, index: int, rows: list[tuple[int, float | str]]) -> None:
    folder = run / "logs" / f"session_{index}"
    folder.mkdir(parents=True)
    lines = ["time/low_level_steps,train/entropy_discrete"] + [f"{step},{value}" for step, value in rows]
    (folder / "progress.csv").write_text("\n".join(lines) + "\n")


def test_sessions_are_read_in_order_and_blank_values_skipped(plot_train_logs, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _session(run, 10, [(3000, 0.7)])  # a resumed run's later session: numeric, not lexical order
    _session(run, 2, [(1000, 1.6), (2000, "")])
    curves = plot_train_logs.read_log(run, ("train/entropy_discrete",))
    assert curves["train/entropy_discrete"] == ([1000.0, 3000.0], [1.6, 0.7])


def test_figure_has_one_panel_per_key(plot_train_logs, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _session(run, 0, [(1000, 1.6), (2000, 0.9)])
    out = tmp_path / "figure.png"
    assert plot_train_logs.main([str(run), "--keys", "train/entropy_discrete", "--out", str(out)]) == 0
    height, width, _ = matplotlib.image.imread(out).shape
    assert width > height  # one panel: 4.2 × 3.4 inches


def test_a_folder_without_logs_is_one_line_and_status_2(plot_train_logs, tmp_path: Path, capsys) -> None:
    assert plot_train_logs.main([str(tmp_path), "--out", str(tmp_path / "f.png")]) == 2
    assert "has no logs/session_*/progress.csv" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        plot_train_logs.main([str(tmp_path), "--labels", "a", "b", "--out", str(tmp_path / "f.png")])


def test_eval_keys_read_the_evaluations_and_panels_wrap_at_four(plot_train_logs, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _session(run, 0, [(1000, 1.6), (2000, 0.9)])
    (run / "evaluations.csv").write_text("low_level_steps,success_rate\n1000,0.0\n2000,0.25\n")
    curves = plot_train_logs.read_log(run, ("eval/success_rate", "train/entropy_discrete"))
    assert curves["eval/success_rate"] == ([1000.0, 2000.0], [0.0, 0.25])
    out = tmp_path / "figure.png"
    keys = ["eval/success_rate"] + ["train/entropy_discrete"] * 4
    assert plot_train_logs.main([str(run), "--keys", *keys, "--out", str(out)]) == 0
    height, width, _ = matplotlib.image.imread(out).shape
    assert width / height == pytest.approx(4 * 4.2 / (2 * 3.4), rel=0.05)  # two rows of four
    (run / "evaluations.csv").unlink()
    assert plot_train_logs.main([str(run), "--keys", "eval/success_rate", "--out", str(out)]) == 2


def test_a_difference_key_subtracts_where_both_were_logged(plot_train_logs, tmp_path: Path) -> None:
    folder = tmp_path / "run" / "logs" / "session_0"
    folder.mkdir(parents=True)
    (folder / "progress.csv").write_text("time/low_level_steps,train/q_a,train/q_b\n1,5,2\n2,,1\n3,4,6\n")
    curves = plot_train_logs.read_log(tmp_path / "run", ("train/q_a - train/q_b",))
    assert curves == {"train/q_a - train/q_b": ([1.0, 3.0], [3.0, -2.0])}


def test_table_every_writes_the_window_means_beside_the_figure(plot_train_logs, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _session(run, 0, [(1000, 1.0), (4000, 3.0), (6000, 5.0)])
    out = tmp_path / "figure.png"
    args = [str(run), "--keys", "train/entropy_discrete", "--out", str(out), "--table-every", "5000"]
    assert plot_train_logs.main(args) == 0
    rows = out.with_suffix(".md").read_text().splitlines()
    assert rows[2:] == ["| run | 0k–5k | 2 |", "| run | 5k–10k | 5 |"]


def test_eval_keys_are_read_once_when_the_training_log_has_them_too(plot_train_logs, tmp_path: Path) -> None:
    run = tmp_path / "run"
    folder = run / "logs" / "session_0"
    folder.mkdir(parents=True)
    # the training callback logs eval/success_rate into progress.csv as well
    (folder / "progress.csv").write_text("time/low_level_steps,eval/success_rate\n1000,0.0\n2000,0.25\n")
    (run / "evaluations.csv").write_text("low_level_steps,success_rate\n1000,0.0\n2000,0.25\n")
    curves = plot_train_logs.read_log(run, ("eval/success_rate",))
    assert curves["eval/success_rate"] == ([1000.0, 2000.0], [0.0, 0.25])


def test_max_steps_keeps_the_values_logged_up_to_the_budget(plot_train_logs, tmp_path: Path) -> None:
    run = tmp_path / "run"
    _session(run, 0, [(1000, 1.0), (4000, 3.0), (6000, 5.0)])
    out = tmp_path / "figure.png"
    args = [str(run), "--keys", "train/entropy_discrete", "--out", str(out), "--table-every", "5000"]
    assert plot_train_logs.main([*args, "--max-steps", "4000"]) == 0
    assert out.with_suffix(".md").read_text().splitlines()[2:] == ["| run | 0k–5k | 2 |"]
