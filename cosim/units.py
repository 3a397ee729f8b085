"""Units at the mapping: a plant's declared unit turned into the controller's, once.

FMI declares a variable's unit by name with its base-unit exponents (kg, m, s, A, K, mol, cd,
rad) and ``factor`` / ``offset`` to them: ``value_SI = factor * value + offset``. The controller
works in rad/s (rates), m/s^2 (the accelerometer of eq. 3.2), N·m (friction torque) and the
normalized command u in [-1, 1]. :func:`conversion` checks that a mapped variable's unit has the
dimension its role needs and returns the gain and offset that bring it to the controller's
unit; the mapping's own ``gain`` / ``offset`` then apply on top (a sign, or a scale the plant
does not declare, such as the torque that ``u = 1`` means).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Unit", "ROLE_DIMENSIONS", "unit_definition", "conversion", "describe"]

_BASES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A declared unit: its name, base-unit exponents and the factor/offset to them."""

    name: str
    exponents: tuple[int, ...] = (0,) * len(_BASES)  # in the order of _BASES
    factor: float = 1.0
    offset: float = 0.0

    @classmethod
    def from_fmi(cls, unit) -> Unit:
        """From an FMPy ``Unit`` (model description unit definition)."""
        b = unit.baseUnit
        if b is None:
            return cls(str(unit.name))
        return cls(str(unit.name), tuple(int(getattr(b, k)) for k in _BASES), float(b.factor),
                   float(b.offset))

    def dimension(self) -> str:
        parts = [f"{k}^{e}" if e != 1 else k for k, e in zip(_BASES, self.exponents,
                                                            strict=True) if e]
        return "·".join(parts) or "1"


def unit_definition(model_description, name: str | None) -> Unit | None:
    """The unit ``name`` as the FMU's ``UnitDefinitions`` define it (base units, factor,
    offset); a name without a definition is a :class:`Unit` with no base units; None for no
    name."""
    if name is None:
        return None
    for u in getattr(model_description, "unitDefinitions", None) or ():
        if u.name == name and u.baseUnit is not None:
            return Unit.from_fmi(u)
    return Unit(name)


def _dims(**kw: int) -> tuple[int, ...]:
    return tuple(kw.get(k, 0) for k in _BASES)


#: the controller's unit per mapping role: (name, accepted exponent tuples); radians are
#: dimensionless in SI, so an angular rate may be declared as rad/s or as 1/s
ROLE_DIMENSIONS: dict[str, tuple[str, tuple[tuple[int, ...], ...]]] = {
    "feedback": ("rad/s", (_dims(rad=1, s=-1), _dims(s=-1))),
    "gyro": ("rad/s", (_dims(rad=1, s=-1), _dims(s=-1))),
    "rel_rate": ("rad/s", (_dims(rad=1, s=-1), _dims(s=-1))),
    "hull_rate": ("rad/s", (_dims(rad=1, s=-1), _dims(s=-1))),
    "accel": ("m/s2", (_dims(m=1, s=-2),)),
    "friction_torque": ("N.m", (_dims(kg=1, m=2, s=-2), _dims(kg=1, m=2, s=-2, rad=-1))),
}


def conversion(role: str, unit: Unit | None) -> tuple[float, float]:
    """``(gain, offset)`` from the plant's value to the controller's unit for ``role``.

    No declared unit, or a role without a physical unit (``u``, whose scale the mapping's own
    gain states), gives ``(1, 0)``. A unit of another dimension raises ValueError.
    """
    if unit is None or role not in ROLE_DIMENSIONS:
        return 1.0, 0.0
    want, dims = ROLE_DIMENSIONS[role]
    if unit.exponents == (0,) * len(_BASES) and unit.factor == 1.0 and unit.offset == 0.0:
        return 1.0, 0.0  # a name only (no base unit declared): nothing to convert
    if unit.exponents not in dims:
        raise ValueError(f"unit {unit.name!r} ({unit.dimension()}) is not a {want} quantity")
    return unit.factor, unit.offset


def describe(role: str, name: str, unit: Unit | None, gain: float, offset: float) -> str:
    """One line for ``cosim validate``: the variable, its unit and the conversion applied."""
    want = ROLE_DIMENSIONS.get(role, ("1",))[0] if role != "u" else "normalized command"
    u = f"[{unit.name}]" if unit is not None else "[no unit]"
    conv = "as is" if (gain, offset) == (1.0, 0.0) else (
        f"x {gain:.6g}" + (f" {'+' if offset >= 0 else '-'} {abs(offset):.6g}" if offset else ""))
    return f"{role:<16} {name} {u} -> {want} ({conv})"
