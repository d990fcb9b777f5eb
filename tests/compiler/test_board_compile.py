"""The board compiler's search for a transit's way (compiler/board/compile.py)."""

from __future__ import annotations

import copy
import itertools
import shutil
from pathlib import Path

import numpy as np
import pytest

import cells
from compiler import jobs
from compiler.board import compile as board_compile
from compiler.board.compile import build_board_plan, compile_board_job
from compiler.errors import PlanError
from compiler.kinematics import load_arms

BOARDS = sorted((Path(__file__).parents[2] / "examples" / "boards").glob("*.yaml"))
CELL = cells.load("yumi-nist")
ARMS = load_arms(CELL)


@pytest.fixture(autouse=True)
def _fresh_memory():
    """Each test starts and ends with the compile's memories empty."""
    board_compile._BRANCHES.clear()
    board_compile._STREAMS.clear()
    yield
    board_compile._BRANCHES.clear()
    board_compile._STREAMS.clear()


@pytest.mark.parametrize("name", ["right", "left"])
def test_half_a_turn_of_the_last_joint_turns_the_tool_about_its_axis(name):
    # the premise of remembering the half-turned wrist: the same tool pose turned by pi
    # about the tool's z axis (the gripper's other yaw)
    arm = ARMS[name]
    rng = np.random.default_rng(3)
    lo, hi = arm.limits.position_lo, arm.limits.position_hi
    turn_z = np.diag([-1.0, -1.0, 1.0, 1.0])
    checked = 0
    for _ in range(20):
        q = rng.uniform(lo, hi)
        q[-1] = rng.uniform(lo[-1] + np.pi, hi[-1])  # room for q[-1] - pi
        q_turned = q.copy()
        q_turned[-1] -= np.pi
        np.testing.assert_allclose(arm.fk(q_turned), arm.fk(q) @ turn_z, atol=1e-9)
        checked += 1
    assert checked == 20


def test_remembered_branches_add_the_half_turned_wrist_within_the_limits():
    arm = ARMS["right"]
    hi = arm.limits.position_hi[-1]
    q = np.asarray(arm.q_home, dtype=float).copy()
    q[-1] = 0.2  # both half turns within the +-4 rad range
    board_compile._remember_branch(arm, q)
    known = board_compile._BRANCHES[id(arm)][1]
    assert len(known) == 3
    lasts = sorted(k[-1] for k in known)
    np.testing.assert_allclose(lasts, [0.2 - np.pi, 0.2, 0.2 + np.pi])
    # near the upper limit only the turn down fits; a repeat adds nothing
    q2 = q.copy()
    q2[0] += 1.0
    q2[-1] = hi - 0.5
    board_compile._remember_branch(arm, q2)
    board_compile._remember_branch(arm, q2 + 0.01)
    known = board_compile._BRANCHES[id(arm)][1]
    assert len(known) == 5
    assert all(arm.limits.position_lo[-1] <= k[-1] <= hi for k in known)
    for a, b in itertools.combinations(known, 2):
        assert np.abs(a - b).max() >= 0.3


