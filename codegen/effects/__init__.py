"""The effect library: every module here (but ``base``) defines one ``EFFECT``.

An effect is one module with a subclass of ``base.Effect`` and a module-level
``EFFECT = MyEffect()``. A user's own effects live outside: ``library(extra_folders)``
(or ``python -m codegen --effects DIR``) loads the ``*.py`` files of each folder
the same way.

The parameter vector is an ABI, so the order is fixed by where an effect comes
from and when it joined, never by its name alone:

- the library's first effects (``FIRST``, by module name) have their parameters
  after the paper's hydrodynamic ones, where they were when the vector was first
  written (as in generated/manifest.json);
- every library effect added since is listed in ``APPENDED``, in the order it
  joined; its parameters go at the end of the library block, after the spine, so
  that it moves no index a user's code or data hold. A module of this package that
  is in neither list is refused: adding a library effect means appending its name
  to ``APPENDED``;
- a user's effects come after all of them, folder by folder in the order given and
  by file name within a folder, their parameters at the very end of the vector.
  Adding one moves no library parameter, and neither does one the library gains later.

A broken effect file is refused before any derivation with an ``EffectError``
whose message is one line naming the file.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import sys
from collections.abc import Sequence
from pathlib import Path

from codegen.effects.base import Effect
from codegen.parameters import CPG, DRIVE, HYDRO, MARKER, SPINE, STATE, Param, layout

#: Module-name prefix of effects loaded from user folders (not importable by name).
USER_PREFIX = "werofi_user_effects"
#: The library's effects of the first parameter vector, by module name: their parameters
#: sit between the hydrodynamics and the CPG. Frozen: the vector is an ABI.
FIRST = ("fin_aoa_force", "head_yaw_damping", "lateral_added_mass", "pf_damping", "servo_delay", "water_current")
#: Library effects added since, in the order they joined: their parameters follow the spine.
#: A new library effect is appended here (never inserted), so that no index moves.
APPENDED = ("servo_bandwidth",)


class EffectError(ValueError):
    """An effect file that cannot be used; the message is one line naming the file."""


def library(extra_folders: Sequence[Path] = ()) -> tuple[Effect, ...]:
    """The library's effects in ABI order (``FIRST``, then ``APPENDED``), then those of ``extra_folders``."""
    found = [_effect(importlib.import_module(f"{__name__}.{name}"), name) for name in _library_modules()]
    for k, folder in enumerate(extra_folders):
        folder = Path(folder)
        if not folder.is_dir():
            raise EffectError(f"{folder}: no such effect folder")
        for path in sorted(folder.glob("*.py")):
            found.append(_effect(_load_file(path, f"{USER_PREFIX}.f{k}_{path.stem}"), str(path)))
    effects = tuple(found)
    check(effects)
    return effects


def _library_modules() -> list[str]:
    """The library's effect modules in ABI order; refuses a module listed in neither FIRST nor APPENDED."""
    present = {info.name for info in pkgutil.iter_modules(__path__)}
    present -= {name for name in present if name == "base" or name.startswith("_")}
    order = FIRST + APPENDED
    unlisted = sorted(present - set(order))
    if unlisted:
        raise EffectError(
            f"{Path(__file__).with_name(unlisted[0] + '.py')}: a library effect must be appended to APPENDED in "
            f"{Path(__file__)} (its parameters then go at the end of the library block, moving no index)"
        )
    missing = [name for name in order if name not in present]
    if missing:
        raise EffectError(f"{Path(__file__)}: FIRST/APPENDED name {missing[0]!r}, which is no module of the library")
    return list(order)


def _load_file(path: Path, module_name: str) -> object:
    """Import one effect file, turning whatever goes wrong into a one-line EffectError."""
    try:
        spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # so that origin() and dataclasses find it
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        sys.modules.pop(module_name, None)
        raise EffectError(f"{path}: syntax error at line {exc.lineno}: {exc.msg}") from None
    except Exception as exc:  # any error while importing a user's file is that file's problem
        sys.modules.pop(module_name, None)
        raise EffectError(f"{path}: importing it raised {type(exc).__name__}: {one_line(exc)}") from None
    return module


