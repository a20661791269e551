/*
 * The parts of fmi2_runtime.c and fmi3_runtime.c that do not depend on the FMI version: the
 * model's hooks offered to the C runtime of robot-cosim (cosim_runtime.c: the sub-step from the
 * tableau, the event locator, the event iteration, the Zeno rule, the modes decided anew where the
 * inputs jump), so that an exported FMU steps, locates and decides its modes with the same code as
 * the compiled engine. Included by both after ModelInstance and the state tables are declared;
 * it declares the model's hooks, which the model file defines.
 *
 * The model's hooks work on the instance's values (M->v.r: time, states, inputs in their slots):
 * model_outputs, model_derivatives, model_event_indicators; with CR_UNITS (an exported model: its
 * blocks are the event units) model_mode_updates(M, mn) gives every unit's new modes from the values
 * now and model_unit_apply(M, unit, mn) applies one unit's (its states reset): whether they changed;
 * without (a hand-written model) model_event(M) is one opaque unit's event, as an FMU keeps it.
 */

/* the model's hooks (the model file defines them; fmi2Status is fmi3Status in an FMI 3.0 build) */
static void model_defaults(ModelInstance *M);
static void model_initialize(ModelInstance *M);
static void model_outputs(ModelInstance *M);
static void model_derivatives(ModelInstance *M);
static void model_event_indicators(ModelInstance *M, double *z);
#if CR_NT > 0
static void model_tear_values(ModelInstance *M, double *g);
static void model_tear_jacobian(ModelInstance *M, double *J);
#endif
#ifdef CR_UNITS
static void model_mode_updates(ModelInstance *M, double *mn);
static int model_unit_apply(ModelInstance *M, int unit, const double *mn);
static void model_event(ModelInstance *M) { (void)M; }
#else
static void model_event(ModelInstance *M);
#endif
static fmi2Status model_check(ModelInstance *M);
#ifdef CR_UNITS
#if CR_NTE > 0
static void model_time_events(ModelInstance *M, double *te);

/* the earliest of the sources' switching times after t (INFINITY: none) */
static double scheduled_after(ModelInstance *M, double t) {
    double te[CR_NTE], best = INFINITY;
    int k;
    model_time_events(M, te);
    for (k = 0; k < CR_NTE; k++) if (te[k] > t && te[k] < best) best = te[k];
    return best;
}
#else
static double scheduled_after(ModelInstance *M, double t) { (void)M; (void)t; return INFINITY; }
#endif

/* the next time event an importer steps onto: the look where an indicator left at zero goes, or
   the sources' next switch, whichever comes first */
static void schedule_next_event(ModelInstance *M) {
    double next = scheduled_after(M, M->v.time);
    if (M->v.leavePending && M->v.leaveTime < next) next = M->v.leaveTime;
    M->v.nextEventTimeDefined = isfinite(next) ? 1 : 0;
    M->v.nextEventTime = isfinite(next) ? next : 0.0;
}
#endif

static const int held_vrs[CR_DIM(CR_NH)] = CR_HELD_VRS;
static const int latched_vrs[CR_DIM(CR_NL)] = CR_LATCHED_VRS;

/* co-simulation: outputs latched as a step ends (fmu.exporting.latched): what the getters give of
   them until the next step is their value then, under the inputs held over it; inputs set at the
   communication point act in the next step, not on them. In Initialization Mode they follow. */
static void latch_outputs(ModelInstance *M) {
    int k;
    for (k = 0; k < CR_NL; k++) M->v.latched[k] = M->v.r[latched_vrs[k]];
    M->v.latched_set = CR_NL > 0;
}

/* the latched values into the outputs (after a getter computed them from the inputs now) */
static void latched_outputs(ModelInstance *M) {
    int k;
    if (M->initializing || !M->v.latched_set) return;
    for (k = 0; k < CR_NL; k++) M->v.r[latched_vrs[k]] = M->v.latched[k];
}

static int is_latched(int vr) {
    int k;
    for (k = 0; k < CR_NL; k++)
        if (latched_vrs[k] == vr) return 1;
    return 0;
}

/* w * p, and 0 where w is 0: a derivative through an untaken branch (its weight 0) may be inf or NaN
   where that branch is (fmu.exporting.program._product) */
