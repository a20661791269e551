"""A diagram's algebraic loops as the C runtime's tables (``runtime/cosim_runtime.c`` solves
them, ``cr_solve_loop``): per span step a run, a due and a dy/du function over the lowered
equations, the slots it reads and writes; per loop its torn slots."""

from __future__ import annotations

from cosim.engines.codegen.lowering import (
    CPrinter,
    LoopStepCode,
    Lowered,
    LoweredLoop,
    c_reference,
    print_assignments,
)

__all__ = ["loop_maxima", "loop_tables"]


def _slots(name: str, slots) -> str:
    """A C table of signal slots (one 0 where there are none: C has no empty arrays)."""
    return f"static const int {name}[{max(1, len(slots))}] = {{{', '.join(map(str, slots)) or '0'}}};"


def loop_maxima(lowered: Lowered) -> str:
    """The sizes the runtime's loop solver allocates for (the largest over the loops)."""
    loops = lowered.loops or []
    n = max([len(loop.slots) for loop in loops] or [1])
    n_in = max([len(step.inputs) for loop in loops for step in loop.steps] or [1])
    n_j = max([len(step.inputs) * len(step.outputs) for loop in loops for step in loop.steps] or [1])
    steps = max([len(loop.steps) for loop in loops] or [1])
    return (f"#define CR_LOOP_MAX_N {max(n, 1)}\n#define CR_LOOP_MAX_IN {max(n_in, 1)}\n"
            f"#define CR_LOOP_MAX_J {max(n_j, 1)}\n#define CR_LOOP_MAX_STEPS {max(steps, 1)}\n")


def _name(loop: LoweredLoop) -> str:
    return f"loop{loop.index}_{'stage' if loop.stage else 'k'}"


def loop_name(loop: LoweredLoop) -> str:
    """The C name of a loop's table."""
    return f"CR_{_name(loop).upper()}"


def _open_function(name: str, step: LoopStepCode, render: dict) -> str:
    """Whether a step's outputs do not depend on the torn values it reads, in its modes now:
    every entry of its dy/du by them structurally zero (``LoopStepCode.opens``); "" for a step
    that reads none (its table entry is NULL)."""
    if step.opens is None:
        return ""
    n = len(step.opens.reduced)
    body = print_assignments(step.opens, CPrinter, render, "otmp{}", "    const double {} = {};",
                             "    O[{}] = {};", "{}")
    return f"""static int {name}(void *M_, double t, const double *x) {{
    Engine *M = (Engine *)M_;
    const double *d = M->d, *m = M->m, *p = M->p, *S = M->S;
    double *r = M->r, O[{n}];
    int i;
    (void)t; (void)x; (void)d; (void)m; (void)p; (void)S; (void)r;
{chr(10).join(body)}
    for (i = 0; i < {n}; i++) if (O[i] != 1.0) return 0;
    return 1;
}}
"""


def loop_tables(lowered: Lowered) -> str:
    """Every loop's step functions and tables."""
    out = []
    for loop in lowered.loops:
        name = _name(loop)
        steps = []
        for s, step in enumerate(loop.steps):
            lb = lowered.blocks[step.block]
            render = {symbol: c_reference(ref) for symbol, ref in lb.refs.items()}
            body = print_assignments(step.jacobian, CPrinter, render, "jtmp{}", "    const double {} = {};",
                                     "    {} = {};", "J[{}]")
            due = "1" if step.held is None else f"((Engine *)M)->n % ((Engine *)M)->ev[{step.held}] == 0"
            out.append(f"""static void {name}_run{s}(void *M_, double t, const double *x) {{
    Engine *M = (Engine *)M_;
    outputs_{lb.index}(t, x, M->d, M->m, M->p, M->r, M->S, M->g);
}}
static int {name}_due{s}(void *M) {{ (void)M; return {due}; }}
static void {name}_jacobian{s}(void *M_, double t, const double *x, double *J) {{
    Engine *M = (Engine *)M_;
    const double *d = M->d, *m = M->m, *p = M->p, *S = M->S;
    double *r = M->r;
    (void)t; (void)x; (void)d; (void)m; (void)p; (void)S; (void)r; (void)J;
{chr(10).join(body)}
}}
{_open_function(f"{name}_open{s}", step, render)}{_slots(f"{name}_in{s}", step.inputs)}
{_slots(f"{name}_out{s}", step.outputs)}""")
            opens = "NULL" if step.opens is None else f"{name}_open{s}"
            steps.append(f"    {{\"{lb.name}\", {name}_run{s}, {name}_jacobian{s}, {name}_due{s}, {opens}, "
                         f"{len(step.inputs)}, {len(step.outputs)}, {name}_in{s}, {name}_out{s}}}")
        out.append(f"static const CrLoopStep {name}_steps[{len(steps)}] = {{\n" + ",\n".join(steps) + "\n};")
        out.append(f"static const int {name}_slots[{len(loop.slots)}] = {{{', '.join(map(str, loop.slots))}}};")
        out.append(f"static const CrLoop {loop_name(loop)} = {{{loop.index}, {len(loop.slots)}, {name}_slots, "
                   f"{len(steps)}, {name}_steps}};")
    return "\n".join(out) + "\n" if out else ""
