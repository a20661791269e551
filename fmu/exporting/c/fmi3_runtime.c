/*
 * A generic FMI 3.0 implementation (model exchange and co-simulation in one binary) for the
 * same model hooks as fmi2_runtime.c (see there). Float64 variables may be arrays: value
 * reference k (0 <= k < N_F64_VARS) covers F64_SIZES[k] slots of M->v.r from F64_OFFSETS[k].
 * Int32 value references are INT_VR_BASE + slot, Boolean ones BOOL_VR_BASE + slot; TIME_VR is
 * the independent variable.
 */
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846 /* sympy prints pi as M_PI; -std=c99 hides it */
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "cosim_runtime.h"

/* the hooks are written against FMI 2.0 status names */
typedef fmi3Status fmi2Status;
#define fmi2OK fmi3OK
#define fmi2Warning fmi3Warning
#define fmi2Discard fmi3Discard
#define fmi2Error fmi3Error
#define fmi2Fatal fmi3Fatal

#define DIM(n) ((n) > 0 ? (n) : 1)
#define INT_VR_BASE 1000000u
#define BOOL_VR_BASE 2000000u
#define TIME_VR 3000000u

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
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    char instanceName[256];
    int isCS;
    int loggingOn;
    int initializing;  /* in Initialization Mode: getters compute f_init (getter_outputs) */
    CrHistory H;   /* the modes each unit had at the current model-exchange event */
    int passes;    /* passes of the event iteration at it */
} ModelInstance;
typedef ModelInstance CrModel;

static const int state_vrs[DIM(N_STATES)] = STATE_VRS;
static const int derivative_vrs[DIM(N_STATES)] = DERIVATIVE_VRS;
static const int f64_offsets[DIM(N_F64_VARS)] = F64_OFFSETS;
static const int f64_sizes[DIM(N_F64_VARS)] = F64_SIZES;

static void log_message(ModelInstance *M, fmi3Status status, const char *category, const char *format, ...);
#include "runtime_common.c"

static void log_message(ModelInstance *M, fmi3Status status, const char *category, const char *format, ...) {
    char text[1024];
    va_list args;
    if (!M || !M->logger) return;
    if (!M->loggingOn && status == fmi3OK) return;
    va_start(args, format);
    vsnprintf(text, sizeof(text), format, args);
    va_end(args);
    M->logger(M->env, status, category, text);
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment env, fmi3LogMessageCallback logger, int isCS) {
    ModelInstance *M;
    if (!token || strcmp(token, MODEL_GUID) != 0) return NULL;
    M = (ModelInstance *)calloc(1, sizeof(ModelInstance));
    if (!M) return NULL;
    M->logger = logger;
    M->env = env;
    M->isCS = isCS;
    M->loggingOn = loggingOn;
    strncpy(M->instanceName, instanceName ? instanceName : "", sizeof(M->instanceName) - 1);
    model_defaults(M);
    init_events(M);
    return M;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t n, const fmi3String categories[]) {
    ((ModelInstance *)c)->loggingOn = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String token, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback logger) {
    return instantiate(instanceName, token, loggingOn, env, logger, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String token, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback logger,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    return instantiate(instanceName, token, loggingOn, env, logger, 1);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String token, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback logger,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ((ModelInstance *)c)->v.time = startTime;
    ((ModelInstance *)c)->initializing = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    ModelInstance *M = (ModelInstance *)c;
    M->initializing = 0;
    model_initialize(M);
    /* no guard check here: the inputs may not be set yet (a master sets them once every unit's
       initial outputs are known); the first step checks */
    return common_initialize_events(M);
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    common_enter_event_mode((ModelInstance *)c);
    return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3Reset(fmi3Instance c) {
    ModelInstance *M = (ModelInstance *)c;
    M->initializing = 0;
    memset(&M->v, 0, sizeof(M->v));
    model_defaults(M);
    init_events(M);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[], size_t nValues) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k, n = 0;
    int j;
    getter_outputs(M);
    if (M->v.loopFailed) return fmi3Error;
    if (N_STATES > 0) model_derivatives(M);
    latched_outputs(M);
    for (k = 0; k < nvr; k++) {
        if (vr[k] == TIME_VR) {
            if (n >= nValues) return fmi3Error;
            values[n++] = M->v.time;
            continue;
        }
        if (vr[k] >= N_F64_VARS) {
            log_message(M, fmi3Error, "logStatusError", "Float64 value reference %u out of range", vr[k]);
            return fmi3Error;
        }
        for (j = 0; j < f64_sizes[vr[k]]; j++) {
            if (n >= nValues) return fmi3Error;
            values[n++] = M->v.r[f64_offsets[vr[k]] + j];
        }
    }
    return n == nValues ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[], size_t nValues) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k, n = 0;
    int j;
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= N_F64_VARS) {
            log_message(M, fmi3Error, "logStatusError", "Float64 value reference %u out of range", vr[k]);
            return fmi3Error;
        }
        for (j = 0; j < f64_sizes[vr[k]]; j++) {
            if (n >= nValues) return fmi3Error;
            M->v.r[f64_offsets[vr[k]] + j] = values[n++];
        }
    }
    return n == nValues ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[], size_t nValues) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (nvr != nValues) return fmi3Error;
    getter_outputs(M);
    for (k = 0; k < nvr; k++) {
        if (vr[k] < INT_VR_BASE || vr[k] - INT_VR_BASE >= N_INTEGERS) return fmi3Error;
        values[k] = M->v.i[vr[k] - INT_VR_BASE];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[], size_t nValues) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (nvr != nValues) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < INT_VR_BASE || vr[k] - INT_VR_BASE >= N_INTEGERS) return fmi3Error;
        M->v.i[vr[k] - INT_VR_BASE] = values[k];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[], size_t nValues) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (nvr != nValues) return fmi3Error;
    getter_outputs(M);
    for (k = 0; k < nvr; k++) {
        if (vr[k] < BOOL_VR_BASE || vr[k] - BOOL_VR_BASE >= N_BOOLEANS) return fmi3Error;
        values[k] = M->v.b[vr[k] - BOOL_VR_BASE] ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean values[], size_t nValues) {
    ModelInstance *M = (ModelInstance *)c;
    size_t k;
    if (nvr != nValues) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] < BOOL_VR_BASE || vr[k] - BOOL_VR_BASE >= N_BOOLEANS) return fmi3Error;
        M->v.b[vr[k] - BOOL_VR_BASE] = values[k] ? 1 : 0;
    }
    return fmi3OK;
}

