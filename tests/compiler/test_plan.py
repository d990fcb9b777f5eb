"""Plans: every example, and hypothesis properties over random valid point lists."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cells
from compiler import jobs
from compiler.errors import PlanError
from compiler.plan import build_plan

EXAMPLES = sorted(Path(__file__).parents[2].joinpath("examples").glob("*.yaml"))
CELL = cells.load("panda-switchgear")


def test_examples_exist():
    assert len(EXAMPLES) >= 4


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_plans(path):
    plan = build_plan(jobs.load(path))
    p = plan.path.p
    np.testing.assert_allclose(p[0], plan.job.points[0].xyz, atol=1e-12)
    np.testing.assert_allclose(p[-1], plan.job.points[-1].xyz, atol=1e-12)
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert steps.max() <= plan.params.max_step_m + 1e-12
    out = plan.to_json()
    assert out["path"]["samples"] == len(p)


def test_bench_operations():
    plan = build_plan(jobs.load(Path(__file__).parents[2] / "examples" / "01-bench.yaml"))
    assert [op.kind for op in plan.operations] == ["start", "fix", "cornerfix", "fix", "fix", "end"]
    xyz = plan.job.xyz
    # the paper's 46 cm to clamp 1 less the 4 cm the track's box has no room for: the
    # full Fix needs 54 mm from clamp 1 to the corner peg (examples/01-bench.yaml)
    assert np.linalg.norm(xyz[1] - xyz[0]) == pytest.approx(0.42)
    # with the room, clamp 1's Fix goes all the way in, not stopping over the clamp
    assert plan.trajectories[1].p[-1][2] == pytest.approx(xyz[1][2] - plan.params.insert_depth_m)
    assert sum(op.kind in ("fix", "cornerfix") for op in plan.operations) == 4


def test_the_tool_slides_along_the_cable_between_fixes_only():
    # tension control runs where the tool moves along the wiring (the point frame's x):
    # on the bench's 42 cm run to clamp 1, not on its Fix's lift, arc and insertion
    from compiler.pipeline import sliding_samples

    plan = build_plan(jobs.load(Path(__file__).parents[2] / "examples" / "01-bench.yaml"))
    p, seg = plan.path.p, plan.path.segment
    sliding = sliding_samples(p, plan.path.q)
    assert sliding.shape == (len(p) - 1,)
    run = (seg[:-1] == 1) & (p[:-1, 1] < 0.40)  # the straight run to clamp 1
    assert sliding[run].all()
    climbing = np.abs(np.diff(p[:, 2])) > 0.5 * np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert climbing.any() and not sliding[climbing].any()


def test_plan_is_deterministic():
    path = Path(__file__).parents[2] / "examples" / "03-pegs-cornerfix.yaml"
    a, b = build_plan(jobs.load(path)), build_plan(jobs.load(path))
    assert a.to_json() == b.to_json()
    assert a.path.p.tobytes() == b.path.p.tobytes()


def test_per_point_params_override():
    path = Path(__file__).parents[2] / "examples" / "03-pegs-cornerfix.yaml"
    plan = build_plan(jobs.load(path))
    fix4 = next(
        k for op, k in zip(plan.operations, plan.trajectories, strict=True) if op.indices == (4,)
    )
    assert fix4.p[:, 2].max() == pytest.approx(0.06 + 0.06)  # lift_height_m: 0.06 on point 4


LABELS_MID = st.sampled_from(["via", "fix", "corner", "peg", "uclip", "cornerfix"])


@st.composite
def point_lists(draw):
    """Random valid path jobs in the work box: a random walk with legs of 6-20 cm."""
    n = draw(st.integers(min_value=2, max_value=8))
    lo, hi = CELL.work_box_min, CELL.work_box_max
    z = draw(st.floats(min_value=0.04, max_value=0.15))
    p = np.array([draw(st.floats(0.02, 0.33)), draw(st.floats(0.02, 0.48)), z])
    pts = [p]
    heading = draw(st.floats(-math.pi, math.pi))
    for _ in range(n - 1):
        turn = draw(st.floats(-math.radians(100), math.radians(100)))
        heading += turn
        length = draw(st.floats(0.06, 0.20))
        nxt = pts[-1] + length * np.array([math.cos(heading), math.sin(heading), 0.0])
        nxt[2] = draw(st.floats(0.04, 0.15))
        nxt = np.clip(nxt, lo + np.array([0, 0, 0.005]), hi - np.array([0, 0, 0.005]))
        if np.linalg.norm(nxt[:2] - pts[-1][:2]) < 0.05:
            continue
        pts.append(nxt)
    if len(pts) < 2:
        pts.append(np.clip(pts[0] + [0.1, 0.1, 0.0], lo, hi))
    labels = ["start"] + [draw(LABELS_MID) for _ in pts[1:-1]] + ["end"]
    return {
        "kind": "path",
        "id": "H",
        "cell": "panda-switchgear",
        "cable": {"diameter_mm": 3.0, "length_m": 20.0},
        "points": [
            {"label": lab, "xyz": [float(v) for v in p]} for lab, p in zip(labels, pts, strict=True)
        ],
    }


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(point_lists())
def test_path_properties(data):
    try:
        job = jobs.parse(data)
    except jobs.JobError:
        return  # e.g. two clipped points coincide: not a valid job, nothing to check
    try:
        plan = build_plan(job, CELL)
    except PlanError:
        return  # valid input that cannot be planned is reported, not silently bent
    path = plan.path
    np.testing.assert_allclose(path.p[0], job.points[0].xyz, atol=1e-12, err_msg="start")
    np.testing.assert_allclose(path.p[-1], job.points[-1].xyz, atol=1e-12, err_msg="end")
    steps = np.linalg.norm(np.diff(path.p, axis=0), axis=1)
    assert steps.max() <= plan.params.max_step_m + 1e-9, "the path jumps"
    np.testing.assert_allclose(np.linalg.norm(path.q, axis=1), 1.0, atol=1e-9)
    assert np.all(np.isfinite(path.p))
    # every clamp is visited (the plan passes over each fix point at the lift height)
    for op, keys in zip(plan.operations, plan.trajectories, strict=True):
        if op.kind == "fix":
            clamp = job.points[op.indices[0]].xyz
            over = np.linalg.norm(keys.p[:, :2] - clamp[:2], axis=1) < 1e-9
            assert over.any()


def _job(points, job_id="TIGHT-1"):
    """A path job of ``(label, xyz)`` points; a third entry adds to the point's mapping."""
    return jobs.parse(
        {
            "kind": "path",
            "id": job_id,
            "cell": "panda-switchgear",
            "cable": {"diameter_mm": 4.0, "length_m": 2.0},
            "points": [
                {"label": p[0], "xyz": p[1], **(p[2] if len(p) > 2 else {})} for p in points
            ],
        }
    )