static double cr_weighted(double w, double p) { return w == 0.0 ? 0.0 : w * p; }

static void bind_events(ModelInstance *M) {
    CrEvents *E = &M->v.E;
    E->log = M->v.E_log;
    E->last = M->v.E_last;
    E->close = M->v.E_close;
    E->z_end = M->v.E_z_end;
    E->held_end = M->v.E_held_end;
    E->loop_stats = M->v.E_stats;
    E->gap = M->v.E_gap;
}

/* the locator's state at instantiation and reset: no event yet, no log (the importer has none) */
static void init_events(ModelInstance *M) {
    int b;
    memset(&M->v.E, 0, sizeof(M->v.E));
    M->v.E.tolerance = EVENT_TOLERANCE;
    M->v.E.capacity = CR_FMU_LOG_ROWS;
    for (b = 0; b < CR_NB; b++) { M->v.E_last[b] = NAN; M->v.E_close[b] = 0.0; M->v.E_gap[b] = NAN; }
    bind_events(M);
}

static void gather_states(ModelInstance *M, double *x) {
    int k;
    for (k = 0; k < N_STATES; k++) x[k] = M->v.r[state_vrs[k]];
}

static void scatter_states(ModelInstance *M, const double *x) {
    int k;
    for (k = 0; k < N_STATES; k++) M->v.r[state_vrs[k]] = x[k];
}

/* during a co-simulation step whose inputs have derivatives: each Real input at t on its polynomial
   u(t0) + r1 (t - t0) + r2 (t - t0)^2 / 2 (fmi2SetRealInputDerivatives; else held) */
static void input_ramp(ModelInstance *M, double t) {
    int k;
    double tau = t - M->v.in_t0;
    for (k = 0; k < CR_NH; k++) M->v.r[held_vrs[k]] = M->v.in_base[k] + tau * (M->v.in_rate1[k] + 0.5 * tau * M->v.in_rate2[k]);
}

static void sync(ModelInstance *M, double t, const double *x) {
    M->v.time = t;
    scatter_states(M, x);
    if (M->v.in_ramp) input_ramp(M, t);
}

/* the derivative of order 1 or 2 of Real inputs for the next doStep (FMI 2.0 canInterpolateInputs) */
static fmi2Status common_set_input_derivatives(ModelInstance *M, const unsigned int vr[], size_t nvr, const int order[],
                                               const double value[]) {
    size_t j;
    int k;
    for (j = 0; j < nvr; j++) {
        for (k = 0; k < CR_NH && held_vrs[k] != (int)vr[j]; k++) {}
        if (k == CR_NH) {
            log_message(M, fmi2Error, "logStatusError", "setRealInputDerivatives: value reference %u is not a Real "
                        "input", vr[j]);
            return fmi2Error;
        }
        if (order[j] != 1 && order[j] != 2) {
            log_message(M, fmi2Error, "logStatusError", "setRealInputDerivatives: order %d (orders 1 and 2 are taken)",
                        order[j]);
            return fmi2Error;
        }
        (order[j] == 1 ? M->v.in_rate1 : M->v.in_rate2)[k] = value[j];
    }
    return fmi2OK;
}

/* the outputs a getter returns: in Initialization Mode computed as exitInitializationMode will have
   them (f_init: the states from their start parameters as set so far, the inputs as set), so that a
   master propagating the connected values there reads consistent ones */
static void getter_outputs(ModelInstance *M) {
    if (M->initializing) model_initialize(M);
    model_outputs(M);
}

/* ---- the runtime's hooks --------------------------------------------------------------------- */

static long cr_model_stage_outputs(ModelInstance *M, double t, const double *x) {
    sync(M, t, x);
    model_outputs(M);
    return CR_OK;
}

static void cr_model_derivatives(ModelInstance *M, double t, const double *x, double *dx) {
    int k;
    sync(M, t, x);
    model_outputs(M);
    model_derivatives(M);
    for (k = 0; k < N_STATES; k++) dx[k] = M->v.r[derivative_vrs[k]];
}

static void cr_model_indicators(ModelInstance *M, double t, const double *x, double *z) {
    sync(M, t, x);
    model_outputs(M);
    model_event_indicators(M, z);
}

static void cr_model_held(ModelInstance *M, double *h) {
    int k;
    for (k = 0; k < CR_NH; k++) h[k] = M->v.r[held_vrs[k]];
}

