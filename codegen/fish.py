"""A fish description file (TOML) read and validated into a ``Chain``, before any derivation.

The format (docs/fishes.md has it in full, with both shipped fishes as examples): top-level
``format = 1``, ``name``, ``symbol`` (the C's file stem and prefix), ``density``; tables
``[amplitude]`` (``scale``: what a tail-tip amplitude scales) and ``[marker]``; and arrays
of tables, one entry per thing, in chain order:

    [[coefficient]]  an identified parameter: name, kind (added_mass, friction, drag, stiffness), value
    [[link]]         name, mass, length, width, height; cm, area_x, area_y, inertia (or a box), and
                     the coefficients acting on it: friction, drag (added_mass: the one of its kind)
    [[joint]]        name, type (arc, servo, passive), parent, child; arc: input, spine;
                     servo: input, servo; passive: coordinate, stiffness
    [[servo]]        name, drive (cpg: oscillator, gain; sine: amplitude, phase, bias; hold: angle),
                     torque_limit, power_limit (default 1.0 N m and 12 W), speed_limit, angle_limit
    [[wire]]         name, servo, gain, spans (the arc joints it runs along)
    [[drive]]        a drive gain: name, value, description
    [[spine]]        an arc's bending stiffness: name, value, description

Dimensional values are strings with their unit (units.py); dimensionless ones bare numbers.
Everything is checked here and a problem is one ``FishError`` line naming the file and the
key: a missing field, a value of the wrong sign, a joint type that does not exist, a name
used twice, a unit in the wrong place, an unknown key, a chain that is not serial, a wire
that does not end on its arc, a parameter nothing uses. Nothing here imports SymPy.
"""

from __future__ import annotations

import functools
import tomllib
from pathlib import Path

from codegen.chain import Chain
from codegen.fish_parts import amplitude, check_serial, links, marker, params, servos, wires
from codegen.fish_tables import FishError, Names, Table, array, ident, one_line_text, positive

#: The shipped fishes: the repository's fishes/ in a checkout, the package's copy in a wheel.
_HERE = Path(__file__).resolve()
FISHES = next(
    (d for d in (_HERE.parents[1] / "fishes", _HERE.parent / "fishes") if d.is_dir()), _HERE.parents[1] / "fishes"
)
LIBRARY_FISH = "werofi.toml"
FORMAT = 1


def load_fish(path: str | Path) -> Chain:
    """The chain of the description file ``path``; a one-line ``FishError`` for anything wrong with it."""
    path = Path(path)
    where = str(path)
    try:
        doc = tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise FishError(f"{where}: no such fish description file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FishError(f"{where}: cannot be read ({type(exc).__name__}: {' '.join(str(exc).split())})") from None
    except tomllib.TOMLDecodeError as exc:
        raise FishError(f"{where}: not TOML: {' '.join(str(exc).split())}") from None
    return _chain(where, doc)


def _format(v: object) -> int:
    if v != FORMAT or isinstance(v, bool):
        raise ValueError(f"this reader knows format {FORMAT}, got {v!r}")
    return FORMAT


def _chain(path: str, doc: dict) -> Chain:
    top = Table(path, "", doc)
    top.take("format", _format)
    name = top.take("name", one_line_text)
    symbol = top.take("symbol", ident, required="the C's file stem and symbol prefix, e.g. 'werofi'")
    rho = top.take("density", positive("density"), required="the water's, e.g. '1000 kg/m^3'")
    top.seen |= {"coefficient", "link", "joint", "servo", "wire", "drive", "spine", "amplitude", "marker"}
    top.done()
    names = Names(path)
    hydro, drive, spine, kinds = params(path, doc, names)
    link_tables = array(path, doc, "link")
    joint_tables = array(path, doc, "joint", required=len(link_tables) > 1)
    servo_list = servos(path, doc, names, {q.name for q in drive})
    chain_links = links(path, link_tables, joint_tables, names, kinds, spine, servo_list)
    wire_list = wires(path, doc, names, chain_links, servo_list, drive)
    chain = Chain(
        name=name,
        links=chain_links,
        rho=rho,
        servos=servo_list,
        wires=wire_list,
        hydro=hydro,
        drive=drive,
        marker=marker(path, doc),
        spine=spine,
        stem=symbol,
        amplitude=amplitude(path, doc, drive),
        source=path,
    )
    check_serial(path, chain)
    return chain


@functools.cache
def library_fish() -> Chain:
    """WE-Rofi, the library fish: ``fishes/werofi.toml``."""
    return load_fish(FISHES / LIBRARY_FISH)


def __getattr__(name: str) -> object:
    # WEROFI, the library fish, is read from its file on first use (importing this module reads nothing).
    if name == "WEROFI":
        return library_fish()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FISHES", "FishError", "library_fish", "load_fish"]  # and WEROFI, read on first use
