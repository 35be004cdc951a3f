"""Result objects: a study's JSON document (the CLI's ``--json``) read as attributes in radians."""

from __future__ import annotations

import copy
import math
from typing import Any, Dict, List

import numpy as np

#: Fields the library writes in degrees carry this suffix; their attributes drop it and hold radians.
_DEG = "_deg"


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _numbers(v: List[Any]) -> bool:
    """Whether ``v`` is a (nested) list of numbers (``None`` read as NaN)."""
    return all(_is_number(x) or x is None or (isinstance(x, list) and _numbers(x)) for x in v)


def _array(v: List[Any]) -> np.ndarray:
    def fill(x: Any) -> Any:
        return [fill(y) for y in x] if isinstance(x, list) else (math.nan if x is None else x)

    return np.asarray(fill(v), dtype=float)


def _value(v: Any, degrees: bool) -> Any:
    """An attribute's value: records for objects, arrays for lists of numbers, radians for degrees."""
    if isinstance(v, dict):
        return Record(v)
    if isinstance(v, list):
        if v and _numbers(v):
            a = _array(v)
            return np.radians(a) if degrees else a
        return [_value(x, degrees) for x in v]
    if degrees and _is_number(v):
        return math.radians(v)
    return v


class Record:
    """One object of a result document, its fields as attributes.

    A field the document writes in degrees (``lock_angle_deg``) is the attribute without the
    suffix (``lock_angle``) in radians; lists of numbers are NumPy arrays; nested objects are
    records. :meth:`to_dict` gives the document's object as it is (degrees).
    """

    __slots__ = ("_fields",)

    def __init__(self, fields: Dict[str, Any]):
        self._fields = fields

    def __getattr__(self, name: str) -> Any:
        fields = object.__getattribute__(self, "_fields")
        if name in fields:
            return _value(fields[name], False)
        if name + _DEG in fields:
            return _value(fields[name + _DEG], True)
        raise AttributeError(f"{type(self).__name__} has no field {name!r} (fields: {', '.join(self._names())})")

    def _names(self) -> List[str]:
        return [k[: -len(_DEG)] if k.endswith(_DEG) else k for k in self._fields]

    def __dir__(self) -> List[str]:
        return sorted(set(self._names()) | set(super().__dir__()))

    def to_dict(self) -> Dict[str, Any]:
        """The object as the document has it (a copy; angles in degrees, ``*_deg``)."""
        return copy.deepcopy(self._fields)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(self._names())})"


class Result(Record):
    """A study's result: the fields of the document's ``result`` and of the document itself
    (``command``, ``model``, ``samples``, ``seed``, ``seconds``, ``schema_version``) as
    attributes in radians; :meth:`to_dict` is the CLI's ``--json`` document."""

    __slots__ = ("_document",)

    def __init__(self, document: Dict[str, Any]):
        self._document = document
        fields = dict(document.get("result", {}))
        fields.update((k, v) for k, v in document.items() if k != "result")
        super().__init__(fields)

    def to_dict(self) -> Dict[str, Any]:
        """The document, as ``kinfault <command> --json`` prints it for the same inputs."""
        return copy.deepcopy(self._document)

    def _frame(self, columns: Dict[str, Any]) -> Any:
        try:
            import pandas as pd
        except ImportError as e:
            raise ImportError("to_pandas() needs pandas (pip install pandas)") from e
        return pd.DataFrame(columns)

    def __repr__(self) -> str:
        d = self._document
        return f"<kinfault.{type(self).__name__} {d.get('command', 'paper')} on {d.get('model', '?')}>"


def _scalars(rows: List[Dict[str, Any]]) -> Dict[str, List[Any]]:
    """The number-valued fields of ``rows`` as columns (angles in radians, ``_deg`` dropped)."""
    if not rows:
        return {}
    columns: Dict[str, List[Any]] = {}
    for key, v in rows[0].items():
        if _is_number(v) or v is None:
            name, deg = (key[: -len(_DEG)], True) if key.endswith(_DEG) else (key, False)
            values = [math.nan if r.get(key) is None else r[key] for r in rows]
            columns[name] = list(np.radians(values)) if deg else values
    return columns


class WorkspaceResult(Result):
    """``workspace``: W_P, W_OP, W_OF, the global indices and the convergence at N/4, N/2, N."""

    __slots__ = ()

    def to_pandas(self) -> Any:
        """The convergence record, one row per sample count."""
        return self._frame(_scalars(self._document["result"]["convergence"]))


class SweepResult(Result):
    """``sweep``: every sub-index, CI and m·CI at every lock angle, and the entropy weights."""

    __slots__ = ()

    def to_pandas(self) -> Any:
        """One row per lock angle: ``angle`` (radians), every sub-index, ``ci`` and ``normalized``."""
        r = self._document["result"]
        columns: Dict[str, Any] = {"angle": np.radians(r["sweep"]["angles_deg"])}
        columns.update(_scalars(r["sweep"]["results"]))
        columns["ci"], columns["normalized"] = r["ckpi"]["ci"], r["ckpi"]["normalized"]
        return self._frame(columns)


class LimitsResult(Result):
    """``artificial_limits``: the artificial limits, admissible runs and iteration history."""

    __slots__ = ()

    def to_pandas(self) -> Any:
        """One row per moving joint: its number, name and limits (radians)."""
        joints = self._document["result"]["joints"]
        limits = np.radians([j["limits_deg"] for j in joints])
        columns = {"joint": [j["joint"] for j in joints], "name": [j["name"] for j in joints]}
        return self._frame({**columns, "min": limits[:, 0], "max": limits[:, 1]})


class FreeswingResult(Result):
    """``freeswing``: the optimal lock angle, the tied angles and the value at every angle."""

    __slots__ = ()

    def to_pandas(self) -> Any:
        """One row per lock angle: ``angle`` (radians) and the criterion's ``value``."""
        r = self._document["result"]
        return self._frame({"angle": np.radians(r["angles_deg"]), "value": r["values"]})


class CopingResult(Result):
    """``cope``: the outcome of every failure event and the state after it."""

    __slots__ = ()


class ThresholdResult(Result):
    """``threshold``: the CKPI threshold the requirements imply and where it is attained."""

    __slots__ = ()


class ToleranceMapResult(Result):
    """``tolerance_map``: every single (and double) failure, with and without artificial limits."""

    __slots__ = ()


class IkResult(Result):
    """``Model.ik``: the best attempt (``success``, ``position_error_m``, ``orientation_error``
    in radians, ``best_q``, ``stop``) and the distinct converged ``solutions``."""

    __slots__ = ()

    @property
    def q(self) -> np.ndarray:
        """The distinct solutions as rows, radians: shape ``(k, dof)``, ``k = 0`` when none converged."""
        r = self._document["result"]
        rows = [s["q_deg"] for s in r["solutions"]]
        return np.radians(np.asarray(rows, dtype=float).reshape(len(rows), len(r["best_q_deg"])))


class PaperResult(Result):
    """``paper``: the whole Section IV study, as ``results.json`` holds it."""

    __slots__ = ()
