"""What the CLI tests share: running a command, and the bad-input case vocabulary.

Bad input to every command must give one line "Error: ...", the right exit code, no traceback,
and nothing new (or changed) on disk. Each ``test_cli_*.py`` file lists the cases of its
commands in ``CASES`` (beside that command's good-input tests) and runs them with
:func:`run_case`. Every case builds its inputs under ``tmp_path`` (the working folder while it
runs), snapshots the whole folder (paths and file hashes), runs one command and checks the
snapshot again. Cases that need a dataset get a private copy of one small dataset built once per
session (``shared_inputs`` in conftest.py). Every command of the CLI has at least two cases
(``test_cli_app.py::test_every_command_has_cases``).

Test modules import this module (``tests.cli.cli_support``); fixtures stay in conftest.py.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
import typer
from typer.testing import CliRunner, Result

from bearing_data.cli import app

#: Exit codes: bad data (the input is wrong) and bad usage (an option or argument is wrong).
BAD_DATA = 1
BAD_USAGE = 2
PROC_OUT = Path("/proc/bearing-out")

NOT_DATASET = ("not a bearing-data dataset",)
CANNOT_WRITE = ("cannot write", str(PROC_OUT))
IMAGE_READ = ("cannot read image",)


def command_names() -> list[str]:
    """Every command of the CLI, sorted."""
    group = typer.main.get_command(app)
    return sorted(group.commands)  # type: ignore[attr-defined]


#: Commands of the CLI, longest first (so 'preview-uav-x' is a preview-uav case).
COMMAND_NAMES = sorted(command_names(), key=len, reverse=True)


# --------------------------------------------------------------------- running commands
def invoke(*args: object) -> Result:
    return CliRunner().invoke(app, [str(a) for a in args])


def ok(*args: object) -> Result:
    """Run a command that must succeed; fails the test if it does not."""
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    return result


def tile_ok(image: Path, out: Path, *extra: object) -> None:
    """Tile a good image (setup for sample cases); fails the test if that does not work."""
    ok("tile", image, "--out", out, *extra)


def snapshot(root: Path) -> dict[str, str]:
    """Every path under ``root`` with the sha256 of its content ('dir' for folders)."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


# ------------------------------------------------------------------- input builders
@dataclass(frozen=True)
class Ctx:
    """A case's scratch folder, the conftest writers (fixtures, not importable), and the
    request that reaches the session's shared dataset and monkeypatch."""

    tmp: Path
    make_geotiff: Callable[..., Any]
    make_jpeg: Callable[..., Any]
    make_reference_city: Callable[..., Any]
    request: pytest.FixtureRequest

    def dataset(self) -> Path:
        """This case's own copy of the shared dataset, ``tmp/ds`` (copied on first use)."""
        target = self.tmp / "ds"
        if not target.exists():
            shutil.copytree(self.shared_root() / "ds", target)
        return target

    def shared_root(self) -> Path:
        path: Path = self.request.getfixturevalue("shared_inputs")
        return path

    def shared(self, name: str) -> Path:
        """A copy of a shared file (routes.geojson, pred.csv) under ``tmp/inputs``."""
        target = inputs(self) / name
        shutil.copy2(self.shared_root() / name, target)
        return target

    @property
    def monkeypatch(self) -> pytest.MonkeyPatch:
        mp: pytest.MonkeyPatch = self.request.getfixturevalue("monkeypatch")
        return mp


def random_bytes(path: Path, n: int = 50_000) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(np.random.default_rng(7).integers(0, 256, n, dtype=np.uint8).tobytes())
    return path


def inputs(ctx: Ctx) -> Path:
    folder = ctx.tmp / "inputs"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def geotiff(ctx: Ctx, name: str = "city.tif", **kw: object) -> Path:
    path = inputs(ctx) / name
    ctx.make_geotiff(path, **kw)
    return path


def corrupt_jpg(ctx: Ctx) -> Path:
    return random_bytes(inputs(ctx) / "city.jpg")


def corrupt_tif(ctx: Ctx) -> Path:
    return random_bytes(inputs(ctx) / "city.tif")


def out_dir(ctx: Ctx) -> Path:
    return ctx.tmp / "out" / "ds"


# --------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One bad invocation: ``setup(ctx)`` writes the inputs under ``ctx.tmp``, returns the argv.

    ``needs``: optional modules the command needs to get as far as the error (skip without).
    """

    id: str
    setup: Callable[[Ctx], list[object]]
    code: int
    needles: tuple[str, ...]
    needs: tuple[str, ...] = ()

    @property
    def command(self) -> str:
        """The command this case runs: the longest command name its id starts with."""
        return next((n for n in COMMAND_NAMES if self.id.startswith(f"{n}-")), "?")


def case_id(case: Case) -> str:
    """The test id of a case (``ids=`` of the parametrisation)."""
    return case.id


# ------------------------------------------------- builders for the dataset commands
def argv(*items: object) -> Callable[[Ctx], list[object]]:
    """A setup returning ``items``; callable items are replaced by their value for the Ctx."""

    def setup(ctx: Ctx) -> list[object]:
        return [a(ctx) if callable(a) else a for a in items]

    return setup


def ds(ctx: Ctx) -> Path:
    """The case's copy of the shared dataset."""
    return ctx.dataset()


def at(rel: str) -> Callable[[Ctx], Path]:
    """A path under the case folder (not created)."""
    return lambda ctx: ctx.tmp / rel


