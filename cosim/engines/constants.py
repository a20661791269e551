"""Every constant of the event and loop algorithms, in one place: the interpreted engine reads
them here (``cosim.engines.events``, ``cosim.engines.loops``), the C runtime
(``cosim/engines/runtime/cosim_runtime.c``) gets them as the ``CR_`` macros ``c_defines()``
prints into each generated file (the compiled engine's and every exported FMU's)."""

from __future__ import annotations

__all__ = ["CAUSES", "DIVERGED", "FAILURES", "ILLINOIS_ITERATIONS", "LEAVE", "MAX_EVENTS", "MAX_ITERATIONS",
           "NO_FAILURE", "ZENO", "ZENO_EVENTS", "ZENO_WIDE", "c_defines", "cause_code"]

MAX_EVENTS = 1000  # in one communication step
ZENO = 100  # events of one block closer than ZENO x the time tolerance, or closer than ZENO_WIDE x it
ZENO_WIDE = 10_000  # and closer than the gap before them (shrinking, as a bouncing ball's: 1e-6 s at the default) ...
ZENO_EVENTS = 10  # ... ZENO_EVENTS times in a row: they accumulate (a few close ones: a joint and the end
#                   point settling which of them sticks, each deciding from the other's constraint force)
MAX_ITERATIONS = 20  # event iterations at one event
LEAVE = 10  # an indicator left at zero is looked at LEAVE x the time tolerance later
ILLINOIS_ITERATIONS = 200  # bisection-guarded regula falsi steps at most, per crossing

#: causes in an event log other than a bit mask of crossing indicators (>= 0)
CAUSES = {-1: "start", -2: "iteration", -3: "leaves zero", -4: "time event", -5: "input jump"}
#: how generated code reports a stop: no failure, a non-finite value; a failed guard is its index (>= 0)
NO_FAILURE, DIVERGED = -1, -2
FAILURES = {"zeno": -3, "unsettled": -4, "log_full": -5, "loop": -6, "loop_singular": -7}


def cause_code(text: str) -> int:
    """The code of a cause named in ``CAUSES``."""
    return next(code for code, name in CAUSES.items() if name == text)


def c_defines() -> str:
    """The constants as C macros, for the generated files that include the runtime."""
    lines = [f"#define CR_MAX_EVENTS {MAX_EVENTS}", f"#define CR_ZENO {ZENO}", f"#define CR_ZENO_WIDE {ZENO_WIDE}",
             f"#define CR_ZENO_EVENTS {ZENO_EVENTS}",
             f"#define CR_MAX_ITERATIONS {MAX_ITERATIONS}", f"#define CR_LEAVE {LEAVE}",
             f"#define CR_ILLINOIS_ITERATIONS {ILLINOIS_ITERATIONS}",
             f"#define CR_OK {NO_FAILURE}", f"#define CR_DIVERGED {DIVERGED}"]
    lines += [f"#define CR_CAUSE_{name.upper().replace(' ', '_')} {code}.0" for code, name in CAUSES.items()]
    lines += [f"#define CR_FAIL_{name.upper()} {code}" for name, code in FAILURES.items()]
    return "/* the constants of cosim.engines.constants */\n" + "\n".join(lines) + "\n"
