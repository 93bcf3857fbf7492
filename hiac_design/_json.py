"""JSON output: matrices as nested lists, non-finite numbers as null."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["fields_dict", "to_jsonable"]


def fields_dict(obj: Any, *, include: tuple[str, ...] = (),
                exclude: tuple[str, ...] = ()) -> dict[str, Any]:
    """A result dataclass as a dict: its fields (less ``exclude``) and the properties named in
    ``include``, values as they are (:func:`to_jsonable` makes them JSON)."""
    from dataclasses import fields

    out = {f.name: getattr(obj, f.name) for f in fields(obj) if f.name not in exclude}
    out.update({name: getattr(obj, name) for name in include})
    return out


def to_jsonable(obj: Any) -> Any:
    """numpy arrays to nested lists, complex numbers to [re, im], non-finite floats to null."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, complex | np.complexfloating):
        return [to_jsonable(float(obj.real)), to_jsonable(float(obj.imag))]
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        x = float(obj)
        return x if np.isfinite(x) else None
    return obj
