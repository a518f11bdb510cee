"""mbkin.dask.point_motion: chunked along samples, equal to one in-process call; Robot pickling."""

import pickle

import numpy as np
import pytest

import mbkin
from mbkin.robot import reference as _pinref

da = pytest.importorskip("dask.array", reason="the dask extra is not installed (pip install 'mbkin[dask]')")
mbd = pytest.importorskip("mbkin.dask")

FRAME, OFFSET, CH = "panda_hand", [0.01, -0.02, 0.1], 70


@pytest.fixture(scope="module")
def panda():
    return mbkin.load_robot("panda")


@pytest.fixture(scope="module")
def states(panda):
    rng = np.random.default_rng(11)
    return _pinref.random_state(panda.model, rng, batch=(250,))   # q, v, a, jerk, snap


def _lazy(states, chunks=CH):
    return [da.from_array(x, chunks=(chunks, -1)) for x in states]


def _close(got, want, tol=1e-15):
    scale = max(1.0, float(np.abs(want).max()))
    assert got.shape == want.shape
    assert np.abs(got - want).max() <= tol * scale


def test_pickled_robot_keeps_kinematics(panda, states):
    q, v, a, j, s = states
    copy = pickle.loads(pickle.dumps(panda))
    assert copy.name == panda.name and copy.bodies == panda.bodies
    assert copy.frame_names() == panda.frame_names()
    np.testing.assert_array_equal(copy.q0, panda.q0)
    assert copy.visual_model.ngeoms == 0    # the meshes stay behind (documented)
    want = panda.motion(q, v, a, j, s).point(FRAME, OFFSET)
    got = copy.motion(q, v, a, j, s).point(FRAME, OFFSET)
    np.testing.assert_array_equal(got.derivatives, want.derivatives)
    np.testing.assert_array_equal(got.position, want.position)


def test_pickled_mjcf_robot_keeps_equalities():
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "models" / "fourbar.xml"
    robot = mbkin.load_robot(str(path))
    copy = pickle.loads(pickle.dumps(robot))
    assert copy.equalities == robot.equalities and len(copy.equalities) >= 1
    assert len(copy.constraint_models) == len(robot.constraint_models)   # parsed again from source
    q_abs, _ = copy.motion(robot.q0, np.zeros(robot.nv)).cartesian()
    m = copy.mechanism()
    assert np.abs(m.residual(q_abs)).max() < 1e-9


@pytest.mark.parametrize("order", [1, 2, 4])
def test_threaded_scheduler_equals_one_call(panda, states, order):
    q, *derivs = states
    lazy = _lazy(states)
    pm = mbd.point_motion(panda, FRAME, OFFSET, lazy[0], *lazy[1:1 + order])
    assert list(pm) == ["position", "velocity", "acceleration", "jerk", "snap"][:1 + order]
    assert all(x.chunks[0] == lazy[0].chunks[0] for x in pm.values())
    (got,) = __import__("dask").compute(pm, scheduler="threads")
    want = panda.motion(q, *derivs[:order]).point(FRAME, OFFSET)
    _close(got["position"], want.position)
    for k, name in enumerate(list(pm)[1:]):
        _close(got[name], want.derivatives[:, k])


def test_derivative_chunks_follow_q(panda, states):
    q, v, a, *_ = states
    pm = mbd.point_motion(panda, FRAME, OFFSET, da.from_array(q, chunks=(100, -1)),
                          da.from_array(v, chunks=(30, -1)), da.from_array(a, chunks=(250, -1)))
    want = panda.motion(q, v, a).point(FRAME, OFFSET)
    _close(pm["acceleration"].compute(scheduler="sync"), want.acceleration)


def test_distributed_cluster_equals_one_call(panda, states):
    distributed = pytest.importorskip("distributed")
    import dask

    q, v, a, j, s = states
    lazy = _lazy(states)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None, silence_logs=40) as cluster, \
            distributed.Client(cluster) as client:
        pm = mbd.point_motion(panda, FRAME, OFFSET, *lazy)
        (got,) = dask.compute(pm)
        # the chunks ran in the two worker processes, not here
        who = client.run(lambda: __import__("os").getpid())
        assert len(set(who.values())) == 2
    want = panda.motion(q, v, a, j, s).point(FRAME, OFFSET)
    _close(got["position"], want.position)
    for k, name in enumerate(("velocity", "acceleration", "jerk", "snap")):
        _close(got[name], want.derivatives[:, k])


def test_bad_quaternion_raises_when_computed(states):
    talos = mbkin.load_robot("talos")
    rng = np.random.default_rng(3)
    q, v = _pinref.random_state(talos.model, rng, batch=(20,))[:2]
    q[5, 3:7] *= 1.1    # the free-flyer quaternion of sample 5 is no longer unit
    pm = mbd.point_motion(talos, "gripper_left_joint", [0, 0, 0], da.from_array(q, chunks=(10, -1)),
                          da.from_array(v, chunks=(10, -1)))
    with pytest.raises(mbkin.InputError, match="quaternion"):
        pm["velocity"].compute(scheduler="sync")


@pytest.mark.parametrize("case, match", [
    ("numpy_q", "q: expected a dask array"),
    ("column_chunks", "chunks along the sample axis only"),
    ("width", r"v: expected shape \(T, nv=9\)"),
    ("length", "v: expected 250 samples"),
    ("three_d", r"q: expected shape \(T, nq=9\)"),
    ("sequence", "in sequence"),
    ("frame", "frame_name: unknown name"),
    ("offset", "offset: expected 3"),
    ("robot", "robot: expected an mbkin.Robot"),
    ("unknown_chunks", "known chunk sizes"),
])
def test_bad_input(panda, states, case, match):
    q, v, a, *_ = states
    Q, V, A = _lazy(states[:3])
    robot, frame, offset, args = panda, FRAME, OFFSET, [Q, V]
    if case == "numpy_q":
        args = [q, V]
    elif case == "column_chunks":
        args = [Q, da.from_array(v, chunks=(CH, 4))]
    elif case == "width":
        args = [Q, da.from_array(v[:, :8], chunks=(CH, -1))]
    elif case == "length":
        args = [Q, da.from_array(v[:200], chunks=(CH, -1))]
    elif case == "three_d":
        args = [da.from_array(q[None], chunks=(1, CH, -1)), V]
    elif case == "sequence":
        with pytest.raises(mbkin.InputError, match=match):
            mbd.point_motion(panda, FRAME, OFFSET, Q, V, jerk=A)
        return
    elif case == "frame":
        frame = "panda_hnd"
    elif case == "offset":
        offset = [0.0, 0.1]
    elif case == "robot":
        robot = panda.model
    elif case == "unknown_chunks":
        args = [Q[Q[:, 0] > -10], V]
    with pytest.raises(mbkin.InputError, match=match):
        mbd.point_motion(robot, frame, offset, *args)
