"""kinfault: how a redundant robot arm degrades when its joints fail, and what to do about it.

The Python package of kinfault (docs/PYTHON.md). Angles are **radians** everywhere in this API
— configurations, steps, stop and lock angles, limits, scenario dicts — as in Robotics Toolbox
and Pinocchio; joints are numbered from 1 along the chain, locked ones included; poses and
Jacobians are in the base frame at the tool point. A result's ``to_dict()`` is the CLI's
``--json`` document (degrees, the same field names); its attributes are the same fields in
radians (``lock_angle_deg`` reads as ``lock_angle``).

>>> import kinfault, numpy as np
>>> arm = kinfault.Model.preset("ssrms-5m")
>>> arm.fk(np.zeros(arm.dof)).shape
(4, 4)
"""

from __future__ import annotations

import json
import math
import os
from typing import TYPE_CHECKING, Any, Callable, Dict, Iterable, List, Mapping, NamedTuple, Optional, Sequence, TypedDict, Union

import numpy as np

from . import _kinfault

if TYPE_CHECKING:
    from typing_extensions import Unpack
from ._kinfault import KinfaultError
from ._results import (
    CopingResult,
    FreeswingResult,
    IkResult,
    LimitsResult,
    PaperResult,
    Record,
    Result,
    SweepResult,
    ThresholdResult,
    ToleranceMapResult,
    WorkspaceResult,
)

__version__: str = _kinfault.__version__

__all__ = [
    "KinfaultError",
    "Model",
    "Joint",
    "Progress",
    "Sampling",
    "Record",
    "Result",
    "WorkspaceResult",
    "SweepResult",
    "LimitsResult",
    "FreeswingResult",
    "IkResult",
    "CopingResult",
    "ThresholdResult",
    "ToleranceMapResult",
    "PaperResult",
    "workspace",
    "sweep",
    "artificial_limits",
    "freeswing",
    "cope",
    "threshold",
    "tolerance_map",
    "paper",
]

_DEFAULTS: Dict[str, Any] = _kinfault.defaults()
PathLike = Union[str, "os.PathLike[str]"]


class Joint(NamedTuple):
    """A joint of the chain: its number (from 1), name, whether it is locked, and where (radians)."""

    number: int
    name: str
    locked: bool
    angle: Optional[float]


