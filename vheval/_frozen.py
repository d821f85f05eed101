"""A faster ``__init__`` for the frozen slots dataclasses built once per step or argument.

A frozen dataclass's generated ``__init__`` stores each field with ``object.__setattr__(self,
"name", value)`` (a global lookup, an attribute lookup and a call that looks the slot up by
name). :func:`fast_init` replaces it with one that calls each slot's own descriptor
(``Cls.__dict__["name"].__set__``): the same signature, defaults, values and class; later
assignments still raise ``FrozenInstanceError``. About 40% less time per object, measured in
docs/design/interpreter.md (Speed).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

__all__ = ["fast_init"]

T = TypeVar("T")


def fast_init(cls: type[T]) -> type[T]:
    """Decorator for a ``@dataclass(frozen=True, slots=True)`` class without ``__post_init__``,
    ``init=False``, keyword-only or ``InitVar`` fields or default factories (checked): its
    ``__init__`` stores through the slot descriptors."""
    if not dataclasses.is_dataclass(cls) or not cls.__dataclass_params__.frozen:  # type: ignore[attr-defined]
        raise TypeError(f"{cls.__name__}: fast_init needs a frozen dataclass")
    if hasattr(cls, "__post_init__"):
        raise TypeError(f"{cls.__name__}: fast_init does not run __post_init__")
    flds = dataclasses.fields(cls)
    if any(not f.init or f.kw_only for f in flds) or any(
            "InitVar" in str(t) for t in cls.__annotations__.values()):
        raise TypeError(f"{cls.__name__}: fast_init takes plain positional fields only")
    ns: dict[str, Any] = {}
    params, body = [], []
    for f in flds:
        if f.default_factory is not dataclasses.MISSING:
            raise TypeError(f"{cls.__name__}.{f.name}: fast_init has no default factories")
        ns[f"_set_{f.name}"] = cls.__dict__[f.name].__set__
        if f.default is dataclasses.MISSING:
            params.append(f.name)
        else:
            ns[f"_default_{f.name}"] = f.default
            params.append(f"{f.name}=_default_{f.name}")
        body.append(f"    _set_{f.name}(self, {f.name})")
    src = f"def __init__(self, {', '.join(params)}):\n" + "\n".join(body or ["    pass"]) + "\n"
    exec(src, ns)  # noqa: S102 - generated from the class's own field names, as dataclasses does
    init = ns["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init  # type: ignore[method-assign]
    return cls
