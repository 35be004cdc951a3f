"""Model, fk, jacobian and indices against an independent NumPy implementation."""

import math
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import kinfault

RNG = np.random.default_rng(7)


def rot(axis, angle):
    """Rotation about a unit axis (Rodrigues), written here from the formula."""
    x, y, z = axis
    c, s, t = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    return np.array(
        [
            [c + t * x * x, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, c + t * y * y, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, c + t * z * z],
        ]
    )


def transform(xyz, rpy_deg):
    """A URDF origin: translation, then fixed-axis roll-pitch-yaw (Rz·Ry·Rx)."""
    r, p, y = np.radians(rpy_deg)
    t = np.eye(4)
    t[:3, :3] = rot((0, 0, 1), y) @ rot((0, 1, 0), p) @ rot((1, 0, 0), r)
    t[:3, 3] = xyz
    return t


def chain_from_cli(cli, model_args):
    """The arm's geometry as `kinfault model show --json` prints it: per moving joint its
    origin and axis, and the tool."""
    m = cli("model", "show", *model_args)["result"]
    joints = [(transform(j["origin_xyz_m"], j["origin_rpy_deg"]), np.array(j["axis"])) for j in m["joints"]]
    return joints, transform(m["tool_xyz_m"], m["tool_rpy_deg"])


def numpy_fk_jacobian(joints, tool, q):
    """Product of exponentials and the geometric Jacobian [z_i × (p_e − p_i); z_i]."""
    t = np.eye(4)
    axes, points = [], []
    for (origin, axis), qi in zip(joints, q):
        t = t @ origin
        axes.append(t[:3, :3] @ axis)
        points.append(t[:3, 3].copy())
        r = np.eye(4)
        r[:3, :3] = rot(axis, qi)
        t = t @ r
    t = t @ tool
    jac = np.array([np.concatenate([np.cross(z, t[:3, 3] - p), z]) for z, p in zip(axes, points)]).T
    return t, jac


def random_q(model, n):
    lo, hi = model.limits[:, 0], model.limits[:, 1]
    return lo + RNG.random((n, model.dof)) * (hi - lo)


@pytest.mark.parametrize("locks", [{}, {3: 0.4}, {2: -0.26, 6: 1.1}])
def test_fk_and_jacobian_match_numpy(cli, arm, locks):
    model = arm.locked(locks)
    lock_args = [a for j, v in locks.items() for a in ("--lock", f"{j}={math.degrees(v)!r}")]
    joints, tool = chain_from_cli(cli, ["--model", "ssrms-5m", *lock_args])
    assert len(joints) == model.dof == 7 - len(locks)
    q = random_q(model, 50)
    poses, jacs = model.fk(q), model.jacobian(q)
    assert poses.shape == (50, 4, 4) and jacs.shape == (50, 6, model.dof)
    for i in range(len(q)):
        t, j = numpy_fk_jacobian(joints, tool, q[i])
        np.testing.assert_allclose(poses[i], t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacs[i], j, rtol=0, atol=1e-12)


def test_jacobian_linear_rows_are_the_derivative_of_the_tool_position(arm):
    q = random_q(arm, 5)
    h = 1e-6
    for row in q:
        jac = arm.jacobian(row)
        for c in range(arm.dof):
            dq = np.zeros(arm.dof)
            dq[c] = h
            dp = (arm.fk(row + dq)[:3, 3] - arm.fk(row - dq)[:3, 3]) / (2 * h)
            np.testing.assert_allclose(jac[:3, c], dp, atol=1e-7)


def dh_rows():
    return [
        {"name": "yaw", "a": 0.0, "alpha": math.pi / 2, "d": 0.3, "limits": (-math.pi, math.pi)},
        {"a": 1.0, "alpha": 0.0, "d": 0.1, "theta": 0.2, "limits": (-2.0, 2.0)},
        {"a": 0.6, "alpha": -math.pi / 2, "d": 0.0, "limits": (-2.5, 2.5)},
        {"a": 0.0, "alpha": math.pi / 2, "d": 0.4, "limits": (-math.pi, math.pi)},
    ]