def _effect(module: object, where: str) -> Effect:
    effect = getattr(module, "EFFECT", None)
    if effect is None:
        raise EffectError(f"{where}: defines no EFFECT (expected EFFECT = <an Effect instance>)")
    if not isinstance(effect, Effect):
        raise EffectError(f"{where}: EFFECT is a {type(effect).__name__}, not an instance of an Effect subclass")
    return effect


def one_line(exc: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(exc).split()) or type(exc).__name__


def origin(effect: object) -> str:
    """The file an effect was defined in (for error messages), or its module's name."""
    module = sys.modules.get(type(effect).__module__)
    return getattr(module, "__file__", None) or type(effect).__module__


def is_library(effect: Effect) -> bool:
    """Whether ``effect`` is one of the library's own (a module of this package)."""
    return type(effect).__module__.rpartition(".")[0] == __name__


def _is_first(effect: Effect) -> bool:
    """Whether ``effect`` is one of the library's first effects (parameters before the CPG's)."""
    module, _, name = type(effect).__module__.rpartition(".")
    return module == __name__ and name in FIRST


def check(effects: Sequence[Effect]) -> None:
    """Refuse effects whose metadata cannot go into the model: names, parameters, clashes."""
    reserved = {q.name: "a library parameter" for q in HYDRO + CPG + DRIVE + MARKER + SPINE}
    reserved |= {name: "a state variable" for name in STATE}
    names: dict[str, str] = {}
    for eff in effects:
        where = origin(eff)
        if not isinstance(eff, Effect):
            raise EffectError(f"{where}: {eff!r} is not an instance of an Effect subclass")
        name = getattr(type(eff), "name", None)
        if not isinstance(name, str) or not name.isidentifier():
            raise EffectError(f"{where}: the effect's name must be an identifier string, got {name!r}")
        if name in names:
            raise EffectError(f"{where}: effect name {name!r} is already used by {names[name]}")
        names[name] = where
        params = getattr(type(eff), "parameters", None)
        if not isinstance(params, tuple) or not all(isinstance(q, Param) for q in params):
            raise EffectError(f"{where}: parameters must be a tuple of Param (use effect_param), got {params!r}")
        if not isinstance(eff.reveal, str):
            raise EffectError(f"{where}: reveal must be a string, got {eff.reveal!r}")
        for q in params:
            if not isinstance(q.name, str) or not q.name.isidentifier():
                raise EffectError(f"{where}: parameter name {q.name!r} is not an identifier")
            if q.name in reserved:
                raise EffectError(f"{where}: parameter {q.name!r} clashes with {reserved[q.name]}")
            reserved[q.name] = f"a parameter of effect {name!r} ({where})"


def parameter_layout(effects: Sequence[Effect]) -> tuple[Param, ...]:
    """The parameter vector for ``effects``: the library's in their ABI places, a user's at the end."""
    check(effects)
    ordered = in_layout_order(effects)
    first = tuple(q for e in ordered if _is_first(e) for q in e.parameters)
    appended = tuple(q for e in ordered if is_library(e) and not _is_first(e) for q in e.parameters)
    user = tuple(q for e in ordered if not is_library(e) for q in e.parameters)
    return layout(first, appended, user)


def in_layout_order(effects: Sequence[Effect]) -> tuple[Effect, ...]:
    """``effects`` in the order of their parameters in ``parameter_layout``: the library's in ABI order, then a user's.

    A user's effects keep the order given (folder by folder, as ``library`` loads them).
    """
    rank = {name: k for k, name in enumerate(FIRST + APPENDED)}
    lib = sorted((e for e in effects if is_library(e)), key=lambda e: rank[type(e).__module__.rpartition(".")[2]])
    return tuple(lib) + tuple(e for e in effects if not is_library(e))