def test_a_fix_40mm_before_the_corner_peg_is_shortened():
    """A clamp 40 mm before the corner peg: the Fix lowers short of it, over the clamp."""
    points = [
        ("start", [0.32, 0.0, 0.06]),
        ("fix", [0.32, 0.46, 0.06]),
        ("corner", [0.32, 0.50, 0.06]),
        ("fix", [0.24, 0.50, 0.06]),
        ("end", [0.10, 0.50, 0.06]),
    ]
    plan = build_plan(_job(points), CELL)
    P = plan.params
    keys = plan.trajectories[1]
    clamp, peg = plan.job.points[1].xyz, plan.job.points[2].xyz
    room = peg[1] - clamp[1] - P.finger_half_length_m - P.fixture_clearance_m
    np.testing.assert_allclose(keys.p[-1], clamp + [0, room, P.clamp_top_clearance_m], atol=1e-12)
    # the fingers' front end stays the clearance short of the peg (tol 1e-12 m)
    past = keys.p[keys.p[:, 1] > clamp[1]]
    assert (past[:, 1] + P.finger_half_length_m).max() <= peg[1] - P.fixture_clearance_m + 1e-12


def test_only_fixtures_limit_the_overshoot():
    # a via point or the end 20 mm after a clamp carries no fixture: full overshoot
    for label in ("via", "end"):
        points = [("start", [0.02, 0.02, 0.06]), ("fix", [0.20, 0.02, 0.06])]
        points.append((label, [0.22, 0.02, 0.06]))
        if label == "via":
            points.append(("end", [0.30, 0.10, 0.06]))
        plan = build_plan(_job(points), CELL)
        assert plan.trajectories[1].p[-1][0] == pytest.approx(0.20 + plan.params.overshoot_m)


