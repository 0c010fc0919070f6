"""The command line: help, and the embedded default job."""

import subprocess
import sys

import pytest

from jaxnav import cli


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    assert "run" in capsys.readouterr().out


def test_no_command_prints_help_and_fails(capsys):
    assert cli.main([]) == 2
    assert "usage: jaxnav" in capsys.readouterr().out


def test_bad_option_is_a_clear_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["demo", "--runs", "0"])
    assert exc.value.code == 2
    assert "must be > 0; got 0" in capsys.readouterr().err


def test_run_default_study_small(capsys):
    out = cli.main(["demo", "--runs", "4", "--steps", "120"])
    assert out == 0
    text = capsys.readouterr().out
    for name in ("EKF", "CKF", "ACKF", "UKF", "AUKF", "CKF5"):
        assert f"\n{name} " in text


def test_entry_point_module_runs():
    proc = subprocess.run(
        [sys.executable, "-m", "jaxnav", "--version"], capture_output=True, text=True, check=True
    )
    assert proc.stdout.startswith("jaxnav ")
