"""The run table: one typed row per run, with an explicit, versioned Arrow schema (the public names in one
place; the parts live in their own modules):

- :mod:`analysis.schema`: the fixed columns, the type rules and their version, unifying and conforming
  the schemas of many tables;
- :mod:`analysis.summaries`: finding run folders (and the jobs a sweep's ``jobs.json`` expects), reading a
  summary through the run layer's safe reader, checking valid runs against their logs;
- :mod:`analysis.rows`: one run's row from its summary, and typing Python rows into a table;
- :mod:`analysis.batch`: :func:`build_table`, many summaries parsed at once by Arrow's JSON reader.
"""
from __future__ import annotations

from navexp.app.runfolder import SummaryError

from .batch import build_table
from .rows import column_type, experiment_of, rows_to_table, split_override, summary_row
from .schema import (BASE_FIELDS, BASE_NAMES, COUNT_METRICS, LIST_F64, LIST_STR, SCHEMA_VERSION, VALID_STATUSES,
                     conform, promote, unify)
from .summaries import JOBS, SKIP_DIRS, check_logs, expected_jobs, find_runs, read_summary

__all__ = ["SCHEMA_VERSION", "BASE_FIELDS", "COUNT_METRICS", "VALID_STATUSES", "find_runs", "read_summary",
           "summary_row", "rows_to_table", "build_table", "unify", "conform", "experiment_of", "SummaryError",
           "expected_jobs", "check_logs", "BASE_NAMES", "JOBS", "SKIP_DIRS", "LIST_STR", "LIST_F64", "promote",
           "column_type", "split_override"]
