"""Design studies on Ray (kinfault.study, docs/STUDIES.md): the spec and its errors, the
designs, rows equal to direct evaluation, resuming after a killed driver, a retried task
after a killed worker, the report. Four designs at tiny settings on a local Ray of 2 CPUs."""

import csv
import math
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT

ray = pytest.importorskip("ray")
import kinfault  # noqa: E402
from kinfault import study  # noqa: E402

# Four designs (the upper boom and the tool offset on a 2 × 2 grid) at tiny settings: one
# artificial-limits case, the coping scenario, Fig. 10 and the single-failure map at Δq = 15°.
SPEC = """
name = "tiny"
base = "ssrms-5m"
method = "grid"
metrics = ["wp_m3", "wof_m3", "ckpi_peak", "coping_value", "single_survival_with_limits", "double_survival_with_limits"]
pareto = ["wp_m3", "single_survival_with_limits"]
[parameters]
"joints.4.xyz.0" = { values = [4.5, 5.5] }
"tool.xyz.0" = { range = [0.4, 0.8], steps = 2 }
[resources]
num_cpus = 1
memory_gb = 0.5
max_retries = 2
[study]
samples = 2000
seed = 5
orientation_estimator = "closing"
step = 15.0
ckpi_step = 15.0
tolerance = 15.0
tolerance_depth = 1
[[study.limits]]
criterion = "ckpi:0.006"
mode = "release"
"""


@pytest.fixture(scope="session")
def cluster():
    """A local Ray of 2 CPUs for the whole session; its address for drivers in subprocesses."""
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20, log_to_driver=False)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture
def spec_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(SPEC)
    return path


def same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def driver(spec_file, out, address):
    """`python -m kinfault.study run` in a subprocess joined to the session's Ray."""
    cmd = [sys.executable, "-m", "kinfault.study", "run", str(spec_file), "--out", str(out), "--address", address]
    return subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def designs_in(out):
    rows = study.read_rows(out)
    with open(out / "results.csv") as f:
        lines = list(csv.DictReader(f))
    assert [int(r["design"]) for r in lines] == [r["design"] for r in rows]
    return [r["design"] for r in rows]


def test_spec_and_designs(spec_file, tmp_path):
    spec = study.load(spec_file)
    assert [d for d in spec.table()] == [
        {"joints.4.xyz.0": a, "tool.xyz.0": t} for a in (4.5, 5.5) for t in (0.4, 0.8)
    ]
    urdf = spec.model_file(3)[1]
    assert '<origin xyz="5.5 0.0 0.0"' in urdf and '<origin xyz="0.8 0.0 0.0"' in urdf
    for method in ("lhs", "sobol"):
        text = SPEC.replace('method = "grid"', f'method = "{method}"\ndesigns = 8\nseed = 4').replace(", steps = 2", "")
        (tmp_path / "s.toml").write_text(text)
        table = study.load(tmp_path / "s.toml").table()
        assert len(table) == 8 and table == study.load(tmp_path / "s.toml").table()
        assert all(d["joints.4.xyz.0"] in (4.5, 5.5) and 0.4 <= d["tool.xyz.0"] < 0.8 for d in table)
        assert len({d["tool.xyz.0"] for d in table}) == 8


def test_study_sets_the_ckpi_definition(spec_file):
    """The `[study]` table's `fluctuation`, `cost_transform` and `orientation_estimator` reach the
    run, which names them."""
    spec_file.write_text(SPEC.replace("seed = 5", 'seed = 5\nfluctuation = "cv"\ncost_transform = "flip"').replace("tolerance_depth = 1", "tolerance_depth = 0"))
    from kinfault.study._evaluate import evaluate

    row, doc = evaluate(study.load(spec_file), 0)
    assert (doc["settings"]["fluctuation"], doc["settings"]["cost_transform"]) == ("cv", "flip")
    assert doc["settings"]["orientation_ik"] is False, "the spec's orientation_estimator reaches the run"
    assert row["design"] == 0


