"""The installed package: its typing files, docstrings, and the Fig. 10 example."""

import importlib.resources
import inspect
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

import kinfault


def test_the_wheel_carries_its_stubs_and_typing_marker():
    files = importlib.resources.files("kinfault")
    assert (files / "py.typed").is_file() and (files / "_kinfault.pyi").is_file()


def test_every_public_name_has_a_docstring():
    for name in kinfault.__all__:
        obj = getattr(kinfault, name)
        assert obj.__doc__ and obj.__doc__.strip(), name
        if isinstance(obj, type):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and callable(getattr(member, "__func__", member)) or isinstance(member, property):
                    assert member.__doc__, f"{name}.{attr}"


def test_fig10_example_prints_the_sweeps_peak(tmp_path):
    out = subprocess.run(
        [sys.executable, ROOT / "examples/python/fig10.py", "--samples", "400", "--step", "30", "--out", tmp_path / "fig10.png"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    r = kinfault.sweep(kinfault.Model.preset("ssrms-5m"), 4, step=math.radians(30), samples=400, progress=False)
    peak = r.ckpi.ci.max()
    angles = np.degrees(r.sweep.angles)[r.ckpi.ci >= peak * (1 - 1e-9)]
    assert f"CKPI peaks at {peak:.6g} with J4 at {', '.join(f'{a:g}°' for a in angles)}" in out
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed" in out
    else:
        assert (tmp_path / "fig10.png").stat().st_size > 0


def test_fig10_sweep_is_the_papers_lock_analysis(tmp_path):
    step = math.radians(30)
    paper = kinfault.paper(out=tmp_path, quick=True, samples=400, step=step, ckpi_step=step, tolerance_depth=0, progress=False)
    analysis = paper.lock_analysis.result
    # --quick estimates W_OF by the closing.
    assert not paper.settings.orientation_ik
    r = kinfault.sweep(kinfault.Model.preset("ssrms-5m"), 4, step=step, samples=400, seed=paper.settings.seed, orientation_ik=False, progress=False)
    np.testing.assert_array_equal(r.ckpi.ci, analysis.ckpi)
    np.testing.assert_array_equal(r.sweep.angles, analysis.angles)
    with pytest.raises(AttributeError):
        analysis.no_such_field


def test_the_documented_defaults_are_the_librarys():
    d = kinfault._kinfault.defaults()
    doc = " ".join(kinfault.Sampling.__doc__.split())
    for key, shown in [("samples", f"{d['samples']:,}"), ("seed", d["seed"]), ("condition_cap", f"{d['condition_cap']:g}")]:
        assert f"``{key}``" in doc and f"({shown})" in doc, key
    assert f"``tau_full`` ({d['tau_full']:g}) and ``tau_partial`` ({d['tau_partial']:g})" in doc
    assert d["orientation_ik"] is True and "(True, as for" in doc
    # Model.ik's signature repeats the library's defaults; they must agree.
    ik = inspect.signature(kinfault.Model.ik).parameters
    assert (ik["starts"].default, ik["distinct"].default) == (d["ik_starts"], pytest.approx(d["ik_distinct"]))
    with pytest.raises(TypeError, match="unexpected keyword argument 'sample'"):
        kinfault.workspace(kinfault.Model.preset("ssrms-5m"), sample=100)
