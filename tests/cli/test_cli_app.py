"""The whole CLI: --version, the root help, every command's --help, and the bad-input tables.

Exit codes: 0 success, ``BAD_DATA`` (1) when the input is wrong, ``BAD_USAGE`` (2) when an option
or argument is; every ``test_cli_*.py`` file checks them for its own commands' bad input.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from bearing_data import __version__, validation
from tests.cli.cli_support import COMMAND_NAMES, case_modules, command_names, invoke, ok


def test_version() -> None:
    result = ok("--version")
    assert result.output.strip() == f"bearing-data {__version__}"


def test_the_command_line_starts_without_the_libraries() -> None:
    """Importing the CLI loads none of the heavy libraries (each command imports its own when
    it runs), so every command starts fast and build's workers start before the library
    loads. Checked in a fresh interpreter."""
    import subprocess
    import sys

    heavy = ("numpy", "pandas", "cv2", "rasterio", "pyproj", "torch")
    code = f"import sys, bearing_data.cli; print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_command_is_listed_in_root_help() -> None:
    result = ok("--help")
    names = command_names()
    assert {"build", "tile", "sample"} <= set(names)
    for name in names:
        assert name in result.output


@pytest.mark.parametrize("command", command_names())
def test_help_has_an_example(command: str) -> None:
    result = ok(command, "--help")
    assert "Example" in result.output
    assert f"bearing-data {command}" in " ".join(result.output.split())


def test_cases_have_unique_ids() -> None:
    ids = [c.id for m in case_modules().values() for c in m.CASES]
    assert len(ids) == len(set(ids))


def test_every_command_has_cases() -> None:
    """A new command without bad-input cases fails here (at least two cases each), and so does
    a case kept in another command's file."""
    per_command = {name: 0 for name in COMMAND_NAMES}
    for stem, module in case_modules().items():
        for case in module.CASES:
            assert case.command in per_command, f"case {case.id} names no command"
            assert case.command in module.COMMANDS, f"case {case.id} is in {stem}"
            per_command[case.command] += 1
    thin = {name: n for name, n in per_command.items() if n < 2}
    assert not thin, f"commands with fewer than two bad-input cases: {thin}"


@pytest.mark.parametrize(
    ("code", "needle"),
    [(errno.ENOSPC, "no space left on the device"), (errno.EACCES, "cannot write '/x/y'")],
)
def test_an_environment_failure_outside_a_stage_is_one_line_with_the_fix(
    code: int, needle: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def fail(*_: object, **__: object) -> None:
        raise OSError(code, os.strerror(code), "/x/y")

    monkeypatch.setattr(validation, "check_dataset", fail)
    result = invoke("validate", tmp_path)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 1 and len(lines) == 1, result.output
    assert lines[0].startswith("Error: ") and needle in lines[0], lines[0]
    assert "run the same command again" in lines[0] and "[Errno" not in lines[0]


def test_ctrl_c_in_a_command_says_how_to_resume(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C while a command runs: exit code 130 and one line that says how to go on (typer
    itself turns the interrupt into a silent 130)."""

    def interrupted(*_: object, **__: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(validation, "check_dataset", interrupted)
    result = invoke("validate", tmp_path)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 130 and len(lines) == 1, result.output
    assert lines[0].startswith("Aborted.") and "run again" in lines[0], lines[0]


def test_early_started_workers_import_what_the_library_warms() -> None:
    """The CLI names the modules its early workers import as text (importing them would defeat
    the early start): they must be the ones build, sample and validate --deep warm up."""
    import inspect

    from bearing_data.build import pipeline
    from bearing_data.cli.build import PIPELINE
    from bearing_data.cli.validate import INSPECTION
    from bearing_data.validation import check

    assert pipeline.__name__ == PIPELINE and "ex.warm_up(__name__)" in inspect.getsource(pipeline)
    assert f'ex.warm_up("{INSPECTION}")' in inspect.getsource(check)