def test_dh_base(tmp_path):
    (tmp_path / "dh.toml").write_text(
        f'base = "{ROOT}/examples/models/kuka-iiwa14.toml"\n[parameters]\n"joints.3.d" = {{ values = [0.3, 0.42] }}\n'
        '"tool.rpy.2" = { values = [90.0] }\n'
    )
    spec = study.load(tmp_path / "dh.toml")
    name, text = spec.model_file(1)
    assert name == "model.toml"
    (tmp_path / name).write_text(text)
    arm = kinfault.Model.from_file(tmp_path / name)
    assert arm.dof == 7 and arm.summary()["tool_rpy_deg"][2] == pytest.approx(90.0)
    assert "d = 0.42" in text.split("[[joints]]")[3]


def test_urdf_base(tmp_path):
    joint = '<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{0}"/><origin xyz="{2}"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>'
    # Seven joints: the `paper` study every design runs needs a redundant arm.
    names = [f"j{k}" for k in range(1, 8)]
    links = "".join(f'<link name="{n}"/>' for n in ["base", *names])
    origins = ["0 0 0.4", "1 0 0", "0.8 0 0"] + ["0.3 0 0"] * 4
    chain = "".join(joint.format(n, p, o) for n, p, o in zip(names, ["base", *names], origins))
    (tmp_path / "arm.urdf").write_text(f'<robot name="arm">{links}{chain}</robot>')
    (tmp_path / "spec.toml").write_text('base = "arm.urdf"\ntip = "j7"\n[parameters]\n"joints.3.xyz.0" = { values = [0.5] }\n"joints.2.limits.1" = { values = [60.0] }\n')
    spec = study.load(tmp_path / "spec.toml")
    name, text = spec.model_file(0)
    (tmp_path / name).write_text(text)
    joints = kinfault.Model.from_file(tmp_path / name).summary()["joints"]
    assert name == "model.urdf" and [j["origin_xyz_m"] for j in joints][:4] == [[0, 0, 0.4], [1, 0, 0], [0.5, 0, 0], [0.3, 0, 0]]
    assert joints[1]["limits_deg"][1] == pytest.approx(60.0) and joints[0]["limits_deg"][1] == pytest.approx(math.degrees(2.0))