def _json_ready(value: Any, where: str) -> Any:
    """``value`` as JSON takes it: NumPy scalars and arrays as Python numbers and lists; a
    non-finite number is refused here, naming where it is (JSON has no NaN)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Mapping):
        return {str(k): _json_ready(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        raise KinfaultError(f"{where} = {value}: must be finite")
    return value


def _real(q: Any) -> Any:
    """``q`` unless it holds something other than real numbers (NumPy would drop an imaginary
    part with only a warning)."""
    kind = np.asarray(q).dtype.kind
    if kind not in "fiub":
        raise KinfaultError(f"q: dtype {np.asarray(q).dtype}: joint values must be real numbers (radians)")
    return q


class Model:
    """An arm: a preset, a DH table or a URDF chain, with its locked joints (immutable).

    Build one with :meth:`preset`, :meth:`from_file` or :meth:`from_dh`; :meth:`locked` gives
    a new model with joints locked. ``fk``, ``jacobian`` and ``indices`` take joint values of
    the moving joints in radians, shape ``(dof,)`` or ``(n, dof)`` (any real dtype, any
    strides; converted to contiguous float64), and work on all rows at once with the GIL
    released.
    """

    __slots__ = ("_native",)

    def __init__(self, native: "_kinfault.Model"):
        """Private: use :meth:`preset`, :meth:`from_file` or :meth:`from_dh`."""
        self._native = native

    @classmethod
    def preset(cls, name: str) -> "Model":
        """A preset arm: ``"ssrms"`` or ``"ssrms-5m"`` (docs/MODELS.md)."""
        return cls(_kinfault.Model.preset(name))

    @classmethod
    def from_file(cls, path: PathLike, tip: Optional[str] = None) -> "Model":
        """A DH table (``*.toml``, angles in degrees as in the file) or a URDF chain
        (``*.urdf``) from the root to the link ``tip`` (needed when the tree has several leaves)."""
        return cls(_kinfault.Model.from_file(os.fspath(path), tip))

    @classmethod
    def from_dh(
        cls,
        rows: Union[Sequence[Mapping[str, Any]], np.ndarray],
        convention: str = "standard",
        tool: Optional[Mapping[str, Sequence[float]]] = None,
        name: Optional[str] = None,
    ) -> "Model":
        """An arm from Denavit–Hartenberg rows, angles in radians.

        ``rows``: one mapping per joint with ``a``, ``alpha``, ``d`` (metres, radians),
        optional ``theta`` (offset, radians) and ``name``, and ``limits`` ``(min, max)``
        (radians); or a structured array with those fields. ``convention``: ``"standard"``
        or ``"modified"`` (Craig). ``tool``: ``{"xyz": (x, y, z), "rpy": (r, p, y)}``
        (metres, radians) after the last frame.
        """
        if isinstance(rows, np.ndarray):
            if rows.dtype.names is None:
                raise KinfaultError("from_dh: rows: a plain array has no field names; use a structured array or a list of dicts")
            rows = [dict(zip(rows.dtype.names, row)) for row in rows.tolist()]
        table: Dict[str, Any] = {"name": name or "dh", "convention": convention, "joints": list(rows)}
        if tool is not None:
            table["tool"] = dict(tool)
        return cls(_kinfault.Model._from_dh_json(json.dumps(_json_ready(table, "from_dh"))))

    @property
    def name(self) -> str:
        """The arm's name."""
        return self._native.name

    @property
    def dof(self) -> int:
        """Moving joints D_f (the columns of ``q``)."""
        return self._native.dof

    @property
    def joint_names(self) -> List[str]:
        """Names of the moving joints, in chain order."""
        return self._native.joint_names

    @property
    def joint_numbers(self) -> List[int]:
        """Chain numbers (from 1) of the moving joints: column i of ``q`` is joint ``joint_numbers[i]``."""
        return self._native.joint_numbers

    @property
    def limits(self) -> np.ndarray:
        """Physical limits of the moving joints, radians, shape ``(dof, 2)`` (min, max)."""
        return self._native.limits

    @property
    def joints(self) -> List[Joint]:
        """Every joint of the chain, locked ones marked, in chain order."""
        return [Joint(n, name, angle is not None, angle) for n, name, angle in self._native._locks()]

    def summary(self) -> Dict[str, Any]:
        """The chain as ``kinfault model show --json`` gives it, without the reach: ``name``,
        ``dof``, per moving joint ``number``, ``name``, ``axis``, ``origin_xyz_m``,
        ``origin_rpy_deg`` and ``limits_deg``; ``locked``; ``tool_xyz_m`` and
        ``tool_rpy_deg`` (docs/RESULTS.md, ``Model``). Degrees, as in the document."""
        return json.loads(self._native._summary_json())

    def locked(self, locks: Mapping[int, float]) -> "Model":
        """A new model with the joints of ``locks`` (``{chain number: angle in radians}``) locked."""
        return Model(self._native.locked([(int(j), float(a)) for j, a in dict(locks).items()]))

    def fk(self, q: Any) -> np.ndarray:
        """Tool poses as 4 × 4 homogeneous transforms in the base frame: ``(4, 4)`` for
        ``q`` of shape ``(dof,)``, ``(n, 4, 4)`` for ``(n, dof)``."""
        return self._native.fk(_real(q))

    def jacobian(self, q: Any) -> np.ndarray:
        """Geometric Jacobians in the base frame at the tool point, linear rows first, one
        column per moving joint (the CLI's order): ``(6, dof)`` or ``(n, 6, dof)``."""
        return self._native.jacobian(_real(q))

    def indices(self, q: Any, length: Optional[float] = None) -> Dict[str, np.ndarray]:
        """Local indices: ``sigma_min`` (s), ``condition_number`` (k, ``inf`` at a
        singularity), ``dexterity`` (1/k) and ``manipulability`` (w = ∏σ), each of shape
        ``()`` or ``(n,)``; ``length`` (metres) scales the Jacobian's linear rows by 1/L."""
        return self._native.indices(_real(q), length)

    def ik(
        self,
        pose: Any,
        q0: Any = None,
        *,
        position_only: bool = False,
        starts: int = 8,
        seed: int = 1,
        distinct: float = math.radians(1.0),
    ) -> Union["IkResult", List["IkResult"]]:
        """Inverse kinematics of a tool pose (``kinfault ik``; docs/DEFINITIONS.md §17): ``pose``
        a 4 × 4 homogeneous transform in the base frame, as :meth:`fk` returns it; ``q0`` a
        first start (radians, one per moving joint, inside the limits), the other ``starts``
        random from ``seed``; two solutions are distinct when their joint-space distance
        exceeds ``distinct`` (radians); ``position_only`` for arms with fewer than 6 moving
        joints. An unreachable pose is an answer (``success`` False, with the closest
        attempt), not an error. ``to_dict()`` is ``kinfault ik --json``'s document.

        A path, ``pose`` of shape ``(n, 4, 4)``, gives a list of n results, each pose's first
        start the previous pose's solution when it had one (else ``q0``), so that consecutive
        solutions stay on one branch where the path allows it."""
        t = np.asarray(pose)
        if t.dtype.kind not in "fiu" or t.shape[-2:] != (4, 4) or t.ndim not in (2, 3):
            raise KinfaultError(
                f"pose: shape {t.shape}, dtype {t.dtype}: expected a (4, 4) homogeneous transform of real numbers, or (n, 4, 4) for a path"
            )
        start = None if q0 is None else [float(x) for x in np.asarray(_real(q0), dtype=float).ravel()]

        def solve(one: np.ndarray, first: Optional[List[float]]) -> IkResult:
            kw: Dict[str, Any] = dict(pose=one.astype(float).tolist(), position_only=bool(position_only), starts=starts, seed=seed, distinct=distinct)
            if first is not None:
                kw["q0"] = first
            return IkResult(_run("ik", self, kw, False))

        if t.ndim == 2:
            return solve(t, start)
        path: List[IkResult] = []
        for one in t:
            path.append(solve(one, start))
            if path[-1].success:
                start = [float(x) for x in path[-1].best_q]
        return path  # type: ignore[return-value]

    def __repr__(self) -> str:
        return repr(self._native)


