"""The ``egm`` backend against a loopback peer that plays the ABB controller's side."""

from __future__ import annotations

import re
import socket
import time

import numpy as np
import pytest

import cells
from compiler.errors import BackendError, DeviceFault, PacketLoss, ProtocolError
from runtime.backends.egm import DEFAULT_AXES, EgmBackend, egm_pb2, joint_map
from runtime.executor import Finished, Stopped, execute
from runtime.supervisor import StopReason

from .egm_peer import EgmPeerProcess, free_ports
from .programs import swing_program

CELL = cells.load("yumi-nist")
SENSOR, CONTROLLER, INTRUDER = "127.0.0.1", "127.0.0.2", "127.0.0.3"
STOP_TIME_S = float(CELL.section("hardware")["stop_time_s"])
# The test machine is shared (other processes may hold a core for tens of ms), so the
# step timeout is long here; the loss tolerances under test are the cell's, except on
# the clean runs, which tolerate a stall of the peer's process of up to 50 cycles.
SHARED = {"timeout_s": 0.5}
CLEAN = {"timeout_s": 0.5, "max_consecutive_lost": 50}


def home(arm: str) -> np.ndarray:
    return np.asarray(CELL.section("arms")[arm]["home_rad"], float)


def setup(seed: int = 0, backend_options=None, **peer_options):
    ports = free_ports(SENSOR, 2)
    arms = {"right": (ports[0], home("right")), "left": (ports[1], home("left"))}
    peer = EgmPeerProcess(
        arms, sensor_address=SENSOR, controller_address=CONTROLLER, seed=seed, **peer_options
    )
    backend = EgmBackend(
        bind_address=SENSOR,
        controller_address=CONTROLLER,
        ports={"right": ports[0], "left": ports[1]},
        **(backend_options or SHARED),
    )
    return peer, backend


def test_cell_axes_match_the_joint_names():
    # the cell's chain order 1, 2, 7, 3, 4, 5, 6 must be what hardware.egm says
    for arm, spec in CELL.section("arms").items():
        from_names = [int(re.search(r"_(\d)_[rl]$", j).group(1)) for j in spec["joints"]]
        axes = list(CELL.section("hardware")["egm"]["arms"][arm]["axes"])
        assert axes == from_names == list(DEFAULT_AXES), arm
    robot, external = joint_map(DEFAULT_AXES)
    assert robot == [0, 1, 3, 4, 5, 6] and external == [2]  # axis 7 is program joint 2


def test_messages_are_abbs_egm_proto():
    pb = egm_pb2()
    assert pb.DESCRIPTOR.package == "abb.egm" and pb.DESCRIPTOR.name == "egm.proto"
    fields = {f.name for f in pb.EgmSensor.DESCRIPTOR.fields}
    assert fields == {"header", "planned", "speedRef", "RAPIDtoRobot"}


def test_a_program_runs_with_joint_mapping_sequence_numbers_and_timing():
    program = swing_program("yumi-nist", seconds=1.0)
    peer, backend = setup(backend_options=CLEAN)
    with peer, backend:
        result = execute(program, backend)
        stats = backend.stats
        time.sleep(0.2)  # the peer takes in the last answer (a loaded machine is slow to)
    assert isinstance(result, Finished), result
    for arm, state in peer.result["arms"].items():
        # the peer saw every set-point in ABB axis order: the external joint is axis 7
        expected = np.rad2deg(program.q[arm][-1])
        np.testing.assert_allclose(state["cmd_deg"], expected, atol=1e-9, err_msg=arm)
        assert state["seq_errors"] == 0 and state["answers"] >= program.samples
        # the median answer well within one cycle of the robot's message
        assert np.median(state["latencies_s"]) < 0.002, arm
        assert stats[arm]["lost"] == 0 and stats[arm]["ignored"] == 0
    # tracking: the peer's 8 ms lag and one 4 ms cycle at 0.2 rad/s peak is 2.4 mrad;
    # a stale cycle or two (a stall of either process) adds 0.8 mrad each
    errors = result.tracking_error_rad
    assert max(errors.values()) < 0.025, errors
    arrivals = np.diff(stats["right"]["arrivals_s"])
    assert abs(np.median(arrivals) - 0.004) < 0.001


