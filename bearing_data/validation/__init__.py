"""Validation of a dataset: its JSON documents and tables against ``schemas/``, and the whole
dataset's integrity through named checks.

* :func:`validate_json` checks one document (``documents``); :func:`validate_table`,
  :func:`validate_csv` and :func:`table_issues` check a table against a row schema
  (``tables``); :func:`validate_sample_jsons` checks many per-sample JSON files (``samples``).
* :func:`check_dataset` (the ``bearing-data validate`` command, the one dataset validator) runs
  every check of :data:`CHECKS` and returns a :class:`ValidationReport` of :class:`Finding`
  values, each naming the check, the file or row, and the found and expected values.
"""

from bearing_data.validation.check import check_dataset
from bearing_data.validation.documents import validate_json
from bearing_data.validation.report import CHECKS, Finding, ValidationReport
from bearing_data.validation.samples import validate_sample_jsons
from bearing_data.validation.tables import (
    TableIssue,
    read_csv_table,
    table_issues,
    validate_csv,
    validate_table,
)

__all__ = [
    "CHECKS",
    "Finding",
    "TableIssue",
    "ValidationReport",
    "check_dataset",
    "read_csv_table",
    "table_issues",
    "validate_csv",
    "validate_json",
    "validate_sample_jsons",
    "validate_table",
]
