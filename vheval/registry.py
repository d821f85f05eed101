"""A generic, lazily-loading plugin registry.

Entries are ``"package.module:attr"`` strings resolved on first use, so that listing or
``vheval --help`` never imports heavy back-ends (torch, transformers). Third-party packages add
entries through Python entry points (group names such as ``vheval.sum`` / ``vheval.apm``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Generic, TypeVar

from vheval.errors import ConfigError

__all__ = ["Registry"]

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class _Entry:
    target: str
    """``module:attr`` path, or empty when ``obj`` is given directly."""
    help: str
    """One line shown by listings."""


class Registry(Generic[T]):
    """Name -> factory registry with lazy imports and entry-point discovery.

    Example:
        >>> reg: Registry[object] = Registry("demo")
        >>> reg.add("json", "json:dumps", help="stdlib json")
        >>> reg.get("json")([1])
        '[1]'
    """

    def __init__(self, kind: str, entry_point_group: str | None = None) -> None:
        self.kind = kind
        self.group = entry_point_group
        self._entries: dict[str, _Entry] = {}
        self._loaded: dict[str, T] = {}
        self._plugins_scanned = False

    def add(self, name: str, target: str | T, *, help: str = "") -> None:
        """Register ``name``; ``target`` is ``"module:attr"`` (lazy) or the object itself."""
        key = name.lower()
        if isinstance(target, str):
            self._entries[key] = _Entry(target, help)
            self._loaded.pop(key, None)
        else:
            self._entries[key] = _Entry("", help)
            self._loaded[key] = target

    def register(self, name: str, *, help: str = "") -> Callable[[T], T]:
        """Decorator form of :meth:`add`."""

        def deco(obj: T) -> T:
            self.add(name, obj, help=help)
            return obj

        return deco

    def _scan_plugins(self) -> None:
        if self._plugins_scanned or not self.group:
            return
        self._plugins_scanned = True
        for ep in entry_points(group=self.group):
            if ep.name.lower() not in self._entries:
                self._entries[ep.name.lower()] = _Entry(ep.value, f"plugin from {ep.value}")

    def names(self) -> list[str]:
        """All registered names, built-ins and plugins, sorted."""
        self._scan_plugins()
        return sorted(self._entries)

    def help(self, name: str) -> str:
        self._scan_plugins()
        return self._entries[name.lower()].help

    def __contains__(self, name: object) -> bool:
        self._scan_plugins()
        return isinstance(name, str) and name.lower() in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def get(self, name: str) -> T:
        """Resolve ``name``, importing its module on first use.

        Raises:
            ConfigError: unknown name (the message lists the known ones) or a broken target.
        """
        key = name.lower()
        self._scan_plugins()
        if key in self._loaded:
            return self._loaded[key]
        entry = self._entries.get(key)
        if entry is None:
            raise ConfigError(
                f"unknown {self.kind} {name!r}",
                hint=f"choose one of: {', '.join(self.names()) or '(none registered)'}",
            )
        module_name, _, attr = entry.target.partition(":")
        try:
            obj = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(
                f"{self.kind} {name!r} points at {entry.target!r}, which cannot be loaded: {exc}",
                hint="install the package that provides it (for model back-ends: "
                "pip install 'vheval[models]')",
            ) from exc
        self._loaded[key] = obj
        return obj  # type: ignore[no-any-return]
