"""Field checks for the typed dataclasses (parameters, scenarios): every value has the annotated type,
numbers are real and finite, tuples have their length.  Bad input is a ``ValueError`` naming the field,
never a value that flows on into the physics (a bool taken for 1.0, a NaN, a 2-tuple indexed at 2)."""
from __future__ import annotations

import math
import numbers
from dataclasses import fields

_NUM = "float"


def _real(cls: str, name: str, x, integral: bool = False):
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise ValueError(f"{cls}.{name} must be a real number, got {x!r}")
    if integral:
        if isinstance(x, numbers.Integral):
            return int(x)
        raise ValueError(f"{cls}.{name} must be an integer, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"{cls}.{name} must be finite, got {x!r}")
    return v


def coerce_fields(obj) -> None:
    """Check (and normalise: numpy scalars → float, lists → tuples) every field of a frozen dataclass."""
    cls = type(obj).__name__
    for f in fields(obj):
        ann = str(f.type).replace(" ", "")
        v = getattr(obj, f.name)
        optional = ann.endswith("|None")
        base = ann[:-len("|None")] if optional else ann
        if v is None:
            if optional:
                continue
            raise ValueError(f"{cls}.{f.name} must not be None")
        if base == "float":
            out = _real(cls, f.name, v)
        elif base == "int":
            out = _real(cls, f.name, v, integral=True)
        elif base == "str":
            if not isinstance(v, str):
                raise ValueError(f"{cls}.{f.name} must be a string, got {v!r}")
            out = v
        elif base.startswith("tuple[") and base.endswith("]"):
            parts = base[6:-1].split(",")
            try:
                seq = list(v)
            except TypeError:
                raise ValueError(f"{cls}.{f.name} must be a sequence of {len(parts)} numbers, got {v!r}") from None
            if isinstance(v, (str, bytes)) or len(seq) != len(parts):
                raise ValueError(f"{cls}.{f.name} must have {len(parts)} entries, got {v!r}")
            out = tuple(_real(cls, f.name, x) for x in seq)
        else:
            continue                          # other types are checked by the class itself
        if out is not v:
            object.__setattr__(obj, f.name, out)
