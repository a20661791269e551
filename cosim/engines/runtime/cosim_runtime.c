/*
 * The event and step runtime (see cosim_runtime.h). Each function performs the operations of its
 * namesake in cosim/engines/events.py (EventLocator) or cosim/engines/loops.py (LoopSolver), in
 * the same order, so that the compiled engine gives the interpreted engine's numbers bit for bit.
 *
 * The includer provides, for its CrModel:
 *   long cr_model_stage_outputs(CrModel *M, double t, const double *x)
 *       the outputs evaluated at a stage (its loops solved there), then its guards: CR_OK, a
 *       guard's index, or a failure code;
 *   void cr_model_derivatives(CrModel *M, double t, const double *x, double *dx)
 *   void cr_model_indicators(CrModel *M, double t, const double *x, double *z)
 *   int  cr_model_event(CrModel *M, int unit, double t, double *x)
 *       the unit's modes updated from the values now, its states reset: 1 where its modes changed,
 *       2 where only its states did, 0 neither (an opaque unit runs its event mode and returns 0);
 *   double *cr_model_modes(CrModel *M);  const double *cr_model_signals(CrModel *M);
 *   void cr_model_held(CrModel *M, double *h)       the held signals now;
 *   double cr_model_time_event(CrModel *M, double after, int *unit)   the earliest time event after
 *       `after` (INFINITY: none);
 *   void cr_model_failed_at(CrModel *M, double t, const double *x)   where a stop happened;
 *   void cr_model_pass_begin(CrModel *M, double t, const double *x)   before each pass of the
 *       event iteration (nothing in the engines and an exported FMU: each unit decides in cr_model_event).
 */
#include "cosim_runtime.h"

static long cr_model_stage_outputs(CrModel *M, double t, const double *x);
static void cr_model_derivatives(CrModel *M, double t, const double *x, double *dx);
static void cr_model_indicators(CrModel *M, double t, const double *x, double *z);
static int cr_model_event(CrModel *M, int unit, double t, double *x);
static double *cr_model_modes(CrModel *M);
static const double *cr_model_signals(CrModel *M);
static void cr_model_held(CrModel *M, double *h);
static double cr_model_time_event(CrModel *M, double after, int *unit);
static void cr_model_failed_at(CrModel *M, double t, const double *x);
static void cr_model_pass_begin(CrModel *M, double t, const double *x);


/* ---- one Runge-Kutta step of x from t over dt (Master.substep) --------------------------------- */
static long cr_substep(CrModel *M, double t, double dt, double *x, int ready) {
    double xs[CR_DIM(CR_NX)], k[CR_NSTAGES][CR_DIM(CR_NX)], ti;
    long f;
    int i, j, s;
    if (!ready && (f = cr_model_stage_outputs(M, t, x)) != CR_OK) { cr_model_failed_at(M, t, x); return f; }
    cr_model_derivatives(M, t, x, k[0]);
    for (s = 1; s < CR_NSTAGES; s++) {
        for (i = 0; i < CR_NX; i++) xs[i] = x[i];
        for (j = 0; j < s; j++) {
            double step = dt * CR_A[s][j];
            if (CR_A[s][j] == 0.0) continue;  /* (the tableau's zeros are not added: Stage.increments) */
            for (i = 0; i < CR_NX; i++) xs[i] += step * k[j][i];
        }
        ti = t + CR_C[s] * dt;
        if ((f = cr_model_stage_outputs(M, ti, xs)) != CR_OK) { cr_model_failed_at(M, ti, xs); return f; }
        cr_model_derivatives(M, ti, xs, k[s]);
    }
    for (s = 0; s < CR_NSTAGES; s++) {
        double step = dt * CR_B[s];
        for (i = 0; i < CR_NX; i++) x[i] += step * k[s][i];
    }
    return CR_OK;
}

/* ---- located events (EventLocator) ---------------------------------------------------------- */

/* x from start at t0 advanced to t (one sub-step); the stage outputs and the indicators there */
static long cr_state_at(CrModel *M, const double *start, double t0, double t, int fresh, double *x, double *z) {
    long f;
    int i;
    for (i = 0; i < CR_NX; i++) x[i] = start[i];
    if (t > t0 && (f = cr_substep(M, t0, t - t0, x, fresh)) != CR_OK) return f;
    if ((f = cr_model_stage_outputs(M, t, x)) != CR_OK) { cr_model_failed_at(M, t, x); return f; }
    cr_model_indicators(M, t, x, z);
    return CR_OK;
}

