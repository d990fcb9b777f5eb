"""The simulation parameters of a cell (``sim:`` in ``cell.yaml``), validated.

Every value has a default, so a cell without a ``sim:`` section still simulates; a
cell overrides what it knows better (its gripper, its cables). Cable types: a job's
cable takes ``sim.cables.default`` unless the job names another type the cell lists.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Self

import cells
from compiler.errors import SimError

__all__ = [
    "SKIN_MASS_KG",
    "CableParams",
    "GripperParams",
    "ServoParams",
    "SimParams",
    "jaws_mass_kg",
    "sim_params",
]

SKIN_MASS_KG = 0.005
"""The moving mass of a finger pad on its silicone skin [kg] (critically damped)."""


def jaws_mass_kg(jaw_mass_kg: float, pad_stiffness_N_m: float) -> float:
    """Both jaws of a gripper with their pads' skins (none when rigid) [kg]."""
    skins = 2.0 * SKIN_MASS_KG if pad_stiffness_N_m > 0.0 else 0.0
    return 2.0 * jaw_mass_kg + skins


def _build(cls: Any, data: Mapping[str, Any] | None, where: str) -> Any:
    data = dict(data or {})
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise SimError(f"{where}: unknown key(s) {unknown}; known: {sorted(known)}", field=where)
    try:
        values = {}
        for key, value in data.items():
            cast: Any = type(getattr(cls, key, 0.0))  # the default's type: float or str
            values[key] = cast(value)
        make: Any = cls
        return make(**values)
    except (TypeError, ValueError) as exc:
        raise SimError(f"{where}: {exc}", field=where) from exc


def _positive(obj: Any, where: str, *, allow_zero: tuple[str, ...] = ()) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        ok = math.isfinite(value) and (value >= 0.0 if f.name in allow_zero else value > 0.0)
        if not ok:
            bound = ">= 0" if f.name in allow_zero else "> 0"
            raise SimError(f"{where}.{f.name}: must be {bound}, got {value!r}", field=where)


@dataclass(frozen=True)
class CableParams:
    """One cable type.

    Attributes:
        segment_m: longest distance between two cable nodes [m].
        mass_per_m_kg: linear density [kg/m].
        young_Pa: Young's modulus of the flex's elasticity [Pa] (bending stiffness).
        damping: the flex's elastic damping [s].
        friction: sliding friction against fixtures and the board.
    """

    segment_m: float = 0.04
    mass_per_m_kg: float = 0.03
    young_Pa: float = 1.0e7
    damping: float = 0.002
    friction: float = 0.4

    def __post_init__(self) -> None:
        _positive(self, "sim.cables", allow_zero=("damping",))


@dataclass(frozen=True)
class GripperParams:
    """The simulated gripper.

    Attributes:
        kind: ``cage`` (bars around the cable that it slides through, the CRAFT
            gripper's rollers) or ``fingers`` (two parallel pads that pinch it).
        clearance_ratio: a cage's inner width when closed, in cable diameters.
        bar_radius_m: radius of a cage's side bars [m].
        bottom_bar_radius_m: radius of a cage's bottom bars [m]: thin rods that
            slide under a cable lying on the board as the jaws close.
        length_m: length of the bars or pads along the cable [m].
        friction: friction of the gripper's contact surfaces (they win over the
            cable's: MuJoCo takes the friction of the geom with the higher priority).
        jaw_mass_kg: mass of one jaw [kg].
        servo_hz: bandwidth of the jaw position servo [Hz].
        pad_stiffness_N_m: fingers only: the stiffness of each pad's silicone skin
            (the tactile sensor's taxel chambers) between the cable and the jaw
            [N/m]; 0 makes the pads rigid on the jaws.
        pad_travel_m: fingers only: how far the skin compresses before the jaw's
            rigid face takes the load [m].
    """

    kind: str = "cage"
    clearance_ratio: float = 1.5
    bar_radius_m: float = 0.002
    bottom_bar_radius_m: float = 0.001
    length_m: float = 0.03
    friction: float = 0.05
    jaw_mass_kg: float = 0.05
    servo_hz: float = 20.0
    pad_stiffness_N_m: float = 0.0
    pad_travel_m: float = 0.0015

    def __post_init__(self) -> None:
        if self.kind not in ("cage", "fingers"):
            raise SimError(
                f"sim.gripper.kind: {self.kind!r}; known: cage, fingers", field="sim.gripper"
            )
        _positive(self, "sim.gripper", allow_zero=("pad_stiffness_N_m",))

    @property
    def jaws_kg(self) -> float:
        """Both jaws with their pads' skins (fingers only) [kg]."""
        skin = self.pad_stiffness_N_m if self.kind == "fingers" else 0.0
        return jaws_mass_kg(self.jaw_mass_kg, skin)


