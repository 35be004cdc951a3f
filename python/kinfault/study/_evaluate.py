"""One design's evaluation: its ``paper`` run and its row."""

from __future__ import annotations

import os
import tempfile
from typing import Any, Dict, Mapping, Tuple

from .. import __version__, paper
from ._metrics import extract
from ._spec import Spec


def evaluate(spec: Spec, i: int, quick: bool = False) -> Tuple[Dict[str, Any], Mapping[str, Any]]:
    """Design ``i``'s row and the ``paper`` document it was taken from."""
    with tempfile.TemporaryDirectory(prefix="kinfault-design-") as tmp:
        study = spec.write(i, tmp)
        doc = paper(os.path.join(tmp, "out"), study=study, quick=quick, progress=False).to_dict()
    settings = doc["settings"]
    row: Dict[str, Any] = {"design": i, **spec.values(i), **extract(doc, spec.metrics)}
    row.update(seed=int(settings["seed"]), samples=int(settings["samples"]), quick=bool(quick), kinfault_version=__version__)
    return row, doc


def evaluate_design(spec: Spec, i: int, quick: bool = False) -> Dict[str, Any]:
    """Design ``i`` of ``spec`` evaluated here, in this process: its row of the study's table
    (``design``, the parameters by path, every metric and its ``<metric>_se``, ``seed``,
    ``samples``, ``quick``, ``kinfault_version``), the same values a study run writes."""
    return evaluate(spec, i, quick)[0]
