"""The design spec (docs/STUDIES.md): its TOML file, its parameter paths and its designs."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Tuple
from xml.sax.saxutils import quoteattr

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

from .. import KinfaultError, Model, _kinfault
from ._metrics import METRICS

METHODS = ("grid", "lhs", "sobol")
SPEC_KEYS = {"name", "base", "tip", "method", "designs", "seed", "metrics", "pareto", "parameters", "resources", "study"}
RESOURCE_KEYS = {"num_cpus", "memory_gb", "max_retries"}
DEFAULT_RESOURCES = {"num_cpus": 1, "memory_gb": 1.0, "max_retries": 3}
# A chain base (a preset or a URDF): per joint its origin and limits; a DH base: its row.
CHAIN_FIELDS = {"xyz": 3, "rpy": 3, "limits": 2}
DH_FIELDS = {"a": None, "alpha": None, "d": None, "theta": None, "limits": 2}
TOOL_FIELDS = {"xyz": 3, "rpy": 3}


class StudyError(KinfaultError):
    """Bad input to a design study: a spec (the message names the file, the field and the
    value), an output folder or a Ray address."""


@dataclass(frozen=True)
class Parameter:
    """One varied parameter: its path (``joints.4.xyz.0``) and its values (a list) or range."""

    path: str
    values: Optional[Tuple[float, ...]] = None
    range: Optional[Tuple[float, float]] = None
    steps: Optional[int] = None

    def grid(self) -> Tuple[float, ...]:
        """The values a grid takes: the list, or ``steps`` evenly spaced over the range."""
        if self.values is not None:
            return self.values
        lo, hi = self.range  # type: ignore[misc]
        n = self.steps or 0
        return tuple(lo + (hi - lo) * k / (n - 1) for k in range(n)) if n > 1 else (lo,)

    def at(self, u: float) -> float:
        """The value at ``u`` in [0, 1) of a space-filling design: the range scaled, or the
        list's element ``floor(u · len)``."""
        if self.values is not None:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        lo, hi = self.range  # type: ignore[misc]
        return lo + (hi - lo) * u


