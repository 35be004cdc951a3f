"""The summary metrics a design study keeps from each design's ``paper`` document
(``results.json``, docs/RESULTS.md), each with its Monte Carlo standard error."""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Tuple


class Metric(NamedTuple):
    """A metric: where it sits in the document, whether larger is better, what it means."""

    where: Callable[[Mapping[str, Any]], Optional[Tuple[Mapping[str, Any], str]]]
    maximize: bool
    meaning: str


def _at(*keys: Any) -> Callable[[Mapping[str, Any]], Optional[Tuple[Mapping[str, Any], str]]]:
    """The metric at ``doc[keys[0]]…[keys[-2]]``, key ``keys[-1]``, as (container, key); an
    ``Outcome``'s ``result`` is stepped into, and a missing part (an error outcome, a map of
    depth 0) gives None."""

    def outcome(node: Any) -> Any:
        return node["result"] if isinstance(node, Mapping) and "status" in node and "result" in node else node

    def find(doc: Mapping[str, Any]) -> Optional[Tuple[Mapping[str, Any], str]]:
        node: Any = doc
        for k in keys[:-1]:
            if isinstance(k, int):
                node = node[k] if isinstance(node, list) and node else None
            else:
                node = outcome(node.get(k)) if isinstance(node, Mapping) else None
            if node is None:
                return None
        return node, keys[-1]

    return find


METRICS: Dict[str, Metric] = {
    "wp_m3": Metric(_at("normal", "reachable_volume_m3"), True, "the healthy arm's reachable workspace W_P, m³"),
    "wop_m3": Metric(_at("normal", "partial_orientation_volume_m3"), True, "the healthy arm's partial-orientation workspace W_OP, m³"),
    "wof_m3": Metric(_at("normal", "full_orientation_volume_m3"), True, "the healthy arm's full-orientation workspace W_OF, m³"),
    "condition_number_mean": Metric(_at("normal", "condition_number_mean"), False, "the healthy arm's mean condition number k̄_G (lower is better)"),
    "ckpi_peak": Metric(_at("lock_analysis", "peak_ckpi"), True, "the CKPI's peak over the analysis joint's lock angles (Fig. 10)"),
    "coping_value": Metric(
        _at("coping", "events", -1, "value"), True, "the scenario criterion's value after the coping scenario's last failure (Fig. 9)"
    ),
    "single_survival_with_limits": Metric(
        _at("tolerance", "with_limits", "single_survival"), True, "the fraction of single failures the task survives, artificial limits set beforehand"
    ),
    "single_survival_without_limits": Metric(
        _at("tolerance", "without_limits", "single_survival"), True, "the fraction of single failures the task survives on physical limits"
    ),
    "double_survival_with_limits": Metric(
        _at("tolerance", "with_limits", "double_survival"), True, "the fraction of double failures survived, artificial limits (tolerance_depth 2)"
    ),
    "double_survival_without_limits": Metric(
        _at("tolerance", "without_limits", "double_survival"), True, "the fraction of double failures survived on physical limits (tolerance_depth 2)"
    ),
}


def standard_error(container: Mapping[str, Any], key: str) -> float:
    """The standard error of ``container[key]`` if the document gives one: a sibling
    ``<key>_se``, or ``standard_error[key]``; NaN when it gives none (no error bar yet)."""
    se = container.get(f"{key}_se")
    if se is None and isinstance(container.get("standard_error"), Mapping):
        se = container["standard_error"].get(key)
    return _float(se)


def _float(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def extract(doc: Mapping[str, Any], names: List[str]) -> Dict[str, float]:
    """The metrics ``names`` of a ``paper`` document and their standard errors (``<name>_se``);
    NaN where the document has no value (a part of the study not run or not solved)."""
    out: Dict[str, float] = {}
    for name in names:
        found = METRICS[name].where(doc)
        out[name] = math.nan if found is None else _float(found[0].get(found[1]))
        out[f"{name}_se"] = math.nan if found is None else standard_error(*found)
    return out
