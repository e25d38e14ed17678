"""The creature and its physics, checked against known figures."""

import mujoco
import numpy as np
import pytest
from conftest import scripted_extension
from reference import observe, up_row

from locustjump.config import CONTROL_DT, PhysicsConfig, substeps_for
from locustjump.creature import load_model
from locustjump.creature.table import DENSITY, creature_geoms, geom_volume
from locustjump.metrics import jump_metrics


def test_every_element_is_named(creature):
    m = creature.model
    kinds = {
        "body": m.nbody,
        "joint": m.njnt,
        "geom": m.ngeom,
        "site": m.nsite,
        "actuator": m.nu,
        "sensor": m.nsensor,
        "camera": m.ncam,
        "light": m.nlight,
    }
    for kind, n in kinds.items():
        for i in range(n):
            if kind == "body" and i == 0:
                continue  # the world body
            assert getattr(m, kind)(i).name, f"unnamed {kind} {i}"


def test_mass_is_density_times_volume(creature):
    m = creature.model
    geoms = creature_geoms(m)
    volume = sum(geom_volume(int(m.geom_type[g]), m.geom_size[g]) for g in geoms)
    total = m.body_subtreemass[m.body("torso").id]
    assert total == pytest.approx(DENSITY * volume, rel=1e-9)
    for g in geoms:  # and every body is the sum of its geoms at 300 kg/m^3
        b = m.geom_bodyid[g]
        own = [h for h in geoms if m.geom_bodyid[h] == b]
        assert m.body_mass[b] == pytest.approx(
            DENSITY * sum(geom_volume(int(m.geom_type[h]), m.geom_size[h]) for h in own), rel=1e-9
        )


def test_locust_like_proportions(creature):
    m = creature.model
    mass = m.body_subtreemass[m.body("torso").id]
    assert 0.02 < mass < 0.04  # a 3x-scale locust: 27 x (1.5 g .. 2 g) is 20 g .. 40 g... of density 300
    assert creature.body_length == pytest.approx(0.1524, abs=1e-4)
    femur = 2 * m.geom("hind_femur_left").size[1] + 2 * m.geom("hind_femur_left").size[0]
    tibia = 2 * m.geom("hind_tibia_left").size[1]
    assert 3 * 0.045 <= femur + tibia <= 3 * 0.052  # adults: 45-50 mm, at 3x scale


def test_joints_are_limited_and_mirrored(creature):
    m = creature.model
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            assert m.jnt_limited[j], m.joint(j).name
            lo, hi = m.jnt_range[j]
            assert lo <= 0.0 <= hi  # zero is the crouch, inside every range
    assert creature.qpos_joint.shape == (5, 2)
    for a in range(m.nu):
        assert m.actuator_forcelimited[a] and m.actuator_forcerange[a, 1] > 0


def test_sensors_and_camera(creature):
    m = creature.model
    assert [m.sensor(i).name for i in range(4)] == [
        "touch_front_left",
        "touch_front_right",
        "touch_hind_left",
        "touch_hind_right",
    ]
    assert m.camera("track").mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM


