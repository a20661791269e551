/*
 * The parts of fmi2_runtime.c and fmi3_runtime.c that do not depend on the FMI version: the
 * event handling and the co-simulation RK4 step. Included by both after ModelInstance, the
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

/* doStep: RK4 sub-steps of at most the CS_SUBSTEP_VR parameter, inputs held, events at sub-step
   ends; *terminated is set when the model asks to stop. Returns model_check's status. */
static fmi2Status common_do_step(ModelInstance *M, double t0, double step, int *terminated) {
    double h_max = CS_SUBSTEP_VR >= 0 ? M->v.r[CS_SUBSTEP_VR > 0 ? CS_SUBSTEP_VR : 0] : step;
    double h;
    int n, k;
    fmi2Status status;
    *terminated = 0;
    if (!(h_max > 0)) h_max = step;
    n = (int)ceil(step / h_max - 1e-9);
    if (n < 1) n = 1;
    h = step / n;
    for (k = 0; k < n; k++) {
        double t = t0 + k * h;
        if (N_STATES > 0) rk4_step(M, t, h);
        M->v.time = (k == n - 1) ? t0 + step : t + h;
        model_outputs(M);
        if (state_event(M) || (M->v.nextEventTimeDefined && M->v.time >= M->v.nextEventTime - 1e-12)) {
            handle_event(M);
        }
        status = model_check(M);
        if (status != fmi2OK) return status;
        if (M->v.terminateSimulation) {
            *terminated = 1;
            return fmi2OK;
        }
    }
    return fmi2OK;
}
