/*
 * The event and step runtime of robot-cosim, in C: one Runge-Kutta sub-step from a tableau,
 * located state events (Illinois' regula falsi), the event iteration with its rule for modes
 * that cycle, the Zeno rule, the modes decided anew where held inputs jump, and algebraic loops
 * solved by Newton's method. The compiled engine (cosim.engines.codegen) and every exported FMU
 * (fmu.exporting) include it; the interpreted engine is the readable reference of the same
 * algorithm (cosim/engines/events.py, cosim/engines/loops.py), and the constants both read come
 * from one Python module (cosim.engines.events), printed by the generator as the CR_ macros
 * below before this file is included.
 *
 * The includer defines, before including cosim_runtime.c:
 *   typedef ... CrModel;               its instance (the engine's arrays, an FMU's instance)
 *   CR_NX, CR_NZ                       continuous states, event indicators
 *   CR_NB, CR_MAXM, CR_LOGW            (before this header) event units (blocks with modes, or opaque: an FMU that keeps
 *                                      its modes inside), the most modes of one, a log row's width
 *   CR_NH, CR_NS                       held signals (watched for input jumps), signals (compared
 *                                      while opaque units change them)
 *   CR_NSTAGES                         stages of the Runge-Kutta tableau
 *   static const int CR_UNIT_M[], CR_UNIT_NM[], CR_UNIT_Z[CR_NB + 1], CR_UNIT_X[], CR_UNIT_NX[];
 *                                      each unit's first mode, modes (0: opaque), first indicator,
 *                                      first state, states
 *   static const double CR_A[CR_NSTAGES][CR_NSTAGES], CR_B[CR_NSTAGES], CR_C[CR_NSTAGES];
 * and the model functions (static) declared at the end of this header.
 *
 * Codes: a function returns CR_OK (-1), a guard's index (>= 0), or a negative failure code.
 * Causes in the event log: a bit mask of the unit's crossing indicators (>= 0), or a CR_CAUSE_.
 */
#ifndef COSIM_RUNTIME_H
#define COSIM_RUNTIME_H

#include <math.h>
#include <stddef.h>

#define CR_DIM(n) ((n) > 0 ? (n) : 1)

#if !defined(CR_MAX_EVENTS) || !defined(CR_ZENO) || !defined(CR_ZENO_WIDE) || !defined(CR_ZENO_EVENTS) || \
    !defined(CR_MAX_ITERATIONS) || !defined(CR_LEAVE) || !defined(CR_OK) || !defined(CR_CAUSE_INPUT_JUMP) || \
    !defined(CR_FAIL_LOOP)
#error "the CR_ constants come from cosim.engines.constants: define them (the generator prints them) before including"
#endif

/* What the event locator keeps between calls, and where a run stopped. Scalars are doubles so
   that the host (Python, ctypes) reads and snapshots them as one array; the arrays are the
   host's. */
typedef struct {
    double tolerance;        /* s: how close a located event is to its time */
    double events;           /* events so far */
    double rows, capacity;   /* event log rows written, and room for */
    double ends_set;         /* whether z_end and held_end hold the last step's end */
    double fail_unit, fail_t, fail_previous, fail_count, fail_cause, fail_since;  /* an event failure */
    double resume;           /* the point to go on from after CR_FAIL_LOG_FULL */
    double fail_loop, fail_residual;  /* a loop failure: which loop, its residual */
    double *log;             /* [capacity * CR_LOGW]: t, unit, cause, modes before [MAXM], after [MAXM] */
    double *last;            /* [CR_NB] each unit's last switching time (NAN: none) */
    double *close;           /* [CR_NB] its close switches in a row */
    double *z_end;           /* [CR_NZ] the indicators where the last step ended */
    double *held_end;        /* [CR_NH] the held signals there */
    double *loop_stats;      /* [3 per loop] solves, Newton steps, the most of one solve */
    double *gap;             /* [CR_NB] the time between each unit's last two switches (NAN: none) */
} CrEvents;

/* One evaluation of an algebraic loop's span (cosim.engines.loops.LoopStep): run it, its
   outputs' derivatives by the inputs that come from inside the loop (row-major), when it is due
   (a held block between its hits is not). */
typedef struct {
    const char *block;
    void (*run)(void *M, double t, const double *x);
    void (*jacobian)(void *M, double t, const double *x, double *J);
    int (*due)(void *M);
    int (*open)(void *M, double t, const double *x);  /* a step reading torn values: whether its outputs
                                                         do not depend on them there, by form; else NULL */
    int n_in, n_out;
    const int *in, *out;     /* slots of the signal vector */
} CrLoopStep;

typedef struct {
    int index;               /* the loop's number (statistics, messages) */
    int n;                   /* torn values */
    const int *slots;        /* their slots in the signal vector */
    int n_steps;
    const CrLoopStep *steps;
} CrLoop;

/* The modes each unit had at the event being handled (its first, then each change), for the
   rule that a unit returning to modes it had keeps its last ones (EventLocator.handle). */
typedef struct {
    double seen[CR_DIM(CR_NB)][CR_MAX_ITERATIONS + 1][CR_DIM(CR_MAXM)];
    int n_seen[CR_DIM(CR_NB)];
    long first;     /* the log row where this event's rows start */
    int logged_who, switched, first_switched;
} CrHistory;

/* the runtime's entry the generated evaluations call (defined in cosim_runtime.c) */
static long cr_solve_loop(void *M, CrEvents *E, const CrLoop *L, double *S, double t, const double *x,
                          double tolerance, long max_iterations);

#endif
