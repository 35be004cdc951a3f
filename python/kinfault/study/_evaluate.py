"""One design's evaluation: its model and study files, its ``paper`` run, its row."""

from __future__ import annotations

import os
import tempfile
from typing import Any, Dict, Mapping, Tuple

from .. import __version__, paper
from ._metrics import extract
from ._spec import Spec


def write_design(spec: Spec, i: int, folder: "os.PathLike[str] | str") -> str:
    """Writes design ``i``'s model file and ``paper`` study file (``study.toml``, naming the
    model beside it) into ``folder``; returns the study file's path."""
    os.makedirs(folder, exist_ok=True)
    model_name, model_text = spec.model_file(i)
    with open(os.path.join(folder, model_name), "w") as f:
        f.write(model_text)
    study = os.path.join(folder, "study.toml")
    with open(study, "w") as f:
        f.write(spec.study_file(i, model_name))
    return study


def evaluate(spec: Spec, i: int, quick: bool = False) -> Tuple[Dict[str, Any], Mapping[str, Any]]:
    """Design ``i``'s row and the ``paper`` document it was taken from."""
    with tempfile.TemporaryDirectory(prefix="kinfault-design-") as tmp:
        study = write_design(spec, i, tmp)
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