static int cr_unit_of(int i) {
    int b = 0;
    while (i >= CR_UNIT_Z[b + 1]) b++;
    return b;
}

/* whether an indicator of a block with modes that is zero in z0 is not in z1 (EventLocator._leaving) */
static int cr_leaving(const double *z0, const double *z1) {
    int i;
    for (i = 0; i < CR_NZ; i++) if (CR_UNIT_NM[cr_unit_of(i)] > 0 && z0[i] == 0.0 && z1[i] != 0.0) return 1;
    return 0;
}

/* the first time after lo (zero there still) at which an indicator zero at t0 is not, bisected to the
   tolerance (hi: not zero), into *t_event; x left there (EventLocator._leaves_zero) */
static long cr_leaves_zero(CrModel *M, const CrEvents *E, const double *start, double t0, double lo, double hi,
                           const double *z0, double *x, double *t_event) {
    double w[CR_DIM(CR_NZ)], mid;
    long f;
    while (hi - lo > E->tolerance) {
        mid = lo + 0.5 * (hi - lo);
        if ((f = cr_state_at(M, start, t0, mid, 0, x, w)) != CR_OK) return f;
        if (cr_leaving(z0, w)) hi = mid; else lo = mid;
    }
    if ((f = cr_state_at(M, start, t0, hi, 0, x, w)) != CR_OK) return f;
    *t_event = hi;
    return CR_OK;
}

/* the crossings from z0 to z1 (sign changed, z0 not zero, z1 finite), into cross; how many */
static int cr_crossings(const double *z0, const double *z1, int *cross) {
    int n = 0, i;
    for (i = 0; i < CR_NZ; i++) if ((z0[i] > 0) != (z1[i] > 0) && z0[i] != 0.0 && isfinite(z1[i])) cross[n++] = i;
    return n;
}

/* the unit of the first crossing, and its crossing indicators as a bit mask */
static double cr_what_crossed(const int *cross, int n, int *who) {
    double what = 0.0;
    int i;
    *who = cr_unit_of(cross[0]);
    for (i = 0; i < n; i++) if (cr_unit_of(cross[i]) == *who) what += ldexp(1.0, cross[i] - CR_UNIT_Z[*who]);
    return what;
}

/* the earliest crossing in (t0, t1] of cross[0..n), bracketed to the tolerance (its right end) */
static long cr_locate(CrModel *M, const CrEvents *E, const double *start, double t0, double t1, const double *z0,
                      const double *z1, const int *cross, int n, double *x, double *earliest) {
    double zs[CR_DIM(CR_NZ)], lo, hi, g_lo, g_hi, tt, gv;
    int c, i, it, side;
    long f;
    *earliest = t1;
    for (c = 0; c < n; c++) {
        i = cross[c];
        lo = t0; hi = *earliest; g_lo = z0[i]; side = 0;
        if (hi == t1) g_hi = z1[i];
        else {
            if ((f = cr_state_at(M, start, t0, hi, 0, x, zs)) != CR_OK) return f;
            g_hi = zs[i];
        }
        if ((g_hi > 0) == (g_lo > 0)) continue;  /* it crosses after the earliest one found */
        for (it = 0; it < CR_ILLINOIS_ITERATIONS; it++) {
            if (hi - lo <= E->tolerance) break;
            tt = g_hi != g_lo ? hi - g_hi * (hi - lo) / (g_hi - g_lo) : 0.5 * (lo + hi);
            if (!(lo < tt && tt < hi)) tt = 0.5 * (lo + hi);
            if ((f = cr_state_at(M, start, t0, tt, 0, x, zs)) != CR_OK) return f;
            gv = zs[i];
            if ((gv > 0) == (g_lo > 0)) {
                lo = tt; g_lo = gv;
                if (side == -1) g_hi = g_hi / 2;  /* Illinois: the stale end halved */
                side = -1;
            } else {
                hi = tt; g_hi = gv;
                if (side == 1) g_lo = g_lo / 2;
                side = 1;
            }
        }
        *earliest = hi;
    }
    return CR_OK;
}