class Progress(NamedTuple):
    """What a long call reports to a ``progress`` callback (at most every 50 ms): the phase,
    its step, and the counted work in progress (``unit`` such as ``"angles"``, ``done`` of
    ``total``; ``None`` when none is)."""

    phase: str
    step: str
    unit: Optional[str]
    done: Optional[int]
    total: Optional[int]


ProgressArg = Union[None, bool, Callable[[Progress], Any]]


class _Bars:
    """tqdm bars, one per unit of counted work (they move at their own pace)."""

    def __init__(self, tqdm: Any):
        self._tqdm, self._bars = tqdm, {}

    def __call__(self, report: Progress) -> None:
        if report.unit is None:
            return
        bar = self._bars.get(report.unit)
        if bar is None:
            bar = self._bars[report.unit] = self._tqdm(total=report.total, unit=report.unit[:-1], leave=False, disable=None)
        if report.done == 0 or bar.total != report.total:
            bar.reset(total=report.total)
        bar.set_description(f"{report.phase}: {report.step}" if report.step else report.phase, refresh=False)
        bar.n = report.done
        bar.refresh()

    def close(self) -> None:
        for bar in self._bars.values():
            bar.close()


def _run(study: str, model: Optional[Model], kw: Dict[str, Any], progress: ProgressArg) -> Dict[str, Any]:
    """Runs ``study`` in the library; returns its document."""
    if model is not None and not isinstance(model, Model):
        raise KinfaultError(f"{study}: model = {model!r}: expected a kinfault.Model")
    sink: Any = None
    if callable(progress):
        sink = progress
    elif progress is None or progress is True:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            if progress is True:
                raise
        else:
            sink = _Bars(tqdm)
    callback = None if sink is None else (lambda *report: sink(Progress(*report)))
    try:
        text = _kinfault.run(study, None if model is None else model._native, kw, callback)
    finally:
        if isinstance(sink, _Bars):
            sink.close()
    return json.loads(text)