def numpy_dh(rows, q, convention, tool):
    t = np.eye(4)
    for r, qi in zip(rows, q):
        th = r.get("theta", 0.0) + qi
        rz, rx = np.eye(4), np.eye(4)
        rz[:3, :3], rx[:3, :3] = rot((0, 0, 1), th), rot((1, 0, 0), r["alpha"])
        tz, tx = np.eye(4), np.eye(4)
        tz[2, 3], tx[0, 3] = r["d"], r["a"]
        t = t @ (rz @ tz @ tx @ rx if convention == "standard" else rx @ tx @ rz @ tz)
    return t @ transform(tool["xyz"], np.degrees(tool["rpy"]))


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_from_dh_rows_and_structured_arrays_match_the_dh_formulas(convention):
    tool = {"xyz": (0.1, 0.0, 0.2), "rpy": (0.3, -0.2, 0.1)}
    model = kinfault.Model.from_dh(dh_rows(), convention=convention, tool=tool, name="arm4")
    assert (model.name, model.dof, model.joint_names[:2]) == ("arm4", 4, ["yaw", "joint2"])
    np.testing.assert_array_equal(model.limits[1], [-2.0, 2.0])
    q = random_q(model, 20)
    poses = model.fk(q)
    for i in range(len(q)):
        np.testing.assert_allclose(poses[i], numpy_dh(dh_rows(), q[i], convention, tool), atol=1e-12)
    dtype = [("a", float), ("alpha", float), ("d", float), ("theta", float), ("limits", float, (2,))]
    table = np.array([(r["a"], r["alpha"], r["d"], r.get("theta", 0.0), r["limits"]) for r in dh_rows()], dtype=dtype)
    same = kinfault.Model.from_dh(table, convention=convention, tool=tool, name="arm4")
    np.testing.assert_array_equal(same.fk(q), poses)


def test_indices_match_numpys_svd(arm):
    for model in (arm, arm.locked({4: 0.7}), arm.locked({2: 0.1, 5: -0.4})):
        q = random_q(model, 300)
        q[0] = 0.0  # the stretched arm: singular
        for length in (None, 7.5):
            ix = model.indices(q, length=length)
            assert set(ix) == {"sigma_min", "condition_number", "dexterity", "manipulability"}
            for i in range(len(q)):
                j = model.jacobian(q[i])
                if length:
                    j[:3] /= length
                sv = np.linalg.svd(j, compute_uv=False)
                if sv[-1] <= 1e-12 * sv[0]:
                    assert (ix["sigma_min"][i], ix["dexterity"][i], ix["manipulability"][i]) == (0, 0, 0)
                    assert ix["condition_number"][i] == math.inf
                    continue
                assert ix["sigma_min"][i] == pytest.approx(sv[-1], rel=1e-9)
                assert ix["condition_number"][i] == pytest.approx(sv[0] / sv[-1], rel=1e-9)
                assert ix["dexterity"][i] == pytest.approx(sv[-1] / sv[0], rel=1e-9)
                assert ix["manipulability"][i] == pytest.approx(np.prod(sv), rel=1e-9)
    # The healthy arm stretched out is singular: every index says so.
    assert arm.indices(np.zeros(7))["condition_number"] == math.inf


def test_indices_match_the_cli(cli, arm):
    q = random_q(arm, 1)[0]
    doc = cli("indices", "--q", ",".join(repr(math.degrees(x)) for x in q))
    ix = arm.indices(q)
    assert ix["sigma_min"].shape == ()
    assert float(ix["sigma_min"]) == pytest.approx(doc["min_singular_value"], rel=1e-9)
    assert float(ix["manipulability"]) == pytest.approx(doc["manipulability"], rel=1e-9)
    np.testing.assert_allclose(arm.fk(np.radians(np.degrees(q)))[:3, 3], doc["position_m"], atol=1e-12)


