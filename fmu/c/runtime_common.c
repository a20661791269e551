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
