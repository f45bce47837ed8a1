"""The command-line contract shared by all subcommands."""

import subprocess
import sys

from irod_mb.cli import main


def test_unknown_subcommand_is_one_error_line(capsys):
    assert main(["no-such-command"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")


def test_unknown_case_is_rejected(capsys):
    assert main(["run", "no-such-case"]) == 2
    err = capsys.readouterr().err
    assert "unknown case" in err and "Traceback" not in err


def test_module_entry_point_runs():
    proc = subprocess.run([sys.executable, "-m", "irod_mb", "--help"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0 and "COMMAND" in proc.stdout