def test_shapes_dtypes_and_strides(arm):
    q = random_q(arm, 8)
    want = arm.fk(q)
    assert arm.fk(q[3]).shape == (4, 4) and arm.jacobian(q[3]).shape == (6, 7)
    np.testing.assert_array_equal(arm.fk(q[3]), want[3])
    np.testing.assert_array_equal(arm.fk(q.tolist()), want)
    np.testing.assert_array_equal(arm.fk(np.asfortranarray(q)), want)
    wide = np.zeros((8, 14))
    wide[:, ::2] = q
    assert not wide[:, ::2].flags.c_contiguous
    np.testing.assert_array_equal(arm.fk(wide[:, ::2]), want)
    np.testing.assert_array_equal(arm.indices(q[::-1])["sigma_min"], arm.indices(q)["sigma_min"][::-1])
    q32 = q.astype(np.float32)
    np.testing.assert_array_equal(arm.fk(q32), arm.fk(q32.astype(np.float64)))
    np.testing.assert_array_equal(arm.fk(np.zeros((2, 7), dtype=np.int32)), arm.fk(np.zeros((2, 7))))
    assert arm.fk(np.zeros((0, 7))).shape == (0, 4, 4)
    assert arm.indices(np.zeros((0, 7)))["sigma_min"].shape == (0,)


@pytest.mark.parametrize(
    "q, message",
    [
        (np.zeros(8), "q: shape (8,): the model `ssrms-5m` has 7 moving joints"),
        (np.zeros((3, 6)), "q: shape (3, 6)"),
        (np.zeros((2, 3, 7)), "q: shape (2, 3, 7)"),
        (np.zeros(()), "q: shape ()"),
        (np.array([[0, 0, 0, math.nan, 0, 0, 0]]), "q: row 0, joint column 3 = NaN: joint values must be finite"),
    ],
)
def test_bad_arrays_are_refused_by_shape_and_value(arm, q, message):
    for f in (arm.fk, arm.jacobian, arm.indices):
        with pytest.raises(kinfault.KinfaultError) as e:
            f(q)
        assert message in str(e.value)
        assert isinstance(e.value, ValueError)


def test_complex_and_text_arrays_are_refused(arm):
    with pytest.raises(kinfault.KinfaultError, match="q: dtype complex128: joint values must be real numbers"):
        arm.fk(np.zeros(7, dtype=complex))
    with pytest.raises(kinfault.KinfaultError, match="q: dtype <U1"):
        arm.indices(["a"] * 7)


def test_model_properties_locks_and_files(arm):
    assert (arm.name, arm.dof, len(arm.joint_names)) == ("ssrms-5m", 7, 7)
    assert arm.limits.shape == (7, 2) and arm.limits[0, 1] == pytest.approx(math.pi)
    locked = arm.locked({2: -0.26})
    assert locked.dof == 6 and locked.joint_numbers == [1, 3, 4, 5, 6, 7]
    joints = locked.joints
    assert [j.number for j in joints] == list(range(1, 8))
    assert joints[1].locked and joints[1].angle == -0.26 and not joints[0].locked and joints[0].angle is None
    assert "J2=-0.260000 rad" in repr(locked)
    for bad, message in [({2: 0.1}, "joint 2 is already locked"), ({9: 0.0}, "has joints 1 to 7"), ({3: math.inf}, "must be finite")]:
        with pytest.raises(kinfault.KinfaultError, match=message):
            locked.locked(bad)
    elbow = kinfault.Model.from_file(kinfault_root() / "examples/models/elbow-3r.toml")
    assert elbow.dof == 3 and elbow.limits[0, 0] == pytest.approx(-math.pi)
    with pytest.raises(kinfault.KinfaultError, match="unknown preset `nope`"):
        kinfault.Model.preset("nope")
    with pytest.raises(kinfault.KinfaultError, match="cannot read"):
        kinfault.Model.from_file("missing.toml")
    with pytest.raises(kinfault.KinfaultError, match="must end in .toml or .urdf"):
        kinfault.Model.from_file("ssrms-5m")
    with pytest.raises(kinfault.KinfaultError, match=r"joints\[2\]: limits = \[1.0\]: expected \[min, max\] in radians"):
        kinfault.Model.from_dh([dh_rows()[0], dict(dh_rows()[1], limits=[1.0])])
    with pytest.raises(kinfault.KinfaultError, match=r"from_dh.joints\[0\].a = nan: must be finite"):
        kinfault.Model.from_dh([dict(dh_rows()[0], a=math.nan)])


