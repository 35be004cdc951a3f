"""Every study against the CLI's --json for the same inputs (small N), the results' attributes
in radians, the errors, progress and Ctrl-C."""

import _thread
import math
import re
import threading
import time

import numpy as np
import pytest
from conftest import ROOT, without_timings

import kinfault

N = 400
# The forward samples' closing where IK is not what a test is about: IK, the default, makes
# these studies 10 times as long (test_workspace compares the defaults).
SAMPLING = dict(samples=N, seed=3, progress=False, orientation_ik=False)
CLI_SAMPLING = ("--samples", N, "--seed", 3, "--orientation-estimator", "closing")
STEP = 30.0  # degrees: 12 lock angles a turn


def same_document(result, cli_doc):
    """Bit for bit the CLI's document, apart from the wall times."""
    assert without_timings(result.to_dict()) == without_timings(cli_doc)


def test_workspace(cli, arm):
    # The defaults, IK among them, are the CLI's.
    r = kinfault.workspace(arm, limits={2: (math.radians(-60), math.radians(60))}, samples=N, seed=3, progress=False)
    same_document(r, cli("workspace", "--limits", "2=-60:60", "--samples", N, "--seed", 3))
    assert r.to_dict()["orientation_estimator"] == "ik"
    assert isinstance(r, kinfault.WorkspaceResult) and r.samples == N and r.command == "workspace"
    assert r.reachable_volume_m3 == r.to_dict()["result"]["reachable_volume_m3"] > 0
    assert r.limits[1].limits == pytest.approx([-math.pi / 3, math.pi / 3], abs=1e-11)
    assert [c.samples for c in r.convergence] == [N // 4, N // 2, N]
    # The record's N is the evaluation itself, not a second one.
    last = r.convergence[-1]
    assert (last.reachable_volume_m3, last.partial_orientation_volume_m3, last.full_orientation_volume_m3) == (
        r.reachable_volume_m3,
        r.partial_orientation_volume_m3,
        r.full_orientation_volume_m3,
    )


def test_workspace_orientation_ik(cli):
    arm = kinfault.Model.from_file(str(ROOT / "examples" / "models" / "spherical-6r.toml"))
    r = kinfault.workspace(arm, orientation_ik=True, samples=20000, seed=3, progress=False)
    doc = cli("workspace", "--model", "examples/models/spherical-6r.toml", "--orientation-ik", "--samples", 20000, "--seed", 3)
    mine = without_timings(r.to_dict()["result"])
    assert mine == without_timings(doc["result"])
    c = r.orientation_completion
    assert c.cells > 0 and c.reached <= c.pairs <= c.solves
    # W_OF's resolution in K: 2K test orientations, and the bias bound it implies.
    q = r.full_orientation_resolution
    assert q.test_orientations == 2 * r.orientation_bins and q.missed <= q.cells <= q.full_cells
    assert q.resolved and q.loss_interval[0] <= q.loss <= q.loss_interval[1]
    # The 3 % bound is IK's at the default N, scaled as (200,000 / N)^(1/3) below it.
    scale = (200000 / 20000) ** (1 / 3)
    assert r.bias_bound.full_orientation_volume_m3 == pytest.approx(max(0.03 * scale, q.loss) * r.full_orientation_volume_m3)
    assert r.full_orientation_volume_m3 <= r.partial_orientation_volume_m3
    # IK is the default, as for the CLI; orientation_ik=False is the closing alone.
    assert without_timings(kinfault.workspace(arm, samples=20000, seed=3, progress=False).to_dict()["result"]) == mine
    closing = kinfault.workspace(arm, orientation_ik=False, samples=20000, seed=3, progress=False)
    assert closing.orientation_completion is None and closing.full_orientation_volume_m3 == c.closing_m3


def test_sweep(cli, arm):
    r = kinfault.sweep(arm, 4, step=math.radians(STEP), **SAMPLING)
    same_document(r, cli("sweep", "--joint", 4, "--step", STEP, *CLI_SAMPLING))
    assert len(r.sweep.angles) == 12
    np.testing.assert_allclose(r.sweep.angles, np.radians(r.to_dict()["result"]["sweep"]["angles_deg"]))
    assert r.sweep.angles[0] == pytest.approx(-math.pi, abs=1e-11)
    assert r.ckpi.weights.shape == (6,) and r.ckpi.weights.sum() == pytest.approx(1)


def test_every_figure_carries_its_jackknife_error(cli, arm):
    """Standard errors beside every figure; W_OP's and W_OF's in a sweep only when asked for,
    at the CLI's flag too; the CKPI's errors say which sub-index's noise they leave out. Bias
    bounds beside every figure, and beside CI_j where IK decided W_OF (none with the closing)."""
    ws = kinfault.workspace(arm, samples=4000, seed=3, progress=False).to_dict()["result"]
    assert set(ws["standard_error"]) >= {"reachable_volume_m3", "full_orientation_volume_m3", "condition_number_mean"}
    assert all(v is not None and v > 0 for v in ws["standard_error"].values())
    assert set(ws["bias_bound"]) == set(ws["standard_error"])
    # The bounds at the default N, scaled as (200,000 / N)^(1/3) below it.
    scale = (200000 / 4000) ** (1 / 3)
    assert ws["bias_bound"]["condition_number_mean"] == pytest.approx(0.15 * scale * ws["condition_number_mean"])
    assert ws["bias_bound"]["min_singular_value_mean"] == pytest.approx(0.05 * scale * ws["min_singular_value_mean"])
    ik = kinfault.sweep(arm, 4, step=math.radians(90), samples=4000, seed=3, progress=False).ckpi
    np.testing.assert_allclose(ik.bias_bound, 0.015 * scale * ik.ci)
    # The closing, whose W_OF with J4 locked is not 0 (IK's is).
    kw = dict(step=math.radians(90), samples=4000, seed=3, orientation_ik=False, progress=False)
    plain = kinfault.sweep(arm, 4, **kw).to_dict()["result"]
    assert plain["sweep"]["results"][0]["standard_error"]["full_orientation_volume_m3"] is None
    assert plain["ckpi"]["error_leaves_out"] == ["W_OF"]
    assert plain["ckpi"]["bias_bound"] == [None] * 4
    full = kinfault.sweep(arm, 4, orientation_error_bars=True, **kw)
    args = ("--step", 90, "--samples", 4000, "--seed", 3, "--orientation-estimator", "closing", "--orientation-error-bars")
    same_document(full, cli("sweep", "--joint", 4, *args))
    d = full.to_dict()["result"]
    assert d["sweep"]["results"][0]["standard_error"]["full_orientation_volume_m3"] > 0
    assert d["ckpi"]["error_leaves_out"] == [] and len(d["ckpi"]["standard_error"]) == 4
    # The same figures either way: error bars never change an estimate.
    assert [r["full_orientation_volume_m3"] for r in d["sweep"]["results"]] == [
        r["full_orientation_volume_m3"] for r in plain["sweep"]["results"]
    ]


def test_artificial_limits(cli, arm):
    kw = dict(mode="release", step=math.radians(STEP), tolerance=math.radians(STEP))
    r = kinfault.artificial_limits(arm, "volume-ratio:0.4", **kw, **SAMPLING)
    doc = cli("limits", "--criterion", "volume-ratio:0.4", "--mode", "release", "--step", STEP, "--tolerance", STEP, *CLI_SAMPLING)
    same_document(r, doc)
    assert [j.joint for j in r.joints] == list(range(1, 8))
    assert r.joints[0].limits.shape == (2,)


def test_limits_at_the_lower_bound_of_an_unresolved_full_orientation_volume(cli, arm):
    # Each joint's limit with W_OF at 0 where IK's W_OF is not resolved, and whether it is the
    # one chosen: the same document as the CLI's, and a flag exactly where a note is.
    kw = dict(mode="release", method="single-pass", step=math.radians(90), samples=5000, orientation_ik=True, progress=False)
    r = kinfault.artificial_limits(arm, "full_orientation_volume_m3:1", **kw)
    doc = cli("limits", "--criterion", "full_orientation_volume_m3:1", "--mode", "release", "--method", "single-pass",
              "--step", 90, "--samples", 5000, "--orientation-ik")
    same_document(r, doc)
    flags = [j.robust_to_unresolved_full_orientation for j in r.joints]
    assert [f is None for f in flags] == [j.resolution_note is None for j in r.joints]
    assert False in flags


def test_freeswing(cli, arm):
    r = kinfault.freeswing(arm, 6, stop=math.radians(30), step=math.radians(STEP), **SAMPLING)
    same_document(r, cli("freeswing", "--joint", 6, "--stop", 30, "--step", STEP, *CLI_SAMPLING))
    assert r.stop == pytest.approx(math.radians(30))
    assert r.lock_angle in list(r.angles) or np.isclose(r.angles, r.lock_angle, atol=1e-11).any()
    # The best angle ties, and so does every angle the noise cannot tell from it; the tied
    # angle nearest the stop is chosen.
    assert r.ties_within_noise
    best = r.angles[int(np.argmax(r.values))]
    assert np.isclose(r.tied, best, atol=1e-11).any()
    assert r.value >= max(r.values) - 1e-12 or len(r.tied) > 1
    nearest = min(r.tied, key=lambda a: abs(a - r.stop))
    assert r.lock_angle == pytest.approx(nearest, abs=1e-11)


SCENARIO_TOML = ROOT / "examples" / "scenarios" / "paper.toml"
SCENARIO = {
    "criterion": "ckpi:0.006",
    "mode": "release",
    "step": math.radians(3.0),
    "tolerance": math.radians(1.0),
    "events": [
        {"kind": "locked", "joint": 2, "angle": math.radians(-15.0)},
        {"kind": "free-swinging", "joint": 6, "stop": math.radians(30.0)},
    ],
}


def test_cope_from_a_file_and_from_a_dict_in_radians(cli, arm):
    doc = cli("cope", "--scenario", SCENARIO_TOML, *CLI_SAMPLING)
    from_file = kinfault.cope(arm, SCENARIO_TOML, **SAMPLING)
    same_document(from_file, doc)
    same_document(kinfault.cope(arm, SCENARIO, **SAMPLING), doc)
    assert from_file.events[0].event.angle == pytest.approx(math.radians(-15.0))


def test_threshold(cli, arm):
    r = kinfault.threshold(arm, ["volume-ratio:0.4"], step=math.radians(STEP), **SAMPLING)
    same_document(r, cli("threshold", "--require", "volume-ratio:0.4", "--step", STEP, *CLI_SAMPLING))
    assert r.ckpi_threshold > 0 and r.attained_at.joint in range(1, 8)
    # Its error bar, CI_j's at the condition that attains it, and each requirement's there.
    assert r.ckpi_threshold_standard_error > 0 and r.ckpi_threshold_standard_error == r.attained_at.ckpi_standard_error
    assert len(r.attained_at.standard_errors) == 1 and r.attained_at.standard_errors[0] > 0
    assert 0 <= r.within_noise <= r.conditions


def test_tolerance_map_writes_its_files(cli, arm, tmp_path):
    kw = dict(mode="release", step=math.radians(STEP), tolerance=math.radians(STEP))
    r = kinfault.tolerance_map(arm, "volume-ratio:0.4", **kw, out=tmp_path / "map", **SAMPLING)
    args = ("--criterion", "volume-ratio:0.4", "--mode", "release", "--step", STEP, "--tolerance", STEP)
    same_document(r, cli("tolerance", *args, *CLI_SAMPLING))
    assert sorted(p.name for p in (tmp_path / "map").iterdir() if not p.name.startswith(".")) == ["tolerance.csv", "tolerance.html", "tolerance.json"]
    assert 0 <= r.with_limits.single_survival <= 1 and r.depth == 1


def test_paper_writes_the_report(cli, tmp_path):
    args = dict(quick=True, samples=N, step=math.radians(STEP), ckpi_step=math.radians(STEP), tolerance_depth=0, orientation_error_bars=True)
    r = kinfault.paper(out=tmp_path / "py", progress=False, **args)
    doc = cli(
        "paper", "--quick", "--samples", N, "--step", STEP, "--ckpi-step", STEP, "--tolerance-depth", 0, "--orientation-error-bars", "--out", tmp_path / "cli"
    )
    mine, theirs = without_timings(r.to_dict()), without_timings(doc)
    # The CLI records its command line; the Python call has none.
    assert theirs["settings"].pop("invocation") is not None and mine["settings"].pop("invocation") is None
    assert mine == theirs
    assert (tmp_path / "py" / "report.html").exists() and (tmp_path / "py" / "results.json").exists()
    assert isinstance(r, kinfault.PaperResult) and r.settings.samples == N and r.to_dict()["settings"]["orientation_error_bars"] is True


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda m: kinfault.workspace(m, samples=10), "settings: samples = 10: use at least 100 samples"),
        (lambda m: kinfault.workspace(m, samples=-1), "samples = -1"),
        (lambda m: kinfault.workspace(m, length=0.0), "length = 0: must be a positive length"),
        (lambda m: kinfault.workspace(m, max_memory=-1.0), "max_memory = -1"),
        (lambda m: kinfault.workspace(m, limits={2: (1.0, -1.0)}), r"limits\[2\]: limits = \[1, -1\]: need finite min ≤ max"),
        (lambda m: kinfault.workspace(m, limits={8: (0.0, 1.0)}), r"limits\[8\]: joint = 8"),
        (lambda m: kinfault.sweep(m, 9), "sweep: joint = 9: the model `ssrms-5m` has joints 1 to 7"),
        (lambda m: kinfault.sweep(m, 4, step=0.0), re.escape("settings: step = 0° (0 rad): must be from 0.01° to 360° (1.745e-4 to 2π rad)")),
        (lambda m: kinfault.sweep(m, 4, step=math.nan), "step = NaN"),
        (lambda m: kinfault.sweep(m, 4, cost_transform="cube"), "cube"),
        (lambda m: kinfault.artificial_limits(m, "volume:x", mode="release"), "volume:x"),
        (lambda m: kinfault.artificial_limits(m, "ckpi", mode="release"), "needs a threshold"),
        (lambda m: kinfault.artificial_limits(m, "ckpi:0.006", mode="keep"), "expected `release` or `maintain`"),
        (lambda m: kinfault.artificial_limits(m, "ckpi:0.006", mode="release", method="newton"), "single-pass"),
        (lambda m: kinfault.artificial_limits(m, "ckpi:0.006", mode="release", max_iterations=0), "max_iterations = 0"),
        (lambda m: kinfault.freeswing(m, 6, stop=4.0), r"free-swinging: stop = 4 rad \(229.183118052°\): outside joint 6's physical range \[-180.0, 180.0\]°"),
        (lambda m: kinfault.freeswing(m, 6, stop=0.0, tie_tolerance=-1.0), "tie_tolerance = -1"),
        (lambda m: kinfault.cope(m, {**SCENARIO, "mode": "x"}), "scenario: mode"),
        (lambda m: kinfault.cope(m, {**SCENARIO, "events": [{"kind": "locked", "joint": 2}]}), "needs `angle` in radians"),
        (lambda m: kinfault.cope(m, {**SCENARIO, "step": math.inf}), r"scenario.step = inf: must be finite"),
        (lambda m: kinfault.cope(m, {**SCENARIO, "extra": 1}), "unknown field `extra`"),
        (lambda m: kinfault.cope(m, ROOT / "missing.toml"), "missing.toml: cannot read"),
        (lambda m: kinfault.threshold(m, ["nonsense:1"]), "nonsense"),
        (lambda m: kinfault.tolerance_map(m, "ckpi:0.006", mode="release", depth=3), "depth"),
        (lambda m: kinfault.paper(model="nope", out="/nonexistent/x"), "unknown preset `nope`"),
        (lambda m: kinfault.paper(quick=True, tolerance_depth=5, out="/nonexistent/x"), "tolerance_depth = 5"),
        (lambda m: kinfault.workspace("ssrms-5m"), "expected a kinfault.Model"),
    ],
)
def test_bad_settings_raise_the_librarys_message(arm, call, message):
    with pytest.raises(kinfault.KinfaultError, match=message) as e:
        call(arm)
    assert isinstance(e.value, ValueError)


