"""The sections of a fish description (fish.py): parameters, links and joints, servos, wires, marker.

Each function reads its tables and returns frozen values; ``check_serial`` then checks what
needs the whole fish (every parameter used, every servo driving exactly one thing).
"""

from __future__ import annotations

from codegen.chain import (
    ArcJoint,
    Chain,
    CpgDrive,
    HoldDrive,
    Joint,
    Link,
    PassiveJoint,
    PrescribedJoint,
    Servo,
    SineDrive,
    Wire,
)
from codegen.fish_tables import (
    FishError,
    Names,
    Table,
    array,
    ident,
    known,
    nonnegative,
    one_line_text,
    one_of,
    positive,
)
from codegen.parameters import KINDS, Param, drive_param, hydro_param, marker_params, spine_param
from codegen.units import number, quantity

#: The servo limits assumed where a file gives none (docs/model.md, Ranges): the paper gives none.
DEFAULT_TORQUE_LIMIT = 1.0  # N m, peak
DEFAULT_POWER_LIMIT = 12.0  # W, peak electrical
JOINT_TYPES = ("arc", "servo", "passive")
DRIVES = ("cpg", "sine", "hold")
MARKER_TEXT = ("tracked point in the head frame C0, along X_0", "tracked point in the head frame C0, along Y_0")


def _coefficient_value(kind: str):
    if KINDS[kind]["unit"] == "-":
        return nonnegative(number)
    return nonnegative(lambda v: quantity(v, "rotational stiffness"))


def params(path: str, doc: dict, names: Names) -> tuple[tuple[Param, ...], tuple[Param, ...], tuple[Param, ...], dict]:
    """The fish's own parameters: identified coefficients, drive gains, spine stiffnesses (file order).

    Also the kind of each coefficient (KINDS), by name.
    """
    hydro, kinds = [], {}
    for t in array(path, doc, "coefficient"):
        name = names.add(t, "name", t.take("name", ident))
        kind = kinds[name] = t.take("kind", one_of(tuple(KINDS), "coefficient kind"))
        value = _coefficient_value(kind)
        bounds = {k: t.take(k, value, None) for k in ("lower", "upper", "start")}
        hydro.append(hydro_param(name, kind, t.take("value", value), t.take("description", one_line_text), **bounds))
        t.done()
    drive = []
    for t in array(path, doc, "drive", required=False):
        name = names.add(t, "name", t.take("name", ident))
        drive.append(drive_param(name, t.take("value", nonnegative(number)), t.take("description", one_line_text)))
        t.done()
    spine = []
    for t in array(path, doc, "spine", required=False):
        name = names.add(t, "name", t.take("name", ident))
        value = t.take("value", nonnegative(lambda v: quantity(v, "bending stiffness")))
        spine.append(spine_param(name, value, t.take("description", one_line_text)))
        t.done()
    return tuple(hydro), tuple(drive), tuple(spine), kinds


def servos(path: str, doc: dict, names: Names, gains: set[str]) -> tuple[Servo, ...]:
    """The servos, each with its command and limits."""
    out = []
    for t in array(path, doc, "servo", required=False):
        name = names.add(t, "name", t.take("name", ident))
        kind = t.take("drive", one_of(DRIVES, "servo drive"))
        if kind == "cpg":
            oscillator = t.take("oscillator", _oscillator)
            drive = CpgDrive(oscillator, t.take("gain", known(gains, "[[drive]] gain"), None))
        elif kind == "sine":
            angle = lambda v: quantity(v, "angle")  # noqa: E731
            drive = SineDrive(
                t.take("amplitude", nonnegative(angle)), t.take("phase", angle, 0.0), t.take("bias", angle, 0.0)
            )
        else:
            drive = HoldDrive(t.take("angle", lambda v: quantity(v, "angle"), 0.0))
        limits = {
            "torque_limit": t.take("torque_limit", positive("torque"), DEFAULT_TORQUE_LIMIT),
            "power_limit": t.take("power_limit", positive("power"), DEFAULT_POWER_LIMIT),
            "speed_limit": t.take("speed_limit", positive("angular speed"), None),
            "angle_limit": t.take("angle_limit", positive("angle"), None),
        }
        t.done()
        out.append(Servo(name, drive, **limits))
    return tuple(out)


def _oscillator(v: object) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v not in (1, 2):
        raise ValueError(f"expected 1 or 2 (the CPG's oscillators), got {v!r}")
    return v