def kinfault_root():
    from conftest import ROOT

    return ROOT


def test_calls_from_several_threads_at_once_give_the_serial_results(arm):
    qs = [random_q(arm, 20_000) for _ in range(6)]
    serial = [arm.indices(q)["sigma_min"] for q in qs]
    start = threading.Barrier(len(qs))

    def one(q):
        start.wait()
        return arm.indices(q)["sigma_min"], arm.fk(q)

    with ThreadPoolExecutor(len(qs)) as pool:
        results = list(pool.map(one, qs))
    for (s, poses), want, q in zip(results, serial, qs):
        np.testing.assert_array_equal(s, want)
        np.testing.assert_array_equal(poses, arm.fk(q))


# The Franka Panda's kinematics (origins, axes and limits of its description), plus a second
# branch from link 4 so that the chain's tip must be named.
PANDA = [
    ((0, 0, 0.333), (0, 0, 0), (-2.8973, 2.8973)),
    ((0, 0, 0), (-1.5708, 0, 0), (-1.7628, 1.7628)),
    ((0, -0.316, 0), (1.5708, 0, 0), (-2.8973, 2.8973)),
    ((0.0825, 0, 0), (1.5708, 0, 0), (-3.0718, -0.0698)),
    ((-0.0825, 0.384, 0), (-1.5708, 0, 0), (-2.8973, 2.8973)),
    ((0, 0, 0), (1.5708, 0, 0), (-0.0175, 3.7525)),
    ((0.088, 0, 0), (1.5708, 0, 0), (-2.8973, 2.8973)),
]
FLANGE = (0, 0, 0.107)


def panda_urdf():
    links = "".join(f'<link name="l{i}"/>' for i in range(9)) + '<link name="camera"/>'
    joints = "".join(
        f'<joint name="j{i + 1}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/><axis xyz="0 0 1"/>'
        f'<limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/></joint>'
        for i, (xyz, rpy, (lo, hi)) in enumerate(PANDA)
    )
    joints += f'<joint name="flange" type="fixed"><parent link="l7"/><child link="l8"/><origin xyz="{" ".join(map(str, FLANGE))}"/></joint>'
    joints += '<joint name="cam" type="fixed"><parent link="l4"/><child link="camera"/><origin xyz="0 0.1 0"/></joint>'
    return f'<robot name="panda">{links}{joints}</robot>'


def test_urdf_with_a_tip_matches_the_urdf_numbers(tmp_path):
    path = tmp_path / "panda.urdf"
    path.write_text(panda_urdf())
    # Two leaves (l8 and camera): the tip must be named.
    with pytest.raises(kinfault.KinfaultError, match="camera|l8|tip"):
        kinfault.Model.from_file(path)
    model = kinfault.Model.from_file(path, tip="l8")
    assert model.dof == 7
    np.testing.assert_allclose(model.limits, [lim for _, _, lim in PANDA], rtol=0, atol=1e-12)
    # Forward kinematics and the Jacobian written from the URDF's own numbers (the base frame
    # is the file's root link).
    joints = [(transform(xyz, np.degrees(rpy)), np.array([0.0, 0.0, 1.0])) for xyz, rpy, _ in PANDA]
    tool = transform(FLANGE, (0, 0, 0))
    q = random_q(model, 40)
    poses, jacs = model.fk(q), model.jacobian(q)
    for i in range(len(q)):
        t, j = numpy_fk_jacobian(joints, tool, q[i])
        np.testing.assert_allclose(poses[i], t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacs[i], j, rtol=0, atol=1e-12)
    # The shorter chain to the camera: four joints.
    assert kinfault.Model.from_file(path, tip="camera").dof == 4


