"""World positions of body points rigid on a link, and their exact sensitivities.

A body point (docs/data.md, ``[points]``) sits at ``at`` = (a_x, a_y) in the frame C_i of
link i; the tail tip of WE-Rofi is (l3, 0) on link 3. From each state the compiled model
gives every link's start joint P_i and axis e_i = (cos theta_i, sin theta_i) in the world
(generated ``<prefix>frames_sens``, codegen/frames.py), so

    r = P_i + a_x e_i + a_y S e_i,         dr/dtheta = dP_i + a_x de_i + a_y S de_i,

S the 90-degree turn, with dP_i, de_i the derivative along the sensitivities (S, P) that
``CompiledModel.simulate_sens`` integrates (P = d p[sens_parameters] / d theta, as there).
Only rigid links carry points: on an arc's chord a point would slide along the bending
arc, so the manifest's ``frames.rigid`` (links 0 and 3 of WE-Rofi) is the list accepted.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the data reader imports BodyPoint without the compiled model (and CasADi)
    from werofi_cg.model.compiled import CompiledModel


@dataclass(frozen=True)
class BodyPoint:
    """A tracked point rigid on link ``link`` at ``at`` [m] in that link's frame (X toward the tail)."""

    name: str
    link: int
    at: tuple[float, float]


def rigid_links(model: CompiledModel) -> tuple[int, ...]:
    """Indices of the links a point may ride on (the manifest's ``frames.rigid``); () without frames."""
    return tuple(model.manifest.get("frames", {}).get("rigid", ()))


def link_names(model: CompiledModel) -> tuple[str, ...]:
    """The links in order, as the chain names them (L0 ... L3 for WE-Rofi)."""
    return tuple(model.manifest.get("frames", {}).get("links", ()))


@functools.cache
def _loop(model: CompiledModel) -> ctypes._CFuncPtr:
    """``<prefix>frames_sens`` of the model's library (GIL released during the call)."""
    name = model.manifest.get("loops", {}).get("frames_sens")
    if name is None:
        raise ValueError(f"{model.generated}: the generated model has no frames_sens (regenerate it: make codegen)")
    fn = getattr(ctypes.CDLL(str(model.library)), name)
    dptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    fn.argtypes = [ctypes.c_long, dptr, dptr, dptr, dptr, dptr, dptr, dptr, dptr]
    fn.restype = None
    return fn


def frames_sens(
    model: CompiledModel, xs: np.ndarray, ss: np.ndarray, p: np.ndarray, dp: np.ndarray
) -> dict[str, np.ndarray]:
    """Every link's joint and axis at states ``xs`` (n, nx) with sensitivities ``ss`` (n, sens_states, K).

    Returns origin, axis (n, n_links, 2) and their sensitivities dorigin, daxis
    (n, n_links, 2, K); ``dp`` as in ``CompiledModel.simulate_sens``.
    """
    xs = np.ascontiguousarray(xs, dtype=float)
    n, k, links = xs.shape[0], model.sens_directions, len(link_names(model))
    out = {key: np.zeros((n, 2 * links)) for key in ("origin", "axis")}
    out |= {key: np.zeros((n, 2 * links, k)) for key in ("dorigin", "daxis")}
    _loop(model)(
        n,
        xs,
        np.ascontiguousarray(ss, dtype=float),
        np.ascontiguousarray(p, dtype=float),
        np.ascontiguousarray(dp, dtype=float),
        out["origin"],
        out["dorigin"],
        out["axis"],
        out["daxis"],
    )
    return {
        "origin": out["origin"].reshape(n, links, 2),
        "axis": out["axis"].reshape(n, links, 2),
        "dorigin": out["dorigin"].reshape(n, links, 2, k),
        "daxis": out["daxis"].reshape(n, links, 2, k),
    }


def _check(model: CompiledModel, points: Sequence[BodyPoint]) -> None:
    rigid = rigid_links(model)
    for pt in points:
        if pt.link not in rigid:
            raise ValueError(f"point {pt.name!r}: link {pt.link} is not rigid; points ride on links {rigid}")


def _place(origin: np.ndarray, axis: np.ndarray, points: Sequence[BodyPoint]) -> np.ndarray:
    """r = P_i + a_x e_i + a_y S e_i for each point; the trailing axes of origin/axis are kept."""
    out = []
    for pt in points:
        o, e = origin[:, pt.link], axis[:, pt.link]
        turned = np.stack([-e[:, 1], e[:, 0]], axis=1)
        out.append(o + pt.at[0] * e + pt.at[1] * turned)
    return np.stack(out, axis=1)


def point_tracks(model: CompiledModel, states: np.ndarray, p: np.ndarray, points: Sequence[BodyPoint]) -> np.ndarray:
    """World positions (n, len(points), 2) [m] of ``points`` at the states (n, nx)."""
    _check(model, points)
    if not points:
        return np.zeros((np.shape(states)[0], 0, 2))
    n, k = np.shape(states)[0], model.sens_directions
    zero_s = np.zeros((n, model.sens_states, k))
    zero_p = np.zeros((len(model.sens_parameters), k))
    f = frames_sens(model, states, zero_s, p, zero_p)
    return _place(f["origin"], f["axis"], points)


def point_sensitivities(
    model: CompiledModel,
    xs: np.ndarray,
    ss: np.ndarray,
    p: np.ndarray,
    dp: np.ndarray,
    points: Sequence[BodyPoint],
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (n, m, 2) of ``points`` and their sensitivities (n, m, 2, K) to the directions of ``dp``.

    ``xs``, ``ss``, ``dp`` as in ``CompiledModel.marker_sens`` (the states and sensitivities
    ``simulate_sens`` integrated, started at ``start_sensitivity``'s S0).
    """
    _check(model, points)
    f = frames_sens(model, xs, ss, p, dp)
    pos = _place(f["origin"], f["axis"], points)
    # The same linear map carries the derivative: place along each direction's columns.
    k = f["dorigin"].shape[-1]
    dpos = np.stack([_place(f["dorigin"][..., j], f["daxis"][..., j], points) for j in range(k)], axis=-1)
    return pos, dpos
