/*
 * The parts of fmi2_runtime.c and fmi3_runtime.c that do not depend on the FMI version: the
 * event handling and the co-simulation RK4 step with located events. Included by both after ModelInstance, the
 * state tables and the model hooks are declared.
 */

static void handle_event(ModelInstance *M) {
    M->v.valuesOfContinuousStatesChanged = 0;
    model_event(M);
    model_outputs(M);
    model_event_indicators(M, M->v.z);
}

static void derivative_at(ModelInstance *M, double t, const double *x, double *dx) {
    int k;
    M->v.time = t;
    for (k = 0; k < N_STATES; k++) M->v.r[state_vrs[k]] = x[k];
    model_outputs(M);
    model_derivatives(M);
    for (k = 0; k < N_STATES; k++) dx[k] = M->v.r[derivative_vrs[k]];
}

static void rk4_step(ModelInstance *M, double t, double h) {
    double x[DIM(N_STATES)], xs[DIM(N_STATES)];
    double k1[DIM(N_STATES)], k2[DIM(N_STATES)], k3[DIM(N_STATES)], k4[DIM(N_STATES)];
    int k;
    for (k = 0; k < N_STATES; k++) x[k] = M->v.r[state_vrs[k]];
    derivative_at(M, t, x, k1);
    for (k = 0; k < N_STATES; k++) xs[k] = x[k] + 0.5 * h * k1[k];
    derivative_at(M, t + 0.5 * h, xs, k2);
    for (k = 0; k < N_STATES; k++) xs[k] = x[k] + 0.5 * h * k2[k];
    derivative_at(M, t + 0.5 * h, xs, k3);
    for (k = 0; k < N_STATES; k++) xs[k] = x[k] + h * k3[k];
    derivative_at(M, t + h, xs, k4);
    for (k = 0; k < N_STATES; k++) M->v.r[state_vrs[k]] = x[k] + h / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
    M->v.time = t + h;
    model_outputs(M);
}

static int state_event(ModelInstance *M) {
    double z[DIM(N_EVENT_INDICATORS)];
    int k, crossed = 0;
    if (N_EVENT_INDICATORS == 0) return 0;
    model_event_indicators(M, z);
    for (k = 0; k < N_EVENT_INDICATORS; k++) {
        if ((M->v.z[k] > 0) != (z[k] > 0)) crossed = 1;
        M->v.z[k] = z[k];
    }
    return crossed;
}

static fmi2Status common_set_states(ModelInstance *M, const double x[], size_t nx) {
    size_t k;
    if (nx != N_STATES) return fmi2Error;
    for (k = 0; k < nx; k++) M->v.r[state_vrs[k]] = x[k];
    return fmi2OK;
}

static fmi2Status common_get_states(ModelInstance *M, double x[], size_t nx) {
    size_t k;
    if (nx != N_STATES) return fmi2Error;
    for (k = 0; k < nx; k++) x[k] = M->v.r[state_vrs[k]];
    return fmi2OK;
}

static fmi2Status common_get_derivatives(ModelInstance *M, double dx[], size_t nx) {
    size_t k;
    if (nx != N_STATES) return fmi2Error;
    model_outputs(M);
    model_derivatives(M);
    for (k = 0; k < nx; k++) dx[k] = M->v.r[derivative_vrs[k]];
    return fmi2OK;
}

static fmi2Status common_get_event_indicators(ModelInstance *M, double z[], size_t n) {
    if (n != N_EVENT_INDICATORS) return fmi2Error;
    if (n > 0) {
        model_outputs(M);
        model_event_indicators(M, z);
    }
    return fmi2OK;
}

static void common_nominals(double x[], size_t nx) {
    size_t k;
    for (k = 0; k < nx; k++) x[k] = 1.0;
}

#define EVENT_TOLERANCE 1e-10  /* s: located events are bracketed to this (the master's default) */
#define MAX_EVENTS 1000        /* in one RK4 sub-step: more is Zeno-like */

static void indicators_now(ModelInstance *M, double *z) {
    model_outputs(M);
    model_event_indicators(M, z);
}

/* the states from x0 at t0 advanced to t by one RK4 step; the indicators there */
static void state_at(ModelInstance *M, const double *x0, double t0, double t, double *z) {
    int k;
    for (k = 0; k < N_STATES; k++) M->v.r[state_vrs[k]] = x0[k];
    M->v.time = t0;
    if (t > t0 && N_STATES > 0) rk4_step(M, t0, t - t0);
    M->v.time = t;
    indicators_now(M, z);
}

static int crossed(const double *z0, const double *z1, int k) {
    return (z0[k] > 0) != (z1[k] > 0) && z0[k] != 0.0 && isfinite(z1[k]);
}

