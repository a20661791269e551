/*
 * The compiled engine's loop over communication points (cosim.engines.codegen.c calls it through
 * ctypes): the step of cosim.engines.step, with the runtime's sub-step and event locator
 * (cosim_runtime.c). Included after cosim_runtime.c by the generated file, which defines the
 * Engine struct's CrModel functions and these (static):
 *   long engine_constants(Engine *M)            constant blocks, once before a run
 *   long engine_outputs(Engine *M, long n, double t)   1. outputs at point n, loops solved
 *   void engine_updates(Engine *M, long n, double t)   3. discrete updates at their hits
 *   int  engine_slave_outputs(Engine *M, long n)       co-simulation slaves' outputs at their hits
 *   int  engine_slave_steps(Engine *M, long n, double t)   ... and their doStep (nonzero: a call
 *                                               failed, M->slave_failure says which)
 *   int  engine_slave_macro_steps(Engine *M, double t, double h)   every slave's doStep over h
 *   void engine_completed(Engine *M, double t)         model-exchange FMUs' completed steps
 *   long engine_failed(const Engine *M)         the first guard below zero, or CR_OK
 * Each returns CR_OK, a guard's index, or a failure code.
 */

static int engine_finite(const Engine *M) {
    int i;
    for (i = 0; i < NS; i++) if (!isfinite(M->S[i])) return 0;
    for (i = 0; i < NX; i++) if (!isfinite(M->x[i])) return 0;
    for (i = 0; i < ND; i++) if (!isfinite(M->d[i])) return 0;
    return 1;
}

/* where a run stopped: the signals, the states x and d and the guards, for the message */
static void engine_keep(Engine *M, const double *x) {
    int i;
    for (i = 0; i < NS; i++) M->kept[i] = M->S[i];
    for (i = 0; i < NX; i++) M->kept[NS + i] = x[i];
    for (i = 0; i < ND; i++) M->kept[NS + NX + i] = M->d[i];
    for (i = 0; i < NG; i++) M->kept[NS + NX + ND + i] = M->g[i];
}

static void cr_model_failed_at(Engine *M, double t, const double *x) {
    M->t_failure = t;
    engine_keep(M, x);
}

static void engine_bind(Engine *M, double *x, double *d, const double *p, const long *ev, double *r, double *S,
                        double *g, double *kept, double *m, CrEvents *E, const Slave *slaves, const Model *models,
                        long *slave_failure) {
    int i;
    M->x = x; M->d = d; M->p = p; M->ev = ev; M->r = r; M->S = S; M->g = g; M->kept = kept; M->m = m; M->E = E;
    M->slaves = slaves; M->slave_failure = slave_failure; M->t_failure = 0.0; M->current = 0;
    for (i = 0; i < NG; i++) g[i] = 0.0;
    me = models;  /* the model-exchange FMUs the loop integrates, or none */
    me_fail = models != NULL ? slave_failure : me_no_failure;
    me_no_failure[0] = -1;
}

/* constant blocks, once before a run (t = 0); CR_OK or the failed guard */
long cosim_constants(const double *d, const double *p, double *r, double *S, double *kept) {
    Engine M;
    double g[CR_DIM(NG)], x[CR_DIM(NX)], m[CR_DIM(NM)] = {0.0};
    long failure;
    int i;
    for (i = 0; i < NX; i++) x[i] = 0.0;
    engine_bind(&M, x, (double *)d, p, NULL, r, S, g, kept, m, NULL, NULL, NULL, NULL);
    if ((failure = engine_constants(&M)) != CR_OK) engine_keep(&M, x);
    return failure;
}

/* One Runge-Kutta step from t_n, or the locator's advance with events */
static long engine_step(Engine *M, double t, double h, double t_next) {
    int ended = 0;
    long f;
    if (CR_NZ == 0) return cr_substep(M, t, h, M->x, 1);
    f = cr_advance(M, M->E, t, t_next, M->x, &ended);
    /* the stage blocks' outputs at the next point are in S where no external block reads anew there */
    M->current = ended && M->slaves == NULL && me == NULL;
    return f;
}

