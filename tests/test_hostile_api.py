"""Hostile values fed to every public function and dataclass of the API.

Whatever a caller passes (None, text, NaN, 10^400, a bool, a wrong shape, a
foreign object), a public callable either works or raises a typed
:class:`~spmkit.errors.SpmkitError`: never a ``TypeError``, ``IndexError``,
``ZeroDivisionError`` or NumPy's own error from deep inside.  Each target lists
valid arguments; the property replaces one of them by a hostile value.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spmkit import AgileEye, AxesSPM, SphericalParallelManipulator, atlas, plan, robots
from spmkit import rotations as rot
from spmkit import singularities as sing
from spmkit.errors import InvalidInputError, SpmkitError
from spmkit.planner import Limits, PlannerOptions, Scenario
from spmkit.planner.scenario import Ball
from spmkit.robots import JointRange, LegBody
from spmkit.trajectory import Detour, JointTrajectory, minimum_duration

E = [0.1, 0.2, 0.3]
START, GOAL = [1.3206, -0.0337, -1.1890], [1.3461, -0.1918, -0.3439]
AGILE = AgileEye()
SPM = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
AXES = AxesSPM(SPM.base_axes, SPM.platform_axes, SPM.alpha1, SPM.alpha2,
               zero_directions=SPM.zero_directions, joint_offsets=[0.1, -0.2, 0.05],
               joint_directions=[1, -1, 1])
BODY = LegBody(1.0, 1.2, 0.02)

HOSTILE = st.one_of(
    st.none(), st.booleans(), st.text(max_size=5), st.binary(max_size=3),
    st.sampled_from([math.nan, math.inf, -math.inf, -1, 0, 1e300, -1e300, 10**400, 1.5,
                     -0.5, 7, 8, 2**63, complex(1, 1), (), [], [1, 2], [[1, 2, 3]],
                     [[[1.0] * 3] * 2], [math.nan, 0, 0], [1, "a", 2], [True, False, True],
                     {"a": 1}, {1, 2, 3}, object(), np.array([1, 2, 3], dtype=object),
                     np.zeros((2, 2)), np.array("x"), np.float16(1), np.array([1j, 0, 0]),
                     np.eye(3) * np.nan, slice(1), Ellipsis, range(3), "agile-eye",
                     "raise", "nan", "svd", "2", "exact", "paper"]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**30, max_value=10**30),
    st.lists(st.floats(allow_nan=True), min_size=0, max_size=4))


def call_hostile(target, kwargs, slot, value):
    args = dict(kwargs)
    args[slot] = value
    try:
        target(**args)
    except SpmkitError:
        pass  # a typed user error: what it must be


def robot_targets():
    out = []
    for name, r in (("agile", AGILE), ("spm", SPM), ("axes", AXES)):
        th = r.ik(E, 0)
        pose = r.fk(th)[0]
        out += [
            (f"{name}.ik", lambda r=r, **k: r.ik(**k),
             dict(euler=E, working_mode=0, degrees=False, on_invalid="raise")),
            (f"{name}.fk", lambda r=r, **k: r.fk(**k),
             dict(theta=th, near=None, degrees=False, on_invalid="raise")),
            (f"{name}.kci", lambda r=r, **k: r.kci(**k),
             dict(euler=E, working_mode=0, matrix="K^-1 J", norm="2", degrees=False,
                  method="svd", on_invalid="raise")),
            (f"{name}.jacobians", lambda r=r, **k: r.jacobians(**k),
             dict(euler=E, working_mode=0, degrees=False, on_invalid="raise")),
            (f"{name}.leg_vectors", lambda r=r, **k: r.leg_vectors(**k),
             dict(euler=E, working_mode=0, degrees=False, on_invalid="raise")),
            (f"{name}.distance_to_singularity",
             lambda r=r, **k: r.distance_to_singularity(**k), dict(euler=E, degrees=False)),
            (f"{name}.determinants", lambda r=r, **k: r.determinants(**k),
             dict(euler=E, working_mode=0, degrees=False)),
            (f"{name}.singularity_type", lambda r=r, **k: r.singularity_type(**k),
             dict(euler=E, working_mode=0, tol=1e-9, degrees=False)),
            (f"{name}.fk_path", lambda r=r, **k: r.fk_path(**k),
             dict(theta_samples=[th, th], start_pose=pose, max_step=0.5, return_modes=False,
                  on_invalid="raise")),
            (f"{name}.refine_fk", lambda r=r, **k: r.refine_fk(**k),
             dict(theta=th, guess=pose, iterations=12, tol=1e-13, degrees=False)),
            (f"{name}.kci_from_joints", lambda r=r, **k: r.kci_from_joints(**k),
             dict(theta=th, euler=pose, method="svd")),
            (f"{name}.interference", lambda r=r, **k: BODY.interference_distance(r, **k),
             dict(euler=E, working_mode=0, degrees=False, return_pair=False,
                  on_invalid="raise")),
        ]
    return out


def construction_targets():
    return [
        ("SphericalParallelManipulator", SphericalParallelManipulator,
         dict(alpha1=60, alpha2=80, beta=40, gamma=50, degrees=True)),
        ("AxesSPM", AxesSPM,
         dict(base_axes=SPM.base_axes, platform_axes=SPM.platform_axes, alpha1=1.0,
              alpha2=1.2, zero_directions=None, joint_offsets=0.0, joint_directions=1,
              degrees=False)),
        ("robots.get", robots.get, dict(name="agile-eye")),
        ("LegBody", LegBody, dict(proximal_sphere=1.0, distal_sphere=[1, 1.1, 1.2],
                                  link_radius=0.05, unit="mm")),
        ("JointRange", JointRange, dict(lower=-1.0, upper=[1.0, 2.0, 3.0], degrees=False)),
        ("Ball", Ball, dict(center=(0.1, 0.2, 0.3), radius=0.05, name="b", kind="obstacle")),
        ("Limits", Limits, dict(max_velocity=1.0, max_acceleration=[1, 2, 3], max_jerk=None)),
        ("PlannerOptions", PlannerOptions,
         dict(fk="exact", model="best", min_kci=0.02, clearance=0.0, distance="euler",
              objective="length", scaling="paper", rate=100.0, max_weight=None,
              amplitudes=None, kci_length_tolerance=0.1, max_iterations=12,
              max_backtracks=16, model_file=None, interference_clearance=0.0)),
        ("Detour", Detour, dict(start_time=1.0, duration=1.0, amplitude=10.0,
                                weights=[0.1, 0.0, -0.1], scaling="paper")),
        ("JointTrajectory", JointTrajectory,
         dict(start=START, goal=GOAL, duration=4.0, detours=(), t0=0.0, via=None,
              via_times=None)),
        ("minimum_duration", minimum_duration,
         dict(start=START, goal=GOAL, max_velocity=1.0, max_acceleration=2.0, max_jerk=5.0)),
    ]


TRAJ = JointTrajectory(START, GOAL, 4.0, [Detour(1.0, 1.0, 10.0, [0.05, -0.05, 0.0])])


def trajectory_targets():
    return [
        ("traj.at", lambda **k: TRAJ.at(**k), dict(t=[0.5, 1.5], derivative=1)),
        ("traj.derivatives", lambda **k: TRAJ.derivatives(**k),
         dict(t=[0.5, 1.5], max_derivative=3)),
        ("traj.times", lambda **k: TRAJ.times(**k), dict(rate_hz=10.0)),
        ("traj.sample", lambda **k: TRAJ.sample(**k), dict(rate_hz=10.0)),
        ("traj.scaled", lambda **k: TRAJ.scaled(**k), dict(factor=2.0)),
        ("traj.with_detours", lambda **k: TRAJ.with_detours(**k), dict(detours=[])),
        ("traj.limits_report", lambda **k: TRAJ.limits_report(**k),
         dict(max_velocity=1.0, max_acceleration=2.0, max_jerk=5.0, samples=2001)),
        ("traj.from_dict", JointTrajectory.from_dict, dict(d=TRAJ.to_dict())),
    ]


def scenario_targets():
    fields = dict(start=np.array(START), goal=np.array(GOAL), duration=4.0,
                  avoidance_duration=1.0, obstacles=(), singular_points=(), working_mode=0,
                  options=PlannerOptions(fk="exact"), robot=AGILE, name="", description="",
                  source="<s>", via=np.empty((0, 3)), via_times=None, via_field="motion.via",
                  start_pose=None, goal_pose=None, via_poses=None, limits=None,
                  duration_from_limits=False, joint_range=None, body=None)
    return [("Scenario.validate", lambda **k: Scenario(**k).validate(), fields),
            ("Scenario.from_dict", Scenario.from_dict,
             dict(data={"motion": {"start": START, "goal": GOAL, "duration": 4.0,
                                   "avoidance_duration": 1.0}}, source="<s>"))]


def other_targets():
    j, k = AGILE.jacobians(E)
    return [
        ("rotations.euler_to_matrix", rot.euler_to_matrix, dict(euler=E)),
        ("rotations.matrix_to_euler", rot.matrix_to_euler, dict(matrix=np.eye(3))),
        ("rotations.geodesic_distance", rot.geodesic_distance,
         dict(euler_a=E, euler_b=[0, 0, 0])),
        ("rotations.matrix_geodesic_distance", rot.matrix_geodesic_distance,
         dict(a=np.eye(3), b=np.eye(3))),
        ("rotations.euler_to_quaternion", rot.euler_to_quaternion, dict(euler=E)),
        ("rotations.quaternion_to_matrix", rot.quaternion_to_matrix, dict(q=[0, 0, 0, 1.0])),
        ("rotations.wrap_angle", rot.wrap_angle, dict(x=[1.0, 4.0])),
        ("rotations.wrap_half_angle", rot.wrap_half_angle, dict(x=[1.0, 4.0])),
        ("rotations.axis_angle_matrix", rot.axis_angle_matrix,
         dict(axis=[0, 0, 1.0], angle=0.3)),
        ("rotations.cross", rot.cross, dict(a=[1.0, 0, 0], b=[0, 1.0, 0])),
        ("rotations.rotvec_compose", rot.rotvec_compose,
         dict(rotvec=[0.1, 0, 0], q=[0, 0, 0, 1.0])),
        ("singularities.kci_from_jacobians", sing.kci_from_jacobians,
         dict(J=j, K=k, matrix="K^-1 J", norm="2", method="svd")),
        ("singularities.normalized_determinants", sing.normalized_determinants,
         dict(J=j, K=k)),
        ("singularities.singularity_type_from_jacobians",
         sing.singularity_type_from_jacobians, dict(J=j, K=k, tol=1e-9)),
        ("singularities.jacobians_from_legs", sing.jacobians_from_legs,
         dict(u=np.eye(3), v=np.eye(3)[[1, 2, 0]], w=np.eye(3)[[2, 0, 1]])),
        ("singularities.kci_of_matrix", sing.kci_of_matrix,
         dict(a=np.eye(3), norm="2", method="svd")),
        ("atlas.workspace_map", atlas.workspace_map,
         dict(robot=AGILE, working_mode=0, points=5)),
        ("atlas.sweep_grid", atlas.sweep_grid,
         dict(spec={"alpha1": [60.0, 70.0], "alpha2": 80.0, "beta": 40.0, "gamma": 50.0},
              degrees=True)),
    ]


def online_targets():
    from spmkit.online import Tracker, track
    from spmkit.trajectory.target import Lissajous, TimedPoses

    lim = Limits(max_velocity=3.0, max_acceleration=30.0, max_jerk=600.0)
    balls = (Ball((0.4, 0.2, 0.1), 0.05, "b"),)

    def ready():
        t = Tracker(AGILE, lim, balls=balls)
        t.reset(np.zeros(3), pose=np.zeros(3))
        return t

    tracker = ready()
    scan = Lissajous(np.zeros(3), np.full(3, 0.1), np.ones(3), np.zeros(3), 0.01)
    return [
        ("Tracker", Tracker, dict(robot=AGILE, limits=lim, working_mode=0, balls=balls,
                                  min_kci=0.1, clearance=0.0, distance="euler",
                                  joint_range=None, body=None, interference_clearance=0.0,
                                  rate_hz=1000.0, compiled=None)),
        ("Tracker.reset", lambda **kw: ready().reset(**kw),
         dict(joints=np.zeros(3), velocity=np.zeros(3), acceleration=np.zeros(3),
              pose=np.zeros(3))),
        ("Tracker.step", tracker.step, dict(target_pose=E, target_velocity=[0.0, 0.1, 0.0])),
        ("Tracker.preview", tracker.preview, dict(target_pose=E, periods=3, every=1)),
        ("track", lambda **kw: track(ready(), **kw), dict(target=scan, duration=0.005)),
        ("TimedPoses", TimedPoses, dict(times=[0.0, 1.0], poses=[E, E],
                                        interpolation="cubic", duration=2.0)),
        ("Lissajous", Lissajous, dict(center=E, amplitudes=E, frequencies=[1.0, 2.0, 3.0],
                                      phases=E, duration=1.0)),
    ]


TARGETS = (robot_targets() + construction_targets() + trajectory_targets()
           + scenario_targets() + other_targets() + online_targets())


@pytest.mark.parametrize(("name", "target", "kwargs"), TARGETS, ids=[t[0] for t in TARGETS])
def test_valid_arguments_work(name, target, kwargs):
    target(**kwargs)  # the baseline: every target's own arguments are valid


@pytest.mark.parametrize(("name", "target", "kwargs"), TARGETS, ids=[t[0] for t in TARGETS])
@settings(max_examples=40)
@given(data=st.data())
def test_a_hostile_argument_is_a_typed_error(name, target, kwargs, data):
    slot = data.draw(st.sampled_from(sorted(kwargs)), label="argument")
    value = data.draw(HOSTILE, label="value")
    call_hostile(target, kwargs, slot, value)


def test_plan_and_train_refuse_hostile_arguments_first(monkeypatch):
    s = Scenario(np.array(START), np.array(GOAL), 4.0, 1.0,
                 options=PlannerOptions(fk="exact")).validate()
    for bad in (3, "bogus", object(), ["exact"]):  # (None: the scenario's own)
        with pytest.raises(SpmkitError):
            plan(s, fk=bad)
    for bad in (None, "x", 3, object()):
        with pytest.raises(SpmkitError):
            plan(bad)
    from spmkit.neural import NeuralFK, recipes

    def never(*a, **k):  # validation must refuse before any training
        raise AssertionError("trained")

    monkeypatch.setattr(recipes, "train_networks", never)
    good = dict(robot=AGILE, recipe="best", seed=0, workspace=None, working_modes=(0,),
                progress=None)
    for slot, bad in (("robot", "agile-eye"), ("working_modes", 3), ("working_modes", (True,)),
                      ("working_modes", ("0",)), ("working_modes", (0.7,)),
                      ("working_modes", ()), ("workspace", object()), ("seed", -1),
                      ("seed", 1.5), ("seed", "x"), ("seed", True), ("progress", 5),
                      ("recipe", "fast")):
        with pytest.raises(SpmkitError):
            NeuralFK.train(**(good | {slot: bad}))


def test_a_bare_import_gives_every_subpackage_and_the_named_api():
    # issue 32 item 15: after ``import spmkit`` only spmkit.errors resolved; the others
    # raised AttributeError until something else imported them; spmkit.calibrate was missing
    code = ("import spmkit\n"
            "assert callable(spmkit.robots.load) and callable(spmkit.calibrate)\n"
            "for name in spmkit.SUBMODULES:\n"
            "    assert getattr(spmkit, name).__name__ == 'spmkit.' + name, name\n"
            "assert spmkit.online.Tracker and spmkit.planner.plan is spmkit.plan\n"
            "assert spmkit.calibrate is spmkit.calibration.calibrate\n"
            "try:\n"
            "    spmkit.nonsense\n"
            "except AttributeError:\n"
            "    pass\n"
            "else:\n"
            "    raise SystemExit('no AttributeError')\n")
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    import spmkit

    assert set(spmkit.SUBMODULES) <= set(dir(spmkit))


# ------------------------------------------------------------ careless and hostile input
# (each failed on the code before the fix it guards: the trust rounds' findings)
robot = AgileEye()


agile = AgileEye()


@pytest.mark.parametrize("call", [
    lambda: robot.kci([0.1, 0.2, 0.3], norm="bogus"),
    lambda: robot.kci([0.1, 0.2, 0.3], matrix="bogus"),
    lambda: robot.ik([0.1 + 1e-3j, 0.2, 0.3]),
    lambda: robot.ik(np.array([0.1, 0.2, 0.3], dtype=complex)),
    lambda: robot.ik([np.complex128(0.1), 0.2, 0.3]),
    lambda: robot.fk(np.zeros((5, 3), dtype=complex)),
])
def test_bad_arguments_raise_spmkit_errors(call):
    with pytest.raises(InvalidInputError):
        call()


def test_flags_are_bools_and_angles_are_numbers():
    from spmkit.errors import InvalidInputError

    for bad in ("yes", 1, None):
        with pytest.raises(InvalidInputError, match="degrees must be True or False"):
            agile.ik([0.1, 0.2, 0.3], degrees=bad)
    for bad in ("0.1 0.2 0.3", ["a", "b", "c"], [True, 0.2, 0.3]):
        with pytest.raises(InvalidInputError):
            agile.kci(bad)
