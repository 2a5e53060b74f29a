"""C for a tangent-linear SX function, with K directions carried side by side (vector forward mode).

CasADi's ``forward(8)`` writes one copy of the derivative code per direction; a
``jtimes`` with eight seed columns gives a 50,000-instruction straight line that gcc
compiles for minutes and spills (38x the cost of the step itself). Here CasADi
differentiates with one symbolic seed, and this module prints that derivative's code
with every instruction that depends on the seed (a *tangent*) acting on a row of K
lanes, one per direction. Everything else (the state's trigonometry, the mass matrix
and its factorization, the partial derivatives of every operation) is computed once
and shared by all K directions.

A lane row is ``count`` vectors of ``width`` doubles (``Lanes``): plain doubles for
any C compiler, or GCC/Clang ``vector_size`` types of the target's native width, one
statement per native vector (wider generic vectors make gcc spill).

The seed enters linearly, so every tangent instruction has one of a few forms:
tangent +- tangent, -tangent, 2 tangent, nominal * tangent, tangent / nominal,
``cond ? tangent : 0``. Anything else is refused (the function was built wrong).
Tangent rows are reused as soon as their last reader has run, so the lane array stays
small enough for the first-level cache.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

_OPS = {getattr(ca, n): n[3:] for n in dir(ca) if n.startswith("OP_")}

#: Nominal (scalar) operations: C expression of the operands a, b.
_NOMINAL = {
    "ASSIGN": "{a}",
    "ADD": "{a} + {b}",
    "SUB": "{a} - {b}",
    "MUL": "{a} * {b}",
    "DIV": "{a} / {b}",
    "NEG": "-{a}",
    "TWICE": "2.0 * {a}",
    "SQ": "{a} * {a}",
    "INV": "1.0 / {a}",
    "SQRT": "sqrt({a})",
    "SIN": "sin({a})",
    "COS": "cos({a})",
    "TAN": "tan({a})",
    "EXP": "exp({a})",
    "LOG": "log({a})",
    "ATAN": "atan({a})",
    "ATAN2": "atan2({a}, {b})",
    "TANH": "tanh({a})",
    "POW": "pow({a}, {b})",
    "CONSTPOW": "pow({a}, {b})",
    "FABS": "fabs({a})",
    "SIGN": "({a} < 0.0 ? -1.0 : ({a} > 0.0 ? 1.0 : 0.0))",
    "LT": "({a} < {b} ? 1.0 : 0.0)",
    "LE": "({a} <= {b} ? 1.0 : 0.0)",
    "EQ": "({a} == {b} ? 1.0 : 0.0)",
    "NE": "({a} != {b} ? 1.0 : 0.0)",
    "NOT": "(!{a} ? 1.0 : 0.0)",
    "AND": "({a} && {b} ? 1.0 : 0.0)",
    "OR": "({a} || {b} ? 1.0 : 0.0)",
    "IF_ELSE_ZERO": "({a} ? {b} : 0.0)",
    "FMIN": "fmin({a}, {b})",
    "FMAX": "fmax({a}, {b})",
    "FLOOR": "floor({a})",
    "CEIL": "ceil({a})",
}


@dataclass(frozen=True)
class Signature:
    """How the C function's arguments map to the SX function's inputs and outputs.

    ``tangent_in`` / ``tangent_out``: indices of the seed inputs and derivative outputs;
    their C arrays hold K lanes per entry, entry-major (entry i, direction j at
    ``i * K + j``). Every other input or output is a plain array; a ``scalar_in`` input
    is passed by value.
    """

    name: str
    in_names: tuple[str, ...]
    out_names: tuple[str, ...]
    tangent_in: frozenset[int]
    tangent_out: frozenset[int]
    scalar_in: frozenset[int] = frozenset()


@dataclass(frozen=True)
class Lanes:
    """K = ``lanes`` directions in vectors of ``width`` doubles of C type ``vtype``."""

    lanes: int
    width: int = 1
    vtype: str = "double"

    @property
    def count(self) -> int:
        """Vectors per lane row."""
        return self.lanes // self.width


def _c_num(v: float) -> str:
    text = repr(float(v))
    return text if any(c in text for c in ".eEn") else text + ".0"


def _last_uses(f: ca.Function, sig: Signature) -> dict[int, int]:
    """For each instruction that writes a tangent: the last instruction that reads it."""
    holder: dict[int, int] = {}  # work slot -> instruction whose tangent it holds
    last: dict[int, int] = {}
    for n in range(f.n_instructions()):
        op = _OPS[f.instruction_id(n)]
        ins, outs = f.instruction_input(n), f.instruction_output(n)
        if op == "INPUT":
            holder.pop(outs[0], None)
            if ins[0] in sig.tangent_in:
                holder[outs[0]] = n
            continue
        reads = [] if op == "CONST" else list(ins)
        for s in reads:
            if s in holder:
                last[holder[s]] = n
        if op == "OUTPUT":
            continue
        tangent = any(s in holder for s in reads)
        holder.pop(outs[0], None)
        if tangent:
            holder[outs[0]] = n
    return last


class _Emitter:
    """Walks the algorithm once: scalar code for nominal slots, lane rows for tangent slots."""

    def __init__(self, f: ca.Function, sig: Signature, lanes: Lanes) -> None:
        self.f, self.sig, self.layout = f, sig, lanes
        self.last_use = _last_uses(f, sig)
        self.lines: list[str] = []
        self.row: dict[int, int] = {}  # work slot -> lane row of the tangent it holds now
        self.free: list[int] = []
        self.n_rows = 0
        self.dying: dict[int, list[int]] = {}  # instruction -> rows free once it has run

    # -- rows
    def define(self, n: int, slot: int) -> int:
        """A row for the tangent that instruction ``n`` writes into ``slot``."""
        self.row.pop(slot, None)
        if self.free:
            row = self.free.pop()
        else:
            row, self.n_rows = self.n_rows, self.n_rows + 1
        self.row[slot] = row
        self.dying.setdefault(self.last_use.get(n, n), []).append(row)
        return row

    def retire(self, n: int) -> None:
        self.free.extend(self.dying.pop(n, []))

    # -- statements
    def each(self, template: str) -> None:
        """One statement per vector of a lane row: ``{m}`` its index, ``{o}`` its first lane."""
        for m in range(self.layout.count):
            self.lines.append("    " + template.format(m=m, o=m * self.layout.width))

    def move(self, dst: str, src: str) -> None:
        """Copy a lane row (``{m}``/``{o}`` templates) between the tangent array and an argument."""
        if self.layout.width == 1:
            self.each(f"{dst} = {src};")
        else:
            self.each(f"memcpy(&{dst}, &{src}, sizeof(t[0][0]));")

    def operand(self, slot: int) -> str:
        return f"t[{self.row[slot]}][{{m}}]" if slot in self.row else f"w[{slot}]"

    def instruction(self, n: int) -> None:
        op = _OPS[self.f.instruction_id(n)]
        ins, outs = self.f.instruction_input(n), self.f.instruction_output(n)
        if op == "INPUT":
            self._input(n, ins[0], ins[1], outs[0])
        elif op == "OUTPUT":
            self._output(ins[0], outs[0], outs[1])
        elif op == "CONST":
            self.row.pop(outs[0], None)
            self.lines.append(f"    w[{outs[0]}] = {_c_num(self.f.instruction_constant(n))};")
        elif any(s in self.row for s in ins):
            self._tangent_op(n, op, ins, outs[0])
        else:
            if op not in _NOMINAL:
                raise ValueError(f"{self.sig.name}: operation {op} has no C translation")
            names = [f"w[{s}]" for s in ins]
            expr = _NOMINAL[op].format(a=names[0], b=names[1] if len(names) > 1 else "")
            self.row.pop(outs[0], None)
            self.lines.append(f"    w[{outs[0]}] = {expr};")
        self.retire(n)

    def _input(self, n: int, i: int, nz: int, slot: int) -> None:
        name = self.sig.in_names[i]
        if i in self.sig.tangent_in:
            row = self.define(n, slot)
            self.move(f"t[{row}][{{m}}]", f"{name}[{nz * self.layout.lanes} + {{o}}]")
        else:
            self.row.pop(slot, None)
            self.lines.append(f"    w[{slot}] = {name if i in self.sig.scalar_in else f'{name}[{nz}]'};")

    def _output(self, slot: int, i: int, nz: int) -> None:
        name = self.sig.out_names[i]
        if i not in self.sig.tangent_out:
            if slot in self.row:
                raise ValueError(f"{self.sig.name}: output {name} depends on the seed")
            self.lines.append(f"    {name}[{nz}] = w[{slot}];")
        elif slot in self.row:
            self.move(f"{name}[{nz * self.layout.lanes} + {{o}}]", f"t[{self.row[slot]}][{{m}}]")
        else:  # a derivative that does not depend on the seed: the same value in every lane
            base = nz * self.layout.lanes
            self.lines.extend(f"    {name}[{base + j}] = w[{slot}];" for j in range(self.layout.lanes))

    def _tangent_op(self, n: int, op: str, ins: Sequence[int], out: int) -> None:
        kinds = [s in self.row for s in ins]
        a = [self.operand(s) for s in ins]
        if op in ("ADD", "SUB") and all(kinds):
            expr = f"{a[0]} {'+' if op == 'ADD' else '-'} {a[1]}"
        elif op in ("NEG", "TWICE", "ASSIGN"):
            expr = {"NEG": f"-{a[0]}", "TWICE": f"2.0 * {a[0]}", "ASSIGN": a[0]}[op]
        elif op == "MUL" and kinds.count(True) == 1:
            expr = f"{a[0]} * {a[1]}"
        elif op == "DIV" and kinds == [True, False]:
            expr = f"{a[0]} / {a[1]}"
        elif op == "IF_ELSE_ZERO" and kinds == [False, True]:
            expr = f"({a[0]} ? {a[1]} : zero)"
        else:
            raise ValueError(f"{self.sig.name}: {op} of {kinds} is not linear in the seed")
        # Elementwise: the operands are read before the target is written, so the
        # target may take a row that this very instruction frees.
        self.retire(n)
        row = self.define(n, out)
        self.each(f"t[{row}][{{m}}] = {expr};")


def emit(f: ca.Function, sig: Signature, lanes: Lanes, attribute: str = "") -> str:
    """A static C function ``sig.name`` computing ``f`` for ``lanes.lanes`` seed directions at once.

    ``attribute`` goes before the definition (e.g. a GCC ``target`` attribute).
    """
    if not f.is_a("SXFunction"):
        raise ValueError(f"{sig.name}: needs an SX function, got {f.class_name()}")
    em = _Emitter(f, sig, lanes)
    for n in range(f.n_instructions()):
        em.instruction(n)
    params = [f"double {nm}" if i in sig.scalar_in else f"const double *{nm}" for i, nm in enumerate(sig.in_names)]
    params += [f"double *{nm}" for nm in sig.out_names]
    head = [
        f"{attribute + ' ' if attribute else ''}static void {sig.name}({', '.join(params)}) {{",
        f"    double w[{max(f.sz_w(), 1)}];",
        f"    {lanes.vtype} t[{max(em.n_rows, 1)}][{lanes.count}];",
        f"    const {lanes.vtype} zero = {{0}};",
        "    (void)zero;",
        *(f"    (void){nm};" for nm in (*sig.in_names, *sig.out_names)),
    ]
    return "\n".join([*head, *em.lines, "}"]) + "\n"