/* Communication points first..last of 0..steps, from x and d (advanced in place) and S (the signals,
   kept by the caller between calls). rows: the signals S[record[j]] at t_k = k h for k a multiple of
   every, and the last; returns the rows written so far, from row. failure: CR_OK, CR_DIVERGED (a value
   not finite at t_failure), the guard that failed there, or a failure code (the event log half full:
   CR_FAIL_LOG_FULL, E->resume the point to go on from). slaves / models: the external blocks' handles
   (NULL: none). */
long cosim_run(double *x, double *d, const double *p, const long *ev, double *r, long first, long last, long steps,
               double h, long every, const long *record, long n_record, double *rows, long row, double *S,
               long *failure, double *t_failure, double *kept, double *m, CrEvents *E, double loop_tolerance,
               long loop_max_iterations, const Slave *slaves, const Model *models, long *slave_failure) {
    Engine M;
    double g[CR_DIM(NG)];
    long n, j, f;
    int changed = 0;
    engine_bind(&M, x, d, p, ev, r, S, g, kept, m, E, slaves, models, slave_failure);
    M.loop_tolerance = loop_tolerance;
    M.loop_max_iterations = loop_max_iterations;
    *failure = CR_OK;
    for (n = first; n <= last; n++) {
        double t = n * h;
        M.n = n;
        if (CR_NZ > 0 && E->rows * 2 > E->capacity) { E->resume = n; *failure = CR_FAIL_LOG_FULL; return row; }
        if (engine_slave_outputs(&M, n)) { *t_failure = t; return row; }  /* (slave_failure says which) */
        f = engine_outputs(&M, n, t);
        M.current = 0;
        if (f != CR_OK) { *failure = f; *t_failure = t; engine_keep(&M, x); return row; }
        if (CR_NZ > 0 && n == 0) {
            if ((*failure = engine_failed(&M)) != CR_OK) { *t_failure = t; engine_keep(&M, x); return row; }
            if ((f = cr_initialize(&M, E, t, x, &changed)) != CR_OK) {
                *failure = f; *t_failure = M.t_failure; return row;
            }
            if (changed && (f = engine_outputs(&M, n, t)) != CR_OK) {
                *failure = f; *t_failure = t; engine_keep(&M, x); return row;
            }
        }
        if ((*failure = engine_failed(&M)) != CR_OK) { *t_failure = t; engine_keep(&M, x); return row; }
        if (!engine_finite(&M)) { *failure = CR_DIVERGED; *t_failure = t; engine_keep(&M, x); return row; }
        if (n % every == 0 || n == steps) {
            for (j = 0; j < n_record; j++) rows[row * n_record + j] = S[record[j]];
            row++;
        }
        if (n == steps) break;
        engine_updates(&M, n, t);
        if (engine_slave_steps(&M, n, t)) { *t_failure = t; return row; }
        if ((f = engine_step(&M, t, h, (n + 1) * h)) != CR_OK) { *failure = f; *t_failure = M.t_failure; return row; }
        engine_completed(&M, (n + 1) * h);
        if (me_fail[0] >= 0) { *failure = CR_OK; *t_failure = (n + 1) * h; return row; }
    }
    return row;
}

/* Kernel entry points for a hybrid run under the Python master (which steps the other blocks and owns
   S, x and d): the outputs at point n (the modes settled at n = 0), then the updates and one step.
   Both return CR_OK, a failed guard or a failure code, the signals, states and guards kept where a
   guard failed. */
long cosim_outputs(long n, double t, double *x, double *d, const double *p, double *r, double *S, const long *ev,
                   double *kept, double *m, CrEvents *E, double loop_tolerance, long loop_max_iterations) {
    Engine M;
    double g[CR_DIM(NG)];
    long failure;
    int changed = 0;
    engine_bind(&M, x, d, p, ev, r, S, g, kept, m, E, NULL, NULL, NULL);
    M.n = n;
    M.loop_tolerance = loop_tolerance;
    M.loop_max_iterations = loop_max_iterations;
    if ((failure = engine_outputs(&M, n, t)) != CR_OK) { engine_keep(&M, x); return failure; }
    if (CR_NZ > 0 && n == 0) {
        if ((failure = engine_failed(&M)) != CR_OK) { engine_keep(&M, x); return failure; }
        if ((failure = cr_initialize(&M, E, t, x, &changed)) != CR_OK) return failure;
        if (changed && (failure = engine_outputs(&M, n, t)) != CR_OK) { engine_keep(&M, x); return failure; }
    }
    if ((failure = engine_failed(&M)) != CR_OK) engine_keep(&M, x);
    return failure;
}

