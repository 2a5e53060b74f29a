"""The FMU's fmi2GetDirectionalDerivative: CasADi's exact forward derivatives of the generated C.

Part of the template of csource.py (formatted with it: doubled braces are C's). The
knowns may be states, model parameters or the gait (through the chain rule of
``set_gait``: d nu_i/df = 1, d gamma_i/da = gamma_ref_i / a_ref, d b_i/db = 1); their seeds
are summed into one direction (dx, dp), and one call of ``fwd1_ode``, ``fwd1_marker`` or
``fwd1_servo`` gives every unknown of its kind along it, as FMI 2.0 defines the result
(dv_unknown = J dv_known).
"""

DERIVATIVES = r"""/* The seed of the known directions, summed: d(x, p) along sum_j dvKnown[j] e_known[j]. */
static fmi2Status seed(Instance *c, const fmi2ValueReference known[], size_t n, const fmi2Real dv[], double dx[NX],
                       double dp[NP]) {{
    memset(dx, 0, NX * sizeof(double));
    memset(dp, 0, NP * sizeof(double));
    for (size_t j = 0; j < n; ++j) {{
        if (known[j] >= NVR) return refuse(c, "fmi2GetDirectionalDerivative: no Real %u", (unsigned)known[j]);
        const int k = INDEX[known[j]];
        switch (ROLE[known[j]]) {{
        case R_STATE: dx[k] += dv[j]; break;
        case R_PARAM: dp[k] += dv[j]; break;
        case R_GAIT:
            if (k == 0) {{
                dp[I_NU1] += dv[j];
                dp[I_NU2] += dv[j];
            }} else if (k == 1) {{
                dp[I_GAMMA1] += GAMMA_REF[0] / A_REF * dv[j];
                dp[I_GAMMA2] += GAMMA_REF[1] / A_REF * dv[j];
            }} else {{
                dp[I_B1] += dv[j];
                dp[I_B2] += dv[j];
            }}
            break;
        default:
            return refuse(c, "fmi2GetDirectionalDerivative: %s is not a state or a tunable parameter", VNAME[known[j]]);
        }}
    }}
    return fmi2OK;
}}

static fmi2Status forward(Instance *c, casadi_fn f, const double *x, const double *p, int n_out, const double *dx,
                          const double *dp, double *const *out) {{
    c->arg[0] = x;
    c->arg[1] = p;
    for (int i = 0; i < n_out; ++i) c->arg[2 + i] = NULL; /* the primal outputs: not needed (no nonzeros) */
    c->arg[2 + n_out] = dx;
    c->arg[3 + n_out] = dp;
    for (int i = 0; i < n_out; ++i) c->res[i] = out[i];
    return f(c->arg, c->res, c->iw, c->w, 0) ? refuse(c, "a derivative function failed") : fmi2OK;
}}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {{
    Instance *c = instance(comp);
    if (place(c) != fmi2OK) return fmi2Error;
    double x[NX], dx[NX], dp[NP], dxdot[NX], dpos[2], dvel[2], dspeed, dtau[2], dpower[2];
    if (seed(c, vKnown_ref, nKnown, dvKnown, dx, dp) != fmi2OK) return fmi2Error;
    {P}get_state(c->m, x);
    const double *p = {P}params(c->m);
    int need_ode = 0, need_marker = 0, need_servo = 0;
    for (size_t i = 0; i < nUnknown; ++i) {{
        const fmi2ValueReference vr = vUnknown_ref[i];
        if (vr >= NVR) return refuse(c, "fmi2GetDirectionalDerivative: no Real %u", (unsigned)vr);
        if (ROLE[vr] == R_DER) need_ode = 1;
        else if (ROLE[vr] == R_OUT && OUT_SOURCE[INDEX[vr]] <= O_SPEED) need_marker = 1;
        else if (ROLE[vr] == R_OUT && OUT_SOURCE[INDEX[vr]] >= O_TAU) need_servo = 1;
        else if (ROLE[vr] != R_STATE && ROLE[vr] != R_OUT)
            return refuse(c, "fmi2GetDirectionalDerivative: %s is not a derivative, output or state", VNAME[vr]);
    }}
    double *ode_out[1] = {{dxdot}}, *marker_out[3] = {{dpos, dvel, &dspeed}};
    double *servo_out[6] = {{NULL, dtau, dpower, NULL, NULL, NULL}};
    if (need_ode && forward(c, {P}casadi_fwd1_ode, x, p, 1, dx, dp, ode_out) != fmi2OK) return fmi2Error;
    if (need_marker && forward(c, {P}casadi_fwd1_marker, x, p, 3, dx, dp, marker_out) != fmi2OK) return fmi2Error;
    if (need_servo && forward(c, {P}casadi_fwd1_servo, x, p, 6, dx, dp, servo_out) != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < nUnknown; ++i) {{
        const int k = INDEX[vUnknown_ref[i]];
        if (ROLE[vUnknown_ref[i]] == R_DER) {{
            dvUnknown[i] = dxdot[k];
        }} else if (ROLE[vUnknown_ref[i]] == R_STATE) {{
            dvUnknown[i] = dx[k];
        }} else {{
            switch (OUT_SOURCE[k]) {{
            case O_POS: dvUnknown[i] = dpos[OUT_ROW[k]]; break;
            case O_SPEED: dvUnknown[i] = dspeed; break;
            case O_STATE: dvUnknown[i] = dx[OUT_ROW[k]]; break;
            case O_TAU: dvUnknown[i] = dtau[OUT_ROW[k]]; break;
            default: dvUnknown[i] = dpower[OUT_ROW[k]]; break;
            }}
        }}
    }}
    return fmi2OK;
}}

"""