def test_remembered_branches_are_bounded_newest_first():
    arm = ARMS["left"]
    q = np.asarray(arm.q_home, dtype=float).copy()
    for k in range(36):
        qk = q.copy()
        qk[0] = -1.5 + 0.31 * (k % 6)  # a 6 x 6 grid, 0.31 rad apart
        qk[3] = -1.5 + 0.31 * (k // 6)
        qk[-1] = arm.limits.position_hi[-1] - 0.1  # one half turn fits
        board_compile._remember_branch(arm, qk)
        newest = qk
    known = board_compile._BRANCHES[id(arm)][1]
    assert len(known) == board_compile._BRANCHES_MAX
    assert any(np.allclose(k, newest) for k in known[:2])


def _first_approach():
    job = jobs.load(BOARDS[0])
    plan = build_board_plan(job, CELL)
    step = next(s for s in plan.steps if s.kind == "approach")
    arm_name = next(iter(step.moves))
    step_m = float(CELL.section("trajectories")["max_step_m"])
    step_rad = float(CELL.section("trajectories")["max_step_rad"])
    p, q_pt = board_compile._step_samples(step, step_m, step_rad)[arm_name]
    return ARMS[arm_name], p, q_pt


def test_transit_ways_build_a_joint_space_path_only_when_asked(monkeypatch):
    arm, p, q_pt = _first_approach()
    built = []
    real = board_compile._joint_transit

    def counting(*args, **kwargs):
        built.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(board_compile, "_joint_transit", counting)
    q0 = np.asarray(arm.q_home, dtype=float)
    where = ["test"] * len(p)
    search = board_compile._transit_ways(arm, CELL, p, q_pt, q0, where)
    ways = board_compile._more_ways(search, 4, 10)
    assert len(ways) >= 2
    assert not built  # the ends are known, no path is built yet
    joint = [w for w in ways if not w.along]
    assert joint
    paths = [w.path() for w in joint]
    assert len(built) == len(joint)
    assert all(w.path() is path for w, path in zip(joint, paths, strict=True))  # built once
    assert len(built) == len(joint)
    path = next(path for path in paths if path is not None)
    np.testing.assert_allclose(path[0], q0)
    # every end, and every built path's end, is an IK solution of the transit's end
    # pose; the ends are distinct branches
    T_end = board_compile.tool_poses(CELL, p[-1:], q_pt[-1:])[0]
    np.testing.assert_allclose(arm.fk(path[-1]), T_end, atol=1e-6)
    for w in ways:
        np.testing.assert_allclose(arm.fk(w.end), T_end, atol=1e-6)
    for a, b in itertools.combinations(ways, 2):
        assert np.abs(a.end - b.end).max() > 0.3


def test_a_search_goes_on_where_it_stopped_and_spends_only_its_random_seeds():
    arm, p, q_pt = _first_approach()
    q0 = np.asarray(arm.q_home, dtype=float)
    where = ["test"] * len(p)
    tries = []

    def counted():
        for item in board_compile._transit_ways(arm, CELL, p, q_pt, q0, where, seeds=20):
            tries.append(item[1])
            yield item

    search = counted()
    first = board_compile._more_ways(search, 2, 12)
    assert 1 <= len(first) <= 2
    assert sum(tries) <= 12
    more = board_compile._more_ways(search, 50, 100)  # the rest: 20 random seeds at most
    assert sum(tries) == 20
    ends = [w.end for w in first + more]
    for a, b in itertools.combinations(ends, 2):
        assert np.abs(a - b).max() > 0.3  # never a way it gave before
    assert board_compile._more_ways(search, 1, 1) == []


def test_a_compile_leaves_no_branches_to_the_next():
    # the branch memory warms the searches of one compile only: compiling twice gives
    # the same program
    job = jobs.load(BOARDS[1])
    a = compile_board_job(job, CELL)
    assert board_compile._BRANCHES  # the compile used it
    b = compile_board_job(job, CELL)
    np.testing.assert_array_equal(a.q["right"], b.q["right"])
    np.testing.assert_array_equal(a.q["left"], b.q["left"])


OTHER_LEADER_JOB = {
    # the left arm, on the first fixture's side, cannot route this one; the right can
    "kind": "board",
    "id": "LEADER-SWAP",
    "cell": "yumi-nist",
    "cable": {"length_m": 4.0, "diameter_mm": 5.0},
    "planner": "craft",
    "fixtures": [
        {"id": 0, "type": "connector", "grid": [21, 10]},
        {"id": 1, "type": "uclip", "grid": [17, 17]},
        {"id": 2, "type": "peg", "grid": [16, 4]},
        {"id": 3, "type": "connector", "grid": [12, 25]},
    ],
    "routing": [0, 1, 2, 3],
}


def test_where_the_planners_leader_cannot_make_a_step_the_other_arm_leads():
    from compiler.board.craft import default_leader
    from compiler.kinematics.ik import UnreachableError
    from compiler.pipeline import cell_checks
    from compiler.verify import verify

    job = jobs.parse(copy.deepcopy(OTHER_LEADER_JOB))
    first = default_leader(job)
    assert first == "left"
    with pytest.raises(UnreachableError):
        board_compile._compile_plan(job, CELL, build_board_plan(job, CELL, first))
    program = compile_board_job(job, CELL)
    assert verify(program, *cell_checks(CELL)).ok
    # the right arm routes the first fixture: it is the one moving in the first primitive
    s = program.segments
    first_primitive = next(k for k in range(len(s.kind)) if s.kind[k] == "bimanual")
    assert s.arm[first_primitive] == "right"


def _motion(n_step: int, kind: str, q_path: np.ndarray) -> board_compile._Motion:
    arm = ARMS["right"]
    return board_compile._Motion(
        n_step=n_step,
        step=board_compile.Step(kind, -1),
        moving=("right",),
        q_path=q_path,
        stops=board_compile.corner_stops(q_path),
        limits=arm.limits,
        tolerance=1e-4,
        caps=[(arm, 0.2)],
        holding=True,
        planned={},
        resting={},
        fingers={},
    )


def test_steps_timed_in_a_batch_each_get_their_stream_and_a_failure_names_its_step():
    from compiler.errors import PlanError
    from compiler.pipeline import motion_params

    params = motion_params(CELL)
    home = np.asarray(ARMS["right"].q_home, dtype=float)
    good = [
        _motion(k, "hold", home + np.outer(np.linspace(0, 0.05 * (k + 1), 12), np.ones(7)))
        for k in range(3)
    ]
    streams = board_compile._timed(good, params)
    for m in good:
        stream, cap = streams[id(m)]
        np.testing.assert_array_equal(stream.q[-1], m.q_path[-1])
        assert cap is not None and cap.shape == (len(m.q_path) - 1,)
    # a sample past a joint limit: the earliest failing step is named, by its own
    # number, though the batch timed first (the steps held at the cable pace) fails later
    hi = ARMS["right"].limits.position_hi
    bad_q = good[2].q_path.copy()
    bad_q[5, 0] = hi[0] + 0.1
    later = _motion(9, "unimanual", bad_q)
    bad = _motion(7, "lay", bad_q)
    bad.holding = False
    with pytest.raises(PlanError, match=r"^step 7 \(lay\): time parameterization: q_path"):
        board_compile._timed([good[0], later, bad, good[1]], params)


def test_a_step_stops_at_its_sharp_corners_only():
    corner_stops = board_compile.corner_stops
    # an L: 5 samples along joint 0, then 5 along joint 1; the corner is sample 4
    L = np.zeros((9, 7))
    L[:5, 0] = np.linspace(0.0, 0.1, 5)
    L[4:, 0] = 0.1
    L[4:, 1] = np.linspace(0.0, 0.1, 5)
    assert corner_stops(L) == [4]
    # a bend of 10 degrees per sample (an arc) is blended; of 25 degrees it stops
    for per_sample_deg, expected in ((10.0, []), (25.0, [1, 2, 3, 4])):
        a = np.radians(per_sample_deg) * np.arange(5)
        arc = np.zeros((6, 7))
        arc[1:, 0] = np.cumsum(np.cos(a))
        arc[1:, 1] = np.cumsum(np.sin(a))
        assert corner_stops(arc) == expected
    # a repeated sample has no direction: no stop next to it; short paths have none
    rest = np.vstack([L[:3], L[2:3], L[3:]])
    assert corner_stops(rest) == [5]
    assert corner_stops(L[:2]) == []


def test_a_boards_timed_steps_rest_at_their_stops_and_the_benchmark_gets_them():
    job = jobs.load(BOARDS[0])
    motions: list[board_compile.BoardMotion] = []
    program = compile_board_job(job, CELL, motions=motions)
    stops = [m[5] for m in motions]
    assert any(stops), "the primitives' sharp corners are stops"
    for q_path, *_, st in motions:
        assert st == board_compile.corner_stops(q_path)
    # the stream rests at each stop of a one-arm step: a tick sits on the stop's joints
    # and the next moves them by less than a hundredth of a degree
    rested = 0
    for q_path, *_, st in motions:
        if q_path.shape[1] != 7:
            continue  # both arms side by side
        for k in st:
            for arm in program.arms:
                q = program.q[arm]
                near = np.flatnonzero(np.abs(q - q_path[k]).max(axis=1) < 1e-6)
                if len(near):
                    i = int(near[0])
                    assert np.abs(q[i + 1] - q[i]).max() < 2e-4
                    rested += 1
    assert rested >= 5


def test_a_step_whose_corner_stops_cannot_be_timed_is_timed_blended(monkeypatch):
    import compiler.pipeline as pipeline
    from compiler.pipeline import motion_params

    params = motion_params(CELL)
    L = np.zeros((13, 7))
    L[:7, 0] = np.linspace(0.0, 0.12, 7)
    L[6:, 0] = 0.12
    L[6:, 1] = np.linspace(0.0, 0.12, 7)
    L += np.asarray(ARMS["right"].q_home, dtype=float)
    motions = [_motion(0, "unimanual", L), _motion(1, "unimanual", L + 0.01)]
    assert [m.stops for m in motions] == [[6], [6]]
    real = pipeline.timed_within_speed_batch
    calls = []

    def no_stops(q_paths, *args, stops=None, **kwargs):
        calls.append([list(s) for s in stops])
        if any(stops):
            raise ValueError("time parameterization: finite differences exceed the limits")
        return real(q_paths, *args, stops=stops, **kwargs)

    monkeypatch.setattr(pipeline, "timed_within_speed_batch", no_stops)
    streams = board_compile._timed(motions, params)
    # the batch, then each step alone with its stops, then without them
    assert calls == [[[6], [6]], [[6]], [[]], [[6]], [[]]]
    for m in motions:
        assert m.stops == []
        np.testing.assert_array_equal(streams[id(m)][0].q[-1], m.q_path[-1])


def _work_samples(arm_name: str, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The work-frame positions and point-frame quaternions of an arm's joint samples."""
    from scipy.spatial.transform import Rotation

    from compiler.kinematics.frames import T_base_work

    Tbw = T_base_work(CELL)
    T = np.array([ARMS[arm_name].fk(q) for q in qs])
    p = (T[:, :3, 3] - Tbw[:3, 3]) @ Tbw[:3, :3]
    R_point_tool = Rotation.from_quat(CELL.quat_xyzw_point_tool)
    R_work_tool = Rotation.from_matrix(Tbw[:3, :3].T @ T[:, :3, :3])
    return p, (R_work_tool * R_point_tool.inv()).as_quat()


def test_samples_are_added_where_the_joints_bow_off_the_tool_path():
    arm = ARMS["left"]
    q0 = np.array(CELL.data["arms"]["left"]["home_rad"], dtype=float)
    q1 = q0.copy()
    q1[0] += 0.3  # the base turns: the tool sweeps an arc, its chord's midpoint is off the line
    qs = np.array([q0, q1])
    p, quat = _work_samples("left", qs)
    chord = arm.tool_positions(0.5 * (qs[:1] + qs[1:]))[0]
    line = 0.5 * (arm.fk(q0)[:3, 3] + arm.fk(q1)[:3, 3])
    assert np.linalg.norm(chord - line) > 0.002
    budget = 0.0005
    ik = board_compile._IK_CRAFT
    out = board_compile._unbowed(CELL, ARMS, {"left": (p, quat, qs)}, budget, ik)
    p2, quat2, qs2 = out["left"]
    assert len(qs2) > 2 and len(p2) == len(quat2) == len(qs2)
    np.testing.assert_array_equal(qs2[[0, -1]], qs)  # the ends stay
    # every added sample reaches its pose: on the straight line between the ends
    T = np.array([arm.fk(q) for q in qs2])
    from compiler.kinematics.frames import T_base_work

    Tbw = T_base_work(CELL)
    np.testing.assert_allclose(T[:, :3, 3], p2 @ Tbw[:3, :3].T + Tbw[:3, 3], atol=1e-6)
    # and no chord's midpoint now strays more than the budget
    mids = arm.tool_positions(0.5 * (qs2[1:] + qs2[:-1]))
    lines = 0.5 * (T[1:, :3, 3] + T[:-1, :3, 3])
    assert np.linalg.norm(mids - lines, axis=1).max() <= budget
    # a path that does not bow comes back as it is
    same = {"left": (p2, quat2, qs2)}
    assert board_compile._unbowed(CELL, ARMS, same, budget, ik) is same


def test_a_board_whose_wrist_swings_between_samples_compiles_within_the_tool_tolerance():
    # a random layout (clips along a diagonal, a C-clip and a peg at the board's side):
    # a unimanual step's wrist swung 0.2 rad between two samples, taking the tool
    # 1.01 mm off its path between them; the compile now adds samples there
    from compiler.pipeline import cell_checks
    from compiler.verify import verify

    grids = [[7, 7], [8, 2], [14, 4], [21, 8], [28, 13], [21, 17], [28, 19], [26, 25]]
    types = ["connector", "uclip", "yclip", "uclip", "cclip", "peg", "yclip", "connector"]
    yaws = {1: -23.0, 2: 25.0, 3: 33.0, 6: 58.0}
    job = jobs.parse_board_job(
        {
            "kind": "board",
            "id": "WRIST",
            "cell": "yumi-nist",
            "planner": "craft",
            "cable": {"length_m": 3.5, "diameter_mm": 5.0},
            "fixtures": [
                {"id": i, "type": t, "grid": g, **({"yaw_deg": yaws[i]} if i in yaws else {})}
                for i, (g, t) in enumerate(zip(grids, types, strict=True))
            ],
            "routing": list(range(8)),
        }
    )
    program = compile_board_job(job, CELL)
    limits, fk = cell_checks(CELL)
    report = verify(program, limits, fk)
    assert report.ok, report.to_json()


def test_a_transit_no_way_carries_on_names_the_step_out_of_reach():
    # MOTORCYCLE from the board's near right-hand part: the initial grasp is in reach,
    # but from either leader, every IK branch of the first grasp runs out of reach in
    # the slide; the error names that step rather than the grasp alone
    from compiler.kinematics.ik import UnreachableError

    job = jobs.parse_board_job(
        {
            "kind": "board",
            "id": "NEAR",
            "cell": "yumi-nist",
            "planner": "motorcycle",
            "cable": {"length_m": 3.5, "diameter_mm": 5.0},
            "fixtures": [
                {"id": 0, "type": "connector", "grid": [8, 7]},
                {"id": 1, "type": "peg", "grid": [13, 6]},
                {"id": 2, "type": "peg", "grid": [14, 14]},
                {"id": 3, "type": "cclip", "grid": [20, 17]},
                {"id": 4, "type": "connector", "grid": [26, 18]},
            ],
            "routing": [0, -1, 2, -3, 4],
        }
    )
    with pytest.raises(UnreachableError) as err:
        compile_board_job(job, CELL)
    assert err.value.reason.startswith("step 0 (approach, fixture 0), arm ")
    assert "no yaw of the gripper carries the arm on until it lets go: step " in err.value.reason
    assert "(slide, fixture " in err.value.reason and err.value.reason.endswith("out of its reach")


def test_a_follower_whose_slide_is_out_of_reach_ahead_is_put_on_the_fallback():
    from compiler.board.craft import ArmKeys, Step
    from compiler.kinematics.ik import UnreachableError

    keys = ArmKeys(p=np.array([[0.10, 0.10, 0.04], [0.20, 0.10, 0.04]]), yaw=np.zeros(2))
    slide = Step("slide", 3, {"right": keys, "left": keys}, leader="right", sync=True)
    exc = UnreachableError("sample 4: tool pose out of reach")
    exc.sample = 4
    stuck = board_compile._Stuck(5, slide, exc)
    out = board_compile._no_way(
        "step 0 (approach, fixture 0), arm left", "left", stuck, 0.005, 0.05
    )
    assert isinstance(out, board_compile._FollowerOutOfReach)
    np.testing.assert_allclose(out.where_xy, [0.12, 0.10], atol=1e-9)  # sample 4 at 5 mm steps
    # the leader's own slide, or any other step, is named instead
    out = board_compile._no_way(
        "step 0 (approach, fixture 0), arm right", "right", stuck, 0.005, 0.05
    )
    assert not isinstance(out, board_compile._FollowerOutOfReach)
    assert out.reason.endswith("step 5 (slide, fixture 3) is out of its reach")
    none = board_compile._no_way(
        "step 0 (approach, fixture 0), arm right", "right", None, 0.005, 0.05
    )
    assert none.reason.endswith("no yaw of the gripper reaches the step")


@pytest.mark.parametrize("seed", [0, 1])
def test_no_transit_sweeps_its_tool_sideways_near_the_board(seed):
    # a retreat or approach that changes IK branch in joint space goes straight up (or
    # down) near the board: its open cage swung sideways there scoops the cable up
    from runtime.backends.sim import SimBackend

    job = jobs.load(next(p for p in BOARDS if p.name.startswith("12-")))
    with SimBackend(job, CELL, seed=seed) as sim:
        observed = sim.cable_initial_work
    program = compile_board_job(job, CELL, cable_xy=observed)
    Tbw = board_compile.T_base_work(CELL)
    seg = program.segments
    checked = 0
    for k, kind in enumerate(seg.kind):
        if str(kind) not in ("retreat", "approach"):
            continue
        k0 = round(float(seg.t0[k]) * program.rate_hz)
        k1 = round(float(seg.t1[k]) * program.rate_hz)
        for arm in [str(seg.arm[k])] if str(seg.arm[k]) else program.arms:
            q = program.q[arm][k0 : k1 + 1]
            p = (ARMS[arm].tool_positions(q) - Tbw[:3, 3]) @ Tbw[:3, :3]
            low_end = p[0] if p[0, 2] <= p[-1, 2] else p[-1]
            low = p[:, 2] < board_compile._LOW_M
            off = np.linalg.norm(p[low, :2] - low_end[:2], axis=1)
            assert off.size == 0 or off.max() <= board_compile._LOW_STRAY_M + 0.002, (k, arm)
            checked += 1
    assert checked >= 3


def test_the_leader_climbs_away_from_the_last_fixture_under_the_glide_slope():
    from compiler.board import craft

    a, b = np.array([0.10, 0.01, 0.006]), np.array([0.095, 0.229, 0.045])
    peg = np.array([0.13, 0.11, 0.0])
    pts, yaws = craft._climb(a, b, -1.85, 1.85, peg)
    p = np.array(pts)
    assert np.allclose(p[-1], b) and len(pts) == len(yaws) > 2
    dist = np.linalg.norm(p[:-1, :2] - peg[:2], axis=1)
    assert np.all(p[:-1, 2] <= a[2] + craft._RISE_SLOPE * dist + 1e-9)
    # beside the peg (3 cm off) it is below 20 mm, where the straight climb was at 25
    near = int(np.argmin(dist))
    assert p[near, 2] < 0.02
    # the yaw turns the shorter way round (through pi, not through 0)
    assert np.all(np.abs(np.diff(np.unwrap([-1.85, *yaws]))) < 0.2)
    # a climb away from the fixture that is under the slope already is left as it is
    far = np.array([0.5, 0.5, 0.0])
    kept, _ = craft._climb(a, b, 0.0, 0.0, far)
    assert len(kept) == 1 and np.allclose(kept[0], b)


def _cell_with(tmp_path, open_m: str | None) -> cells.Cell:
    """yumi-nist with ``gripper.open_m`` set (a YAML value), in a folder of its own."""
    root = tmp_path / "cells"
    shutil.copytree(cells.CELLS_DIR / "yumi-nist", root / "yumi-nist")
    path = root / "yumi-nist" / "cell.yaml"
    old = "  speed_m_s: 0.020\n"
    text = path.read_text()
    assert old in text and "\n  open_m:" not in text
    if open_m is not None:
        path.write_text(text.replace(old, f"{old}  open_m: {open_m}\n"))
    return cells.load("yumi-nist", root=root)


def test_the_gripper_opens_to_open_m_and_each_grip_takes_that_stroke(tmp_path):
    cell = _cell_with(tmp_path, "0.030")
    job = jobs.load(BOARDS[0])
    program = compile_board_job(job, cell)
    speed = float(cell.section("gripper")["speed_m_s"])
    closed = job.cable.diameter_m - float(cell.section("motion")["squeeze_m"])
    ticks = int(np.ceil((0.030 - closed) / speed * program.rate_hz)) + 1
    seg = program.segments
    grips = np.isin(seg.kind, ["grasp", "release"])
    assert grips.sum() == 3
    np.testing.assert_allclose(seg.t1[grips] - seg.t0[grips], (ticks - 1) / program.rate_hz)
    for arm in program.arms:
        g = program.gripper[arm]
        assert g.max() == pytest.approx(0.030) and g[0] == pytest.approx(0.030)
        assert g.min() == pytest.approx(closed)
    # the same plan at the whole stroke, only its grips longer
    whole = compile_board_job(job, CELL)
    assert max(whole.gripper[a].max() for a in whole.arms) == pytest.approx(0.05)
    saved = 3 * (0.05 - 0.030) / speed
    assert whole.duration_s - program.duration_s == pytest.approx(saved, abs=0.02)


@pytest.mark.parametrize("value", ["0.004", "0.060"])
def test_an_open_m_the_cable_cannot_pass_or_beyond_the_stroke_is_refused(tmp_path, value):
    cell = _cell_with(tmp_path, value)
    message = r"gripper\.open_m: .* must be wider than the cable"
    with pytest.raises(PlanError, match=message) as info:
        compile_board_job(jobs.load(BOARDS[0]), cell)
    assert info.value.field == "gripper.open_m"