static void cr_log_row(CrEvents *E, long at, double t, int b, double cause, const double *before,
                       const double *after) {
    long rows = (long)E->rows, j;
    int k;
    if (rows < (long)E->capacity) {
        for (j = rows; j > at; j--) for (k = 0; k < CR_LOGW; k++) E->log[j * CR_LOGW + k] = E->log[(j - 1) * CR_LOGW + k];
        E->log[at * CR_LOGW] = t; E->log[at * CR_LOGW + 1] = b; E->log[at * CR_LOGW + 2] = cause;
        for (k = 0; k < CR_MAXM; k++) {
            E->log[at * CR_LOGW + 3 + k] = k < CR_UNIT_NM[b] ? before[k] : 0.0;
            E->log[at * CR_LOGW + 3 + CR_MAXM + k] = k < CR_UNIT_NM[b] ? after[k] : 0.0;
        }
    }
    E->rows = rows + 1;
}

static void cr_history_begin(CrModel *M, const CrEvents *E, CrHistory *H) {
    const double *m = cr_model_modes(M);
    int b, k;
    for (b = 0; b < CR_NB; b++) {
        H->n_seen[b] = 1;
        for (k = 0; k < CR_UNIT_NM[b]; k++) H->seen[b][0][k] = m[CR_UNIT_M[b] + k];
    }
    H->first = (long)E->rows;
    H->logged_who = H->switched = 0;
    H->first_switched = -1;
}

/* One pass of the event iteration: every unit's mode update (only_modes: the units with modes)
   from the values now; a unit back at modes it had at this event keeps its last. Whether any
   mode changed. (The caller evaluates the stage outputs after it.) */
static int cr_event_pass(CrModel *M, CrEvents *E, CrHistory *H, double t, int who, double cause, int only_modes,
                         double *x) {
    double before[CR_DIM(CR_NX)], *m = cr_model_modes(M);
    int b, j, k, same, result, changed = 0;
    cr_model_pass_begin(M, t, x);
    for (b = 0; b < CR_NB; b++) {
        const double *old = H->seen[b][H->n_seen[b] - 1];
        if (only_modes && CR_UNIT_NM[b] == 0) continue;
        for (k = 0; k < CR_UNIT_NX[b]; k++) before[k] = x[CR_UNIT_X[b] + k];
        result = cr_model_event(M, b, t, x);
        if (result == 0) continue;
        if (result == 2) {  /* its states reset only (a joint left at rest): evaluated again */
            changed = 1;
            if (CR_UNIT_NM[b] > 0) (void)cr_model_stage_outputs(M, t, x);  /* (see below) */
            continue;
        }
        for (j = 0; j < H->n_seen[b]; j++) {  /* back to modes it had at this event: it keeps its last */
            for (same = 1, k = 0; k < CR_UNIT_NM[b]; k++) same = same && m[CR_UNIT_M[b] + k] == H->seen[b][j][k];
            if (same) break;
        }
        if (j < H->n_seen[b]) {
            for (k = 0; k < CR_UNIT_NM[b]; k++) m[CR_UNIT_M[b] + k] = old[k];
            for (k = 0; k < CR_UNIT_NX[b]; k++) x[CR_UNIT_X[b] + k] = before[k];
            continue;
        }
        /* the next unit decides from what these new modes give (Gauss-Seidel): two units whose modes
           depend on each other (a joint and the end point both at rest) never each decide from the
           other's old modes. (A failure here shows again where the caller evaluates them.) Modes whose
           loop has no unique solution need a force nothing determines: the unit keeps its last ones */
        if (cr_model_stage_outputs(M, t, x) == CR_FAIL_LOOP_SINGULAR) {
            for (k = 0; k < CR_UNIT_NM[b]; k++) m[CR_UNIT_M[b] + k] = old[k];
            for (k = 0; k < CR_UNIT_NX[b]; k++) x[CR_UNIT_X[b] + k] = before[k];
            (void)cr_model_stage_outputs(M, t, x);
            continue;
        }
        changed = 1;
        if (!H->switched) H->first_switched = b;
        H->switched = 1;
        if (H->n_seen[b] <= CR_MAX_ITERATIONS) {
            for (k = 0; k < CR_UNIT_NM[b]; k++) H->seen[b][H->n_seen[b]][k] = m[CR_UNIT_M[b] + k];
            H->n_seen[b]++;
        }
        cr_log_row(E, (long)E->rows, t, b, cause, H->seen[b][H->n_seen[b] - 2], H->seen[b][H->n_seen[b] - 1]);
        if (b == who) H->logged_who = 1;
    }
    return changed;
}

