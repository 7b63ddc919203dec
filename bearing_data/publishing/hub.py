"""The Hub side: the repository id, the token, the upload, and :func:`publish`, which checks
everything, stages and uploads.

``huggingface_hub`` is optional (``pip install 'bearing-data[publish]'``) and imported only
here, when a dataset is published. The token comes from ``huggingface_hub.get_token()``
(``HF_TOKEN`` or the login file) and is never printed, logged or written.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

from bearing_data import __version__
from bearing_data.errors import (
    BearingDataError,
    DatasetError,
    MissingDependencyError,
    ParameterError,
)
from bearing_data.estimate import SizeCheck, preflight
from bearing_data.progress import Progress
from bearing_data.publishing.arrow import import_pyarrow
from bearing_data.publishing.options import PublishOptions
from bearing_data.publishing.source import load_source, require_dataset, validation_summary
from bearing_data.publishing.stage import (
    STAGING_MARKER,
    PublishReport,
    check_out,
    default_out,
    publish_estimate,
    resume_report,
    stage_hub_folder,
)

__all__ = [
    "TOKEN_MISSING",
    "HubError",
    "check_repo_id",
    "find_token",
    "publish",
    "repo_url",
    "upload_folder",
]

TOKEN_MISSING = (
    "no Hugging Face token found: run `huggingface-cli login` (`hf auth login` with "
    "huggingface_hub 1.0 or later) or set HF_TOKEN"
)


class HubError(BearingDataError):
    """The Hub cannot be used: no token, or a request that failed (exit code 1)."""


def _import_hub() -> ModuleType:
    try:
        import huggingface_hub
    except ImportError:
        raise MissingDependencyError("huggingface_hub", "publish") from None
    return huggingface_hub


def check_repo_id(repo_id: str) -> str:
    """``repo_id`` if it is a valid ``OWNER/NAME`` Hub repository id, else a ParameterError."""
    _import_hub()
    utils = importlib.import_module("huggingface_hub.utils")
    problem = None
    if repo_id.count("/") != 1:
        problem = "is not of the form OWNER/NAME"
    else:
        try:
            utils.validate_repo_id(repo_id)
        except ValueError as exc:  # HFValidationError
            problem = f"is not a valid Hub repository id ({str(exc).splitlines()[0]})"
    if problem:
        raise ParameterError(
            f"--repo-id '{repo_id}' {problem}",
            "give OWNER/NAME with letters, digits, '-', '_' and '.', e.g. my-org/my-dataset",
        )
    return repo_id


def find_token() -> str | None:
    """The Hugging Face token from the standard places (``HF_TOKEN``, the login file)."""
    hub = _import_hub()
    token = hub.get_token()
    return str(token) if token else None


def repo_url(repo_id: str) -> str:
    """The web address of the Hub dataset repository ``repo_id``."""
    return f"https://huggingface.co/datasets/{repo_id}"


def _scrub(text: str, token: str) -> str:
    one = " ".join(text.split())
    return one.replace(token, "***") if token else one


def upload_folder(out: Path, repo_id: str, token: str, *, private: bool = False) -> str:
    """Create the dataset repo (if new) and upload ``out`` resumably; return the repo URL.

    Uses ``HfApi.upload_large_folder`` where the installed huggingface_hub has it, else
    ``upload_folder`` (huggingface_hub 2: multi-commit and resumable through Xet).
    """
    hub = _import_hub()
    api = hub.HfApi(token=token)
    try:
        api.create_repo(
            repo_id, repo_type="dataset", private=True if private else None, exist_ok=True
        )
        large = getattr(api, "upload_large_folder", None)
        if callable(large):
            large(
                repo_id=repo_id,
                folder_path=str(out),
                repo_type="dataset",
                private=True if private else None,
                ignore_patterns=[STAGING_MARKER],
            )
        else:
            api.upload_folder(
                repo_id=repo_id,
                folder_path=str(out),
                repo_type="dataset",
                commit_message=f"Upload dataset with bearing-data {__version__}",
                ignore_patterns=[STAGING_MARKER],
            )
    except Exception as exc:  # any client or HTTP failure becomes one line, token scrubbed
        first = _scrub(str(exc), token).split(". ")[0][:300]
        raise HubError(
            f"upload to the Hub dataset '{repo_id}' failed ({type(exc).__name__}: {first})",
            f"check the token's write access and the network, then re-run with --resume "
            f"--out {out} to continue",
        ) from None
    return repo_url(repo_id)


def publish(
    root: Path,
    options: PublishOptions,
    *,
    out: Path | None = None,
    dry_run: bool = False,
    private: bool = False,
    force: bool = False,
    resume: bool = False,
    progress: Progress | None = None,
    size_check: SizeCheck | None = None,
) -> PublishReport:
    """Stage ``root`` for the Hub in ``out`` and (unless ``dry_run``) upload it to
    ``options.repo_id``.

    Refuses an invalid repo id, a missing token (without ``dry_run``), a non-empty ``out``
    (unless ``resume``: upload a folder staged before) and a dataset that fails validation
    (unless ``force``), and a staging folder whose estimate exceeds the free disk or memory
    (unless ``size_check.force``; the estimate is in the report). Nothing is written before
    these checks pass.
    """
    repo_id = check_repo_id(options.repo_id)
    import_pyarrow()
    out = out if out is not None else default_out(root)
    token = None if dry_run else find_token()
    if not dry_run and not token:
        raise HubError(TOKEN_MISSING, "or pass --dry-run to stage without uploading")
    if resume:
        report = resume_report(root, out, repo_id)
    else:
        require_dataset(root)
        check_out(root, out)
        src = load_source(root)  # refuses a file that leaves the dataset, even with --force
        passed, problems, messages = validation_summary(root, progress)
        if not passed and not force:
            first = f": {messages[0]}" if messages else ""
            raise DatasetError(
                f"dataset '{root}' fails validation ({problems:,} problem(s){first})",
                f"run bearing-data validate {root} and fix them, or pass --force to publish anyway",
            )
        estimate = publish_estimate(src, options)
        preflight(estimate, out, SizeCheck(force=bool(size_check and size_check.force)))
        report = stage_hub_folder(
            root, out, options, validation=(passed, problems, force), progress=progress, source=src
        )
        report.validation = (passed, problems)
        report.estimate = estimate
    if not dry_run:
        assert token is not None
        report.url = upload_folder(out, repo_id, token, private=private)
        report.uploaded = True
    return report