@dataclass
class Spec:
    """A parsed design spec. ``base`` is the arm every design starts from, as a plain dict:
    ``{"kind": "chain", "name", "joints": [{"name", "axis", "xyz", "rpy", "limits"}], "tool":
    {"xyz", "rpy"}}`` (a preset or a URDF: origins in metres, angles in degrees) or ``{"kind":
    "dh", "table": the DH TOML's fields}``. ``study`` is the ``paper`` study file without its
    model. ``text`` is the spec file as read, ``source`` its path."""

    name: str
    base: Dict[str, Any]
    method: str
    parameters: List[Parameter]
    metrics: List[str]
    pareto: List[str]
    study: Dict[str, Any]
    resources: Dict[str, Any]
    designs: Optional[int] = None
    seed: int = 1
    source: str = ""
    text: str = ""
    _table: List[Dict[str, float]] = field(default_factory=list, repr=False)

    @property
    def sample_seed(self) -> int:
        """The seed of the joint samples, the same for every design (the study's ``seed``)."""
        return int(self.study.get("seed", 1))

    def fingerprint(self) -> str:
        """A hash of everything that decides the designs' rows (not the resources), the design
        table included (a Latin hypercube or a Sobol sequence could change with SciPy)."""
        keep = {k: v for k, v in self.to_json().items() if k not in ("resources", "source", "text")}
        keep["table"] = self.table()
        return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()

    def to_json(self) -> Dict[str, Any]:
        """The spec as a JSON-ready dict (``from_json`` reads it back)."""
        return {
            "name": self.name,
            "base": self.base,
            "method": self.method,
            "parameters": [p.__dict__ for p in self.parameters],
            "metrics": self.metrics,
            "pareto": self.pareto,
            "study": self.study,
            "resources": self.resources,
            "designs": self.designs,
            "seed": self.seed,
            "source": self.source,
            "text": self.text,
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "Spec":
        """The spec ``to_json`` wrote."""
        d = dict(d)
        d["parameters"] = [
            Parameter(p["path"], None if p["values"] is None else tuple(p["values"]), None if p["range"] is None else tuple(p["range"]), p["steps"])
            for p in d["parameters"]
        ]
        return cls(**d)

    def table(self) -> List[Dict[str, float]]:
        """Every design's parameter values, design ``i`` at index ``i`` (in parameter order)."""
        if not self._table:
            self._table = _designs(self)
        return self._table

    def values(self, i: int) -> Dict[str, float]:
        """Design ``i``'s parameter values by path."""
        table = self.table()
        if not 0 <= i < len(table):
            raise StudyError(f"{self.source}: design {i}: the spec has designs 0 to {len(table) - 1}")
        return table[i]

    def model_file(self, i: int) -> Tuple[str, str]:
        """Design ``i``'s arm as a model file: (file name, text), a URDF for a chain base, a
        DH TOML for a DH base."""
        base = copy.deepcopy(self.base)
        for path, value in self.values(i).items():
            _set(base, path, value)
        if base["kind"] == "dh":
            return "model.toml", dumps_toml(base["table"])
        return "model.urdf", _urdf(base)

    def study_file(self, i: int, model_file: str) -> str:
        """Design ``i``'s ``paper`` study file, naming ``model_file`` beside it."""
        return f"# {self.name}, design {i}: {json.dumps(self.values(i))}\n" + dumps_toml({"model": model_file, **self.study})

    def write(self, i: int, folder: "os.PathLike[str] | str") -> str:
        """Writes design ``i``'s model file and ``paper`` study file (``study.toml``, naming the
        model beside it) into ``folder``; returns the study file's path."""
        os.makedirs(folder, exist_ok=True)
        model_name, model_text = self.model_file(i)
        with open(os.path.join(folder, model_name), "w") as f:
            f.write(model_text)
        study = os.path.join(folder, "study.toml")
        with open(study, "w") as f:
            f.write(self.study_file(i, model_name))
        return study

    def check(self) -> None:
        """Reads design 0's study file and model as ``paper`` would before running them, so that
        a bad ``[study]`` (or a parameter value the library refuses) stops the study before
        anything runs; raises ``StudyError``."""
        with tempfile.TemporaryDirectory(prefix="kinfault-check-") as tmp:
            study = self.write(0, tmp)
            try:
                _kinfault._check_paper(study, False)
            except KinfaultError as e:
                raise StudyError(f"{self.source}: design 0 ({json.dumps(self.values(0))}): {str(e).replace(study, 'its study')}") from None


def load(path: "os.PathLike[str] | str") -> Spec:
    """Reads and checks the design spec at ``path`` (docs/STUDIES.md); raises ``StudyError``
    naming the file, the field and the value."""
    src = os.fspath(path)
    try:
        with open(src, "rb") as f:
            raw = f.read()
        doc = tomllib.loads(raw.decode())
    except OSError as e:
        raise StudyError(f"{src}: cannot read the design spec: {e.strerror}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise StudyError(f"{src}: not a TOML file: {e}") from None

    def fail(what: str) -> StudyError:
        return StudyError(f"{src}: {what}")

    _known(doc, SPEC_KEYS, "", fail)
    base_name = doc.get("base")
    if not isinstance(base_name, str):
        raise fail(f"base = {base_name!r}: name a preset (ssrms, ssrms-5m), a DH table (*.toml) or a URDF (*.urdf)")
    base = _base(base_name, doc.get("tip"), os.path.dirname(os.path.abspath(src)), fail)
    method = doc.get("method", "grid")
    if method not in METHODS:
        raise fail(f"method = {method!r}: use one of {', '.join(METHODS)}")
    params = doc.get("parameters")
    if not isinstance(params, dict) or not params:
        raise fail("[parameters]: name at least one parameter, e.g. \"joints.4.xyz.0\" = { range = [4.0, 6.0], steps = 3 }")
    parameters = [_parameter(p, v, base, method, fail) for p, v in params.items()]
    designs = doc.get("designs")
    if method == "grid":
        if designs is not None:
            raise fail(f"designs = {designs!r}: a grid has as many designs as its values' product; drop `designs`")
    elif not isinstance(designs, int) or isinstance(designs, bool) or designs < 1:
        raise fail(f"designs = {designs!r}: method {method} needs the number of designs, a positive integer")
    seed = doc.get("seed", 1)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise fail(f"seed = {seed!r}: the design seed must be a non-negative integer")
    metrics = _names(doc.get("metrics", list(METRICS)), "metrics", fail)
    pareto = _names(doc.get("pareto", metrics[:2]), "pareto", fail)
    if not set(pareto) <= set(metrics):
        raise fail(f"pareto = {pareto!r}: every Pareto metric must be one of `metrics`")
    resources = dict(DEFAULT_RESOURCES)
    res = doc.get("resources", {})
    _known(res, RESOURCE_KEYS, "resources.", fail)
    resources.update(res)
    for key, low in (("num_cpus", 1), ("memory_gb", 0), ("max_retries", 0)):
        v = resources[key]
        if not isinstance(v, (int, float)) or isinstance(v, bool) or v < low or (key != "memory_gb" and v != int(v)):
            raise fail(f"resources.{key} = {v!r}: must be a {'number' if key == 'memory_gb' else 'whole number'} ≥ {low}")
    study = doc.get("study", {})
    if not isinstance(study, dict):
        raise fail("study: must be a table, the `paper` study file's keys (docs/MODELS.md §7)")
    if "model" in study:
        raise fail("study.model: the designs' arm is `base` with the parameters applied; drop study.model")
    spec = Spec(
        name=str(doc.get("name", os.path.splitext(os.path.basename(src))[0])),
        base=base,
        method=method,
        parameters=parameters,
        metrics=metrics,
        pareto=pareto,
        study=study,
        resources=resources,
        designs=designs,
        seed=seed,
        source=src,
        text=raw.decode(),
    )
    spec.check()
    return spec


def _known(table: Any, keys: set, prefix: str, fail: Any) -> None:
    if not isinstance(table, dict):
        raise fail(f"{prefix.rstrip('.')}: must be a table")
    for key in table:
        if key not in keys:
            raise fail(f"{prefix}{key}: unknown key; the keys are {', '.join(sorted(keys))}")


def _names(names: Any, key: str, fail: Any) -> List[str]:
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise fail(f"{key} = {names!r}: a non-empty list of metric names")
    for n in names:
        if n not in METRICS:
            raise fail(f"{key}: unknown metric `{n}`; the metrics are {', '.join(METRICS)}")
    return list(names)


def _base(name: str, tip: Optional[str], here: str, fail: Any) -> Dict[str, Any]:
    """The base arm as a dict (see ``Spec``)."""
    is_file = name.lower().endswith((".toml", ".urdf"))
    path = os.path.join(here, name) if is_file else name
    try:
        model = Model.from_file(path, tip) if is_file else Model.preset(name)
    except KinfaultError as e:
        raise fail(f"base = {name!r}: {e}") from None
    if name.lower().endswith(".toml"):
        with open(path, "rb") as f:
            return {"kind": "dh", "table": tomllib.load(f)}
    s = model.summary()
    if s["locked"]:
        raise fail(f"base = {name!r}: the base arm has locked joints; give the arm itself")
    joints = [{"name": j["name"], "axis": j["axis"], "xyz": j["origin_xyz_m"], "rpy": j["origin_rpy_deg"], "limits": j["limits_deg"]} for j in s["joints"]]
    return {"kind": "chain", "name": s["name"], "joints": joints, "tool": {"xyz": s["tool_xyz_m"], "rpy": s["tool_rpy_deg"]}}


def parameter_paths(base: Mapping[str, Any]) -> str:
    """The parameter paths a base arm accepts, for error messages and docs."""
    n = len(base["table"]["joints"]) if base["kind"] == "dh" else len(base["joints"])
    fields = "a, alpha, d, theta, limits.0, limits.1" if base["kind"] == "dh" else "xyz.0-2, rpy.0-2, limits.0, limits.1"
    return f"joints.J.F with J in 1..{n} and F one of {fields}; tool.xyz.0-2, tool.rpy.0-2"


def _parse_path(path: str, base: Mapping[str, Any]) -> Optional[Tuple[Any, ...]]:
    """``path`` as the keys that reach it inside ``base``, or None when the arm has no such
    parameter."""
    m = re.fullmatch(r"joints\.([1-9][0-9]*)\.([a-z]+)(?:\.([0-9]))?", path) or re.fullmatch(r"(tool)\.([a-z]+)\.([0-9])", path)
    if m is None:
        return None
    joint, name, index = m.group(1), m.group(2), m.group(3)
    fields = TOOL_FIELDS if joint == "tool" else DH_FIELDS if base["kind"] == "dh" else CHAIN_FIELDS
    if name not in fields or (fields[name] is None) != (index is None) or (index is not None and int(index) >= fields[name]):
        return None
    joints = base["table"]["joints"] if base["kind"] == "dh" else base["joints"]
    if joint == "tool":
        return ("tool", name, int(index))
    if int(joint) > len(joints):
        return None
    return ("joints", int(joint) - 1, name) + (() if index is None else (int(index),))


def _set(base: Dict[str, Any], path: str, value: float) -> None:
    """Sets the parameter ``path`` of ``base`` (a dict as in ``Spec``) to ``value``."""
    keys = _parse_path(path, base)
    assert keys is not None, path
    node = base["table"] if base["kind"] == "dh" else base
    if keys[0] == "tool":
        node = node.setdefault("tool", {})
        node.setdefault(keys[1], [0.0, 0.0, 0.0])
        keys = keys[1:]
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _parameter(path: str, v: Any, base: Mapping[str, Any], method: str, fail: Any) -> Parameter:
    where = f"parameters.\"{path}\""
    if _parse_path(path, base) is None:
        raise fail(f"{where}: unknown parameter; the base arm's are {parameter_paths(base)}")
    if not isinstance(v, dict) or set(v) - {"values", "range", "steps"} or ("values" in v) == ("range" in v):
        raise fail(f"{where} = {v!r}: give {{ values = [...] }} or {{ range = [lo, hi] }} (a grid also needs steps = n)")
    if "values" in v:
        values = v["values"]
        if not isinstance(values, list) or not values or not all(_number(x) for x in values):
            raise fail(f"{where}.values = {values!r}: a non-empty list of finite numbers")
        if "steps" in v:
            raise fail(f"{where}.steps: only a range has steps")
        return Parameter(path, values=tuple(float(x) for x in values))
    rng = v["range"]
    if not isinstance(rng, list) or len(rng) != 2 or not all(_number(x) for x in rng) or rng[0] > rng[1]:
        raise fail(f"{where}.range = {rng!r}: [lo, hi], finite numbers, lo ≤ hi")
    steps = v.get("steps")
    if method == "grid" and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 1):
        raise fail(f"{where}.steps = {steps!r}: a grid range needs steps, a positive integer")
    if method != "grid" and steps is not None:
        raise fail(f"{where}.steps: method {method} draws from the range itself; drop steps")
    return Parameter(path, range=(float(rng[0]), float(rng[1])), steps=steps)


def _designs(spec: Spec) -> List[Dict[str, float]]:
    """Every design's values: the grid's product (the first parameter varying slowest), or
    ``designs`` points of a Latin hypercube or a scrambled Sobol sequence seeded by ``seed``."""
    paths = [p.path for p in spec.parameters]
    if spec.method == "grid":
        return [dict(zip(paths, combo)) for combo in itertools.product(*(p.grid() for p in spec.parameters))]
    from scipy.stats import qmc  # only the space-filling designs need SciPy

    d = len(spec.parameters)
    engine = qmc.LatinHypercube(d, seed=spec.seed) if spec.method == "lhs" else qmc.Sobol(d, scramble=True, seed=spec.seed)
    points = engine.random(spec.designs)
    return [{p.path: p.at(float(u)) for p, u in zip(spec.parameters, row)} for row in points]


def _urdf(base: Mapping[str, Any]) -> str:
    """A chain base as a URDF: one revolute joint per moving joint, then the fixed tool."""
    fmt = " ".join
    lines = [f'<robot name={quoteattr(base["name"])}>', '  <link name="base"/>']
    parent = "base"
    for k, j in enumerate(base["joints"], 1):
        lo, hi = (math.radians(x) for x in j["limits"])
        lines += [
            f'  <link name="l{k}"/>',
            f'  <joint name={quoteattr(j["name"])} type="revolute">',
            f'    <parent link="{parent}"/><child link="l{k}"/>',
            f'    <origin xyz="{fmt(map(repr, map(float, j["xyz"])))}" rpy="{fmt(repr(math.radians(x)) for x in j["rpy"])}"/>',
            f'    <axis xyz="{fmt(map(repr, map(float, j["axis"])))}"/>',
            f'    <limit lower="{lo!r}" upper="{hi!r}" effort="1" velocity="1"/>',
            "  </joint>",
        ]
        parent = f"l{k}"
    tool = base["tool"]
    lines += [
        '  <link name="tool"/>',
        '  <joint name="tool" type="fixed">',
        f'    <parent link="{parent}"/><child link="tool"/>',
        f'    <origin xyz="{fmt(map(repr, map(float, tool["xyz"])))}" rpy="{fmt(repr(math.radians(x)) for x in tool["rpy"])}"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"no TOML form for {v!r}")


def dumps_toml(doc: Mapping[str, Any], prefix: str = "") -> str:
    """``doc`` (as ``tomllib`` reads it) as TOML text: plain keys, then tables, then arrays
    of tables. Floats are written by ``repr``, so they read back exactly."""
    plain, tables, arrays = [], [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            plain.append(f"{k} = {_toml_value(v)}")
    out = "\n".join(plain) + ("\n" if plain else "")
    for k, v in tables:
        out += f"\n[{prefix}{k}]\n" + dumps_toml(v, f"{prefix}{k}.")
    for k, rows in arrays:
        for row in rows:
            out += f"\n[[{prefix}{k}]]\n" + dumps_toml(row, f"{prefix}{k}.")
    return out
