"""Build-time derivation of the WE-Rofi equations of motion (SymPy -> CasADi -> C).

The pipeline, one module per step:

    chain.py        the fish as data: links, joints, Table II
    parameters.py   every parameter's name, unit, default and bounds (one place)
    kinematics.py   planar head-frame kinematics of a chain (SymPy)
    hydro.py        the paper's added-mass and drag loads (Eq. 18-21)
    effects/        candidate physical effects, one file each (MODEL.md Sec. 7)
    cpg.py          Ijspeert CPG and wire coupling (Eq. 1-3)
    derive.py       Lagrange's equations in d'Alembert form: M(x, p) z = F(x, p)
    to_casadi.py    SymPy -> CasADi SX translation and the smooth sinc functions
    emit.py         named CasADi functions, C code, manifest
    __main__.py     ``python -m codegen``: derive, emit, write generated/

Only this package imports SymPy; the runtime (``werofi_cg``) reads generated/.
"""
