"""MuJoCo models from the example-robot-data URDF: same kinematics as Pinocchio, a
sane physical scene, and a short physically simulated pushing run."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from secmpc_casadi.kinematics import Kinematics
from secmpc_casadi.problems import pushing
from secmpc_casadi.robots import example_robot_urdf
from secmpc_casadi.sims.harness import Clock
from secmpc_casadi.sims.panda import ARM_JOINTS, FINGER_JOINTS, panda_spec
from secmpc_casadi.sims.pushing_mujoco import pushing_model

IDEAL = Clock(realtime=False)  # deterministic: compute time is free

FRAMES = (
    *(f"panda_link{i}" for i in range(8)),
    "panda_hand",
    "panda_hand_tcp",
    "panda_leftfinger",
    "panda_rightfinger",
)


def test_mujoco_bodies_match_pinocchio_frames():
    model = panda_spec().compile()
    data = mujoco.MjData(model)
    kinematics = Kinematics.from_urdf(example_robot_urdf("panda"))
    rng = np.random.default_rng(0)
    lower, upper = kinematics.lower_limits, kinematics.upper_limits
    addresses = [model.joint(name).qposadr[0] for name in (*ARM_JOINTS, *FINGER_JOINTS)]
    for _ in range(10):
        q = rng.uniform(lower, upper)
        data.qpos[addresses] = q  # Pinocchio's order is the URDF's joint order too
        mujoco.mj_kinematics(model, data)
        for frame in FRAMES:
            body = model.body(frame).id
            position, rotation = kinematics.frame_pose(frame, q)
            np.testing.assert_allclose(data.xpos[body], position, atol=1e-10)
            np.testing.assert_allclose(data.xmat[body].reshape(3, 3), rotation, atol=1e-10)


def test_stick_tip_matches_the_controller_frame():
    scene = pushing.PushingScene()
    parameters = pushing.sample_parameters(np.random.default_rng(0), scene)
    model = pushing_model(scene, parameters)
    data = mujoco.MjData(model)
    kinematics = pushing.stick_kinematics(scene)
    q = pushing.INITIAL_CONFIGURATION + 0.1
    data.qpos[[model.joint(name).qposadr[0] for name in ARM_JOINTS]] = q
    mujoco.mj_kinematics(model, data)
    tip = data.geom_xpos[model.geom("stick_tip").id]
    np.testing.assert_allclose(tip, kinematics.frame_position("stick_tip", q), atol=1e-10)


def test_boxes_rest_on_the_table():
    scene = pushing.PushingScene()
    parameters = pushing.sample_parameters(np.random.default_rng(1), scene)
    model = pushing_model(scene, parameters)
    data = mujoco.MjData(model)
    red = model.body("red_box").id
    arm = [model.joint(name).qposadr[0] for name in ARM_JOINTS]
    data.qpos[arm] = pushing.INITIAL_CONFIGURATION
    for _ in range(250):  # 0.5 s; the arm falls (no torque), the box must not move
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(data.xpos[red][2], scene.red_half, atol=2e-3)
    np.testing.assert_allclose(data.xpos[red][:2], parameters["red_box"][:2], atol=2e-3)


@pytest.fixture(scope="module")
def mpc():
    from secmpc_casadi.cycle import SecMPC
    from secmpc_casadi.sims.pushing_run import pushing_options

    controller = SecMPC(pushing.build(), pushing_options(kinematic=False))
    controller.prepare()
    return controller


def test_physical_push_succeeds(mpc):
    from secmpc_casadi.sims.pushing_run import run_pushing

    outcome, _, world = run_pushing(0, (), 12.0, kinematic=False, mpc=mpc, clock=IDEAL)
    assert outcome.success, outcome.summary()
    assert world.task_error() <= 0.01
    # The joint controller really lags: the physics is not perfect tracking.
    q = outcome.log.column("q")
    assert np.all(np.isfinite(q))


def test_physical_push_recovers_from_a_moved_box(mpc):
    from secmpc_casadi.sims.pushing_run import run_pushing

    outcome, _, _ = run_pushing(0, ("move_red_box",), 25.0, kinematic=False, mpc=mpc, clock=IDEAL)
    assert [item["kind"] for item in outcome.interventions] == ["move_red_box"]
    assert outcome.backtracks >= 1
    assert outcome.success, outcome.summary()


def test_offscreen_render_and_cli_contract(tmp_path, capsys):
    import json

    from secmpc_casadi import cli

    out = tmp_path / "push.json"
    code = cli.main(
        [
            "run",
            "pushing",
            "--interventions",
            "none",
            "--duration",
            "12",
            "--json",
            str(out),
            "--video",
            str(tmp_path / "push.gif"),
        ]
    )
    assert code == 0
    summary = json.loads(out.read_text())
    assert summary["kinematic"] is False
    assert set(summary["cycle_ms"]) >= {"median", "p99", "max"}
    # The honest clock is the default: the JSON says so and counts what ran late.
    assert summary["realtime"] is True
    assert summary["late_cycles"] >= 0 and summary["deadline_misses"] >= summary["late_cycles"]
    from PIL import Image

    with Image.open(tmp_path / "push.gif") as gif:
        assert gif.n_frames > 20
        frame = np.asarray(gif.convert("RGB"))
    assert frame.shape == (480, 640, 3) and frame.std() > 10  # not a blank image