def test_no_room_before_the_next_fixture_names_job_point_and_field():
    points = [
        ("start", [0.02, 0.02, 0.06]),
        ("fix", [0.20, 0.02, 0.06]),
        ("peg", [0.23, 0.02, 0.06]),  # 30 mm on: not even the least overshoot fits
        ("end", [0.23, 0.20, 0.06]),
    ]
    with pytest.raises(PlanError) as err:
        build_plan(_job(points), CELL)
    assert err.value.job == "TIGHT-1" and err.value.item == "point 1"
    assert err.value.field == "overshoot_m"
    assert "job TIGHT-1: point 1: overshoot_m: point 2 is 0.030 m ahead" in str(err.value)


def test_a_sharp_turn_right_after_a_fixture_goes_on_a_finger_length_first():
    from scipy.spatial.transform import Rotation

    # a U-clip, then the end 90 deg to the left: the fingers' rear end is beside the clip
    job = _job(
        [("start", [0.02, 0.38, 0.08]), ("uclip", [0.20, 0.38, 0.08]), ("end", [0.23, 0.48, 0.08])]
    )
    plan = build_plan(job, CELL)
    clip, end = plan.trajectories[-2], plan.trajectories[-1]
    assert end.kind == "end" and len(end.p) == 3
    np.testing.assert_allclose(end.p[0], clip.p[-1])
    half = plan.params.finger_half_length_m
    np.testing.assert_allclose(end.p[1], clip.p[-1] + [half, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(end.q[1], end.q[0])  # it turns only after
    assert Rotation.from_quat(end.q[2]).as_euler("zyx")[0] > math.radians(60)
    # a gentle turn, or a sharp one with no fixture just behind, goes straight there
    gentle = build_plan(
        _job(
            [
                ("start", [0.02, 0.38, 0.08]),
                ("uclip", [0.20, 0.38, 0.08]),
                ("end", [0.30, 0.40, 0.08]),
            ]
        ),
        CELL,
    )
    assert len(gentle.trajectories[-1].p) == 2
    free = build_plan(_job([("start", [0.02, 0.38, 0.08]), ("end", [0.02, 0.48, 0.08])]), CELL)
    assert len(free.trajectories[-1].p) == 2


def test_a_turn_after_a_fixture_with_the_fingers_along_the_vertical_stays_finite():
    # a U-clip point whose orientation turns the point frame's x axis straight down:
    # no horizontal heading to go on along first, so the move goes straight there
    job = jobs.parse(
        {
            "kind": "path",
            "id": "TILT",
            "cell": "panda-switchgear",
            "cable": {"diameter_mm": 4.0, "length_m": 2.0},
            "points": [
                {"label": "start", "xyz": [0.02, 0.38, 0.08]},
                {
                    "label": "uclip",
                    "xyz": [0.20, 0.38, 0.08],
                    "quat_xyzw": [0, 0.7071068, 0, 0.7071068],
                },
                {"label": "end", "xyz": [0.23, 0.48, 0.08]},
            ],
        }
    )
    plan = build_plan(job, CELL)
    assert all(np.isfinite(k.p).all() and np.isfinite(k.q).all() for k in plan.trajectories)
    assert len(plan.trajectories[-1].p) == 2


# a U-clip behind a corner: from the clip at point 1 round point 2 to the clip at
# point 3, whose channel runs along the leg from point 2 (+y); the cable's straight run
# from point 1 comes in atan2(0.15, 0.08) = 61.9 deg, 28.1 deg off it
_VIA_CORNER = [
    ("start", [0.02, 0.05, 0.05]),
    ("uclip", [0.22, 0.05, 0.05]),
    ("via", [0.30, 0.05, 0.05]),
    ("uclip", [0.30, 0.20, 0.05]),
    ("end", [0.30, 0.35, 0.05]),
]


def _with(points, k, extra):
    """``points`` with point ``k``'s mapping extended by ``extra``."""
    return [(*pt, extra) if i == k else pt for i, pt in enumerate(points)]


def test_a_clip_behind_a_via_corner_is_warned_of_naming_the_via():
    plan = build_plan(_job(_VIA_CORNER, "VIA-1"), CELL)
    (warning,) = plan.warnings
    assert warning.startswith(
        "point 3 (uclip): the cable runs straight from point 1 (uclip) and reaches the "
        "U-clip 28 deg off its channel (max_entry_angle_deg 20): it will not go in; "
        "point 2 (via) holds nothing"
    )
    assert plan.to_json()["warnings"] == [warning]
    # two vias between: either may become the corner
    two = [*_VIA_CORNER[:2], ("via", [0.26, 0.05, 0.05]), *_VIA_CORNER[2:]]
    (warning,) = build_plan(_job(two), CELL).warnings
    assert "points 2, 3 (vias) hold nothing; make one a corner or peg" in warning


def test_a_held_corner_a_turned_clip_a_slight_bend_or_a_wider_limit_give_no_warning():
    # a corner point carries a peg, which holds the cable's turn
    held = [(lab if i != 2 else "corner", xyz) for i, (lab, xyz) in enumerate(_VIA_CORNER)]
    assert build_plan(_job(held), CELL).warnings == ()
    # the clip's channel turned along the run from point 1 (61.9 deg)
    half = math.radians(61.9) / 2.0
    turned = _with(_VIA_CORNER, 3, {"quat_xyzw": [0.0, 0.0, math.sin(half), math.cos(half)]})
    assert build_plan(_job(turned), CELL).warnings == ()
    # the point's own limit lets the 28 deg through
    wide = _with(_VIA_CORNER, 3, {"params": {"max_entry_angle_deg": 30}})
    assert build_plan(_job(wide), CELL).warnings == ()
    # run from point 1 at atan2(0.04, 0.18) = 12.5 deg, channel along the leg from the
    # via at atan2(0.04, 0.10) = 21.8 deg: 9.3 deg off
    slight = [
        ("start", [0.02, 0.05, 0.05]),
        ("uclip", [0.12, 0.05, 0.05]),
        ("via", [0.20, 0.05, 0.05]),
        ("uclip", [0.30, 0.09, 0.05]),
        ("end", [0.33, 0.30, 0.05]),
    ]
    assert build_plan(_job(slight), CELL).warnings == ()


def test_a_cornerfix_about_a_via_is_warned_of_and_about_a_corner_not():
    # a CornerFix turns the cable about its corner: at a via nothing holds it, and the
    # run from the clamp at point 1 reaches the next clamp atan2(0.08, -0.12) off: 33.7 deg
    points = [
        ("start", [0.30, 0.10, 0.06]),
        ("fix", [0.30, 0.26, 0.06]),
        ("via", [0.30, 0.34, 0.06]),
        ("cornerfix", [0.18, 0.34, 0.06]),
        ("end", [0.05, 0.34, 0.06]),
    ]
    plan = build_plan(_job(points), CELL)
    assert [op.rule for op in plan.operations][2] == "via-then-cornerfix"
    (warning,) = plan.warnings
    assert "from point 1 (fix) and reaches the clamp 34 deg off its channel" in warning
    points[2] = ("corner", points[2][1])
    plan = build_plan(_job(points), CELL)
    assert [op.kind for op in plan.operations] == ["start", "fix", "cornerfix", "end"]
    assert plan.warnings == ()


def test_the_examples_warn_where_their_fixtures_cannot_take_the_cable():
    # 02's second clip and 03's last clamp sit behind via corners: no trial routes them
    warned = {p.stem: build_plan(jobs.load(p)).warnings for p in EXAMPLES}
    assert [w.split(":")[0] for w in warned["02-harness-uclips"]] == ["point 4 (uclip)"]
    assert [w.split(":")[0] for w in warned["03-pegs-cornerfix"]] == ["point 6 (cornerfix)"]
    assert warned["01-bench"] == () and warned["04-zigzag-vias"] == ()
