/*
 * A generic FMI 2.0 implementation (model exchange and co-simulation in one binary).
 *
 * The model file that includes this one defines, before the #include:
 *   MODEL_GUID, N_REALS, N_INTEGERS, N_BOOLEANS, N_STATES, N_EVENT_INDICATORS,
 *   STATE_VRS / DERIVATIVE_VRS (initialisers of the value references of states and derivatives),
 *   CS_SUBSTEP_VR (value reference of the Real parameter "solver step" used by doStep's
 *   fixed-step RK4, or -1 for one RK4 step per communication step),
 * and these functions, all pure functions of the instance's values:
 *   model_defaults(M)     start values (at instantiation and reset)
 *   model_initialize(M)   derived start values at exitInitializationMode
 *   model_outputs(M)      outputs and other dependent variables from time, states, inputs
 *   model_derivatives(M)  derivative variables from time, states, inputs
 *   model_event_indicators(M, z)
 *   model_event(M)        discrete update at an event; may set M->nextEventTime(Defined)
 *   model_check(M)        fmi2OK, or an error status (after logging why) to fail a step
 * Values live in M->r, M->i, M->b indexed by value reference. CS steps integrate the states
 * with RK4 sub-steps, inputs held; events are detected at sub-step ends (sign changes of the
 * event indicators, time events) and handled there.
 */
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846 /* sympy prints pi as M_PI; -std=c99 hides it */
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "cosim_runtime.h"

#define DIM(n) ((n) > 0 ? (n) : 1)

typedef struct {
    double time;
    double r[DIM(N_REALS)];
    int i[DIM(N_INTEGERS)];
    int b[DIM(N_BOOLEANS)];
    double z[DIM(N_EVENT_INDICATORS)];
    int nextEventTimeDefined;
    double nextEventTime;
    int terminateSimulation;
    int valuesOfContinuousStatesChanged;
    int leavePending;  /* a time event looks where an indicator left at zero goes */
    int loopFailed;    /* an algebraic loop inside did not converge (logged; every call fails after) */
    double leaveDelay; /* after how long (longer while it stays zero) */
    double leaveTime;  /* when */
    /* the C runtime's event state (cosim_runtime.h) and its arrays, part of an FMU state */
    CrEvents E;
    double E_last[DIM(CR_NB)], E_close[DIM(CR_NB)], E_gap[DIM(CR_NB)], E_z_end[DIM(N_EVENT_INDICATORS)], E_held_end[DIM(CR_NH)];
    double E_stats[3], E_log[CR_FMU_LOG_ROWS * CR_LOGW];  /* the events of one step, for logEvents */
    double mn[DIM(CR_NM)];  /* every unit's new modes in a pass of the event iteration */
    /* co-simulation: the Real inputs followed over a step from their derivatives (input_ramp) */
    double in_base[DIM(CR_NH)], in_rate1[DIM(CR_NH)], in_rate2[DIM(CR_NH)], in_t0;
    int in_ramp;
    /* co-simulation: the latched outputs (CR_LATCHED_VRS) as the last step or Initialization Mode ended */
    double latched[DIM(CR_NL)];
    int latched_set;
} ModelValues;

typedef struct {
    ModelValues v;
    fmi2CallbackFunctions cb;
    char instanceName[256];
    fmi2Type type;
    int loggingOn;
    double stopTime;
    int initializing;  /* in Initialization Mode: getters compute f_init (getter_outputs) */
    CrHistory H;   /* the modes each unit had at the current model-exchange event */
    int passes;    /* passes of the event iteration at it */
} ModelInstance;
typedef ModelInstance CrModel;

#define M_TIME(M) ((M)->v.time)

static const int state_vrs[DIM(N_STATES)] = STATE_VRS;
static const int derivative_vrs[DIM(N_STATES)] = DERIVATIVE_VRS;

#ifdef HAS_JACOBIAN
static void model_jacobian(ModelInstance *M, double *J);
#endif

static void log_message(ModelInstance *M, fmi2Status status, const char *category, const char *format, ...);
#include "runtime_common.c"

