"""``report.html`` of a design study: one self-contained page (inline SVG, no scripts, no
external addresses) with the Pareto front, each parameter's effect on each metric and the
best designs with the files that run their full ``paper`` study."""

from __future__ import annotations

import html
import itertools
import math
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ._metrics import METRICS
from ._spec import Spec
from ._store import read_rows, read_spec

BEST = 10  # the best designs listed
WIDTH, HEIGHT, MARGIN = 330, 230, 48


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def pareto_front(rows: Sequence[Dict[str, Any]], metrics: Sequence[str]) -> List[Dict[str, Any]]:
    """The rows no other row dominates on ``metrics`` (each in its better direction, no worse
    on every metric and better on one); rows with a NaN among them are left out."""
    sign = {m: 1.0 if METRICS[m].maximize else -1.0 for m in metrics}
    scored = [(r, [sign[m] * r[m] for m in metrics]) for r in rows if all(_finite(r[m]) for m in metrics)]

    def dominated(s: List[float]) -> bool:
        return any(all(a >= b for a, b in zip(t, s)) and any(a > b for a, b in zip(t, s)) for _, t in scored)

    return [r for r, s in scored if not dominated(s)]


def _ticks(lo: float, hi: float) -> List[float]:
    step = 10 ** math.floor(math.log10((hi - lo) / 4))
    step *= next(k for k in (1, 2, 5, 10) if (hi - lo) / (step * k) <= 5)
    return [k * step for k in range(math.ceil(lo / step), math.floor(hi / step) + 1)]


def _span(values: List[float]) -> Tuple[float, float]:
    lo, hi = min(values), max(values)
    pad = (hi - lo) * 0.08 or abs(hi) * 0.05 or 1.0
    return lo - pad, hi + pad


