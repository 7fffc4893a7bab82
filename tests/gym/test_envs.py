"""The single environments: Gymnasium's own checker, the paper's MPC as a baseline, seeding, the
physical plant's stops, rendering, the residual action, and bad input."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import armlaws.gym  # noqa: F401  (registers the environments)
from armlaws.core.errors import ConfigError
from armlaws.gym.arm_env import ArmEnv
from armlaws.gym.baselines import LawPolicy, ResidualAction
from armlaws.gym.registration import ENVS
from armlaws.gym.settings import ArmEnvSettings
from armlaws.gym.vector_env import ArmVectorEnv


@pytest.fixture(scope="module")
def reach():
    return ArmEnv()


def episode(env, policy, seed, options=None):
    """Run one episode under ``policy``: (rewards, last info, observations)."""
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(obs)
    rewards, observations = [], [obs]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rewards.append(reward)
        observations.append(obs)
        if terminated or truncated:
            return np.array(rewards), info, np.array(observations)


@pytest.mark.parametrize("env_id", ENVS.names())
def test_every_registered_env_passes_gymnasiums_checker(env_id):
    env = gymnasium.make(env_id, render_mode=None)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.spec.id == env_id


def test_the_mpc_baseline_reaches_on_100_of_100_seeds(reach):
    """The paper's incremental MPC (Np = 100, Nc = 20, the r_w of Table III's reading) as
    policy(obs): every seed's target is reached (every joint within 0.02 rad, below 0.05 rad/s,
    on the true state) before the 3 s episode is truncated."""
    policy = LawPolicy(reach, "mpc")
    reached, steps = 0, []
    for seed in range(100):
        rewards, info, _ = episode(reach, policy, seed)
        reached += info["success"]
        steps.append(len(rewards))
        assert rewards[-1] > 0 if info["success"] else True  # the success bonus is paid on that step
    assert reached == 100
    assert max(steps) < reach.settings.episode_steps


def test_reset_with_a_seed_reproduces_the_episode(reach):
    policy = LawPolicy(reach, "pd")
    first = episode(reach, policy, 7)
    episode(reach, policy, 8)
    again = episode(reach, policy, 7)
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[2], again[2])
    other = episode(reach, policy, 8)
    assert not np.array_equal(first[2][0], other[2][0])  # another seed, another target


def test_the_observation_is_the_encoders_view(reach):
    """Positions are whole counts of the robot's [encoders] table; the velocity is their
    backward difference; the last nv entries are the target."""
    nv = reach.columns.nv
    obs, _ = reach.reset(seed=0)
    c = reach.columns.counts_per_rad
    previous = obs[:nv]
    for _ in range(20):
        obs, *_ = reach.step(obs[2 * nv:])
    counts = obs[:nv] * c
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.all(np.abs(obs[:nv] - reach.columns.q_rows[0]) <= 0.5 / c + 1e-12)
    obs0, _ = reach.reset(seed=0)
    obs1, *_ = reach.step(obs0[2 * nv:])
    assert np.array_equal(obs1[nv:2 * nv], (obs1[:nv] - previous) / reach.settings.control_period)


def test_the_physical_plant_stops_the_shoulder_at_its_limit():
    """A torque pushing the shoulder up: it ends at its +35 deg stop (0.611 rad), never past it."""
    env = ArmEnv(action="torque", sensor="state")
    env.reset(seed=0)
    shoulder = env.robot.joint_names.index("shoulder")
    push = np.zeros(env.columns.nv)
    push[shoulder] = env.action_space.high[shoulder]
    highest = -np.inf
    for _ in range(200):
        obs, *_ = env.step(push)
        highest = max(highest, env.columns.q_rows[0, shoulder])
    assert highest == pytest.approx(env.columns.upper[shoulder], abs=0.0)
    assert np.degrees(highest) == pytest.approx(35.0, abs=1e-6)


def test_saturation_clips_the_torque_of_eq_10_at_the_effort_limits():
    """u_c = -100 rad on the shoulder (bounds widened to allow it): eq. (10) asks it for more
    than its 30 N m (and the elbow, coupled, for more than its 15); the saturated plant delivers
    the limits, so the shoulder does not go as far up (negative) in the period."""
    moved, asked = {}, None
    for saturation in (False, True):
        env = ArmEnv(sensor="state", saturation=saturation, action_margin=100.0)
        env.reset(seed=0)
        shoulder = env.robot.joint_names.index("shoulder")
        u = np.zeros((4, 1))
        u[shoulder] = -100.0
        asked = env.columns.controller.torque_for(env.columns.q_meas.T, env.columns.v_hat.T, u)[shoulder, 0]
        env.step(u[:, 0])
        moved[saturation] = env.columns.q_rows[0, shoulder]
    assert asked < -env.columns.effort[shoulder]  # beyond the rating
    assert moved[False] < -1e-3 and moved[True] > moved[False] + 1e-3


def test_a_joint_faster_than_max_speed_ends_the_episode_at_the_last_finite_state():
    env = ArmEnv(sensor="state", max_speed=0.05)
    obs, _ = env.reset(seed=0)
    before = env.columns.q_rows[0].copy()
    obs, reward, terminated, truncated, info = env.step(np.full(4, 30.0))  # u_c far away: fast joints
    assert terminated and not truncated and info["diverged"] and not info["success"]
    assert reward == -env.settings.success_bonus
    assert np.array_equal(env.columns.q_rows[0], before)
    obs, info = env.reset(seed=0)  # the next episode starts afresh
    assert not info["success"] and np.array_equal(obs[:4], np.zeros(4))


def test_a_vector_column_that_diverges_ends_alone():
    vec = ArmVectorEnv(3, sensor="state", max_speed=0.05)
    obs, _ = vec.reset(seed=0)
    actions = obs[:, 8:].copy()
    actions[1] = 30.0
    obs, reward, terminated, truncated, info = vec.step(actions)
    assert terminated.tolist() == [False, True, False] and info["diverged"].tolist() == [False, True, False]
    assert reward[1] == -vec.settings.success_bonus and reward[0] < 0 and reward[2] < 0


def test_the_track_task_steps_its_reference_every_second():
    env = ArmEnv(task="track", episode_steps=500)
    obs, _ = env.reset(seed=3)
    nv = env.columns.nv
    refs = [obs[2 * nv:]]
    for _ in range(500):
        obs, reward, terminated, truncated, _ = env.step(obs[2 * nv:])
        refs.append(obs[2 * nv:])
        assert not terminated
    assert truncated
    changes = [k for k in range(1, len(refs)) if not np.array_equal(refs[k], refs[k - 1])]
    assert changes == [200, 400]  # 1 s of 5 ms samples


@pytest.mark.parametrize("robot", ["panda", "z1"])
def test_the_mpc_baseline_reaches_on_other_bundled_arms(robot):
    env = ArmEnv(robot=robot, sensor="state", reach=0.5)
    _, info, observations = episode(env, LawPolicy(env, "mpc"), 0)
    assert info["success"] and observations.shape[1] == 3 * env.columns.nv


@pytest.mark.parametrize("action", ["torque", "voltage"])
def test_a_torque_or_voltage_env_under_the_mpc_baseline_reaches_too(action):
    """The policy applies eq. (10) itself (and, for a voltage, the motors' inverse model)."""
    env = ArmEnv(action=action)
    _, info, _ = episode(env, LawPolicy(env, "mpc"), 0)
    assert info["success"]


def test_the_voltage_action_drives_the_motors_of_the_parameter_file():
    """Full voltage on the waist from rest: the motor's forward model gives the stall torque
    N eta k_t V / R (the waist's effort estimate, 30 N m) at the first physics step, and the
    armature N^2 J_m is in the plant's model."""
    env = ArmEnv(action="voltage", sensor="state")
    env.reset(seed=0)
    motors = env.columns.motors
    assert np.array_equal(env.action_space.high, motors.V)
    np.testing.assert_allclose(env.columns.plant.model.armature, motors.armature())
    stall = (motors.N * motors.eta * motors.kt * motors.V / motors.R)[0]
    assert stall == pytest.approx(30.0, rel=1e-3)
    hook = env.columns.plant.torque_hooks[0]
    torque = hook.torque(0.0, np.zeros((4, 1)), np.zeros((4, 1)), np.full((4, 1), 12.0))
    assert torque[0, 0] == pytest.approx(stall)


def test_a_zero_residual_is_the_base_policy_bit_for_bit(reach):
    base = episode(reach, LawPolicy(reach, "mpc"), 5)
    wrapped = ResidualAction(reach, LawPolicy(reach, "mpc"), scale=0.2)
    obs, _ = wrapped.reset(seed=5)
    observations = [obs]
    while True:
        obs, _, terminated, truncated, _ = wrapped.step(np.zeros(reach.columns.nv))
        observations.append(obs)
        if terminated or truncated:
            break
    assert np.array_equal(np.array(observations), base[2])


def test_render_returns_the_episode_as_an_offline_meshcat_page():
    env = ArmEnv(render_mode="html")
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step(obs[8:])
    page = env.render()
    assert page.startswith("<!DOCTYPE html>") and "armlaws gym episode" in page
    assert "10 steps of 5 ms" in page
    assert "http://" not in page.split("<script>")[0]  # nothing fetched before the inline viewer


@pytest.mark.parametrize("make, match", [
    (lambda: ArmEnvSettings(task="fly"), r"task='fly'; expected one of reach, track"),
    (lambda: ArmEnvSettings(action="volts"), r"action='volts'; expected one of u_c, torque, voltage"),
    (lambda: ArmEnvSettings(action="voltage", saturation=True), r"saturation=True with action='voltage'"),
    (lambda: ArmEnv(robot="panda", sensor="state", action="voltage"),
     r"action='voltage' drives the robot's \[actuators\] motors: robot panda has no actuator block"),
    (lambda: ArmEnvSettings(physics_dt=0.003), r"physics_dt=0.003 s must divide control_period"),
    (lambda: ArmEnvSettings(linearize_at="physics"), r"linearize_at='physics' with sensor='counts'"),
    (lambda: ArmEnvSettings(episode_steps=0), r"episode_steps=0 must be"),
    (lambda: ArmEnv(render_mode="rgb_array"), r"render_mode='rgb_array'; expected one of html"),
    (lambda: ArmEnv(settings={"task": "reach"}), r"settings=\{'task': 'reach'\} must be an ArmEnvSettings"),
    (lambda: ArmEnv().step(np.zeros(4)), r"step\(\) before reset\(\)"),
    (lambda: ArmEnv().reset(options={"goal": 1}), r"reset options 'goal'; expected q0 or target"),
    (lambda: ArmEnv().reset(options={"target": [0.1]}), r"target=\[0.1\] must be 4 finite joint positions"),
    (lambda: ArmEnv().reset(options={"q0": [0.0, 1.0, 0.0, 0.0]}), r"shoulder at 1 rad, outside its range"),
    (lambda: LawPolicy(ArmEnv(), "lqr"), r"law='lqr'; expected one of pd, mpc, hinf"),
    (lambda: ArmEnv(robot="nosuch"), r"robot 'nosuch' is neither a URDF file nor a known robot name"),
    (lambda: ArmEnv(robot="panda"), r"sensor='counts' reads the robot's \[encoders\] table: .*; or use sensor='state'"),
    (lambda: LawPolicy(ArmEnv(), "mpc")(np.zeros(12)), r"called before reset"),
    (lambda: ResidualAction(ArmEnv(), None, scale=-1.0), r"scale=\[-1.0, -1.0, -1.0, -1.0\] must be > 0"),
])
def test_bad_input_is_one_config_error_naming_the_value(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def test_a_wrong_action_shape_is_refused(reach):
    reach.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action has shape \(3,\); expected \(4,\)"):
        reach.step(np.zeros(3))