@pytest.mark.parametrize("integrator", ["RK4", "implicitfast"])
def test_free_fall_matches_g(integrator):
    m = load_model(CONTROL_DT / 4, integrator=integrator)
    d = mujoco.MjData(m)
    d.qpos[2] = 1.0  # one metre up, nothing touching
    mujoco.mj_forward(m, d)
    z0 = d.qpos[2]
    t = 0.25
    for _ in range(round(t / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert d.ncon == 0
    assert d.qvel[2] == pytest.approx(-9.81 * t, rel=1e-6)
    n = round(t / m.opt.timestep)
    if integrator == "RK4":  # exact for constant acceleration
        assert d.qpos[2] == pytest.approx(z0 - 0.5 * 9.81 * t * t, rel=1e-9)
    else:  # semi-implicit Euler: z = z0 - g dt^2 n(n+1)/2
        assert d.qpos[2] == pytest.approx(z0 - 9.81 * m.opt.timestep**2 * n * (n + 1) / 2, rel=1e-9)
        assert z0 - d.qpos[2] == pytest.approx(0.5 * 9.81 * t * t, rel=0.01)


def test_feet_sink_less_than_1mm_at_rest(creature):
    m = creature.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for _ in range(round(2.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.abs(d.qvel).max() < 1e-3  # at rest
    feet = [m.geom(f"{leg}_foot_{side}").id for leg in ("front", "hind") for side in ("left", "right")]
    for f in feet:
        bottom = d.geom_xpos[f][2] - m.geom_size[f][0]
        assert -1e-3 < bottom < 1e-3  # touching, not sinking 1 mm
    assert min(c.dist for c in d.contact[: d.ncon]) > -1e-3


@pytest.mark.parametrize("bad", [1 / 100, 0.003, 1 / 119, -1.0, 0.0])
def test_timestep_must_divide_control_step(bad):
    with pytest.raises(ValueError, match="timestep"):
        load_model(bad)


def test_timestep_divisors_are_accepted():
    for k in (1, 2, 4, 8, 16):
        assert substeps_for(CONTROL_DT / k) == k


def test_bad_model_file_names_the_file(tmp_path):
    p = tmp_path / "broken.xml"
    p.write_text("<mujoco><worldbody><geom type='nonsense'/></worldbody></mujoco>")
    with pytest.raises(ValueError, match="broken.xml"):
        load_model(CONTROL_DT / 4, str(p))


def test_scripted_hind_leg_extension_jumps():
    traj, cr = scripted_extension(4, 10, 150)
    m = jump_metrics(traj, cr.body_length)
    assert m["n_jumps"] >= 1
    j = m["jumps"][0]
    assert j["flight_s"] >= 0.08
    assert j["apex_m"] > 2 * traj.pos[0, 0, 2]
    assert j["distance_bl"] > 0.4
    assert not m["overturned"]


SCRIPTED_TAKEOFFS = ((10, 150), (20, 150), (30, 160), (40, 170), (0, 100))  # (phi1, phi2) targets, degrees


def _scripted_jump(integrator, sub, target):
    m = load_model(CONTROL_DT / sub, integrator=integrator)
    traj, cr = scripted_extension(sub, *target, model=m)
    return jump_metrics(traj, cr.body_length, gravity=m.opt.gravity)["jumps"][0]


def test_default_physics_is_converged_for_scripted_takeoffs():
    """At the default physics (RK4, 1/960 s), scripted take-offs jump within 5% of the
    same at a quarter of the timestep, in distance and launch speed (measured: 3%)."""
    phys = PhysicsConfig()
    sub = substeps_for(phys.timestep)
    for target in SCRIPTED_TAKEOFFS:
        here, fine = _scripted_jump(phys.integrator, sub, target), _scripted_jump(phys.integrator, 4 * sub, target)
        assert here["distance_m"] == pytest.approx(fine["distance_m"], rel=0.05), target
        assert here["takeoff_speed_mps"] == pytest.approx(fine["takeoff_speed_mps"], rel=0.05), target


def test_the_old_physics_is_not_converged():
    """Why the default changed: implicitfast at 1/480 s jumps 45% short of 1/3840 s on
    one of these scripts (4.9 against 9.0 cm), and RK4 at 1/960 s does not (docs/model.md)."""
    worst = max(
        abs(
            _scripted_jump("implicitfast", 4, t)["distance_m"] / _scripted_jump("implicitfast", 32, t)["distance_m"] - 1
        )
        for t in SCRIPTED_TAKEOFFS
    )
    assert worst > 0.3


def _obs_in_pose(creature, pos, quat, angles=None):
    m = creature.model
    d = mujoco.MjData(m)
    d.qpos[0:3] = pos
    d.qpos[3:7] = quat
    if angles is not None:
        d.qpos[creature.qpos_joint] = np.asarray(angles)[:, None]
    mujoco.mj_forward(m, d)
    touch = d.sensordata[creature.touch_adr].sum(axis=1)[None]
    angles = d.qpos[creature.qpos_joint].mean(axis=1)[None]
    return observe(angles, d.qpos[2:3], d.qpos[None, 3:7], touch, creature.body_length)[0], d


def test_observation_upright_on_the_ground(creature):
    m = creature.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for _ in range(400):
        mujoco.mj_step(m, d)
    angles = np.deg2rad([5, -10, 20, 0, 0])
    obs, _ = _obs_in_pose(creature, d.qpos[0:3].copy(), d.qpos[3:7].copy(), angles)
    h = d.qpos[2]
    np.testing.assert_allclose(obs[0:5], angles, atol=1e-15)
    assert obs[5] == pytest.approx(1 / (h / creature.body_length + 1))
    np.testing.assert_allclose(obs[6:9], [0, 0, 1], atol=0.02)
    assert obs[9] == 1 and obs[10] == 1  # both pairs of feet on the ground
    assert obs[11] == 1


def test_observation_feet_in_the_air(creature):
    obs, _ = _obs_in_pose(creature, [0, 0, 0.3], [1, 0, 0, 0])
    assert obs[9] == 0 and obs[10] == 0
    assert obs[5] == pytest.approx(1 / (0.3 / creature.body_length + 1))
    np.testing.assert_allclose(obs[6:9], [0, 0, 1], atol=1e-12)


def test_observation_tilted_90_degrees_nose_down(creature):
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, [0, 1, 0], np.pi / 2)  # forward axis -> down
    obs, _ = _obs_in_pose(creature, [0, 0, 0.3], q)
    np.testing.assert_allclose(obs[6:9], [-1, 0, 0], atol=1e-12)


def test_observation_rolled_90_degrees(creature):
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, [1, 0, 0], np.pi / 2)  # left axis -> up
    obs, _ = _obs_in_pose(creature, [0, 0, 0.3], q)
    np.testing.assert_allclose(obs[6:9], [0, 1, 0], atol=1e-12)


def test_observation_upside_down(creature):
    obs, _ = _obs_in_pose(creature, [0, 0, 0.3], [0, 1, 0, 0])
    np.testing.assert_allclose(obs[6:9], [0, 0, -1], atol=1e-12)


def test_up_row_matches_mujoco_rotation(rng):
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        np.testing.assert_allclose(up_row(q), mat.reshape(3, 3)[2], atol=1e-12)


def test_build_compiles_the_packaged_locust_or_a_named_file(tmp_path):
    from locustjump import config, creature

    phys = config.PhysicsConfig(timestep=CONTROL_DT / 2)
    cr = creature.build(phys)
    assert cr.substeps == 2 and cr.model.opt.timestep == CONTROL_DT / 2
    copy = tmp_path / "my_locust.xml"
    copy.write_text(open(creature.model_path()).read())
    other = creature.build(config.PhysicsConfig(timestep=CONTROL_DT / 2, model_file=str(copy)))
    assert other.body_length == cr.body_length and other.model.nq == cr.model.nq


def test_build_names_what_is_wrong_with_a_model_file(tmp_path):
    from locustjump import config, creature

    with pytest.raises(creature.ModelError, match="physics.model_file: .*gone.xml: file not found"):
        creature.build(config.PhysicsConfig(model_file=str(tmp_path / "gone.xml")))
    not_a_locust = tmp_path / "ball.xml"
    not_a_locust.write_text("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(creature.ModelError, match="ball.xml: lacks a part the locust model names"):
        creature.build(config.PhysicsConfig(model_file=str(not_a_locust)))


def test_a_model_files_own_integrator_is_kept_when_asked(tmp_path):
    from locustjump import config, creature

    text = open(creature.model_path()).read().replace('integrator="RK4"', 'integrator="Euler"')
    p = tmp_path / "euler.xml"
    p.write_text(text)
    kept = creature.build(config.PhysicsConfig(model_file=str(p), integrator=config.MODEL_INTEGRATOR))
    assert kept.model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert (
        creature.build(config.PhysicsConfig(model_file=str(p))).model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    )
    with pytest.raises(creature.ModelError, match="unknown integrator 'leapfrog'"):
        creature.build(config.PhysicsConfig(integrator="leapfrog"))


def test_a_com_velocity_sensor_of_the_wrong_kind_is_refused(tmp_path):
    from locustjump import config, creature

    text = open(creature.model_path()).read()
    text = text.replace("</sensor>", '<touch name="com_velocity" site="front_foot_left"/></sensor>')
    p = tmp_path / "odd.xml"
    p.write_text(text)
    with pytest.raises(creature.ModelError, match="com_velocity must be a subtreelinvel"):
        creature.build(config.PhysicsConfig(model_file=str(p)))


def _spin_yaw_deg(model, rate=10.0, seconds=0.2) -> tuple[float, set]:
    """Yaw the standing locust turns through after a spin of `rate` rad/s, and its contacts' dims."""
    d = mujoco.MjData(model)
    for _ in range(round(0.3 / model.opt.timestep)):  # settle onto the feet
        mujoco.mj_step(model, d)
    d.qvel[5] = rate
    yaw = 0.0
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, d)
        yaw += d.qvel[5] * model.opt.timestep
    return np.degrees(yaw), {int(d.contact.dim[i]) for i in range(d.ncon)}


def test_foot_condim_sets_the_feet_alone_and_adds_torsional_friction(tmp_path):
    """physics.foot_condim = 4: the four feet (and no other geom) touch the floor with
    torsional friction, so a planted foot resists spinning: a standing locust set
    spinning turns through less. 0 keeps the model file's own (3)."""
    from locustjump import config, creature

    feet = creature.FOOT_GEOMS
    assert len(feet) == 4
    plain = creature.build(config.PhysicsConfig()).model
    torsional = creature.build(config.PhysicsConfig(foot_condim=4)).model
    foot_ids = [plain.geom(n).id for n in feet]
    assert all(plain.geom_condim[i] == 3 for i in foot_ids)
    assert all(torsional.geom_condim[i] == 4 for i in foot_ids)
    others = [i for i in range(plain.ngeom) if i not in foot_ids]
    assert np.array_equal(plain.geom_condim[others], torsional.geom_condim[others])
    yaw3, dims3 = _spin_yaw_deg(plain)
    yaw4, dims4 = _spin_yaw_deg(torsional)
    assert dims3 == {3} and dims4 == {4}  # standing on the four feet
    assert 0.0 < yaw4 < yaw3
    # a model file without the named feet is refused, naming them
    p = tmp_path / "ball.xml"
    p.write_text("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    assert load_model(CONTROL_DT / 8, str(p)).ngeom == 1
    with pytest.raises(creature.ModelError, match="ball.xml: physics.foot_condim: no foot geom named front_foot_left"):
        load_model(CONTROL_DT / 8, str(p), foot_condim=4)


def _resting_depth_mm(model, seconds=0.5):
    """How deep the crouch, held (ctrl 0), rests in the floor after `seconds` (mm)."""
    d = mujoco.MjData(model)
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, d)
    return -1000.0 * float(d.contact.dist[: d.ncon].min())


def test_contact_timeconst_sets_every_contact_and_a_stiffer_one_sinks_less():
    """physics.contact_timeconst = 0.004: every geom's solref time constant (the floor's
    too, so that mixing two geoms keeps it), dampratio untouched; the resting locust
    then sinks less into the floor (a contact's stiffness goes as 1 / timeconst^2).
    0 keeps the model file's own (0.02 s)."""
    from locustjump import config, creature

    soft = creature.build(config.PhysicsConfig()).model
    stiff = creature.build(config.PhysicsConfig(contact_timeconst=0.004)).model
    assert np.all(soft.geom_solref[:, 0] == 0.02)
    assert np.all(stiff.geom_solref[:, 0] == 0.004)
    assert np.array_equal(soft.geom_solref[:, 1], stiff.geom_solref[:, 1])
    deep, shallow = _resting_depth_mm(soft), _resting_depth_mm(stiff)
    assert 0.0 < shallow < 0.5 * deep