def scatter(points: List[Tuple[float, float, float, bool, str]], xlabel: str, ylabel: str, means: Optional[List[Tuple[float, float]]] = None) -> str:
    """An inline SVG chart of ``points`` (x, y, y's standard error or NaN, highlighted, tooltip):
    ±1 standard error bars where there is one, highlighted points in red, ``means`` joined."""
    pts = [p for p in points if _finite(p[0]) and _finite(p[1])]
    if not pts:
        return f'<p class="none">{html.escape(ylabel)}: no values</p>'
    (x0, x1) = _span([p[0] for p in pts])
    (y0, y1) = _span([p[1] + s * e for p in pts for s in (-1, 1) for e in ([p[2]] if _finite(p[2]) else [0.0])])
    sx = lambda x: MARGIN + (x - x0) / (x1 - x0) * (WIDTH - MARGIN - 10)  # noqa: E731
    sy = lambda y: HEIGHT - MARGIN + 10 - (y - y0) / (y1 - y0) * (HEIGHT - MARGIN)  # noqa: E731
    out = [f'<svg width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-size="10">']
    base = HEIGHT - MARGIN + 10
    out.append(f'<path d="M{MARGIN},10 V{base} H{WIDTH - 10}" fill="none" stroke="#333"/>')
    for t in _ticks(x0, x1):
        out.append(f'<text x="{sx(t):.1f}" y="{base + 13}" text-anchor="middle">{t:.4g}</text>')
    for t in _ticks(y0, y1):
        out.append(f'<text x="{MARGIN - 4}" y="{sy(t) + 3:.1f}" text-anchor="end">{t:.4g}</text>')
    out.append(f'<text x="{(MARGIN + WIDTH) / 2}" y="{HEIGHT - 6}" text-anchor="middle">{html.escape(xlabel)}</text>')
    out.append(f'<text transform="translate(11,{base / 2 + 5}) rotate(-90)" text-anchor="middle">{html.escape(ylabel)}</text>')
    if means:
        path = " ".join(f"{'M' if k == 0 else 'L'}{sx(x):.1f},{sy(y):.1f}" for k, (x, y) in enumerate(means))
        out.append(f'<path d="{path}" fill="none" stroke="#3a6ea5" stroke-width="1.5"/>')
    for x, y, se, hot, tip in sorted(pts, key=lambda p: p[3]):
        colour = "#c0392b" if hot else "#777"
        if _finite(se) and se > 0:
            out.append(f'<path d="M{sx(x):.1f},{sy(y - se):.1f} V{sy(y + se):.1f}" stroke="{colour}"/>')
        out.append(f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="{3.5 if hot else 2.5}" fill="{colour}"><title>{html.escape(tip)}</title></circle>')
    out.append("</svg>")
    return "".join(out)


def _tip(row: Dict[str, Any], spec: Spec) -> str:
    return f"design {row['design']}: " + ", ".join(f"{p.path} = {row[p.path]:.6g}" for p in spec.parameters)


def _means(rows: List[Dict[str, Any]], x: str, y: str) -> Optional[List[Tuple[float, float]]]:
    """The mean of ``y`` at each value of ``x``, when the values repeat (a grid)."""
    groups: Dict[float, List[float]] = {}
    for r in rows:
        if _finite(r[y]):
            groups.setdefault(r[x], []).append(r[y])
    if len(groups) == len(rows) or len(groups) < 2:
        return None
    return [(v, sum(ys) / len(ys)) for v, ys in sorted(groups.items())]


def _number(v: float) -> str:
    """A table's number to 6 significant digits; "—" for a value the study has none of (NaN)."""
    return f"{v:.6g}" if _finite(v) else "—"


def _table(rows: List[Dict[str, Any]], columns: List[str]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{_number(r[c])}</td>" if isinstance(r[c], float) else f"<td>{html.escape(str(r[c]))}</td>" for c in columns) + "</tr>"
        for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;font-size:12px;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f2f2f2}.charts{display:flex;flex-wrap:wrap;gap:6px}pre{background:#f7f7f7;padding:6px;font-size:11px;overflow:auto}
.none{color:#999;width:330px}"""


def report(out: "os.PathLike[str] | str") -> str:
    """Writes ``out/report.html`` for the study in ``out`` (and the best designs' study files
    into ``out/best/``); returns its path."""
    out = os.fspath(out)
    spec = read_spec(out)
    rows = read_rows(out)
    params = [p.path for p in spec.parameters]
    front = pareto_front(rows, spec.pareto)
    hot = {r["design"] for r in front}
    first = spec.pareto[0]
    best = sorted(front, key=lambda r: -r[first] if METRICS[first].maximize else r[first])[:BEST]
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(spec.name)}</title><style>{STYLE}</style></head><body>"]
    parts.append(f"<h1>Design study: {html.escape(spec.name)}</h1>")
    quick = bool(rows and rows[0]["quick"])
    version = rows[0]["kinfault_version"] if rows else "?"
    parts.append(
        f"<p>{len(rows)} of {len(spec.table())} designs evaluated ({spec.method}, design seed {spec.seed}); every design sampled with seed "
        f"{spec.sample_seed}{' at the quick settings' if quick else ''}; kinfault {html.escape(str(version))}. Spec: "
        f"<code>{html.escape(spec.source)}</code>. Error bars are ±1 standard error where the library gives one (docs/STUDIES.md).</p>"
    )
    parts.append("<h2>Metrics</h2><table><tr><th>metric</th><th>better</th><th>meaning</th></tr>")
    parts += [f"<tr><td>{m}</td><td>{'higher' if METRICS[m].maximize else 'lower'}</td><td style='text-align:left'>{html.escape(METRICS[m].meaning)}</td></tr>" for m in spec.metrics]
    parts.append("</table>")
    parts.append(
        f"<h2>Pareto front</h2><p>The {len(front)} design{'' if len(front) == 1 else 's'} (red) that no other design beats on every one of {', '.join(spec.pareto)} at once; "
        "grey: the others. Hover a point for its design.</p><div class='charts'>"
    )
    for a, b in itertools.combinations(spec.pareto, 2):
        parts.append(scatter([(r[a], r[b], r[f"{b}_se"], r["design"] in hot, _tip(r, spec)) for r in rows], a, b))
    parts.append("</div><h2>Each parameter's effect</h2><p>Each metric against each parameter, every design a point (red: the Pareto front), "
                 "with ±1 standard error; on a grid the line joins the means over the other parameters.</p>")
    for p in params:
        parts.append(f"<h3>{html.escape(p)}</h3><div class='charts'>")
        parts += [scatter([(r[p], r[m], r[f"{m}_se"], r["design"] in hot, _tip(r, spec)) for r in rows], p, m, _means(rows, p, m)) for m in spec.metrics]
        parts.append("</div>")
    parts.append(f"<h2>The best designs</h2><p>The Pareto front by {first}, best first (at most {BEST}). Each one's full <code>paper</code> study "
                 "(report, figures, failure-tolerance map) runs with the command below; its files are also in <code>best/</code> beside this report.</p>")
    parts.append(_table(best, ["design"] + params + spec.pareto))
    for r in best:
        folder = os.path.join(out, "best", f"design-{r['design']:06d}")
        study = spec.write(r["design"], folder)
        model_name = spec.model_file(r["design"])[0]
        parts.append(f"<h3>Design {r['design']}</h3><pre>kinfault paper --study {html.escape(study)} --out out/design-{r['design']:06d}\n"
                     f"# or: python -c \"import kinfault; kinfault.paper('out/design-{r['design']:06d}', study='{html.escape(study)}')\"</pre>")
        for name in ("study.toml", model_name):
            with open(os.path.join(folder, name)) as f:
                parts.append(f"<details><summary>{name}</summary><pre>{html.escape(f.read())}</pre></details>")
    parts.append(f"<h2>All designs</h2>{_table(rows, ['design'] + params + [c for m in spec.metrics for c in (m, m + '_se')])}</body></html>")
    path = os.path.join(out, "report.html")
    with open(path, "w") as f:
        f.write("".join(parts))
    return path