/* The event at t caused by unit who (-1: none): passes and the stage outputs until no mode changes
   (and, with opaque units, no signal); logged: a row for who and one per change (EventLocator.handle) */
static long cr_handle(CrModel *M, CrEvents *E, CrHistory *H, double t, int who, double cause, int only_modes,
                      double *x) {
    double signals[CR_DIM(CR_NS)];
    const double *S = cr_model_signals(M);
    int b, k, it, changed, opaque = 0;
    double trigger = cause;
    long f;
    cr_history_begin(M, E, H);
    for (b = 0; b < CR_NB; b++) opaque = opaque || (!only_modes && CR_UNIT_NM[b] == 0);
    /* units that keep their modes inside (FMUs): what they changed shows in the signals, which the
       others must see at this event too: iterate while the signals change */
    if (opaque) for (k = 0; k < CR_NS; k++) signals[k] = S[k];
    for (it = 0; it < CR_MAX_ITERATIONS; it++) {
        changed = cr_event_pass(M, E, H, t, who, cause, only_modes, x);
        if (!changed && !opaque) break;  /* nothing switched: the stage outputs are those already evaluated */
        if ((f = cr_model_stage_outputs(M, t, x)) != CR_OK) { cr_model_failed_at(M, t, x); return f; }
        if (opaque) for (k = 0; k < CR_NS; k++) {
            if (!(S[k] == signals[k] || (isnan(S[k]) && isnan(signals[k])))) changed = 1;
            signals[k] = S[k];
        }
        if (!changed) break;
        cause = CR_CAUSE_ITERATION;
    }
    if (it == CR_MAX_ITERATIONS) {
        E->fail_t = t;
        return CR_FAIL_UNSETTLED;
    }
    if (who >= 0 && !H->logged_who) {
        const double *m = cr_model_modes(M);
        cr_log_row(E, H->first, t, who, trigger, m + CR_UNIT_M[who], m + CR_UNIT_M[who]);
    }
    return CR_OK;
}

/* the modes settled at the start; whether any changed (EventLocator.initialize) */
static long cr_initialize(CrModel *M, CrEvents *E, double t, double *x, int *changed) {
    CrHistory H;
    long f = cr_handle(M, E, &H, t, -1, CR_CAUSE_START, 1, x);
    if (f != CR_OK) return f;
    *changed = H.switched;
    cr_model_indicators(M, t, x, E->z_end);
    cr_model_held(M, E->held_end);
    E->ends_set = 1.0;
    if (*changed) E->events += 1;
    return CR_OK;
}

/* the event at t_event (x there, its stage outputs evaluated), counted; events that accumulate stop
   the run (EventLocator._event). who < 0: an indicator left zero or held inputs jumped; then it is an
   event only where a mode changed, caused by the first unit that switched */
static long cr_count_event(CrEvents *E, double t_event, int who, double what, int switched, int left, long *count,
                           double since) {
    double previous = E->last[who], gap = E->gap[who], dt = t_event - previous;
    int close;
    E->events += 1;
    (*count)++;
    if (switched) {
        E->last[who] = t_event;
        if (!isnan(previous)) E->gap[who] = dt;
    }
    /* within ZENO tolerances, or within ZENO_WIDE and nearer than the gap before (a bouncing ball) */
    close = !isnan(previous) && (dt < CR_ZENO * E->tolerance
                                 || (dt < CR_ZENO_WIDE * E->tolerance && !isnan(gap) && dt < gap));
    if (switched && what != CR_CAUSE_TIME_EVENT) {  /* consecutive close switches of this unit */
        if (!left) E->close[who] = close ? E->close[who] + 1 : 0;
        else if (!close) E->close[who] = 0;  /* (not counted, but one far from the last ends a row) */
    }
    if (*count > CR_MAX_EVENTS || E->close[who] >= CR_ZENO_EVENTS) {
        E->fail_unit = who; E->fail_t = t_event; E->fail_previous = previous; E->fail_count = (double)*count;
        E->fail_cause = what; E->fail_since = since;
        return CR_FAIL_ZENO;
    }
    return CR_OK;
}

