"""Import on first use: a package's public names (PEP 562) and a hook that runs once a module has
been imported. Imports nothing beyond the standard library, so that ``import hubev_gym`` stays
cheap (docs/design.md §12)."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any


def lazy_getattr(package: str, names: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: ``names`` maps a public name to the module that
    defines it (imported at the first access); any other name that is a submodule of
    ``package`` is imported as such (``hubev_gym.config`` after a bare ``import hubev_gym``)."""

    def __getattr__(name: str) -> Any:
        if name in names:
            return getattr(importlib.import_module(names[name]), name)
        if not name.startswith("_") and importlib.util.find_spec(f"{package}.{name}") is not None:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__


class _Loader(importlib.abc.Loader):
    """Runs a module's own loader, then ``hook``."""

    def __init__(self, loader: importlib.abc.Loader, hook: Callable[[], None]):
        self.loader, self.hook = loader, hook

    def create_module(self, spec: Any) -> ModuleType | None:
        return self.loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self.loader.exec_module(module)
        self.hook()

    def __getattr__(self, name: str) -> Any:  # get_resource_reader, is_package, ...
        return getattr(self.loader, name)


class _AfterImport(importlib.abc.MetaPathFinder):
    """Finds ``name`` through the other finders, with :class:`_Loader` around its loader."""

    def __init__(self, name: str, hook: Callable[[], None]):
        self.name, self.hook = name, hook

    def find_spec(self, fullname: str, path: Any, target: Any = None) -> Any:
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            spec.loader = _Loader(spec.loader, self.hook)
        return spec


def when_imported(name: str, hook: Callable[[], None]) -> None:
    """Call ``hook()`` once the top-level module ``name`` is imported (at once if it is), before
    the import returns to whoever asked for it."""
    if name in sys.modules:
        hook()
    elif not any(isinstance(f, _AfterImport) and f.name == name for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport(name, hook))
