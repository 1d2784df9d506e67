"""Command-line messages a new user meets: what failed and where, in one line, with the
documented exit code; help text without raw markup; where the outputs went; floats as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent


def _cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=cwd,
    )


def test_a_step_the_config_does_not_fit_names_the_option_not_an_untouched_field(
    tmp_path: Path,
) -> None:
    """A free flight has no platform: a step too coarse for the modes is the model's error (4).
    A hybrid run's step the config refuses names --step, the option the user gave (2)."""
    out = str(tmp_path / "out")
    result = _cli("simulate", "freeflight", "--step", "0.05", "--no-plots", "--out", out)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 4, result.stderr  # README: 4 a model cannot be built or solved
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert "step 0.05 s is too coarse" in lines[0] and "platform" not in lines[0], lines[0]
    args = ("simulate", "hybrid", "--step", "0.25", "--no-plots", "--out", out)
    result = _cli(*args)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr  # README: 2 is a bad configuration or option
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert lines[0].startswith("hybrid-tunnel simulate: error: --step 0.25: "), lines[0]
    assert "loop.period_s = 0.25: expected a number > 0 and <= 0.1" in lines[0], lines[0]


def test_replay_of_a_file_that_is_no_bag_names_the_file() -> None:
    result = _cli("replay", "README.md")
    assert result.returncode == 3, result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert "README.md" in line and "not an MCAP file" in line, line


@pytest.mark.parametrize(
    "command",
    [
        [],
        ["run"],
        ["simulate"],
        ["flutter"],
        ["beam"],
        ["beam", "fit"],
        ["model", "export"],
        ["config"],
        ["bag", "check"],
        ["bag", "recover"],
        ["replay"],
        ["bags"],
        ["bags", "regenerate"],
    ],
    ids=lambda c: " ".join(c) or "top",
)
def test_help_has_no_raw_double_backticks(command: list[str]) -> None:
    result = _cli(*command, "--help")
    assert result.returncode == 0, result.stderr
    assert "``" not in result.stdout, result.stdout


def test_beam_plot_says_where_it_wrote(tmp_path: Path) -> None:
    result = _cli("beam", "--plot", str(tmp_path / "plots"))
    assert result.returncode == 0, result.stderr
    line = result.stdout.strip().splitlines()[-1]
    assert line.startswith(f"plots written to {tmp_path / 'plots'}/: "), line
    for name in re.split(r", ", line.split(": ", 1)[1]):
        assert (tmp_path / "plots" / name).is_file(), name


def test_config_show_prints_floats_as_written(tmp_path: Path) -> None:
    result = _cli("config", "--show")
    assert result.returncode == 0, result.stderr
    # EI_lag of segment 4: E I_zz = 7.1e10 Pa x 3.681e-8 m^4 (Tables 4.2, 4.16) = 2613.51 N m^2
    assert "ei_lag_nm2: 2613.51\n" in result.stdout and "2613.5099999999998" not in result.stdout
    longest = max(len(m) for m in re.findall(r"\d+\.\d+", result.stdout))
    assert longest <= 17, f"a float printed with {longest} characters of digits"
    shown = tmp_path / "shown.yaml"
    shown.write_text(result.stdout)
    assert yaml.safe_load(result.stdout)["wing"], "not YAML"
    check = _cli("config", "--check", str(shown))
    assert check.returncode == 0, check.stdout + check.stderr


def test_model_show_of_a_text_file_never_advises_loading_it_unsafely(tmp_path: Path) -> None:
    """issue 20: numpy's 'load it unsafely using allow_pickle=' advice reached the user."""
    text = tmp_path / "notes.txt"
    text.write_text("not a model\n")
    result = _cli("model", "show", str(text))
    (line,) = result.stderr.strip().splitlines()
    assert result.returncode == 3, result.stderr  # README: 3 a bad or unreadable data file
    assert "pickle" not in line.lower() and "unsafe" not in line.lower(), line
    assert str(text) in line and "not a model artifact" in line and "model export" in line, line


@pytest.mark.parametrize(
    ("args", "choices"),
    [(["run", "bogus"], "'feedback', 'feedforward'"), (["run", "feedback", "--clock", "x"], "")],
)
def test_an_unknown_run_mode_or_clock_lists_the_names_not_enum_reprs(
    args: list[str], choices: str
) -> None:
    """issue 20: `run bogus` listed "<RunMode.FEEDBACK: 'feedback'>, ..."."""
    result = _cli(*args)
    assert result.returncode == 2, result.stderr
    assert "<RunMode" not in result.stderr and "<ClockMode" not in result.stderr, result.stderr
    assert (choices or "'realtime', 'lockstep'") in result.stderr, result.stderr
