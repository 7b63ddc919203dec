"""The Hub side: the upload goes through a recorded fake ``HfApi``, the token never appears
anywhere, a failed upload is one line and resumes, and a bad repo id or a missing token is
refused before anything is written."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar

import pytest
from typer.testing import Result

from bearing_data.publishing import STAGING_MARKER, TOKEN_MISSING

from .conftest import REPO_ID, TOKEN, invoke, one_line_error

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


class FakeApi:
    """Records what publish asks of the Hub; uploads nothing."""

    calls: ClassVar[list[tuple[str, dict[str, Any]]]] = []
    fail: ClassVar[Exception | None] = None

    def __init__(self, token: str | None = None, **kwargs: Any) -> None:
        self.calls.append(("init", {"token": token, **kwargs}))

    def create_repo(self, repo_id: str, **kwargs: Any) -> str:
        self.calls.append(("create_repo", {"repo_id": repo_id, **kwargs}))
        if self.fail is not None:
            raise self.fail
        return f"https://huggingface.co/datasets/{repo_id}"

    def upload_folder(self, **kwargs: Any) -> None:
        folder = Path(kwargs["folder_path"])
        files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
        self.calls.append(("upload_folder", {**kwargs, "files": files}))


class FakeLargeApi(FakeApi):
    """huggingface_hub < 2: ``upload_large_folder`` is there and preferred."""

    def upload_large_folder(self, **kwargs: Any) -> None:
        self.calls.append(("upload_large_folder", kwargs))


@pytest.fixture
def fake_hub(monkeypatch: pytest.MonkeyPatch) -> type[FakeApi]:
    FakeApi.calls = []
    FakeApi.fail = None
    monkeypatch.setattr(huggingface_hub, "HfApi", FakeApi)
    monkeypatch.setenv("HF_TOKEN", TOKEN)
    return FakeApi


def no_token_anywhere(result: Result, out: Path) -> None:
    assert TOKEN not in result.output
    for p in out.rglob("*"):
        if p.is_file():
            assert TOKEN.encode() not in p.read_bytes(), p


@pytest.mark.parametrize("api", [FakeApi, FakeLargeApi])
def test_upload_path(
    dataset: Path,
    tmp_path: Path,
    fake_hub: type[FakeApi],
    monkeypatch: pytest.MonkeyPatch,
    api: type[FakeApi],
) -> None:
    monkeypatch.setattr(huggingface_hub, "HfApi", api)
    out = tmp_path / "hub"
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--private"])
    assert result.exit_code == 0, result.output
    assert f"to https://huggingface.co/datasets/{REPO_ID}" in result.output
    no_token_anywhere(result, out)
    names = [name for name, _ in api.calls]
    upload = "upload_large_folder" if api is FakeLargeApi else "upload_folder"
    assert names == ["init", "create_repo", upload]
    assert api.calls[0][1]["token"] == TOKEN  # handed to the client, nowhere else
    create = api.calls[1][1]
    assert create["repo_id"] == REPO_ID and create["repo_type"] == "dataset"
    assert create["exist_ok"] is True and create["private"] is True
    up = api.calls[2][1]
    assert up["repo_id"] == REPO_ID and up["repo_type"] == "dataset"
    assert Path(up["folder_path"]) == out
    assert STAGING_MARKER in up["ignore_patterns"]
    if api is FakeApi:
        assert "README.md" in up["files"]
        assert "data/satellite-view/train-00000-of-00001.parquet" in up["files"]
    for _, kwargs in api.calls[1:]:
        assert TOKEN not in json.dumps(kwargs, default=str)


def test_failed_upload_is_one_line_and_resumes(
    dataset: Path, tmp_path: Path, fake_hub: type[FakeApi]
) -> None:
    out = tmp_path / "hub"
    fake_hub.fail = RuntimeError(f"401 Client Error: bad credentials {TOKEN}. Details follow")
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert lines[-1].startswith("Error: upload to the Hub dataset") and "--resume" in lines[-1]
    no_token_anywhere(result, out)
    assert (out / "README.md").is_file()  # the staged folder stays for --resume
    fake_hub.fail = None
    fake_hub.calls = []
    again = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--resume"])
    assert again.exit_code == 0, again.output
    assert [n for n, _ in fake_hub.calls] == ["init", "create_repo", "upload_folder"]
    other = invoke(["publish", dataset, "--repo-id", "someone/else", "--out", out, "--resume"])
    assert other.exit_code == 2 and "was staged for" in other.output


@pytest.mark.parametrize(
    ("repo_id", "text"),
    [("owner/not a repo", "is not a valid Hub repository id"), ("justname", "OWNER/NAME"),
     ("a/b/c", "OWNER/NAME"), ("owner/-bad--name..", "is not a valid Hub repository id")],
)  # fmt: skip
def test_invalid_repo_id(dataset: Path, tmp_path: Path, repo_id: str, text: str) -> None:
    out = tmp_path / "hub"
    one_line_error(invoke(["publish", dataset, "--repo-id", repo_id, "--out", out]), 2, text)
    assert not out.exists()


def test_missing_token(dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ("HF_TOKEN", "HUGGING_FACE_HUB_TOKEN", "HF_OIDC_RESOURCE"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(huggingface_hub.constants, "HF_TOKEN_PATH", str(tmp_path / "no-token"))
    out = tmp_path / "hub"
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out])
    one_line_error(result, 1, TOKEN_MISSING)
    assert not out.exists()