def _limits(limits: Optional[Mapping[int, Sequence[float]]]) -> Optional[List[Any]]:
    return None if limits is None else [(int(j), (float(r[0]), float(r[1]))) for j, r in dict(limits).items()]


class Sampling(TypedDict, total=False):
    """The sampling and estimator options every study takes as keyword arguments, with the
    CLI's defaults (``kinfault workspace --help``): ``samples`` N (200,000), ``seed`` (1),
    ``length`` the characteristic length L of the indices in metres (none), ``condition_cap``
    (1000), ``tau_full`` (0.95) and ``tau_partial`` (0.5) the orientation coverage of a fully
    and a partially orientable cell, ``max_memory`` the memory budget in GB (80 % of the
    machine's), ``orientation_error_bars`` error bars on W_OP and W_OF at every lock angle of a
    sweep too (False: their jackknife doubles to triples a sweep's time; single evaluations
    always have them), ``orientation_ik`` W_OF's boundary decided by inverse kinematics, and
    W_OP's too where the answer uses W_OP (``workspace``, a criterion on W_OP) (True, as for
    the CLI; False: the forward samples' closing alone, far off on locked arms but 26–90 times
    faster in a sweep; IK takes 0.5–2.5 s per evaluation of ``ssrms-5m`` at N = 200,000 on 2
    cores, 10–25 s with W_OP, against 0.1 s;
    ``orientation_completion`` of each workspace result says what it did, and
    ``full_orientation_resolution`` whether W_OF is resolved in K: whether twice the test
    orientations drop more of it than its 3 % bias bound; limits and free-swinging results say
    with ``robust_to_unresolved_full_orientation`` whether their answer holds with W_OF at 0
    where it is not). The library validates them, as for the CLI."""

    samples: int
    seed: int
    length: Optional[float]
    condition_cap: float
    tau_full: float
    tau_partial: float
    max_memory: Optional[float]
    orientation_error_bars: bool
    orientation_ik: bool


def _sampling(options: Mapping[str, Any]) -> Dict[str, Any]:
    unknown = sorted(set(options) - set(Sampling.__annotations__))
    if unknown:
        raise TypeError(f"unexpected keyword argument {unknown[0]!r}")
    return dict(options)


def workspace(
    model: Model,
    *,
    limits: Optional[Mapping[int, Sequence[float]]] = None,
    progress: ProgressArg = None,
    **sampling: Unpack[Sampling],
) -> WorkspaceResult:
    """W_P, W_OP, W_OF, s̄_G, ŝ_G, k̄_G, k̂_G and the estimator's convergence at N/4, N/2, N
    (``kinfault workspace``). ``limits``: ``{joint: (min, max)}`` in radians in place of the
    physical limits; the sampling options are :class:`Sampling`'s. W_OP and W_OF are decided by
    inverse kinematics unless ``orientation_ik=False`` (the forward samples' closing alone,
    which ``orientation_completion`` also reports beside IK's figures)."""
    kw = _sampling(sampling)
    return WorkspaceResult(_run("workspace", model, dict(kw, limits=_limits(limits)), progress))


def sweep(
    model: Model,
    joint: int,
    *,
    step: Optional[float] = None,
    limits: Optional[Mapping[int, Sequence[float]]] = None,
    cost_transform: str = "reciprocal",
    fluctuation: str = "cv",
    progress: ProgressArg = None,
    **sampling: Unpack[Sampling],
) -> SweepResult:
    """Locks ``joint`` at every multiple of ``step`` (radians; default 3°, the CKPI's) inside
    its range: every sub-index, CI and m·CI per angle and the entropy weights (``kinfault sweep``)."""
    kw = _sampling(sampling)
    kw.update(joint=joint, step=step, limits=_limits(limits), cost_transform=cost_transform, fluctuation=fluctuation)
    return SweepResult(_run("sweep", model, kw, progress))