def test_progress_reaches_a_callback_in_order(arm):
    reports = []
    kinfault.sweep(arm, 4, step=math.radians(1.0), samples=20_000, orientation_ik=False, progress=reports.append)
    angles = [r for r in reports if r.unit == "angles"]
    assert angles, reports
    assert all(isinstance(r, kinfault.Progress) and 0 <= r.done <= r.total == 360 for r in angles)
    assert [r.done for r in angles] == sorted(r.done for r in angles)


def test_a_failing_callback_stops_the_run_with_its_exception(arm):
    def fail(report):
        raise RuntimeError("stop here")

    started = time.monotonic()
    with pytest.raises(RuntimeError, match="stop here"):
        kinfault.sweep(arm, 4, step=math.radians(0.5), samples=50_000, progress=fail)
    assert time.monotonic() - started < 5


def test_ctrl_c_stops_a_long_run_within_a_second(arm):
    """Ctrl-C (SIGINT, as interrupt_main raises it) stops minutes of work within a second. The
    interrupt is repeated until it is heard, under Python's own SIGINT handler: a CI run once
    saw the sweep finish uninterrupted, as if the one interrupt had been lost."""
    import signal

    heard = threading.Event()

    def interrupt():
        time.sleep(0.5)
        while not heard.is_set():
            _thread.interrupt_main()
            heard.wait(0.25)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    interrupter = threading.Thread(target=interrupt)
    started = time.monotonic()
    interrupter.start()
    try:
        # Minutes of work: 720 lock angles at N = 200,000.
        kinfault.sweep(arm, 4, step=math.radians(0.5), progress=False)
        interrupted = False
    except KeyboardInterrupt:
        interrupted = True
    elapsed = time.monotonic() - started
    heard.set()
    # An interrupt sent just before `heard` was set may still arrive: absorb it here.
    while True:
        try:
            interrupter.join()
            time.sleep(0.3)
            break
        except KeyboardInterrupt:
            pass
    signal.signal(signal.SIGINT, previous)
    assert interrupted, "the sweep ran to its end"
    assert elapsed < 1.5, f"stopped after {elapsed:.2f} s"


