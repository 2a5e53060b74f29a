"""The FMU's C for model exchange, co-simulation and the FMI 2.0 functions this model does not provide.

Part of the template of csource.py (formatted with it: doubled braces are C's). Model
exchange hands the ODE to the tool's integrator; co-simulation splits each communication
interval into equal RK4 steps of at most ``step_s`` (exactly ``step_s`` when the interval
is a whole number of them, so that the steps are the runtime's). What is not provided
(FMU states, inputs, Integer/Boolean/String variables, asynchronous steps) returns
fmi2Error with a logged sentence, never a crash; with no variables asked for it is fmi2OK.
"""

MODES = r"""/* Model exchange */
fmi2Status fmi2EnterEventMode(fmi2Component comp) {{ (void)comp; return fmi2OK; }}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {{
    (void)comp;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {{ (void)comp; return fmi2OK; }}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {{
    (void)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {{
    instance(comp)->time = time;
    return fmi2OK;
}}

static fmi2Status count(Instance *c, size_t n, const char *what) {{
    return n == NX ? fmi2OK : refuse(c, "%s: %u states given; the model has %d", what, (unsigned)n, NX);
}}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {{
    Instance *c = instance(comp);
    if (count(c, nx, "fmi2SetContinuousStates") != fmi2OK) return fmi2Error;
    c->placed = 1;
    return api(c, {P}set_state(c->m, x), "fmi2SetContinuousStates");
}}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {{
    Instance *c = instance(comp);
    if (count(c, nx, "fmi2GetDerivatives") != fmi2OK || place(c) != fmi2OK) return fmi2Error;
    return api(c, {P}derivatives(c->m, derivatives), "fmi2GetDerivatives");
}}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {{
    (void)eventIndicators;
    return ni == 0 ? fmi2OK : refuse(instance(comp), "fmi2GetEventIndicators: the model has none");
}}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {{
    Instance *c = instance(comp);
    if (count(c, nx, "fmi2GetContinuousStates") != fmi2OK || place(c) != fmi2OK) return fmi2Error;
    return api(c, {P}get_state(c->m, x), "fmi2GetContinuousStates");
}}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx) {{
    Instance *c = instance(comp);
    if (count(c, nx, "fmi2GetNominalsOfContinuousStates") != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < nx; ++i) x_nominal[i] = 1.0;
    return fmi2OK;
}}

/* Co-simulation: each communication interval in equal RK4 steps of at most step_s. */
fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {{
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    Instance *c = instance(comp);
    const double h = communicationStepSize;
    if (!(h > 0 && isfinite(h))) return refuse(c, "fmi2DoStep: the communication step %g s is not positive", h);
    if (place(c) != fmi2OK) return fmi2Error;
    long n = (long)ceil(h / c->step - 1e-9);
    if (n < 1) n = 1;
    /* A whole number of step_s: step_s itself, so that the steps are the runtime's to the last bit. */
    const double sub = fabs(n * c->step - h) <= 1e-12 * h ? c->step : h / n;
    for (long k = 0; k < n; ++k) {{
        const int status = {P}step(c->m, sub);
        if (status != {U}OK)
            return refuse(c, "fmi2DoStep at t = %g s: %s (step_s = %g s)", currentCommunicationPoint + k * sub,
                          {P}strerror(status), c->step);
    }}
    c->time = currentCommunicationPoint + h;
    return fmi2OK;
}}

fmi2Status fmi2CancelStep(fmi2Component comp) {{
    return refuse(instance(comp), "fmi2CancelStep: fmi2DoStep always returns at once");
}}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {{
    Instance *c = instance(comp);
    if (s != fmi2LastSuccessfulTime) return refuse(c, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *value = c->time;
    return fmi2OK;
}}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {{
    (void)s;
    (void)value;
    return refuse(instance(comp), "fmi2GetStatus: fmi2DoStep is synchronous");
}}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {{
    (void)s;
    (void)value;
    return refuse(instance(comp), "fmi2GetIntegerStatus: no integer status");
}}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {{
    (void)s;
    (void)value;
    return refuse(instance(comp), "fmi2GetBooleanStatus: fmi2DoStep is synchronous");
}}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {{
    (void)s;
    (void)value;
    return refuse(instance(comp), "fmi2GetStringStatus: no string status");
}}

/* The model has no inputs and no Integer, Boolean or String variables. */
#define NONE(name, type)                                                                                         \
    fmi2Status name(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, type value) {{                \
        (void)vr;                                                                                                \
        (void)value;                                                                                             \
        return nvr == 0 ? fmi2OK : refuse(instance(comp), #name ": the model has no such variable");            \
    }}
NONE(fmi2GetInteger, fmi2Integer *)
NONE(fmi2GetBoolean, fmi2Boolean *)
NONE(fmi2GetString, fmi2String *)
NONE(fmi2SetInteger, const fmi2Integer *)
NONE(fmi2SetBoolean, const fmi2Boolean *)
NONE(fmi2SetString, const fmi2String *)

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {{
    (void)vr;
    (void)order;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(instance(comp), "fmi2SetRealInputDerivatives: the model has no inputs");
}}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {{
    (void)vr;
    (void)order;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(instance(comp), "fmi2GetRealOutputDerivatives: not provided");
}}

/* canGetAndSetFMUstate="false" */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {{
    (void)state;
    return refuse(instance(comp), "fmi2GetFMUstate: not supported");
}}
fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {{
    (void)state;
    return refuse(instance(comp), "fmi2SetFMUstate: not supported");
}}
fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {{
    (void)state;
    return refuse(instance(comp), "fmi2FreeFMUstate: not supported");
}}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {{
    (void)state;
    (void)size;
    return refuse(instance(comp), "fmi2SerializedFMUstateSize: not supported");
}}
fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {{
    (void)state;
    (void)bytes;
    (void)size;
    return refuse(instance(comp), "fmi2SerializeFMUstate: not supported");
}}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {{
    (void)bytes;
    (void)size;
    (void)state;
    return refuse(instance(comp), "fmi2DeSerializeFMUstate: not supported");
}}
"""