def artificial_limits(
    model: Model,
    criterion: str,
    *,
    mode: str,
    method: str = "auto",
    tolerance: float = _DEFAULTS["tolerance"],
    max_iterations: int = _DEFAULTS["max_iterations"],
    step: Optional[float] = None,
    cost_transform: str = "reciprocal",
    fluctuation: str = "cv",
    progress: ProgressArg = None,
    **sampling: Unpack[Sampling],
) -> LimitsResult:
    """The prevention strategy (``kinfault limits``): artificial limits under which any single
    lock keeps ``criterion`` (e.g. ``"ckpi:0.006"``, ``"volume-ratio:0.4"``) in ``mode``
    ``"release"`` or ``"maintain"``; ``method`` ``"auto"``, ``"single-pass"`` or
    ``"iterative"``; ``tolerance`` ν in radians (default 1°); ``step`` Δq in radians
    (default 3° for a CKPI criterion, else 1°)."""
    kw = _sampling(sampling)
    kw.update(
        criterion=criterion, mode=mode, method=method, tolerance=tolerance, max_iterations=max_iterations, step=step, cost_transform=cost_transform,
        fluctuation=fluctuation,
    )
    return LimitsResult(_run("limits", model, kw, progress))


def freeswing(
    model: Model,
    joint: int,
    *,
    stop: float,
    criterion: str = "ckpi",
    tie_tolerance: float = _DEFAULTS["tie_tolerance"],
    step: Optional[float] = None,
    cost_transform: str = "reciprocal",
    fluctuation: str = "cv",
    progress: ProgressArg = None,
    **sampling: Unpack[Sampling],
) -> FreeswingResult:
    """The treatment strategy (``kinfault freeswing``): the optimal lock angle of ``joint``,
    free-swinging and come to rest at ``stop`` (radians), by ``criterion``; angles whose value
    lies within ``tie_tolerance`` (relative) of the best tie, the nearest to ``stop`` wins."""
    kw = _sampling(sampling)
    kw.update(joint=joint, stop=stop, criterion=criterion, tie_tolerance=tie_tolerance, step=step, cost_transform=cost_transform, fluctuation=fluctuation)
    return FreeswingResult(_run("freeswing", model, kw, progress))


def cope(
    model: Model,
    scenario: Union[PathLike, Mapping[str, Any]],
    *,
    cost_transform: str = "reciprocal",
    fluctuation: str = "cv",
    progress: ProgressArg = None,
    **sampling: Unpack[Sampling],
) -> CopingResult:
    """The coping strategy (``kinfault cope``) over a list of failure events: ``scenario`` is a
    TOML file (degrees, ``examples/scenarios/paper.toml``) or a dict with the same fields in
    radians: ``criterion``, ``mode``, ``step``, optional ``tolerance``, ``max_iterations``,
    ``tie_tolerance``, and ``events``, each ``{"kind": "locked", "joint": J, "angle": a}`` or
    ``{"kind": "free-swinging", "joint": J, "stop": a}``."""
    kw = _sampling(sampling)
    kw["cost_transform"] = cost_transform
    kw["fluctuation"] = fluctuation
    if isinstance(scenario, Mapping):
        kw["scenario_json"] = json.dumps(_json_ready(scenario, "scenario"))
    else:
        kw["scenario_file"] = os.fspath(scenario)
    return CopingResult(_run("cope", model, kw, progress))