/* the earliest crossing in (t0, t1] (z1 at t1), by Illinois' regula falsi on re-stepped states */
static double locate(ModelInstance *M, const double *x0, double t0, double t1, const double *z0, const double *z1) {
    double zs[DIM(N_EVENT_INDICATORS)], earliest = t1, lo, hi, g_lo, g_hi, t, g;
    int k, it, side;
    for (k = 0; k < N_EVENT_INDICATORS; k++) {
        if (!crossed(z0, z1, k)) continue;
        lo = t0; hi = earliest; g_lo = z0[k]; side = 0;
        if (hi == t1) g_hi = z1[k];
        else { state_at(M, x0, t0, hi, zs); g_hi = zs[k]; }
        if ((g_hi > 0) == (g_lo > 0)) continue;
        for (it = 0; it < 200 && hi - lo > EVENT_TOLERANCE; it++) {
            t = g_hi != g_lo ? hi - g_hi * (hi - lo) / (g_hi - g_lo) : 0.5 * (lo + hi);
            if (!(lo < t && t < hi)) t = 0.5 * (lo + hi);
            state_at(M, x0, t0, t, zs);
            g = zs[k];
            if ((g > 0) == (g_lo > 0)) { lo = t; g_lo = g; if (side == -1) g_hi /= 2; side = -1; }
            else { hi = t; g_hi = g; if (side == 1) g_lo /= 2; side = 1; }
        }
        earliest = hi;
    }
    return earliest;
}

/* the states from t0 (in M) to t1, inputs held, every state and time event on the way located
   and handled; 0, or -1 when events accumulate (Zeno-like) */
static int advance_located(ModelInstance *M, double t0, double t1) {
    double x0[DIM(N_STATES)], z0[DIM(N_EVENT_INDICATORS)], z1[DIM(N_EVENT_INDICATORS)];
    double t_event, t_time;
    int k, any, count = 0;
    for (k = 0; k < N_STATES; k++) x0[k] = M->v.r[state_vrs[k]];
    M->v.time = t0;
    indicators_now(M, z0);
    for (;;) {
        t_time = M->v.nextEventTimeDefined && M->v.nextEventTime > t0 && M->v.nextEventTime <= t1
            ? M->v.nextEventTime : INFINITY;
        state_at(M, x0, t0, t1, z1);
        for (any = 0, k = 0; k < N_EVENT_INDICATORS; k++) any = any || crossed(z0, z1, k);
        if (!any && t_time > t1) return 0;
        t_event = any ? locate(M, x0, t0, t1, z0, z1) : t1;
        if (t_time <= t_event) t_event = t_time;
        state_at(M, x0, t0, t_event, z1);
        handle_event(M);
        if (++count > MAX_EVENTS) {
            log_message(M, fmi2Error, "logStatusError", "events accumulate (Zeno-like) at t = %.12g", t_event);
            return -1;
        }
        if (t_event >= t1) return 0;
        for (k = 0; k < N_STATES; k++) x0[k] = M->v.r[state_vrs[k]];
        t0 = t_event;
        for (k = 0; k < N_EVENT_INDICATORS; k++) z0[k] = M->v.z[k];
    }
}

/* doStep: RK4 sub-steps of at most the CS_SUBSTEP_VR parameter, inputs held, state events
   located inside them (as the master locates them) and time events stepped onto; an indicator
   whose sign the new inputs changed is an event at the step's start. *terminated is set when
   the model asks to stop. Returns model_check's status. */
static fmi2Status common_do_step(ModelInstance *M, double t0, double step, int *terminated) {
    double h_max = CS_SUBSTEP_VR >= 0 ? M->v.r[CS_SUBSTEP_VR > 0 ? CS_SUBSTEP_VR : 0] : step;
    double h, z[DIM(N_EVENT_INDICATORS)];
    int n, k, jumped = 0;
    fmi2Status status;
    *terminated = 0;
    if (!(h_max > 0)) h_max = step;
    n = (int)ceil(step / h_max - 1e-9);
    if (n < 1) n = 1;
    h = step / n;
    if (N_EVENT_INDICATORS > 0) {
        M->v.time = t0;
        indicators_now(M, z);
        for (k = 0; k < N_EVENT_INDICATORS; k++) jumped = jumped || crossed(M->v.z, z, k);
        if (jumped) handle_event(M);
    }
    for (k = 0; k < n; k++) {
        double t = t0 + k * h, t_end = (k == n - 1) ? t0 + step : t + h;
        if (N_EVENT_INDICATORS > 0 || M->v.nextEventTimeDefined) {
            if (advance_located(M, t, t_end) < 0) return fmi2Error;
        } else if (N_STATES > 0) {
            rk4_step(M, t, h);
        }
        M->v.time = t_end;
        model_outputs(M);
        if (N_EVENT_INDICATORS > 0) model_event_indicators(M, M->v.z);
        status = model_check(M);
        if (status != fmi2OK) return status;
        if (M->v.terminateSimulation) {
            *terminated = 1;
            return fmi2OK;
        }
    }
    return fmi2OK;
}