def test_ik_round_trips_fk_and_matches_the_cli(cli, arm):
    """Every solution of ``Model.ik`` of a pose ``fk`` gave puts the tool at that pose; the
    solutions are those of ``kinfault ik`` for the same pose (the CLI's pose is fk's, printed
    in degrees, so the solutions agree to the solver's tolerance, not bit for bit)."""
    lo, hi = arm.limits[:, 0], arm.limits[:, 1]
    for q in RNG.uniform(lo, hi, (3, arm.dof)):
        target = arm.fk(q)
        r = arm.ik(target)
        assert r.success and r.command == "ik" and len(r.solutions) == r.q.shape[0] >= 1
        assert r.position_error_m <= 1e-6 and r.orientation_error <= 1e-6
        for qs in r.q:
            assert np.all(qs >= lo - 1e-12) and np.all(qs <= hi + 1e-12)
            assert np.abs(arm.fk(qs) - target).max() < 1e-5
        fk = cli("fk", "--q", ",".join(repr(float(x)) for x in np.degrees(q)))
        pose = ",".join(repr(float(x)) for x in fk["position_m"] + fk["rpy_deg"])
        doc = cli("ik", f"--pose={pose}")
        assert doc["result"]["success"] and len(doc["result"]["solutions"]) == len(r.solutions)
        assert np.abs(np.radians([s["q_deg"] for s in doc["result"]["solutions"]]) - r.q).max() < 1e-5
        np.testing.assert_allclose(r.target.rpy, np.radians(doc["result"]["target"]["rpy_deg"]), atol=1e-9)
        assert r.to_dict()["result"].keys() == doc["result"].keys()


def test_ik_from_a_start_unreachable_poses_and_bad_input(arm):
    """A start near a solution converges from it; a pose out of reach is an answer with
    ``success`` False; malformed poses and starts raise ``KinfaultError`` naming them."""
    q = np.full(arm.dof, 0.3)
    target = arm.fk(q)
    r = arm.ik(target, q0=q + 0.01, starts=1)
    assert r.success and r.starts == 1 and np.abs(r.best_q - q).max() < 0.05
    far = target.copy()
    far[0, 3] = 100.0
    miss = arm.ik(far, starts=2)
    assert not miss.success and miss.q.shape == (0, arm.dof) and miss.position_error_m > 80.0
    scaled = target.copy()
    scaled[:3, :3] *= 2.0
    cases = [
        (lambda: arm.ik(np.eye(3)), "pose: shape (3, 3)"),
        (lambda: arm.ik(scaled), "must be a rotation"),
        (lambda: arm.ik(np.full((4, 4), np.nan)), "must be finite"),
        (lambda: arm.ik(target, q0=[0.0, 0.0]), "ik: q0 = 2"),
        (lambda: arm.ik(target, q0=np.full(arm.dof, 4.0)), "outside the limits"),
        (lambda: arm.ik(target, starts=0), "ik: starts = 0"),
        (lambda: arm.ik(target, distinct=-1.0), "ik: distinct"),
    ]
    for call, needle in cases:
        with pytest.raises(kinfault.KinfaultError) as e:
            call()
        assert needle in str(e.value), (needle, str(e.value))


def test_ik_along_a_path_stays_on_one_branch(arm):
    """A path of poses from a smooth joint path: each pose is solved first from the previous
    solution, so the solutions follow the joint path's branch (they step as little as the
    joint path does), and each one's FK is its pose."""
    q_path = np.linspace(np.full(arm.dof, 0.2), np.full(arm.dof, 0.5), 6)
    poses = arm.fk(q_path)
    path = arm.ik(poses, q0=q_path[0], starts=1)
    assert len(path) == 6 and all(r.success for r in path)
    q = np.array([r.best_q for r in path])
    assert np.abs(arm.fk(q) - poses).max() < 1e-5
    steps = np.abs(np.diff(q, axis=0)).max()
    assert steps < 3 * np.abs(np.diff(q_path, axis=0)).max(), steps
    with pytest.raises(kinfault.KinfaultError, match="for a path"):
        arm.ik(np.zeros((2, 3, 4, 4)))
