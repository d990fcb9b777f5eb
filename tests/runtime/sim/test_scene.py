"""Every example's scene compiles and steps without MuJoCo warnings (runtime.sim.scene)."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from compiler import jobs
from runtime.sim.scene import build_scene

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml")) + sorted(
    (ROOT / "examples" / "boards").glob("*.yaml")
)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_the_scene_compiles_and_steps_without_warnings(path):
    job = jobs.load(path)
    scene = build_scene(job, seed=0)
    m = mujoco.MjModel.from_xml_string(scene.xml)
    d = mujoco.MjData(m)
    for arm, h in scene.arms.items():
        for joint, q in zip(h.joints, scene.q_home[arm], strict=True):
            d.joint(joint).qpos = q
        for act, q in zip(h.actuators, scene.q_home[arm], strict=True):
            d.actuator(act).ctrl = q
    mujoco.mj_forward(m, d)
    for _ in range(50):
        mujoco.mj_step(m, d)
    assert all(int(w.number) == 0 for w in d.warning), [int(w.number) for w in d.warning]
    assert np.all(np.isfinite(d.qpos))
    # the cable is the job's, from its anchor, and has not moved off while at rest
    cable = scene.to_work(np.array(d.flexvert_xpos))
    length = np.linalg.norm(np.diff(cable, axis=0), axis=1).sum()
    assert length == pytest.approx(job.cable.length_m, rel=0.02)
    assert np.abs(cable - scene.cable_start_work).max() < 0.01


def test_the_scene_has_every_fixture_of_the_job_and_the_seed_sets_the_cable():
    job = jobs.load(ROOT / "examples" / "boards" / "22-board-tier2-clips.yaml")
    a, b, c = build_scene(job, seed=5), build_scene(job, seed=5), build_scene(job, seed=6)
    assert a.xml == b.xml
    assert np.abs(a.cable_start_work - c.cable_start_work).max() > 0.01
    assert sorted(f.id for f in a.fixtures) == sorted(f.id for f in job.fixtures)
    m = mujoco.MjModel.from_xml_string(a.xml)
    for f in job.fixtures:
        assert m.body(f"fixture{f.id}").id > 0
    for arm in ("right", "left"):
        assert m.site(f"{arm}/tcp").id >= 0


def _collide(m: mujoco.MjModel, a: int, b: int) -> bool:
    """MuJoCo's contact filter: either geom's contype meets the other's conaffinity."""
    return bool(
        (m.geom_contype[a] & m.geom_conaffinity[b]) or (m.geom_contype[b] & m.geom_conaffinity[a])
    )


@pytest.mark.parametrize("name", ["01-bench.yaml", "03-pegs-cornerfix.yaml"])
def test_the_fingers_collide_with_a_path_jobs_fixtures(name):
    """A tool path through a track's fixture is a collision, as on a real cell."""
    scene = build_scene(jobs.load(ROOT / "examples" / name), seed=0)
    m = mujoco.MjModel.from_xml_string(scene.xml)
    pads = [m.geom(g).id for h in scene.arms.values() for g in h.pads]
    fixture_geoms = [
        g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("fixture")
    ]
    assert pads and fixture_geoms
    for p in pads:
        assert all(_collide(m, p, g) for g in fixture_geoms)
        assert not _collide(m, p, m.geom("table").id)  # the fingers pass through the table
        assert not any(_collide(m, p, q) for q in pads)  # and do not touch each other
    flex = m.flex_contype[0], m.flex_conaffinity[0]
    for g in pads + fixture_geoms:  # the cable still touches both
        assert (flex[0] & m.geom_conaffinity[g]) or (m.geom_contype[g] & flex[1])


def test_a_board_jobs_fixtures_touch_the_cable_only():
    """Board planners press the cable in with the fingers inside a connector (scene.py)."""
    scene = build_scene(jobs.load(ROOT / "examples" / "boards" / "11-board-tier1-short.yaml"))
    m = mujoco.MjModel.from_xml_string(scene.xml)
    pads = [m.geom(g).id for h in scene.arms.values() for g in h.pads]
    fixture_geoms = [
        g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("fixture")
    ]
    assert not any(_collide(m, p, g) for p in pads for g in fixture_geoms)


def _piece_in_clamp(throat: float, z0: float, pushes: list[tuple[float, int]]) -> list[float]:
    """A 40 mm piece of a 4 mm cable on a slide across a clamp; its height after each push."""
    from runtime.sim.scene import CABLE_BIT, SOLID_BIT, SceneFixture, _fixture_xml

    d = 0.004
    clamp = SceneFixture(1, "clamp", np.zeros(3), 0.0, throat * d, 0.06, 0.01)
    xml = f"""<mujoco><compiler angle="radian"/><asset><material name="clamp"/></asset>
<option timestep="0.001" integrator="discrete" cone="elliptic" impratio="10"/>
<default><geom solref="0.002 1" solimp="0.95 0.99 0.001"/></default>
<worldbody>{_fixture_xml(clamp, np.eye(4), d, False)}
<body name="piece" pos="0 0 {z0}"><joint type="slide" axis="0 0 1" damping="0.01"/>
<geom type="capsule" fromto="-0.02 0 0 0.02 0 0" size="{d / 2}" mass="0.0012"
 friction="0.4 0.005 0.0001" contype="{CABLE_BIT}" conaffinity="{SOLID_BIT}"/></body>
</worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d_ = mujoco.MjData(m)
    body = m.body("piece").id
    heights = []
    for force, ticks in pushes:
        d_.xfrc_applied[body, 2] = force
        for _ in range(ticks):
            mujoco.mj_step(m, d_)
        heights.append(float(d_.xpos[body, 2]))
    return heights


def test_a_clamp_takes_the_cable_in_easily_and_holds_it_against_a_pull():
    """The snap-in clamp: a light push through its throat seats the cable, its centre
    at the clamp point (0.06 m); a pull that lifts a cable out of a plain slot does not
    lift it out, a strong one does."""
    throat = 0.47  # the scene's clamps: the throat 0.94 of the cable's diameter
    seated, held = _piece_in_clamp(throat, 0.068, [(-0.1, 1000), (0.2, 1000)])
    assert seated == pytest.approx(0.06, abs=5e-4)
    assert held < 0.063  # drawn up against the throat's foot (0.062 m), not through it
    assert _piece_in_clamp(throat, 0.068, [(-0.1, 1000), (1.0, 1000)])[-1] > 0.065
    # without the throat the same 0.2 N lifts it straight out
    assert _piece_in_clamp(0.55, 0.060, [(0.2, 1000)])[-1] > 0.065
