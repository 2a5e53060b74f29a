"""Build-time derivation of a fish's equations of motion (SymPy -> CasADi -> C); WE-Rofi's is generated/.

The pipeline, one module per step:

    fish.py         a fish description file (fishes/*.toml) read and validated into a chain
                    (fish_parts.py its sections, fish_tables.py its tables, units.py quantities)
    chain.py        the fish as data: links, joints, servos, wires, its parameters
    parameters.py   every parameter's name, unit, default and bounds (one place)
    vectors.py      a chain's parameter and state vectors, in order
    kinematics.py   planar head-frame kinematics of a chain (SymPy)
    hydro.py        the paper's added-mass and drag loads (Eq. 18-21)
    effects/        candidate physical effects, one file each (docs/model.md, Effects)
    cpg.py          Ijspeert CPG and the reels that follow it (Eq. 1)
    actuation.py    servo angles and joint inputs (wires, Eq. 2-3), and the servos' torques back
    derive.py       Lagrange's equations in d'Alembert form: M(x, p) z = F(x, p)
    servo.py        the joint inputs as coordinates: the servos' inverse dynamics
    to_casadi.py    SymPy -> CasADi SX translation and the smooth sinc functions
    emit.py         named CasADi functions, C code, manifest
    __main__.py     ``python -m codegen``: derive, emit, write generated/ (or a fish's folder)

Only this package imports SymPy; the runtime (``werofi_cg``) reads generated/.
"""