static void log_message(ModelInstance *M, fmi2Status status, const char *category, const char *format, ...) {
    char text[1024];
    va_list args;
    if (!M || !M->cb.logger) return;
    if (!M->loggingOn && status == fmi2OK) return;
    va_start(args, format);
    vsnprintf(text, sizeof(text), format, args);
    va_end(args);
    M->cb.logger(M->cb.componentEnvironment, M->instanceName, status, category, "%s", text);
}

static fmi2Status check_vrs(ModelInstance *M, const fmi2ValueReference vr[], size_t nvr, int n, const char *kind) {
    size_t k;
    for (k = 0; k < nvr; k++) {
        if ((int)vr[k] >= n) {
            log_message(M, fmi2Error, "logStatusError", "%s value reference %u out of range", kind, vr[k]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    ((ModelInstance *)c)->loggingOn = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    ModelInstance *M;
    if (!functions || !fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) return NULL;
    M = (ModelInstance *)calloc(1, sizeof(ModelInstance));
    if (!M) return NULL;
    M->cb = *functions;
    strncpy(M->instanceName, instanceName ? instanceName : "", sizeof(M->instanceName) - 1);
    M->type = fmuType;
    M->loggingOn = loggingOn;
    model_defaults(M);
    init_events(M);
    return M;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ModelInstance *M = (ModelInstance *)c;
    M->v.time = startTime;
    M->stopTime = stopTimeDefined ? stopTime : INFINITY;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((ModelInstance *)c)->initializing = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ModelInstance *M = (ModelInstance *)c;
    M->initializing = 0;
    model_initialize(M);
    /* no guard check here: the inputs may not be set yet (a master sets them once every unit's
       initial outputs are known); the first step checks */
    return common_initialize_events(M);
}

fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    ModelInstance *M = (ModelInstance *)c;
    double t = M->v.time;
    M->initializing = 0;
    memset(&M->v, 0, sizeof(M->v));
    M->v.time = t;
    model_defaults(M);
    init_events(M);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (check_vrs(M, vr, nvr, N_REALS, "Real") != fmi2OK) return fmi2Error;
    getter_outputs(M);
    if (M->v.loopFailed) return fmi2Error;
    if (N_STATES > 0) model_derivatives(M);
    latched_outputs(M);
    for (k = 0; k < nvr; k++) value[k] = M->v.r[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (check_vrs(M, vr, nvr, N_INTEGERS, "Integer") != fmi2OK) return fmi2Error;
    getter_outputs(M);
    for (k = 0; k < nvr; k++) value[k] = M->v.i[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (check_vrs(M, vr, nvr, N_BOOLEANS, "Boolean") != fmi2OK) return fmi2Error;
    getter_outputs(M);
    for (k = 0; k < nvr; k++) value[k] = M->v.b[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return nvr == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (check_vrs(M, vr, nvr, N_REALS, "Real") != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) M->v.r[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (check_vrs(M, vr, nvr, N_INTEGERS, "Integer") != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) M->v.i[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (check_vrs(M, vr, nvr, N_BOOLEANS, "Boolean") != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) M->v.b[vr[k]] = value[k] ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return nvr == 0 ? fmi2OK : fmi2Error;
}

/* FMU state: a copy of the values (time, variables, event bookkeeping). */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ModelInstance *M = (ModelInstance *)c;
    if (!*state) *state = malloc(sizeof(ModelValues));
    if (!*state) return fmi2Error;
    memcpy(*state, &M->v, sizeof(ModelValues));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (!state) return fmi2Error;
    memcpy(&((ModelInstance *)c)->v, state, sizeof(ModelValues));
    bind_events((ModelInstance *)c);  /* (the state may come from another instance or process) */
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    *size = sizeof(ModelValues);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (size < sizeof(ModelValues) || !state) return fmi2Error;
    memcpy(bytes, state, sizeof(ModelValues));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    if (size != sizeof(ModelValues)) return fmi2Error;
    if (!*state) *state = malloc(sizeof(ModelValues));
    if (!*state) return fmi2Error;
    memcpy(*state, bytes, sizeof(ModelValues));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
#ifdef HAS_JACOBIAN
    /* the exact Jacobian of (derivatives, outputs) with respect to (states, inputs), generated */
    static const int rows[N_JAC_ROWS] = JAC_ROW_VRS;
    static const int cols[N_JAC_COLS] = JAC_COL_VRS;
    ModelInstance *M = (ModelInstance *)c;
    double J[N_JAC_ROWS * N_JAC_COLS];
    size_t i, j;
    int r, k;
    model_jacobian(M, J);
    for (i = 0; i < nUnknown; i++) {
        for (r = 0; r < N_JAC_ROWS && rows[r] != (int)vUnknown_ref[i]; r++) {}
        if (r == N_JAC_ROWS) {
            log_message(M, fmi2Error, "logStatusError", "no directional derivative for value reference %u", vUnknown_ref[i]);
            return fmi2Error;
        }
        dvUnknown[i] = 0.0;
        if (is_latched((int)vUnknown_ref[i]) && !M->initializing) continue;  /* (held until the next step) */
        for (j = 0; j < nKnown; j++) {
            for (k = 0; k < N_JAC_COLS && cols[k] != (int)vKnown_ref[j]; k++) {}
            if (k == N_JAC_COLS) {
                log_message(M, fmi2Error, "logStatusError", "value reference %u is not a state or an input", vKnown_ref[j]);
                return fmi2Error;
            }
            dvUnknown[i] += J[r * N_JAC_COLS + k] * dvKnown[j];
        }
    }
    return fmi2OK;
#else
    log_message((ModelInstance *)c, fmi2Error, "logStatusError", "directional derivatives are not provided");
    return fmi2Error;
#endif
}

/* ---- model exchange ------------------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    common_enter_event_mode((ModelInstance *)c);
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    ModelInstance *M = (ModelInstance *)c;
    int needed = 0;
    fmi2Status status = common_new_discrete_states(M, &needed);
    if (status != fmi2OK) return status;
    info->newDiscreteStatesNeeded = needed ? fmi2True : fmi2False;
    info->terminateSimulation = M->v.terminateSimulation;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = M->v.valuesOfContinuousStatesChanged;
    info->nextEventTimeDefined = M->v.nextEventTimeDefined;
    info->nextEventTime = M->v.nextEventTime;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ModelInstance *M = (ModelInstance *)c;
    *enterEventMode = fmi2False;
    *terminateSimulation = M->v.terminateSimulation;
    return model_check(M);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ((ModelInstance *)c)->v.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return common_set_states((ModelInstance *)c, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return common_get_derivatives((ModelInstance *)c, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    return common_get_event_indicators((ModelInstance *)c, eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return common_get_states((ModelInstance *)c, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    common_nominals(x_nominal, nx);
    return fmi2OK;
}

/* ---- co-simulation ------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    ModelInstance *M = (ModelInstance *)c;
    int terminated;
    fmi2Status status;
    if (!(communicationStepSize > 0)) {
        log_message(M, fmi2Error, "logStatusError", "doStep: communication step %g must be > 0", communicationStepSize);
        return fmi2Error;
    }
    status = common_do_step(M, currentCommunicationPoint, communicationStepSize, &terminated);
    if (status == fmi2OK && terminated) {
        log_message(M, fmi2OK, "logEvents", "the model requested termination at t = %g", M->v.time);
        return fmi2Discard;
    }
    return status;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
#ifdef SAMPLE_PERIOD
    log_message((ModelInstance *)c, fmi2Error, "logStatusError", "a sampled model takes no input derivatives");
    return fmi2Error;
#else
    return common_set_input_derivatives((ModelInstance *)c, vr, nvr, order, value);
#endif
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return fmi2Error;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s == fmi2LastSuccessfulTime) {
        *value = ((ModelInstance *)c)->v.time;
        return fmi2OK;
    }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s == fmi2Terminated) {
        *value = ((ModelInstance *)c)->v.terminateSimulation;
        return fmi2OK;
    }
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { return fmi2Discard; }