static void cr_model_failed_at(ModelInstance *M, double t, const double *x) { (void)M; (void)t; (void)x; }

#ifdef CR_UNITS
static void cr_model_pass_begin(ModelInstance *M, double t, const double *x) { (void)M; (void)t; (void)x; }

/* the unit's new modes from the values now: after the units before it in this pass changed and the
   stage outputs were evaluated again (Gauss-Seidel, as the engines' on_event: the end point decides
   from what the joints' new modes give, not from their modes before the pass) */
static int cr_model_event(ModelInstance *M, int unit, double t, double *x) {
    int changed;
    sync(M, t, x);
    model_mode_updates(M, M->v.mn);
    changed = model_unit_apply(M, unit, M->v.mn);
    gather_states(M, x);  /* (its states reset where its modes changed) */
    return changed;
}

static double *cr_model_modes(ModelInstance *M) { return M->v.r + CR_FIRST_MODE_VR; }
static const double *cr_model_signals(ModelInstance *M) { (void)M; return NULL; }
/* the switches of its sources at given times (model_time_events): the earliest after `after` */
static double cr_model_time_event(ModelInstance *M, double after, int *unit) {
    *unit = -1;  /* (every unit decides at a time event) */
    return scheduled_after(M, after);
}
#else
static void cr_model_pass_begin(ModelInstance *M, double t, const double *x) { (void)M; (void)t; (void)x; }

/* one opaque unit: the model's own event (its discrete update); what it changed shows in the values */
static int cr_model_event(ModelInstance *M, int unit, double t, double *x) {
    (void)unit;
    sync(M, t, x);
    M->v.valuesOfContinuousStatesChanged = 0;
    model_event(M);
    model_outputs(M);
    gather_states(M, x);
    return 0;
}

static double *cr_model_modes(ModelInstance *M) { return M->v.mn; }
static const double *cr_model_signals(ModelInstance *M) { return M->v.r; }
static double cr_model_time_event(ModelInstance *M, double after, int *unit) {
    (void)after;
    *unit = 0;
    return CR_NB > 0 && M->v.nextEventTimeDefined ? M->v.nextEventTime : INFINITY;
}
#endif

#include "cosim_runtime.c"

/* ---- algebraic loops inside the model (fmu.exporting.loops) ----------------------------------- */

#if CR_NT > 0
static const int tear_vrs[CR_NT] = CR_TEAR_VRS;

/* The torn values in M->v.r solved by Newton's method from what they hold (LoopSolver.solve):
   |g - x| <= LOOP_TOLERANCE (1 + |x|) for each, g what the loop computes from them. 0; or 1 where
   it does not converge or its matrix is singular (logged, M->v.loopFailed set). */
static int solve_tears(ModelInstance *M) {
    double g[CR_NT], J[CR_NT * CR_NT], a[CR_LOOP_MAX_N][CR_LOOP_MAX_N], r[CR_NT], dx[CR_NT], worst;
    int i, j, converged;
    long iteration;
    if (M->v.loopFailed) return 1;
    for (iteration = 0;; iteration++) {
        model_tear_values(M, g);
        for (converged = 1, worst = 0.0, i = 0; i < CR_NT; i++) {
            const double x = M->v.r[tear_vrs[i]];
            r[i] = g[i] - x;
            converged = converged && fabs(r[i]) <= LOOP_TOLERANCE * (1.0 + fabs(x));
            if (!(fabs(r[i]) <= worst)) worst = fabs(r[i]);
        }
        if (converged) return 0;
        if (iteration == LOOP_MAX_ITERATIONS) {
            log_message(M, fmi2Error, "logStatusError", "algebraic loop %s does not converge at t = %.12g s: "
                        "residual %.3g after %d Newton iterations", LOOP_TEXT, M->v.time, worst, LOOP_MAX_ITERATIONS);
            M->v.loopFailed = 1;
            return 1;
        }
        model_tear_jacobian(M, J);
        for (i = 0; i < CR_NT; i++) for (j = 0; j < CR_NT; j++) a[i][j] = (i == j ? 1.0 : 0.0) - J[i * CR_NT + j];
        if (!cr_lu_solve(CR_NT, a, r, dx)) {
            log_message(M, fmi2Error, "logStatusError", "algebraic loop %s has no unique solution at t = %.12g s "
                        "(its Newton matrix is singular; residual %.3g)", LOOP_TEXT, M->v.time, worst);
            M->v.loopFailed = 1;
            return 1;
        }
        for (i = 0; i < CR_NT; i++) M->v.r[tear_vrs[i]] = M->v.r[tear_vrs[i]] + dx[i];
    }
}