long cosim_step(long n, double t, double *x, double *d, const double *p, double *r, double *S, const long *ev,
                double h, double t_next, double *kept, double *t_failure, double *m, CrEvents *E,
                double loop_tolerance, long loop_max_iterations) {
    Engine M;
    double g[CR_DIM(NG)];
    long failure;
    engine_bind(&M, x, d, p, ev, r, S, g, kept, m, E, NULL, NULL, NULL);
    M.n = n;
    M.loop_tolerance = loop_tolerance;
    M.loop_max_iterations = loop_max_iterations;
    engine_updates(&M, n, t);
    failure = engine_step(&M, t, h, t_next);
    *t_failure = M.t_failure;
    return failure;
}

/* One macro step of a step-controlled run (cosim.engines.compiled_steps) from t over h, the outputs at t
   evaluated: every co-simulation slave's inputs set (their derivatives where its handle gives rates) and
   doStep(t, h), the compiled blocks' updates and states to t + h, then the slaves' and the
   compiled blocks' outputs at t + h: the Python master's macro step (cosim.engines.step_control._step,
   Kernel.step and Kernel.outputs at point 1 around the FMU blocks' update and outputs) in one call. CR_OK,
   a failed guard or a failure code (t_failure: where); a slave's failed call: CR_OK with slave_failure set. */
long cosim_macro_step(double t, double h, double *x, double *d, const double *p, double *r, double *S,
                      const long *ev, double *kept, double *t_failure, double *m, CrEvents *E, double loop_tolerance,
                      long loop_max_iterations, const Slave *slaves, long *slave_failure) {
    Engine M;
    double g[CR_DIM(NG)];
    long f;
    engine_bind(&M, x, d, p, ev, r, S, g, kept, m, E, slaves, NULL, slave_failure);
    M.n = 1;  /* (every unit is due at every point: no sampled block under step control) */
    M.loop_tolerance = loop_tolerance;
    M.loop_max_iterations = loop_max_iterations;
    *t_failure = t;
    if (engine_slave_macro_steps(&M, t, h)) return CR_OK;  /* (the master's order: the units, then the kernel) */
    engine_updates(&M, 1, t);
    if ((f = engine_step(&M, t, h, t + h)) != CR_OK) { *t_failure = M.t_failure; return f; }
    M.current = 0;  /* (the kernel's outputs are evaluated anew, as cosim_outputs does) */
    *t_failure = t + h;
    if (engine_slave_outputs(&M, 1)) return CR_OK;
    if ((f = engine_outputs(&M, 1, t + h)) != CR_OK) { engine_keep(&M, x); return f; }
    if ((f = engine_failed(&M)) != CR_OK) engine_keep(&M, x);
    return f;
}

/* The slaves' FMU states (fmi2GetFMUstate / SetFMUstate / FreeFMUstate, FMI 3.0 alike) into or from
   states[0..n-1] (what: 0 save, reusing a state saved there before; 1 restore; 2 free): a step-controlled
   run's snapshot, without serialising. The slave whose call failed, or -1. */
long cosim_slave_states(const Slave *slaves, long n, void **states, long what) {
    long i;
    for (i = 0; i < n; i++) {
        const Slave *s = &slaves[i];
        int status = what == 0 ? s->get_state(s->component, &states[i])
                   : what == 1 ? s->set_state(s->component, states[i])
                   : states[i] != NULL ? s->free_state(s->component, &states[i]) : 0;
        if (status > 1) return i;
    }
    return -1;
}