def test_studies_from_several_threads_at_once(arm):
    from concurrent.futures import ThreadPoolExecutor

    def one(seed):
        # IK (the default) too is the same whatever else runs beside it; its wall times are not.
        return without_timings(kinfault.sweep(arm, 4, step=math.radians(STEP), samples=N, seed=seed, progress=False).to_dict()["result"])

    serial = [one(s) for s in range(4)]
    with ThreadPoolExecutor(4) as pool:
        assert list(pool.map(one, range(4))) == serial


def test_results_read_as_records_and_tables(arm):
    r = kinfault.freeswing(arm, 6, stop=0.5, step=math.radians(STEP), **SAMPLING)
    assert "lock_angle" in dir(r) and "lock_angle_deg" not in dir(r)
    with pytest.raises(AttributeError, match="no field 'nope'"):
        r.nope
    d = r.to_dict()
    d["result"]["value"] = None
    assert r.to_dict()["result"]["value"] is not None, "to_dict() is a copy"
    pd = pytest.importorskip("pandas")
    frame = r.to_pandas()
    assert isinstance(frame, pd.DataFrame) and list(frame.columns) == ["angle", "value"] and len(frame) == 12
    table = kinfault.sweep(arm, 4, step=math.radians(STEP), **SAMPLING).to_pandas()
    assert {"angle", "reachable_volume_m3", "ci", "normalized"} <= set(table.columns) and len(table) == 12
    kw = dict(mode="release", step=math.radians(STEP), tolerance=math.radians(STEP))
    limits = kinfault.artificial_limits(arm, "volume-ratio:0.4", **kw, **SAMPLING)
    joints = limits.to_pandas()
    assert list(joints.columns) == ["joint", "name", "min", "max"] and list(joints["joint"]) == list(range(1, 8))
    np.testing.assert_allclose(joints["min"], [j.limits[0] for j in limits.joints])
    convergence = kinfault.workspace(arm, **SAMPLING).to_pandas()
    assert list(convergence["samples"]) == [N // 4, N // 2, N]


def test_tqdm_draws_the_bars_when_installed(arm, capsys):
    pytest.importorskip("tqdm")
    r = kinfault.sweep(arm, 4, step=math.radians(10), samples=N, progress=True)
    assert len(r.sweep.angles) == 36
