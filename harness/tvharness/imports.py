"""``tvharness import <source> ...``: converters of public data sets into the experiment format.

Sources: ``borealtc`` (:func:`tvharness.borealtc.import_run`).
"""
from __future__ import annotations

from . import borealtc


def add_parser(sub):
    borealtc.add_import_parser(sub)