/* the event at t_event (x there, its stage outputs evaluated), counted; events that accumulate stop
   the run (EventLocator._event). who < 0: an indicator left zero or held inputs jumped; then it is an
   event only where a mode changed, caused by the first unit that switched */
static long cr_event(CrModel *M, CrEvents *E, double t_event, int who, double what, long *count, double since,
                     int only_modes, double *x) {
    CrHistory H;
    int switched, left = who < 0;
    long f;
    if ((f = cr_handle(M, E, &H, t_event, who, what, only_modes, x)) != CR_OK) return f;
    switched = H.switched;
    if (left) {
        if (!switched) return CR_OK;
        who = H.first_switched;
    } else if (CR_UNIT_NM[who] == 0) switched = 1;  /* its row has no modes: switched, as EventLocator counts it */
    return cr_count_event(E, t_event, who, what, switched, left, count, since);
}

/* x from t to the communication point t_next, every event on the way located and handled
   (EventLocator._advance) */
static long cr_advance_events(CrModel *M, CrEvents *E, double t, double t_next, double *x, int *ended) {
    double start[CR_DIM(CR_NX)], z0[CR_DIM(CR_NZ)], z1[CR_DIM(CR_NZ)], later[CR_DIM(CR_NZ)], held[CR_DIM(CR_NH)];
    double t0 = t, t_event, t_leave, what, te;
    int cross[CR_DIM(CR_NZ)], n_cross, fresh = 1, zero, jumped, who, timed, i;
    long f, count = 0;
    for (i = 0; i < CR_NX; i++) start[i] = x[i];
    cr_model_indicators(M, t0, x, z0);
    jumped = 0;
    if (E->ends_set != 0.0) {  /* held inputs (a sampled controller's torque) changed at t: every mode anew */
        cr_model_held(M, held);
        for (i = 0; i < CR_NH; i++) jumped = jumped || !(held[i] == E->held_end[i]);
        jumped = jumped || cr_crossings(E->z_end, z0, cross) > 0;
    }
    if (jumped) {
        double logged = E->rows;
        int reset = 0;
        if ((f = cr_event(M, E, t0, -1, CR_CAUSE_INPUT_JUMP, &count, t, 0, x)) != CR_OK) return f;
        for (i = 0; i < CR_NX; i++) reset = reset || !(x[i] == start[i]);
        if (E->rows > logged || reset) {  /* (else x and the indicators are as they were) */
            for (i = 0; i < CR_NX; i++) start[i] = x[i];
            cr_model_indicators(M, t0, x, z0);
        }
    }
    for (;;) {
        t_leave = t0;  /* where the zero indicators were looked at last */
        for (zero = 0, i = 0; i < CR_NZ; i++) zero = zero || z0[i] == 0.0;
        if (zero) {  /* the sign it takes, LEAVE tolerances on */
            t_leave = t0 + CR_LEAVE * E->tolerance;
            if (t_next < t_leave) t_leave = t_next;
            if ((f = cr_state_at(M, start, t0, t_leave, fresh, x, later)) != CR_OK) return f;
            fresh = 0;
            if (cr_leaving(z0, later)) {  /* the modes follow that sign */
                if ((f = cr_event(M, E, t_leave, -1, CR_CAUSE_LEAVES_ZERO, &count, t, 1, x)) != CR_OK) return f;
                if (t_leave >= t_next) return CR_OK;
                for (i = 0; i < CR_NX; i++) start[i] = x[i];
                t0 = t_leave;
                cr_model_indicators(M, t0, x, z0);
                continue;
            }
            for (i = 0; i < CR_NZ; i++) if (z0[i] == 0.0) z0[i] = later[i];
        }
        if ((f = cr_state_at(M, start, t0, t_next, fresh, x, z1)) != CR_OK) return f;
        fresh = 0;
        te = cr_model_time_event(M, t0, &timed);
        n_cross = cr_crossings(z0, z1, cross);
        if (!n_cross && !(t0 < te && te <= t_next)) {
            if (cr_leaving(z0, z1)) {  /* zero still where it was looked at, not at the step's end: where it leaves */
                if ((f = cr_leaves_zero(M, E, start, t0, t_leave, t_next, z0, x, &t_event)) != CR_OK) return f;
                if ((f = cr_event(M, E, t_event, -1, CR_CAUSE_LEAVES_ZERO, &count, t, 1, x)) != CR_OK) return f;
                if (t_event >= t_next) return CR_OK;
                for (i = 0; i < CR_NX; i++) start[i] = x[i];
                t0 = t_event;
                cr_model_indicators(M, t0, x, z0);
                continue;
            }
            for (i = 0; i < CR_NZ; i++) E->z_end[i] = z1[i];  /* the indicators where the step ends */
            *ended = 1;
            return CR_OK;
        }
        t_event = t_next;
        if (n_cross && (f = cr_locate(M, E, start, t0, t_next, z0, z1, cross, n_cross, x, &t_event)) != CR_OK)
            return f;
        if (t0 < te && te <= t_event) t_event = te;  /* stepped onto exactly */
        if ((f = cr_state_at(M, start, t0, t_event, 0, x, later)) != CR_OK) return f;
        if (t_event == te) { who = timed; what = CR_CAUSE_TIME_EVENT; }
        else what = cr_what_crossed(cross, n_cross, &who);
        if ((f = cr_event(M, E, t_event, who, what, &count, t, 0, x)) != CR_OK) return f;
        if (t_event >= t_next) return CR_OK;
        for (i = 0; i < CR_NX; i++) start[i] = x[i];
        t0 = t_event;
        cr_model_indicators(M, t0, x, z0);
    }
}

