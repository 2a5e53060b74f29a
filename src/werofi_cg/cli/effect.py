"""``python -m werofi_cg.effect new NAME --out DIR``: write a commented effect template.

An effect is one small file: a frozen dataclass with the physics in its docstring,
its parameters (unit, bounds, a typical value, off at 0), what data would reveal it
and one method ``terms(ctx)`` returning the loads it adds. Load the folder with
``--effects DIR`` on simulate, synth, identify and diagnose; the extended model is
derived and compiled on first use and cached. An effect file is Python code that runs
with your rights, like any plugin: load only effect files you trust.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path

from werofi_cg.cli.common import Parser
from werofi_cg.errors import UsageError
from werofi_cg.outputs import claim_file, publish_file

NAME_RE = re.compile(r"[a-z][a-z0-9_]{0,40}")

TEMPLATE = '''"""{title}: an effect the paper's model leaves out (load it with --effects {folder}).

An effect file is Python code that runs with your rights, like any plugin: --effects
imports it, so keep in it only the effect's definition.
"""

from dataclasses import dataclass

from codegen.effects.base import Effect, LinkForce, Terms, effect_param


@dataclass(frozen=True)
class {cls}(Effect):
    """Say here, in words and one equation, what physics this adds and why it could matter.

    Worked example (what the template does): a force -{par} v on the head CM, linear in
    the head's velocity v relative to the water (head frame). Linear drag matters most at
    low speeds, where the paper's quadratic drag is weak, so no re-tuning of the
    quadratic coefficients can reproduce it across a range of frequencies.
    """

    name = "{name}"
    # effect_param(name, unit, upper bound, description, typical "on" value); the lower
    # bound is 0 and 0 means off. Names must not clash with the library's (the model
    # refuses a clash with one line naming this file).
    parameters = (effect_param("{par}", "N s/m", 2.0, "linear drag coefficient of {name}", 0.1),)
    # What data would show the effect apart from a re-tuning of the baseline parameters.
    reveal = "runs over a wide range of speeds (low frequencies)"

    def terms(self, ctx):
        # ctx offers (see codegen/effects/base.py): ctx.p[name] parameter symbols,
        # ctx.links[i].w head-frame velocity of CM_i, .a its acceleration, .v_rel its
        # link-frame velocity relative to the water, .to_link(v); ctx.rate["Theta"],
        # ctx.rate["Phi"], ctx.rho, ctx.water_head (the current, head frame).
        head = ctx.links[0]
        rel = head.w - ctx.water_head
        force = (-ctx.p["{par}"] * rel[0], -ctx.p["{par}"] * rel[1])
        # Loads: LinkForce(link, (fx, fy), "link" or "head"), LinkMoment(link, m),
        # GeneralizedForce("Theta" or "Phi", value). Terms(current=..., reel_phase_lag=...)
        # add a water velocity or a reel lag instead.
        return Terms(loads=(LinkForce(0, force, "head"),))


EFFECT = {cls}()
'''


def template(name: str, folder: str) -> str:
    """The template text of effect ``name`` (to be kept in ``folder``)."""
    cls = "".join(part.capitalize() for part in name.split("_"))
    par = "c_" + "".join(part[0] for part in name.split("_") if part)
    return TEMPLATE.format(title=name.replace("_", " ").capitalize(), folder=folder, cls=cls, name=name, par=par)


def main(argv: list[str] | None = None) -> int:
    ap = Parser(prog="python -m werofi_cg.effect", description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    new = sub.add_parser("new", help="write a commented template DIR/NAME.py", description=__doc__.split("\n\n")[1])
    new.add_argument("name", metavar="NAME", help="effect name, lower case with underscores (e.g. tether_drag)")
    new.add_argument("--out", required=True, metavar="DIR", help="folder of your effect files (created if missing)")
    new.add_argument("--force", action="store_true", help="overwrite an existing DIR/NAME.py")
    args = ap.parse_args(argv)
    if not NAME_RE.fullmatch(args.name) or keyword.iskeyword(args.name):
        raise UsageError(f"NAME {args.name!r}: expected lower case letters, digits and underscores, e.g. tether_drag")
    if not args.out:
        raise UsageError("--out: expected a folder name, got an empty string")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    if (out / "dataset.toml").exists():
        raise UsageError(f"--out {out}: holds a data set (dataset.toml); keep effect files in a folder of their own")
    path = out / f"{args.name}.py"
    out.mkdir(parents=True, exist_ok=True)
    publish_file(claim_file(path, "effect", args.force), template(args.name, str(out)))
    print(f"wrote {path}: edit its docstring, parameters and terms(ctx), then use --effects {out}")
    return 0