@dataclass(frozen=True)
class ServoParams:
    """The arms' joint position servos (PD with velocity feed-forward).

    Attributes:
        bandwidth_hz: closed-loop natural frequency of each joint [Hz].
        damping_ratio: of each joint's loop.
        armature: rotor inertia added to each joint [kg m^2].
    """

    bandwidth_hz: float = 25.0
    damping_ratio: float = 1.0
    armature: float = 0.01

    def __post_init__(self) -> None:
        _positive(self, "sim.servo", allow_zero=("armature",))


@dataclass(frozen=True)
class SimParams:
    """A cell's ``sim:`` section.

    Attributes:
        timestep_s: the physics step [s]; the program's tick must be a whole number
            of steps.
        fixture_height_m: height of pegs, clips and clamps above the board [m].
        settle_s: how long the cable settles after the program, grippers open [s].
        contact_solref_s: contact time constant [s] (about twice the timestep).
        impratio: MuJoCo's ratio of the frictional to the normal constraints'
            impedance (elliptic cones): above 1 a grip creeps less while it should
            stick, and slides at its full friction at low speeds.
        cables: cable types by name; ``default`` is always present.
        gripper: the simulated gripper.
        servo: the arms' servos.
    """

    timestep_s: float = 0.002
    fixture_height_m: float = 0.03
    settle_s: float = 1.0
    contact_solref_s: float = 0.004
    impratio: float = 1.0
    cables: Mapping[str, CableParams] = field(default_factory=lambda: {"default": CableParams()})
    gripper: GripperParams = field(default_factory=GripperParams)
    servo: ServoParams = field(default_factory=ServoParams)

    def __post_init__(self) -> None:
        _positive(self, "sim", allow_zero=("settle_s",))

    def cable(self, kind: str | None = None) -> CableParams:
        """The parameters of a cable type (``None``: the default)."""
        name = kind or "default"
        if name not in self.cables:
            raise SimError(
                f"cable type {name!r} is not in the cell's sim.cables; "
                f"known: {sorted(self.cables)}",
                field="cable",
            )
        return self.cables[name]

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> Self:
        """Parse a ``sim:`` section (``None``: all defaults)."""
        raw = dict(data or {})
        cables_raw = raw.pop("cables", None) or {}
        if not isinstance(cables_raw, Mapping):
            raise SimError("sim.cables: expected a mapping of cable type to parameters")
        cables = {str(k): _build(CableParams, v, f"sim.cables.{k}") for k, v in cables_raw.items()}
        cables.setdefault("default", CableParams())
        gripper = _build(GripperParams, raw.pop("gripper", None), "sim.gripper")
        servo = _build(ServoParams, raw.pop("servo", None), "sim.servo")
        top = _build(cls, raw, "sim")
        return cls(
            timestep_s=top.timestep_s,
            fixture_height_m=top.fixture_height_m,
            settle_s=top.settle_s,
            contact_solref_s=top.contact_solref_s,
            impratio=top.impratio,
            cables=cables,
            gripper=gripper,
            servo=servo,
        )


def sim_params(cell: cells.Cell) -> SimParams:
    """The ``sim:`` section of a cell, validated (``SimError`` names the key)."""
    try:
        return SimParams.from_mapping(cell.section("sim"))
    except SimError as exc:
        raise SimError(f"cell {cell.name}: {exc}", field="sim") from exc