def in_ds(rel: str) -> Callable[[Ctx], Path]:
    """A path inside the case's dataset copy."""
    return lambda ctx: ctx.dataset() / rel


def shared(name: str) -> Callable[[Ctx], Path]:
    """A copy of a shared file (routes.geojson, pred.csv) under ``inputs``."""
    return lambda ctx: ctx.shared(name)


def write(name: str, content: str | bytes) -> Callable[[Ctx], Path]:
    """A file under ``inputs`` with this content."""

    def make(ctx: Ctx) -> Path:
        path = inputs(ctx) / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return path

    return make


def garbage(name: str) -> Callable[[Ctx], Path]:
    """A file of random bytes under ``inputs``."""
    return lambda ctx: random_bytes(inputs(ctx) / name, 3000)


#: In the file outside the dataset that a link or a ``..`` path points at: a failed command
#: must not have copied a byte of it anywhere (:func:`run_case` greps for it).
OUTSIDE_MARKER = b"bearing-outside-marker-5c1e0a"
OUTSIDE_NAME = "outside-secret.jpg"
ESCAPES = ("resolves outside the dataset root", OUTSIDE_NAME)


def _outside(ctx: Ctx) -> Path:
    path = inputs(ctx) / OUTSIDE_NAME
    path.write_bytes(b"\xff\xd8" + OUTSIDE_MARKER * 64)
    return path


def _first_query(ds_root: Path) -> str:
    """The sat_path of the dataset's first sample."""
    header, first = (ds_root / "metadata.csv").read_text().splitlines()[:2]
    return first.split(",")[header.split(",").index("sat_path")]


def ds_link_out(ctx: Ctx) -> Path:
    """The dataset copy with its first query image a symbolic link to a file outside it."""
    root = ctx.dataset()
    link = root / _first_query(root)
    link.unlink()
    link.symlink_to(_outside(ctx))
    return root


def ds_dotdot(ctx: Ctx) -> Path:
    """The dataset copy whose metadata.csv names its first query image '../inputs/...'."""
    root = ctx.dataset()
    table = root / "metadata.csv"
    rel = _first_query(root)
    table.write_text(table.read_text().replace(rel, f"../inputs/{_outside(ctx).name}", 1))
    return root


#: The pre-flight refusal: the estimate, and how to go ahead anyway.
TOO_LARGE = ("would write", "files", "of memory", "--force-size")


def ds_low_memory(ctx: Ctx) -> Path:
    """The case's dataset copy on a machine with 1 MB of memory available: the pre-flight
    estimate of any step exceeds it."""
    root = ctx.dataset()  # the shared dataset is built first, with the real numbers
    ctx.monkeypatch.setattr("bearing_data.estimate.available_memory", lambda: 1_000_000)
    return root


def ds_low_disk(ctx: Ctx) -> Path:
    """The case's dataset copy on a disk with 1 kB free (for the step's estimate)."""
    root = ctx.dataset()
    ctx.monkeypatch.setattr("bearing_data.estimate.free_bytes", lambda _path: 1_000)
    return root


def plain_folder(ctx: Ctx) -> Path:
    """A folder that is not a dataset (one text file)."""
    folder = ctx.tmp / "plain"
    folder.mkdir(exist_ok=True)
    (folder / "notes.txt").write_text("just a folder\n")
    return folder


# ----------------------------------------------------------------------- the check
def run_case(case: Case, ctx: Ctx) -> None:
    """Run one bad invocation and check its error line, exit code and the disk."""
    tmp_path = ctx.tmp
    if case.id.endswith("-readonly") and os.geteuid() == 0:
        pytest.skip("permission bits do not stop root; the /proc variant covers this")
    for module in case.needs:
        pytest.importorskip(module)
    ctx.monkeypatch.chdir(tmp_path)  # relative (default) output paths land in the snapshot
    args = case.setup(ctx)
    assert str(args[0]) == case.command, f"case {case.id} runs '{args[0]}'"
    before = snapshot(tmp_path)
    proc_before = PROC_OUT.exists()
    try:
        result = invoke(*args)
    finally:
        for p in tmp_path.rglob("*"):  # undo chmod so pytest can clean up
            if p.is_dir():
                p.chmod(0o755)

    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"traceback instead of an error line: {result.exception!r}\n{result.output}"
    )
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line, got:\n{result.output}"
    line = lines[0]
    assert line.startswith("Error: "), line
    assert "Traceback" not in result.output
    assert "previous exception" not in line, "the message points at an error nobody sees"
    for needle in case.needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    assert result.exit_code == case.code, f"exit {result.exit_code}: {line}"
    assert snapshot(tmp_path) == before, "the failed command changed files on disk"
    assert PROC_OUT.exists() == proc_before
    assert not list(tmp_path.rglob(".bearing-staging-*")), "staging folder left behind"
    for p in tmp_path.rglob("*"):
        if p.is_file() and not p.is_symlink() and p.name != OUTSIDE_NAME:
            assert OUTSIDE_MARKER not in p.read_bytes(), f"{p} holds bytes from outside"


def case_modules() -> dict[str, ModuleType]:
    """Every ``test_cli_*.py`` module of this folder that lists bad-input ``CASES``, by name."""
    modules = {}
    for path in sorted(Path(__file__).parent.glob("test_cli_*.py")):
        module = importlib.import_module(f"tests.cli.{path.stem}")
        if hasattr(module, "CASES"):
            modules[path.stem] = module
    return modules