/* J (rows x cols) = dy/dk of the unknowns by the knowns with the torn values solved: from B, their
   derivatives with the torn values held ((rows + n) x (cols + n), the last n rows what the torn
   values must equal, the last n columns by the torn values): dy/dk = B_yk + B_yx dx/dk, where
   (I - B_gx) dx/dk = B_gk. */
static void tear_jacobian(const double *B, int rows, int cols, double *J) {
    const int w = cols + CR_NT;
    double a[CR_LOOP_MAX_N][CR_LOOP_MAX_N], b[CR_NT], dxdk[CR_NT];
    int i, j, k;
    for (k = 0; k < cols; k++) {
        for (i = 0; i < CR_NT; i++) {
            for (j = 0; j < CR_NT; j++) a[i][j] = (i == j ? 1.0 : 0.0) - B[(rows + i) * w + cols + j];
            b[i] = B[(rows + i) * w + k];
        }
        if (!cr_lu_solve(CR_NT, a, b, dxdk)) for (i = 0; i < CR_NT; i++) dxdk[i] = 0.0;
        for (i = 0; i < rows; i++) {
            double s = B[i * w + k];
            for (j = 0; j < CR_NT; j++) s += B[i * w + cols + j] * dxdk[j];
            J[i * cols + k] = s;
        }
    }
}
#endif

/* ---- FMI calls ------------------------------------------------------------------------------- */

static void handle_event(ModelInstance *M) {
    M->v.valuesOfContinuousStatesChanged = 0;
    model_event(M);
    model_outputs(M);
    model_event_indicators(M, M->v.z);
}

/* the events the runtime logged since the last flush, one logEvents message each (with logging
   on): time, block, cause (a mask of its crossing indicators, or a CR_CAUSE_ code), its modes */
static void flush_event_log(ModelInstance *M) {
    CrEvents *E = &M->v.E;
    long j, n = (long)E->rows < (long)E->capacity ? (long)E->rows : (long)E->capacity;
    int k;
    if (M->loggingOn) {
        for (j = 0; j < n; j++) {
            const double *row = E->log + j * CR_LOGW;
            char modes[32 * 2 * CR_MAXM + 8];
            size_t used = 0;
            for (k = 0; k < 2 * CR_MAXM && used + 32 < sizeof(modes); k++)
                used += (size_t)snprintf(modes + used, sizeof(modes) - used, k == CR_MAXM ? " -> %g" : " %g",
                                         row[3 + k]);
            log_message(M, fmi2OK, "logEvents", "event at t = %.17g s: block %s, cause %g, modes%s", row[0],
                        unit_names[(int)row[1]], row[2], modes);
        }
        if ((long)E->rows > n)
            log_message(M, fmi2OK, "logEvents", "(%ld more events not shown)", (long)E->rows - n);
    }
    E->rows = 0;
}

/* why the runtime stopped, logged where the importer reads it */
static void log_failure(ModelInstance *M, long f) {
    CrEvents *E = &M->v.E;
    if (f == CR_FAIL_ZENO)
        log_message(M, fmi2Error, "logStatusError", "events accumulate (Zeno-like): unit %s at t = %.12g s, %.3g s "
                    "after the one before (%d events in this step)", unit_names[(int)E->fail_unit], E->fail_t,
                    isnan(E->fail_previous) ? 0.0 : E->fail_t - E->fail_previous, (int)E->fail_count);
    else if (f == CR_FAIL_UNSETTLED)
        log_message(M, fmi2Error, "logStatusError", "the modes do not settle at t = %.12g s after %d event "
                    "iterations", E->fail_t, CR_MAX_ITERATIONS);
    else
        log_message(M, fmi2Error, "logStatusError", "the step failed (code %ld) at t = %.12g s", f, E->fail_t);
}