def links(
    path: str,
    link_tables: list[Table],
    joint_tables: list[Table],
    names: Names,
    kinds: dict[str, str],
    spine: tuple[Param, ...],
    servo_list: tuple[Servo, ...],
) -> tuple[Link, ...]:
    """The links in chain order, each with the joint that starts it (the head has none)."""
    by_kind = {k: {name for name, kind in kinds.items() if kind == k} for k in KINDS}
    added = sorted(by_kind["added_mass"])
    added_mass = known(by_kind["added_mass"], "added-mass coefficient")
    link_names = []
    for t in link_tables:
        link_names.append(names.add(t, "name", t.take("name", ident)))
    joints = _joints(path, joint_tables, names, link_names, by_kind["stiffness"], {q.name for q in spine}, servo_list)
    out = []
    for k, t in enumerate(link_tables):
        length = t.take("length", positive("length"))
        width = t.take("width", positive("length"))
        height = t.take("height", positive("length"), None)
        box = "a box: give height" if height is None else ""
        area_x = t.take("area_x", positive("area"), None if height is None else width * height)
        area_y = t.take("area_y", positive("area"), None if height is None else length * height)
        for key, value in (("area_x", area_x), ("area_y", area_y)):
            if value is None:
                t.fail(f"missing (or {box} for S_x = w h, S_y = l h)", key)
        cm = t.take("cm", nonnegative(lambda v: quantity(v, "length")), None)
        if cm is not None and cm > length:
            t.fail(f"the CM must lie on the link (0 .. {length:g} m), got {cm:g} m", "cm")
        inertia = t.take("inertia", lambda v: None if v == "box" else positive("inertia")(v), None)
        link = Link(
            name=link_names[k],
            mass=t.take("mass", positive("mass")),
            length=length,
            width=width,
            cm=cm,
            area_x=area_x,
            area_y=area_y,
            friction=t.take("friction", known(by_kind["friction"], "friction coefficient")),
            drag=t.take("drag", known(by_kind["drag"], "drag coefficient")),
            joint=joints[k],
            inertia=inertia,
            # The one added-mass coefficient acts on every link unless a link names its own.
            added_mass=t.take("added_mass", added_mass, *(added if len(added) == 1 else ())),
        )
        t.done()
        out.append(link)
    return tuple(out)


def _joints(
    path: str,
    tables: list[Table],
    names: Names,
    link_names: list[str],
    stiffness: set[str],
    spine: set[str],
    servo_list: tuple[Servo, ...],
) -> list[Joint]:
    """The joint of each link (None for the head): the chain is serial, joint k joins link k to k + 1."""
    if len(tables) != len(link_names) - 1:
        raise FishError(
            f"{path}: [[joint]]: {len(tables)} joints for {len(link_names)} links (a serial chain has one joint "
            f"between each pair of consecutive links)"
        )
    out: list[Joint] = [None]
    servo_names = {s.name for s in servo_list}
    for k, t in enumerate(tables):
        names.add(t, "name", t.take("name", ident))
        kind = t.take("type", one_of(JOINT_TYPES, "joint type"))
        for key, want in (("parent", link_names[k]), ("child", link_names[k + 1])):
            got = t.take(key, known(set(link_names), "link"))
            if got != want:
                t.fail(
                    f"the chain is serial in file order: joint #{k + 1} joins {link_names[k]!r} to "
                    f"{link_names[k + 1]!r}, got {key} {got!r}",
                    key,
                )
        if kind == "arc":
            beta = names.add(t, "input", t.take("input", ident))
            joint: Joint = ArcJoint(beta, t.take("spine", known(spine, "[[spine]] stiffness"), None))
        elif kind == "servo":
            angle = names.add(t, "input", t.take("input", ident))
            joint = PrescribedJoint(angle, t.take("servo", known(servo_names, "[[servo]]")))
        else:
            coordinate = names.add(t, "coordinate", t.take("coordinate", ident), state=True)
            joint = PassiveJoint(coordinate, t.take("stiffness", known(stiffness, "stiffness coefficient")))
        t.done()
        out.append(joint)
    return out