def threshold(
    model: Model,
    requirements: Union[str, Iterable[str]],
    *,
    step: Optional[float] = None,
    cost_transform: str = "reciprocal",
    fluctuation: str = "cv",
    progress: ProgressArg = None,
    **sampling: Unpack[Sampling],
) -> ThresholdResult:
    """The CKPI threshold a task's single-aspect ``requirements`` (e.g. ``["volume-ratio:0.4"]``)
    imply, and the locked-failure condition that attains it (``kinfault threshold``)."""
    reqs = [requirements] if isinstance(requirements, str) else list(requirements)
    kw = _sampling(sampling)
    kw.update(requirements=reqs, step=step, cost_transform=cost_transform, fluctuation=fluctuation)
    return ThresholdResult(_run("threshold", model, kw, progress))


def tolerance_map(
    model: Model,
    criterion: str,
    *,
    mode: str,
    depth: int = 1,
    tolerance: float = _DEFAULTS["tolerance"],
    max_iterations: int = _DEFAULTS["max_iterations"],
    step: Optional[float] = None,
    out: Optional[PathLike] = None,
    cost_transform: str = "reciprocal",
    fluctuation: str = "cv",
    progress: ProgressArg = None,
    **sampling: Unpack[Sampling],
) -> ToleranceMapResult:
    """The failure-tolerance map (``kinfault tolerance``): every single (``depth=1``) and double
    (``depth=2``) failure under the coping strategy, with and without artificial limits;
    ``out`` writes tolerance.json, tolerance.csv and tolerance.html into that folder."""
    kw = _sampling(sampling)
    kw.update(
        criterion=criterion,
        mode=mode,
        depth=depth,
        tolerance=tolerance,
        max_iterations=max_iterations,
        step=step,
        out=None if out is None else os.fspath(out),
        cost_transform=cost_transform,
        fluctuation=fluctuation,
    )
    return ToleranceMapResult(_run("tolerance", model, kw, progress))


def paper(
    out: PathLike = "out/paper",
    *,
    study: Optional[PathLike] = None,
    model: Optional[str] = None,
    tip: Optional[str] = None,
    quick: bool = False,
    samples: Optional[int] = None,
    seed: Optional[int] = None,
    step: Optional[float] = None,
    ckpi_step: Optional[float] = None,
    tolerance_depth: Optional[int] = None,
    cost_transform: Optional[str] = None,
    fluctuation: Optional[str] = None,
    orientation_error_bars: Optional[bool] = None,
    orientation_ik: Optional[bool] = None,
    max_memory: Optional[float] = None,
    progress: ProgressArg = None,
) -> PaperResult:
    """The paper's Section IV (``kinfault paper``): every case, written to ``out``
    (report.html, results.json, a CSV file per curve). ``study``: a study file; ``model``: a
    preset or model file (default the study's, else ``ssrms-5m``); ``quick``: the small
    settings, and W_OF by the closing unless ``orientation_ik`` or the study file says
    otherwise; ``samples``, ``seed``, ``step``, ``ckpi_step`` (radians), ``tolerance_depth``,
    ``cost_transform``, ``fluctuation`` and ``orientation_error_bars`` override the paper's (or
    the study file's) settings (the paper's: ``"reciprocal"``, ``"spread"`` and error bars on
    W_OP and W_OF in Fig. 10's sweep only; ``True`` puts them in every sweep, so in every CKPI
    error bar; Fig. 8 then took a third longer at the paper's settings); ``orientation_ik``
    whether W_OF is decided by inverse kinematics in every evaluation (default: the study
    file's ``orientation_estimator``, else True but with ``quick``; False, the forward
    samples' closing alone, takes about a sixth of the time)."""
    kw = dict(
        study=None if study is None else os.fspath(study),
        model=model,
        tip=tip,
        quick=quick,
        samples=samples,
        seed=seed,
        step=step,
        ckpi_step=ckpi_step,
        tolerance_depth=tolerance_depth,
        cost_transform=cost_transform,
        fluctuation=fluctuation,
        orientation_error_bars=orientation_error_bars,
        orientation_ik=orientation_ik,
        max_memory=max_memory,
        out=os.fspath(out),
    )
    return PaperResult(_run("paper", None, kw, progress))
