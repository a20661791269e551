/*
 * The handles a compiled loop calls external blocks through (fmu.importing.slave fills them:
 * Fmi2Slave, Fmi2Model): co-simulation slaves stepped at their hits, model-exchange FMUs
 * integrated with the compiled blocks. FMI 3.0's functions sit behind the same fields; the calls
 * whose signatures differ are wrapped once here.
 */
#ifndef COSIM_HANDLES_H
#define COSIM_HANDLES_H
#include <stddef.h>

/* an external block stepped through the co-simulation API (fmu.importing.slave.Fmi2Slave) */
typedef int (*fmi2_set_real)(void *, const unsigned int *, size_t, const double *);
typedef int (*fmi2_get_real)(void *, const unsigned int *, size_t, double *);
typedef int (*fmi2_do_step)(void *, double, double, int);
typedef int (*fmi2_get_state)(void *, void **);  /* fmi2GetFMUstate, fmi2FreeFMUstate (FMI 3.0 alike) */
typedef int (*fmi2_set_state)(void *, void *);
typedef int (*fmi2_set_derivatives)(void *, const unsigned int *, size_t, const int *, const double *);
typedef struct {
    void *component;
    fmi2_set_real set_real;
    fmi2_get_real get_real;
    fmi2_do_step do_step;
    const unsigned int *in_vr, *out_vr;
    long every;
    double interval;
    long version, n_in_vr, n_out_vr;  /* FMI 3.0: fmi3SetFloat64 / fmi3GetFloat64 / fmi3DoStep behind the fields */
    /* a step-controlled run's macro steps (cosim_macro_step): the FMU state saved and restored around a
       rejected step, and the inputs' derivatives where they are extrapolated (rates: the first, then the
       second derivatives of the inputs for the next step; NULL: held) */
    fmi2_get_state get_state, free_state;
    fmi2_set_state set_state;
    fmi2_set_derivatives set_derivatives;
    const double *rates;
} Slave;
typedef int (*fmi3_set_float64)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*fmi3_get_float64)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*fmi3_do_step)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);
/* FMI 2.0's fmi2SetReal/GetReal and FMI 3.0's fmi3SetFloat64/GetFloat64 behind one call: FMI 3.0
   counts the value references (n_vr) apart from the values (n; an array variable has one for many) */
static int set_reals(long version, fmi2_set_real f, void *c, const unsigned int *vr, long n_vr, const double *u,
                     size_t n) {
    return version == 3 ? ((fmi3_set_float64)f)(c, vr, n_vr, u, n) : f(c, vr, n, u);
}
static int get_reals(long version, fmi2_get_real f, void *c, const unsigned int *vr, long n_vr, double *y, size_t n) {
    return version == 3 ? ((fmi3_get_float64)f)(c, vr, n_vr, y, n) : f(c, vr, n, y);
}

/* an external block integrated with the others through the model-exchange API
   (fmu.importing.slave.Fmi2Model); me and me_fail are set by cosim_run_slaves */
typedef struct {
    int newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    double nextEventTime;
} fmi2_event_info;
typedef int (*fmi2_set_time)(void *, double);
typedef int (*fmi2_set_vector)(void *, const double *, size_t);
typedef int (*fmi2_get_vector)(void *, double *, size_t);
typedef int (*fmi2_completed)(void *, int, int *, int *);
typedef int (*fmi2_mode)(void *);
typedef int (*fmi2_new_discrete)(void *, fmi2_event_info *);
typedef struct {
    void *component;
    fmi2_set_time set_time;
    fmi2_set_vector set_states;
    fmi2_set_real set_real;
    fmi2_get_real get_real;
    fmi2_get_vector get_derivatives;
    fmi2_completed completed;
    fmi2_mode enter_event_mode;
    fmi2_new_discrete new_discrete_states;
    fmi2_mode enter_continuous_time_mode;
    fmi2_get_vector get_states;
    fmi2_get_vector get_event_indicators;
    const unsigned int *in_vr, *out_vr;
    double next_event;
    long version, n_in_vr, n_out_vr;  /* FMI 3.0: the fmi3 functions behind the fields (me_* call them so) */
} Model;
typedef int (*fmi3_completed)(void *, _Bool, _Bool *, _Bool *);
typedef int (*fmi3_update_discrete)(void *, _Bool *, _Bool *, _Bool *, _Bool *, _Bool *, double *);
/* the other calls whose FMI 3.0 signature differs from FMI 2.0's */
static int me_completed_step(const Model *s, int *enter, int *terminate) {
    _Bool e = 0, t = 0;
    int status;
    if (s->version != 3) return s->completed(s->component, 1, enter, terminate);
    status = ((fmi3_completed)s->completed)(s->component, 1, &e, &t);
    *enter = e; *terminate = t;
    return status;
}
static int me_update_discrete(const Model *s, fmi2_event_info *info) {
    _Bool need = 0, terminate = 0, nominals = 0, values = 0, defined = 0;
    double next = 0.0;
    int status;
    if (s->version != 3) return s->new_discrete_states(s->component, info);
    status = ((fmi3_update_discrete)s->new_discrete_states)(s->component, &need, &terminate, &nominals, &values,
                                                            &defined, &next);
    info->newDiscreteStatesNeeded = need; info->terminateSimulation = terminate;
    info->nominalsOfContinuousStatesChanged = nominals; info->valuesOfContinuousStatesChanged = values;
    info->nextEventTimeDefined = defined; info->nextEventTime = next;
    return status;
}
static const Model *me = NULL;  /* set by cosim_run for its call */
static long me_no_failure[3] = {-1, -1, -1};
static long *me_fail = me_no_failure;
/* every entry point but cosim_run_slaves: no model handles (the last call's are gone) */
#define NO_MODELS do { me = NULL; me_fail = me_no_failure; me_no_failure[0] = -1; } while (0)
static void me_failed(int e, int call, int status) {
    if (me_fail[0] < 0) { me_fail[0] = e; me_fail[1] = call; me_fail[2] = status; }
}

#endif