def wires(
    path: str, doc: dict, names: Names, chain_links: tuple[Link, ...], servo_list: tuple[Servo, ...], drive: tuple
) -> tuple[Wire, ...]:
    """The wire pairs; each arc is the last span of exactly one, and a wire runs along consecutive arcs."""
    joint_names = [t.take("name", ident) for t in array(path, doc, "joint", required=False)]
    arcs = {jn: lk.joint.beta for jn, lk in zip(joint_names, chain_links[1:]) if isinstance(lk.joint, ArcJoint)}
    order = [jn for jn in joint_names if jn in arcs]
    ends: dict[str, str] = {}
    out = []
    for t in array(path, doc, "wire", required=False):
        name = names.add(t, "name", t.take("name", ident))
        servo = t.take("servo", known({s.name for s in servo_list}, "[[servo]]"))
        gain = t.take("gain", known({q.name for q in drive}, "[[drive]] gain"))
        spans = t.take(
            "spans", lambda v: v if isinstance(v, list) and v and all(isinstance(s, str) for s in v) else _list(v)
        )
        for s in spans:
            if s not in arcs:
                t.fail(f"{s!r} is not an arc joint ({', '.join(order) or 'none'})", "spans")
        idx = [order.index(s) for s in spans]
        if idx != list(range(idx[0], idx[0] + len(idx))):
            t.fail(f"a wire runs along consecutive arcs, in chain order; got {spans}", "spans")
        if spans[-1] in ends:
            t.fail(f"arc {spans[-1]!r} is already the end of wire {ends[spans[-1]]!r}", "spans")
        ends[spans[-1]] = name
        t.done()
        out.append(Wire(name, servo, gain, tuple(arcs[s] for s in spans)))
    for jn in order:
        if jn not in ends:
            raise FishError(
                f"{path}: joint {jn!r}: no [[wire]] ends on this arc (each arc is bent by the wire that ends on it)"
            )
    return tuple(out)


def _list(v: object) -> None:
    raise ValueError(f"expected a non-empty list of arc joint names, got {v!r}")


def marker(path: str, doc: dict) -> tuple[Param, Param]:
    """The marker in the head frame C0: [marker] x, y (lengths), with their descriptions."""
    t = Table(path, "[marker]", doc.get("marker", {}))
    if "marker" not in doc:
        t.fail("missing (the tracked point in the head frame: x, y)")
    length = lambda v: quantity(v, "length")  # noqa: E731
    x, y = t.take("x", length), t.take("y", length)
    texts = (
        t.take("x_description", one_line_text, MARKER_TEXT[0]),
        t.take("y_description", one_line_text, MARKER_TEXT[1]),
    )
    t.done()
    return marker_params(x, y, texts)


def amplitude(path: str, doc: dict, drive: tuple[Param, ...]) -> str:
    """[amplitude] scale: "cpg" (the CPG amplitudes gamma) or the drive gain a tail-tip amplitude scales."""
    t = Table(path, "[amplitude]", doc.get("amplitude", {}))
    scale = t.take("scale", one_of(("cpg", *(q.name for q in drive)), "amplitude scale"), "cpg")
    t.done()
    return scale


def check_serial(path: str, chain: Chain) -> None:
    """What needs the whole fish: every parameter acts on something, every servo drives exactly one thing."""
    used = {name for lk in chain.links for name in (lk.friction, lk.drag, lk.added_mass)}
    used |= {lk.joint.stiffness for lk in chain.links if isinstance(lk.joint, PassiveJoint)}
    for q in chain.hydro:
        if q.name not in used:
            raise FishError(f"{path}: coefficient {q.name!r}: declared but acts on nothing (no link or joint names it)")
    gains = {w.gain for w in chain.wires} | {s.drive.gain for s in chain.servos if isinstance(s.drive, CpgDrive)}
    for q in chain.drive:
        if q.name not in gains:
            raise FishError(f"{path}: drive {q.name!r}: declared but no wire or servo uses it as its gain")
    arcs = [lk.joint.spine for lk in chain.links if isinstance(lk.joint, ArcJoint)]
    for q in chain.spine:
        if arcs.count(q.name) != 1:
            raise FishError(f"{path}: spine {q.name!r}: used by {arcs.count(q.name)} arcs (each arc has its own)")
    drives = [w.servo for w in chain.wires] + [
        lk.joint.servo for lk in chain.links if isinstance(lk.joint, PrescribedJoint)
    ]
    for s in chain.servos:
        if drives.count(s.name) != 1:
            raise FishError(f"{path}: servo {s.name!r}: drives {drives.count(s.name)} joints or wires (exactly one)")