/* cr_advance_events, then the indicators and the held signals where the step ended (EventLocator.advance);
   *ended: whether the step ended with the stage outputs evaluated at t_next from the final x */
static long cr_advance(CrModel *M, CrEvents *E, double t, double t_next, double *x, int *ended) {
    long f;
    *ended = 0;  /* (where the last sub-step ended the step, its indicators at t_next are in z_end already) */
    f = cr_advance_events(M, E, t, t_next, x, ended);
    if (f == CR_OK) {
        if (!*ended) cr_model_indicators(M, t_next, x, E->z_end);
        cr_model_held(M, E->held_end);
        E->ends_set = 1.0;
    }
    return f;
}

/* ---- algebraic loops (LoopSolver) ------------------------------------------------------------- */

#ifndef CR_LOOP_MAX_N  /* the generator sets them from the diagram's loops: torn values, a step's inputs, */
#define CR_LOOP_MAX_N 1   /* its Jacobian's entries, steps of a span */
#endif
#ifndef CR_LOOP_MAX_IN
#define CR_LOOP_MAX_IN 1
#endif
#ifndef CR_LOOP_MAX_J
#define CR_LOOP_MAX_J 1
#endif
#ifndef CR_LOOP_MAX_STEPS
#define CR_LOOP_MAX_STEPS 1
#endif

/* x with a x = b by Gaussian elimination with partial pivoting (lu_solve); 0 where singular */
static int cr_lu_solve(int n, double a[][CR_LOOP_MAX_N], double *b, double *x) {
    int i, j, k, p;
    double f, s, swap;
    for (k = 0; k < n; k++) {
        p = k;
        for (i = k + 1; i < n; i++) if (fabs(a[i][k]) > fabs(a[p][k])) p = i;
        if (a[p][k] == 0.0) return 0;
        if (p != k) {
            for (j = 0; j < n; j++) { swap = a[k][j]; a[k][j] = a[p][j]; a[p][j] = swap; }
            swap = b[k]; b[k] = b[p]; b[p] = swap;
        }
        for (i = k + 1; i < n; i++) {
            f = a[i][k] / a[k][k];
            for (j = k + 1; j < n; j++) a[i][j] = a[i][j] - f * a[k][j];
            b[i] = b[i] - f * b[k];
        }
    }
    for (i = n - 1; i >= 0; i--) {
        s = b[i];
        for (j = i + 1; j < n; j++) s = s - a[i][j] * x[j];
        x[i] = s / a[i][i];
    }
    return 1;
}

/* d(S)/dx through the loop's span (seeds at the torn slots) into d; dG/dx into gain
   (LoopSolver._derivatives) */
