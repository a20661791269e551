/*
 * The compiled engine's instance (the CrModel of cosim_runtime.c): the arrays of one call into the
 * generated library, owned by the Python side (cosim.engines.codegen.c), and where it stopped.
 */
#ifndef COSIM_ENGINE_H
#define COSIM_ENGINE_H

typedef struct {
    double *x, *d, *m, *r, *S, *g, *kept;  /* states, held states, modes, held rates, signals, guards, kept */
    const double *p;                        /* parameters */
    const long *ev;                         /* every how many points each held block is hit */
    long n;                                 /* the communication point being evaluated */
    CrEvents *E;                            /* the locator's state, loop statistics, failures */
    double loop_tolerance;
    long loop_max_iterations;
    const Slave *slaves;                    /* co-simulation slaves stepped by the loop (NULL: none) */
    long *slave_failure;                    /* which slave, which call, the status */
    double t_failure;                       /* where a stage, an event or a loop failed */
    int current;                            /* the stage outputs at this point are evaluated already */
} Engine;
typedef Engine CrModel;

#endif
