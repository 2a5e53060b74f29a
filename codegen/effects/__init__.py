"""The effect library: every module here (but ``base``) defines one ``EFFECT``.

A user adds an effect by writing one more module with a subclass of
``base.Effect`` and a module-level ``EFFECT = MyEffect()``, then ``make codegen``.
Effect files may also live outside the repo: ``WEROFI_EXTRA_EFFECTS`` lists folders
(separated by ``os.pathsep``) whose ``*.py`` files are loaded the same way.
Effects are ordered by module name; that order fixes their parameters' place in
the parameter vector (written to generated/manifest.json).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import pkgutil
from pathlib import Path

from codegen.effects.base import Effect


def library() -> tuple[Effect, ...]:
    """All effects found in this package, ordered by module name."""
    modules = {
        info.name: lambda n=info.name: importlib.import_module(f"{__name__}.{n}")
        for info in pkgutil.iter_modules(__path__)
        if info.name != "base" and not info.name.startswith("_")
    }
    for folder in filter(None, os.environ.get("WEROFI_EXTRA_EFFECTS", "").split(os.pathsep)):
        for path in sorted(Path(folder).glob("*.py")):
            if path.stem in modules:
                raise ValueError(f"effect module {path} has the name of an existing effect module")
            modules[path.stem] = lambda p=path: _load_file(p)
    found = []
    for name in sorted(modules):
        effect = getattr(modules[name](), "EFFECT", None)
        if not isinstance(effect, Effect):
            raise TypeError(f"effect module {name}.py must define EFFECT = <an Effect instance>")
        found.append(effect)
    names = [e.name for e in found]
    if len(set(names)) != len(names):
        raise ValueError(f"effect names must be unique, got {names}")
    return tuple(found)


def _load_file(path: Path) -> object:
    spec = importlib.util.spec_from_file_location(f"codegen.effects.{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