@pytest.mark.parametrize(
    "old, new, message",
    [
        ('"tool.xyz.0"', '"joints.9.a"', 'parameters."joints.9.a": unknown parameter; the base arm\'s are joints.J.F with J in 1..7'),
        ('"tool.xyz.0"', '"joints.2.alpha"', 'parameters."joints.2.alpha": unknown parameter'),
        ("steps = 2", "steps = 0", 'parameters."tool.xyz.0".steps = 0: a grid range needs steps'),
        ('"wof_m3"', '"volume"', "metrics: unknown metric `volume`; the metrics are wp_m3"),
        ("num_cpus = 1", "num_cpu = 1", "resources.num_cpu: unknown key"),
        ('base = "ssrms-5m"', 'base = "ssrms-9m"', "base = 'ssrms-9m': unknown preset"),
        ('method = "grid"', 'method = "random"', "method = 'random': use one of grid, lhs, sobol"),
        ("seed = 5", "sed = 5", "design 0 ({\"joints.4.xyz.0\": 4.5, \"tool.xyz.0\": 0.4}): its study: "),
        ("seed = 5", 'seed = 5\nfluctuation = "range"', "its study: fluctuation = range: expected `spread` or `cv`"),
        ("tolerance_depth = 1", "tolerance_depth = 1\n[study.analysis]\njoint = 9", "its study: analysis"),
    ],
)
def test_bad_spec(spec_file, old, new, message, tmp_path):
    spec_file.write_text(SPEC.replace(old, new))
    with pytest.raises(study.StudyError) as e:
        study.load(spec_file)
    assert str(e.value).startswith(f"{spec_file}: ") and message in str(e.value)
    done = subprocess.run([sys.executable, "-m", "kinfault.study", "run", str(spec_file), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr == f"error: {e.value}\n"


def test_rows_equal_direct_evaluation_and_report(cluster, spec_file, tmp_path, capsys):
    spec = study.load(spec_file)
    out = tmp_path / "out"
    assert study.run(spec, out, address=cluster) == 0
    rows = study.read_rows(out)
    assert [r["design"] for r in rows] == [0, 1, 2, 3]
    for row in rows:
        direct = study.evaluate_design(spec, row["design"])
        assert list(row) == list(direct) and all(same(row[k], direct[k]) for k in row), row["design"]
        assert row["seed"] == 5 and row["samples"] == 2000 and row["kinfault_version"] == kinfault.__version__
        assert math.isnan(row["double_survival_with_limits"]) and math.isnan(row["double_survival_with_limits_se"])  # depth 1
        assert math.isnan(row["wp_m3_se"]) or row["wp_m3_se"] >= 0
    err = capsys.readouterr().err
    assert "study: 4/4 designs done, 0 failed" in err and "rayon pool" not in err  # each task's pool had 1 thread
    assert designs_in(out) == [0, 1, 2, 3]
    # A second run finds nothing to do; another spec is refused.
    assert study.run(spec, out, address=cluster) == 0 and "nothing to do" in capsys.readouterr().err
    spec_file.write_text(SPEC.replace("[4.5, 5.5]", "[4.5, 6.5]"))
    with pytest.raises(study.StudyError, match="this folder holds a study run with another spec"):
        study.run(study.load(spec_file), out, address=cluster)
    page = open(study.report(out)).read()
    assert "<svg" in page and "Pareto front" in page and "http" not in page and "<script" not in page
    front = study.pareto_front(rows, spec.pareto)
    assert front and all(f"Design {r['design']}</h3>" in page for r in front)
    assert (out / "best" / f"design-{front[0]['design']:06d}" / "study.toml").exists()


def wait_for(condition, timeout=120.0):
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.05)


def test_killed_driver_resumes(cluster, spec_file, tmp_path):
    # Eight designs, so that some are still to run when the first row lands (with four, the
    # driver sometimes finished them all between the poll and the kill).
    spec_file.write_text(SPEC.replace("[4.5, 5.5]", "[4.5, 5.0, 5.5, 6.0]"))
    out = tmp_path / "out"
    first = driver(spec_file, out, cluster)
    wait_for(lambda: (out / "results.parquet").is_dir() and len(study.read_rows(out)) >= 1)
    first.send_signal(signal.SIGKILL)
    first.wait()
    kept = len(study.read_rows(out))
    assert kept < 8, "the driver finished before it was killed"
    second = driver(spec_file, out, cluster)
    _, err = second.communicate(timeout=300)
    assert second.returncode == 0, err
    assert f"{8 - kept} designs submitted" in err
    assert designs_in(out) == list(range(8))


def test_killed_worker_is_retried(cluster, spec_file, tmp_path):
    out = tmp_path / "out"
    run = driver(spec_file, out, cluster)

    def busy_workers():
        """The pids of the Ray workers running a design (Ray titles them after the task)."""
        pids = []
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    if f.read().startswith(b"ray::kinfault-design"):
                        pids.append(int(pid))
            except OSError:
                continue
        return pids

    wait_for(busy_workers)
    os.kill(busy_workers()[0], signal.SIGKILL)
    _, err = run.communicate(timeout=300)
    assert run.returncode == 0, err
    assert "0 failed" in err.splitlines()[-1]
    assert designs_in(out) == [0, 1, 2, 3]


def test_report_of_a_folder_without_a_study(tmp_path):
    done = subprocess.run([sys.executable, "-m", "kinfault.study", "report", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr == f"error: {tmp_path / 'study.json'}: no study was run into this folder (`python -m kinfault.study run SPEC --out DIR` first)\n"