static void cr_loop_derivatives(void *M, const CrLoop *L, double t, const double *x, double d[][CR_LOOP_MAX_N],
                                double gain[][CR_LOOP_MAX_N]) {
    double J[CR_LOOP_MAX_J], du[CR_LOOP_MAX_IN][CR_LOOP_MAX_N];
    int s, i, j, k, o, any;
    const int n = L->n;
    for (i = 0; i < CR_NS; i++) for (k = 0; k < n; k++) d[i][k] = 0.0;
    for (j = 0; j < n; j++) for (k = 0; k < n; k++) d[L->slots[j]][k] = j == k ? 1.0 : 0.0;
    for (s = 0; s < L->n_steps; s++) {
        const CrLoopStep *step = &L->steps[s];
        for (any = 0, j = 0; j < step->n_in; j++)
            for (k = 0; k < n; k++) { du[j][k] = d[step->in[j]][k]; any = any || du[j][k] != 0.0; }
        if (!step->due(M) || !any) {
            for (o = 0; o < step->n_out; o++) for (k = 0; k < n; k++) d[step->out[o]][k] = 0.0;
            continue;
        }
        step->jacobian(M, t, x, J);
        for (o = 0; o < step->n_out; o++) {
            for (k = 0; k < n; k++) {
                double acc = 0.0;
                for (j = 0; j < step->n_in; j++) acc += J[o * step->n_in + j] * du[j][k];
                d[step->out[o]][k] = acc;
            }
        }
    }
    for (i = 0; i < n; i++) for (k = 0; k < n; k++) gain[i][k] = d[L->slots[i]][k];
}

/* The loop solved at t (LoopSolver.solve): CR_OK, or CR_FAIL_LOOP / CR_FAIL_LOOP_SINGULAR with
   E->fail_loop, fail_t, fail_residual */
static long cr_solve_loop(void *M, CrEvents *E, const CrLoop *L, double *S, double t, const double *x,
                          double tolerance, long max_iterations) {
    static double d[CR_DIM(CR_NS)][CR_LOOP_MAX_N];
    double xv[CR_LOOP_MAX_N], r[CR_LOOP_MAX_N], gain[CR_LOOP_MAX_N][CR_LOOP_MAX_N], a[CR_LOOP_MAX_N][CR_LOOP_MAX_N];
    double dx[CR_LOOP_MAX_N], worst;
    int i, j, s, converged, open;
    long iteration;
    double *stats = E->loop_stats + 3 * L->index;
    const int n = L->n;
    for (i = 0; i < n; i++) xv[i] = S[L->slots[i]];
    stats[0] += 1;
    for (iteration = 0; iteration <= max_iterations; iteration++) {
        for (s = 0; s < L->n_steps; s++) if (L->steps[s].due(M)) L->steps[s].run(M, t, x);
        if (iteration == 0) {  /* open here: nothing read x */
            for (open = 1, s = 0; s < L->n_steps && open; s++)
                if (L->steps[s].open != NULL && L->steps[s].due(M)) open = L->steps[s].open(M, t, x);
            if (open) break;
        }
        for (converged = 1, i = 0; i < n; i++) {
            r[i] = S[L->slots[i]] - xv[i];
            converged = converged && fabs(r[i]) <= tolerance * (1.0 + fabs(xv[i]));
        }
        if (converged) break;
        for (worst = 0.0, i = 0; i < n; i++) if (fabs(r[i]) > worst) worst = fabs(r[i]);
        if (iteration == max_iterations) {
            E->fail_loop = L->index; E->fail_t = t; E->fail_residual = worst;
            return CR_FAIL_LOOP;
        }
        cr_loop_derivatives(M, L, t, x, d, gain);
        for (i = 0; i < n; i++) for (j = 0; j < n; j++) a[i][j] = (i == j ? 1.0 : 0.0) - gain[i][j];
        if (!cr_lu_solve(n, a, r, dx)) {
            E->fail_loop = L->index; E->fail_t = t; E->fail_residual = worst;
            return CR_FAIL_LOOP_SINGULAR;
        }
        for (i = 0; i < n; i++) {
            xv[i] = xv[i] + dx[i];
            S[L->slots[i]] = xv[i];
        }
    }
    stats[1] += (double)iteration;
    if ((double)iteration > stats[2]) stats[2] = (double)iteration;
    return CR_OK;
}