def test_datagrams_from_another_source_are_ignored():
    program = swing_program("yumi-nist", seconds=0.3)
    peer, backend = setup(backend_options=CLEAN)
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    intruder.bind((INTRUDER, 0))
    with peer, backend, intruder:
        bad = egm_pb2().EgmRobot()
        bad.header.seqno = 10**6
        bad.feedBack.joints.joints.extend([90.0] * 6)
        bad.feedBack.externalJoints.joints.append(90.0)
        for _ in range(20):
            intruder.sendto(bad.SerializeToString(), (SENSOR, backend.ports["right"]))
            intruder.sendto(b"junk", (SENSOR, backend.ports["left"]))
        result = execute(program, backend)
        stats = backend.stats
    assert isinstance(result, Finished), result
    assert stats["right"]["ignored"] == 20 and stats["left"]["ignored"] == 20


def test_sockets_bind_only_the_configured_address():
    peer, backend = setup()
    with peer, backend:
        for arm, port in backend.ports.items():
            ch = backend._channels[arm]
            assert ch.sock.getsockname() == (SENSOR, port)
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        with probe:  # the same port on another local address is still free
            probe.bind(("127.0.0.9", backend.ports["right"]))


def test_one_percent_loss_is_tolerated():
    program = swing_program("yumi-nist", seconds=1.5)
    peer, backend = setup(seed=4, backend_options=CLEAN, drop_probability=0.01)
    with peer, backend:
        result = execute(program, backend)
    assert isinstance(result, Finished), result
    assert peer.result["dropped"] > 0


def stopped_by(result, reason, detail):
    assert isinstance(result, Stopped), result
    if reason == StopReason.FEEDBACK_TIMEOUT and result.reason == StopReason.STALE_FEEDBACK:
        # both arms short of messages in turn: the stale answers ran out first
        assert re.search("not after the last answer", result.detail), result.detail
        return result
    assert result.reason == reason, (result.reason, result.detail)
    assert re.search(detail, result.detail), result.detail
    assert result.stop_s <= STOP_TIME_S, result.stop_s
    return result


@pytest.mark.parametrize(
    ("options", "reason", "detail"),
    [
        # 10 % loss: the loss rate or a run of lost cycles, whichever the timing shows first
        ({"drop_probability": 0.10}, StopReason.FEEDBACK_TIMEOUT, "lost|in a row"),
        ({"drop_window": (0.3, 0.35)}, StopReason.FEEDBACK_TIMEOUT, "in a row"),
        ({"kill_at": 0.3}, StopReason.FEEDBACK_TIMEOUT, "in a row"),
        ({"delay_at": (0.3, 0.03)}, StopReason.FEEDBACK_TIMEOUT, "in a row"),  # 7.5 cycles
        # not about loss: a stall of the shared machine must not stop these runs first
        ({"malformed_at": 0.3, "clean": True}, StopReason.BACKEND_ERROR, "malformed EGM"),
        ({"motors_off_at": 0.3, "clean": True}, StopReason.BACKEND_ERROR, "motors off"),
    ],
    ids=["drop-10pct", "burst-50ms", "killed", "delayed-30ms", "malformed", "motors-off"],
)
def test_faults_end_in_a_controlled_stop(options, reason, detail):
    program = swing_program("yumi-nist", seconds=1.5)
    options = dict(options)
    clean = options.pop("clean", False)
    peer, backend = setup(seed=2, backend_options=CLEAN if clean else None, **options)
    with peer, backend:
        result = execute(program, backend)
    stopped_by(result, reason, detail)
    assert result.log.phase.max() >= 1 or result.stop_method == "at rest"


def test_errors_name_the_fault():
    assert issubclass(PacketLoss, TimeoutError) and issubclass(ProtocolError, BackendError)
    assert issubclass(DeviceFault, BackendError)


def test_no_controller_means_open_fails():
    ports = free_ports(SENSOR, 2)
    backend = EgmBackend(
        bind_address=SENSOR,
        controller_address=CONTROLLER,
        ports={"right": ports[0], "left": ports[1]},
        open_timeout_s=0.05,
    )
    started = time.monotonic()
    with pytest.raises(BackendError, match="no EGM message"):
        backend.open()
    assert time.monotonic() - started < 1.0 and not backend.is_open