#define UNSUPPORTED_GETSET(NAME, T)                                                                           \
    fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[], size_t n) { \
        return nvr == 0 ? fmi3OK : fmi3Error;                                                                \
    }                                                                                                        \
    fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T values[], size_t n) { \
        return nvr == 0 ? fmi3OK : fmi3Error;                                                                \
    }
UNSUPPORTED_GETSET(Float32, fmi3Float32)
UNSUPPORTED_GETSET(Int8, fmi3Int8)
UNSUPPORTED_GETSET(UInt8, fmi3UInt8)
UNSUPPORTED_GETSET(Int16, fmi3Int16)
UNSUPPORTED_GETSET(UInt16, fmi3UInt16)
UNSUPPORTED_GETSET(UInt32, fmi3UInt32)
UNSUPPORTED_GETSET(Int64, fmi3Int64)
UNSUPPORTED_GETSET(UInt64, fmi3UInt64)
UNSUPPORTED_GETSET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[], fmi3Binary values[], size_t n) {
    return nvr == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[], const fmi3Binary values[], size_t n) {
    return nvr == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) { return fmi3Error; }
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) { return fmi3Error; }

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) { return fmi3Error; }
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    return fmi3Error;
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    if (!*state) *state = malloc(sizeof(ModelValues));
    if (!*state) return fmi3Error;
    memcpy(*state, &((ModelInstance *)c)->v, sizeof(ModelValues));
    return fmi3OK;
}
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    if (!state) return fmi3Error;
    memcpy(&((ModelInstance *)c)->v, state, sizeof(ModelValues));
    bind_events((ModelInstance *)c);  /* (the state may come from another instance or process) */
    return fmi3OK;
}
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    free(*state);
    *state = NULL;
    return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    *size = sizeof(ModelValues);
    return fmi3OK;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    if (size < sizeof(ModelValues) || !state) return fmi3Error;
    memcpy(bytes, state, sizeof(ModelValues));
    return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    if (size != sizeof(ModelValues)) return fmi3Error;
    if (!*state) *state = malloc(sizeof(ModelValues));
    if (!*state) return fmi3Error;
    memcpy(*state, bytes, sizeof(ModelValues));
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return fmi3Error;
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return fmi3Error;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return fmi3Error; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return fmi3Error; }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) { return fmi3Error; }
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) { return fmi3Error; }
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) { return fmi3Error; }
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) { return fmi3Error; }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[]) { return fmi3Error; }
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) { return fmi3Error; }
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) { return fmi3Error; }
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) { return fmi3Error; }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    ModelInstance *M = (ModelInstance *)c;
    int needed = 0;
    fmi3Status status = common_new_discrete_states(M, &needed);
    if (status != fmi3OK) return status;
    *discreteStatesNeedUpdate = needed ? fmi3True : fmi3False;
    *terminateSimulation = M->v.terminateSimulation;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = M->v.valuesOfContinuousStatesChanged;
    *nextEventTimeDefined = M->v.nextEventTimeDefined;
    *nextEventTime = M->v.nextEventTime;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    ModelInstance *M = (ModelInstance *)c;
    *enterEventMode = fmi3False;
    *terminateSimulation = M->v.terminateSimulation;
    return model_check(M);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    ((ModelInstance *)c)->v.time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    return common_set_states((ModelInstance *)c, x, nx);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nx) {
    return common_get_derivatives((ModelInstance *)c, derivatives, nx);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) {
    return common_get_event_indicators((ModelInstance *)c, z, n);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    return common_get_states((ModelInstance *)c, x, nx);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx) {
    common_nominals(nominals, nx);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    *n = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    *n = N_STATES;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 order[],
                                    fmi3Float64 values[], size_t nValues) {
    return fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    ModelInstance *M = (ModelInstance *)c;
    int terminated;
    fmi3Status status;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint;
    if (!(communicationStepSize > 0)) return fmi3Error;
    status = common_do_step(M, currentCommunicationPoint, communicationStepSize, &terminated);
    if (status == fmi3OK) {
        *lastSuccessfulTime = M->v.time;
        *terminateSimulation = terminated ? fmi3True : fmi3False;
    }
    return status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    return fmi3Error;
}