/* the modes settled at the start (exitInitializationMode), the inputs as they are held then */
static fmi2Status common_initialize_events(ModelInstance *M) {
    double x[CR_DIM(N_STATES)];
    int changed = 0;
    long f;
    gather_states(M, x);
    if (CR_NZ > 0 || CR_NTE > 0) {  /* (the modes of switches at given times settle here too) */
        if ((f = cr_initialize(M, &M->v.E, M->v.time, x, &changed)) != CR_OK) {
            log_failure(M, f);
            return fmi2Error;
        }
        flush_event_log(M);
        scatter_states(M, x);
    } else {
        cr_model_held(M, M->v.E.held_end);
        M->v.E.ends_set = 1.0;
    }
    model_outputs(M);
    model_event_indicators(M, M->v.z);
    latch_outputs(M);
#ifdef CR_UNITS
    schedule_next_event(M);
#endif
    return fmi2OK;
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
    if (M->v.loopFailed) return fmi2Error;
    model_derivatives(M);
    for (k = 0; k < nx; k++) dx[k] = M->v.r[derivative_vrs[k]];
    return fmi2OK;
}

static fmi2Status common_get_event_indicators(ModelInstance *M, double z[], size_t n) {
    if (n != N_EVENT_INDICATORS) return fmi2Error;
    if (n > 0) {
        model_outputs(M);
        if (M->v.loopFailed) return fmi2Error;
        model_event_indicators(M, z);
    }
    return fmi2OK;
}

static void common_nominals(double x[], size_t nx) {
    size_t k;
    for (k = 0; k < nx; k++) x[k] = 1.0;
}

/* ---- model exchange: the importer locates the events; the modes decided one pass per call ---- */

/* enterEventMode: a new event (the modes each unit had are remembered for it) */
static void common_enter_event_mode(ModelInstance *M) {
    cr_history_begin(M, &M->v.E, &M->H);
    M->passes = 0;
}

/* newDiscreteStates / updateDiscreteStates: one pass of the event iteration from the values now (the
   importer sets the inputs in between: a loop through this FMU is solved between the passes, as the
   master does for its own blocks); *needed while modes changed. An event that is over counts for
   the Zeno rule, and an indicator it leaves at zero schedules a look where it goes. */
static fmi2Status common_new_discrete_states(ModelInstance *M, int *needed) {
#ifdef CR_UNITS
    double x[CR_DIM(N_STATES)], before[CR_DIM(N_STATES)];
    int k, changed, zero = 0;
    long count = 0, f;
    int look = M->v.leavePending && M->v.time >= M->v.leaveTime;  /* this event is the scheduled look */
    gather_states(M, x);
    for (k = 0; k < N_STATES; k++) before[k] = x[k];
    M->v.valuesOfContinuousStatesChanged = 0;
    changed = cr_event_pass(M, &M->v.E, &M->H, M->v.time, -1, M->passes ? CR_CAUSE_ITERATION : CR_CAUSE_START, 0,
                            x);
    scatter_states(M, x);
    for (k = 0; k < N_STATES; k++) if (x[k] != before[k]) M->v.valuesOfContinuousStatesChanged = 1;
    model_outputs(M);
    model_event_indicators(M, M->v.z);
    M->passes++;
    *needed = changed;
    if (changed && M->passes >= CR_MAX_ITERATIONS) {
        log_message(M, fmi2Error, "logStatusError", "the modes do not settle at t = %.12g s after %d event "
                    "iterations", M->v.time, CR_MAX_ITERATIONS);
        return fmi2Error;
    }
    if (changed) return fmi2OK;
    flush_event_log(M);
    if (M->H.switched && (f = cr_count_event(&M->v.E, M->v.time, M->H.first_switched,
                                             look ? CR_CAUSE_TIME_EVENT : CR_CAUSE_ITERATION, 1, 0, &count,
                                             M->v.time)) != CR_OK) {
        log_failure(M, f);
        return fmi2Error;
    }
    for (k = 0; k < N_EVENT_INDICATORS; k++) zero = zero || M->v.z[k] == 0.0;
    if (zero) {  /* where the zero goes: a look a little later (ten times later each time it is zero still) */
        M->v.leaveDelay = look ? 10.0 * M->v.leaveDelay : CR_LEAVE * EVENT_TOLERANCE;
        M->v.leavePending = 1;
        M->v.leaveTime = M->v.time + M->v.leaveDelay;
    } else if (look) {  /* this was the look */
        M->v.leavePending = 0;
    }
    schedule_next_event(M);
    return fmi2OK;
#else
    handle_event(M);
    *needed = 0;
    return fmi2OK;
#endif
}

