"""Design studies (docs/STUDIES.md): many candidate arms, each a base arm with some
parameters changed, each evaluated by the same ``paper`` study, distributed with Ray.

``python -m kinfault.study run SPEC --out DIR`` runs a spec's designs and
``python -m kinfault.study report DIR`` writes ``DIR/report.html``. From Python::

    from kinfault import study
    spec = study.load("examples/studies/ssrms-booms.toml")
    row = study.evaluate_design(spec, 0, quick=True)   # one design, here; the row a run writes
    study.run(spec, "out/booms", quick=True)            # every design, on a local Ray
    rows = study.read_rows("out/booms")
"""

from ._driver import run
from ._evaluate import evaluate_design
from ._metrics import METRICS, Metric
from ._report import pareto_front, report
from ._spec import Parameter, Spec, StudyError, load, parameter_paths
from ._store import read_rows, read_spec

__all__ = [
    "METRICS",
    "Metric",
    "Parameter",
    "Spec",
    "StudyError",
    "evaluate_design",
    "load",
    "parameter_paths",
    "pareto_front",
    "read_rows",
    "read_spec",
    "report",
    "run",
]
