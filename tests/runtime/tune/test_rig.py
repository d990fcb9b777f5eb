"""The tension rig: it holds the cable, tension follows the grip, the loop tracks, drops cost."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from controllers import w_target
from runtime.tune.errors import TuneError
from runtime.tune.optimise import ObjectiveWeights, scenario_cost
from runtime.tune.rig import LoopConfig, RigScenario


def _steady(trace, last_s: float = 0.4) -> tuple[float, float]:
    """Mean true tension and mean raw estimate over the last ``last_s`` [N]."""
    k = round(last_s / trace.dt_s)
    return float(trace.true_N[-k:].mean()), float(trace.raw_N[-k:].mean())


def test_tension_rises_monotonically_with_grip_tightness(
    slide: RigScenario, base: LoopConfig
) -> None:
    quiet = dataclasses.replace(slide, noise_std_N=0.0)
    w0 = w_target(quiet.diameter_m, base.squeeze_m)
    openings = [w0 + 0.0003, w0, w0 - 0.0003, w0 - 0.0006]  # loosest to tightest [m]
    tensions = []
    for w in openings:
        trace = quiet.evaluate(base, closed_loop=False, opening_m=w)
        assert trace.dropped_at_s is None, f"W = {w * 1e3:.2f} mm: the cable was dropped"
        hold = round(0.4 / trace.dt_s)
        assert np.all(trace.pinch_N[-hold:] > 0.05), f"W = {w * 1e3:.2f} mm: not pinched"
        true, raw = _steady(trace)
        # two methods: MuJoCo's contact forces and eq. 7 on the carriage's joint forces
        np.testing.assert_allclose(
            raw, true, atol=0.1, rtol=0.05, err_msg=f"W = {w * 1e3:.2f} mm: estimate vs truth"
        )
        tensions.append(true)
    assert tensions[0] > 0.2, tensions
    assert all(b > a + 0.2 for a, b in itertools.pairwise(tensions)), tensions


def test_closed_loop_with_the_cells_gains_beats_open_loop(
    slide: RigScenario, base: LoopConfig
) -> None:
    # a set-point well below what the feedforward opening W_target gives, and within the
    # PID's reach: 30 % of the way from what the widest opening it may command gives
    open_trace = slide.evaluate(base, closed_loop=False)
    held, _ = _steady(open_trace)
    widest = base.opening.limits(slide.diameter_m, 0.07).max_m
    loosest, _ = _steady(slide.evaluate(base, closed_loop=False, opening_m=widest))
    setpoint = round(loosest + 0.3 * (held - loosest), 2)
    assert loosest < 0.8 * held and setpoint > 0.3, (held, loosest)
    scenario = dataclasses.replace(slide, setpoints=((0.0, setpoint),), duration_s=2.0)
    closed = scenario.evaluate(base).metrics()
    opened = scenario.evaluate(base, closed_loop=False).metrics()
    assert closed.drops == 0
    assert closed.iae_rel < 0.6 * opened.iae_rel, (closed, opened)
    # the cell's gains are conservative: a clear gain in band time, not a tuned one
    assert closed.within_20pct > opened.within_20pct + 0.2, (closed, opened)


def test_a_drop_is_detected_and_penalised(slide: RigScenario, base: LoopConfig) -> None:
    hold = slide.evaluate(base, closed_loop=False)
    # fingers opened beyond the cable's diameter: nothing pinches it any more
    released = slide.evaluate(base, closed_loop=False, opening_m=slide.diameter_m + 0.0005)
    assert hold.metrics().drops == 0
    dropped = released.metrics()
    assert dropped.drops == 1 and released.dropped_at_s is not None
    assert released.t[-1] < released.t_end_s  # the run stopped at the drop
    assert dropped.within_20pct < 0.1
    weights = ObjectiveWeights()
    cost_drop = scenario_cost(dropped, weights)
    assert cost_drop == pytest.approx(
        dropped.iae_rel + weights.drop + weights.overshoot * dropped.overshoot
    )
    assert cost_drop > scenario_cost(hold.metrics(), weights) + 0.9 * weights.drop


def test_scenarios_refuse_bad_schedules(slide: RigScenario) -> None:
    with pytest.raises(TuneError, match="setpoints"):
        dataclasses.replace(slide, setpoints=((0.5, 3.0),))
    with pytest.raises(TuneError, match="speed_m_s"):
        dataclasses.replace(slide, speed_m_s=0.0)


@pytest.mark.parametrize("impratio, full", [(None, True), (1.0, False)])
def test_a_slow_slide_pulls_the_pads_full_friction_with_the_cells_impratio(
    cell, base: LoopConfig, impratio, full
) -> None:
    """Coulomb: a sliding grip pulls mu * (both pads' pinch). With MuJoCo's default
    impratio of 1 the cable creeps through a slow grip at a fraction of that."""
    from runtime.tune.scenarios import make_scenarios

    slow = make_scenarios(cell, ["slide-slow"])[0]
    assert isinstance(slow, RigScenario)
    slow = dataclasses.replace(slow, noise_std_N=0.0, duration_s=1.0)
    if impratio is not None:
        slow = dataclasses.replace(slow, rig=dataclasses.replace(slow.rig, impratio=impratio))
    trace = slow.evaluate(base, closed_loop=False, opening_m=0.001)
    late = trace.t > trace.t_on_s + 0.5
    coulomb = slow.rig.pad_friction * 2.0 * float(trace.pinch_N[late].mean())
    ratio = float(trace.true_N[late].mean()) / coulomb
    if full:
        assert 0.75 < ratio < 1.1, ratio
    else:
        assert ratio < 0.6, ratio