/* ---- co-simulation: doStep with the runtime's sub-steps --------------------------------------- */

#ifdef SAMPLE_PERIOD
/* a sampled model (fmu/exporting/sampled.py): no continuous states; it runs at the hits m * P */
static fmi2Status model_sample(ModelInstance *M);

/* whether t is a hit: within a billionth of a period of m * P */
static int sample_hit(double t) {
    double m = floor(t / SAMPLE_PERIOD + 0.5);
    return fabs(t - m * SAMPLE_PERIOD) <= 1e-9 * SAMPLE_PERIOD;
}

/* doStep: every hit in [t0, t0 + step), at m * P (not accumulated, as the master's grid), with
   the inputs set before the call; the outputs hold what the last hit left */
static fmi2Status common_do_step(ModelInstance *M, double t0, double step, int *terminated) {
    double t_end = t0 + step, m;
    fmi2Status status;
    *terminated = 0;
    for (m = ceil(t0 / SAMPLE_PERIOD - 1e-9); m * SAMPLE_PERIOD < t_end - 1e-9 * SAMPLE_PERIOD; m += 1.0) {
        M->v.time = m * SAMPLE_PERIOD;
        status = model_sample(M);
        if (status != fmi2OK) return status;
    }
    M->v.time = t_end;
    return fmi2OK;
}
#else
/* doStep: sub-steps of at most the CS_SUBSTEP_VR parameter, inputs held; the modes decided anew
   where the inputs jumped at the step's start, state events located inside the sub-steps and time
   events stepped onto, as the master does. *terminated is set when the model asks to stop.
   Returns model_check's status. */
static fmi2Status step_substeps(ModelInstance *M, double t0, double step, int n, double h, double *x, int *terminated);

static fmi2Status common_do_step(ModelInstance *M, double t0, double step, int *terminated) {
    double h_max = CS_SUBSTEP_VR >= 0 ? M->v.r[CS_SUBSTEP_VR > 0 ? CS_SUBSTEP_VR : 0] : step;
    double h, x[CR_DIM(N_STATES)];
    int n, k;
    fmi2Status status;
    *terminated = 0;
    if (!(h_max > 0)) h_max = step;
    n = (int)ceil(step / h_max - 1e-9);
    if (n < 1) n = 1;
    h = step / n;
    gather_states(M, x);
    M->v.in_ramp = 0;  /* the inputs' derivatives, where the importer set them: followed over this step */
    for (k = 0; k < CR_NH; k++) {
        M->v.in_base[k] = M->v.r[held_vrs[k]];
        M->v.in_ramp = M->v.in_ramp || M->v.in_rate1[k] != 0.0 || M->v.in_rate2[k] != 0.0;
    }
    M->v.in_t0 = t0;
    status = step_substeps(M, t0, step, n, h, x, terminated);
    if (status == fmi2OK) latch_outputs(M);
    M->v.in_ramp = 0;  /* (they hold for one step; the inputs stay where the polynomial ended) */
    for (k = 0; k < CR_NH; k++) M->v.in_rate1[k] = M->v.in_rate2[k] = 0.0;
    return status;
}

/* doStep's n sub-steps of h from t0 */
static fmi2Status step_substeps(ModelInstance *M, double t0, double step, int n, double h, double *x, int *terminated) {
    int k, ended;
    long f;
    fmi2Status status;
    for (k = 0; k < n; k++) {
        double t = t0 + k * h, t_end = (k == n - 1) ? t0 + step : t + h;
        if (CR_NZ > 0 || CR_NTE > 0 || M->v.nextEventTimeDefined) {
            if ((f = cr_model_stage_outputs(M, t, x)) == CR_OK) f = cr_advance(M, &M->v.E, t, t_end, x, &ended);
        } else {
            f = N_STATES > 0 ? cr_substep(M, t, t_end - t, x, 0) : CR_OK;
        }
        flush_event_log(M);
        if (f != CR_OK) {
            scatter_states(M, x);
            log_failure(M, f);
            return fmi2Error;
        }
        sync(M, t_end, x);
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
#endif
