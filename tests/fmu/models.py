"""FMUs the tests build themselves: small models in C for fmu/c/fmi2_runtime.c, and a small
symbolic block to export."""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from blocks.base import Port, State
from blocks.parameters import Parameter
from blocks.symbolic import Equations, SymbolicBlock
from fmu.exporting.build import FmuSpec, FmuVariable, build_fmu

V = FmuVariable

MASS_SPRING_DAMPER = FmuSpec(
    model_name="MassSpringDamper",
    description="m x'' = F - k x - d x'",
    variables=[
        V("m", 0, causality="parameter", variability="fixed", initial="exact", start=1.0, unit="kg"),
        V("k", 1, causality="parameter", variability="fixed", initial="exact", start=40.0, unit="N/m"),
        V("d", 2, causality="parameter", variability="fixed", initial="exact", start=0.4, unit="N.s/m"),
        V("x0", 3, causality="parameter", variability="fixed", initial="exact", start=0.1, unit="m"),
        V("solver_step", 4, causality="parameter", variability="fixed", initial="exact", start=1e-3, unit="s",
          description="RK4 sub-step of doStep"),
        V("F", 5, causality="input", start=0.0, unit="N", description="applied force"),
        V("x", 6, initial="calculated", unit="m"),
        V("v", 7, initial="calculated", unit="m/s"),
        V("der_x", 8, initial="calculated", unit="m/s", derivative_of="x"),
        V("der_v", 9, initial="calculated", unit="m/s2", derivative_of="v"),
        V("position", 10, causality="output", initial="calculated", unit="m", description="x"),
        V("velocity", 11, causality="output", initial="calculated", unit="m/s"),
        V("omega", 12, causality="calculatedParameter", variability="fixed", initial="calculated", unit="rad/s"),
    ],
    states=["x", "v"],
    dependencies={"position": ["x"], "velocity": ["v"], "der_x": ["v"], "der_v": ["F", "x", "v"]},
    cs_substep="solver_step",
    c_code=r"""
#define R(vr) (M->v.r[vr])
static void model_defaults(ModelInstance *M) { R(0) = 1.0; R(1) = 40.0; R(2) = 0.4; R(3) = 0.1; R(4) = 1e-3; R(5) = 0.0; }
static void model_initialize(ModelInstance *M) { R(6) = R(3); R(7) = 0.0; R(12) = sqrt(R(1) / R(0)); }
static void model_outputs(ModelInstance *M) { R(10) = R(6); R(11) = R(7); }
static void model_derivatives(ModelInstance *M) { R(8) = R(7); R(9) = (R(5) - R(1) * R(6) - R(2) * R(7)) / R(0); }
static void model_event_indicators(ModelInstance *M, double *z) {}
static void model_event(ModelInstance *M) {}
static fmi2Status model_check(ModelInstance *M) { return fmi2OK; }
""",
)

LAG_WITH_FEEDTHROUGH = FmuSpec(
    model_name="LagWithFeedthrough",
    description="x' = -x + u, y = k u + x (direct feedthrough from u)",
    variables=[
        V("k", 0, causality="parameter", variability="fixed", initial="exact", start=2.0),
        V("u", 1, causality="input", start=0.0),
        V("x", 2, initial="exact", start=0.0),
        V("der_x", 3, initial="calculated", derivative_of="x"),
        V("y", 4, causality="output", initial="calculated"),
    ],
    states=["x"],
    dependencies={"y": ["u", "x"], "der_x": ["u", "x"]},
    c_code=r"""
#define R(vr) (M->v.r[vr])
static void model_defaults(ModelInstance *M) { R(0) = 2.0; R(1) = 0.0; R(2) = 0.0; }
static void model_initialize(ModelInstance *M) {}
static void model_outputs(ModelInstance *M) { R(4) = R(0) * R(1) + R(2); }
static void model_derivatives(ModelInstance *M) { R(3) = -R(2) + R(1); }
static void model_event_indicators(ModelInstance *M, double *z) {}
static void model_event(ModelInstance *M) {}
static fmi2Status model_check(ModelInstance *M) { return fmi2OK; }
""",
)

FAILING = FmuSpec(
    model_name="FailsLater",
    description="integrates its input and fails at t >= fail_time",
    variables=[
        V("fail_time", 0, causality="parameter", variability="fixed", initial="exact", start=0.5, unit="s"),
        V("x", 1, causality="output", initial="exact", start=0.0),
        V("der_x", 2, initial="calculated", derivative_of="x"),
        V("u", 3, causality="input", start=1.0),
    ],
    states=["x"],
    dependencies={"x": ["x"], "der_x": ["u"]},
    c_code=r"""
#define R(vr) (M->v.r[vr])
static void model_defaults(ModelInstance *M) { R(0) = 0.5; R(1) = 0.0; R(3) = 1.0; }
static void model_initialize(ModelInstance *M) {}
static void model_outputs(ModelInstance *M) {}
static void model_derivatives(ModelInstance *M) { R(2) = R(3); }
static void model_event_indicators(ModelInstance *M, double *z) {}
static void model_event(ModelInstance *M) {}
static fmi2Status model_check(ModelInstance *M) {
    if (M->v.time >= R(0) - 1e-12) {
        log_message(M, fmi2Error, "logStatusError", "internal solver diverged at t = %g (x = %g)", M->v.time, R(1));
        return fmi2Error;
    }
    return fmi2OK;
}
""",
)

TICKER = FmuSpec(
    model_name="Ticker",
    description="Boolean/Integer ports, array ports, time events: counts ticks every `period` while enabled",
    variables=[
        V("period", 0, causality="parameter", variability="fixed", initial="exact", start=0.1, unit="s"),
        V("w[1]", 1, causality="input", start=0.0),
        V("w[2]", 2, causality="input", start=0.0),
        V("y[1]", 3, causality="output", initial="calculated"),
        V("y[2]", 4, causality="output", initial="calculated"),
        V("count", 0, type="Integer", causality="output", variability="discrete", initial="calculated"),
        V("gain", 1, type="Integer", causality="input", variability="discrete", start=1),
        V("start_count", 2, type="Integer", causality="parameter", variability="fixed", initial="exact", start=0),
        V("enable", 0, type="Boolean", causality="input", variability="discrete", start=False),
        V("positive", 1, type="Boolean", causality="output", variability="discrete", initial="calculated"),
        V("verbose", 2, type="Boolean", causality="parameter", variability="fixed", initial="exact", start=False),
        V("two", 5, variability="constant", initial="exact", start=2.0),
    ],
    dependencies={"y[1]": ["w[1]", "gain"], "y[2]": ["w[1]", "w[2]"], "count": [], "positive": ["w[2]"]},
    c_code=r"""
#define R(vr) (M->v.r[vr])
#define I(vr) (M->v.i[vr])
#define B(vr) (M->v.b[vr])
static void model_defaults(ModelInstance *M) { R(0) = 0.1; R(1) = R(2) = 0.0; I(1) = 1; I(2) = 0; B(0) = 0; B(2) = 0; R(5) = 2.0; }
static void model_initialize(ModelInstance *M) {
    I(0) = I(2);
    M->v.nextEventTimeDefined = 1;
    M->v.nextEventTime = M->v.time + R(0);
}
static void model_outputs(ModelInstance *M) { R(3) = I(1) * R(1); R(4) = R(1) + R(2); B(1) = R(2) > 0; }
static void model_derivatives(ModelInstance *M) {}
static void model_event_indicators(ModelInstance *M, double *z) {}
static void model_event(ModelInstance *M) {
    if (M->v.time >= M->v.nextEventTime - 1e-12) {
        if (B(0)) I(0) += 1;
        M->v.nextEventTime += R(0);
    }
}
static fmi2Status model_check(ModelInstance *M) { return fmi2OK; }
""",
)

BOUNCING_BALL = FmuSpec(
    model_name="BouncingBall",
    description="h'' = -g; at h = 0 (falling) v := -e v: a state event",
    variables=[
        V("g", 0, causality="parameter", variability="fixed", initial="exact", start=9.81, unit="m/s2"),
        V("e", 1, causality="parameter", variability="fixed", initial="exact", start=0.7),
        V("h", 2, causality="output", initial="exact", start=1.0, unit="m"),
        V("der_h", 3, initial="calculated", unit="m/s", derivative_of="h"),
        V("v", 4, causality="output", initial="exact", start=0.0, unit="m/s"),
        V("der_v", 5, initial="calculated", unit="m/s2", derivative_of="v"),
    ],
    states=["h", "v"],
    n_event_indicators=1,
    event_indicators=["h"],
    dependencies={"h": ["h"], "v": ["v"], "der_h": ["v"], "der_v": []},
    c_code=r"""
#define R(vr) (M->v.r[vr])
static void model_defaults(ModelInstance *M) { R(0) = 9.81; R(1) = 0.7; R(2) = 1.0; R(4) = 0.0; }
static void model_initialize(ModelInstance *M) {}
static void model_outputs(ModelInstance *M) {}
static void model_derivatives(ModelInstance *M) { R(3) = R(4); R(5) = -R(0); }
static void model_event_indicators(ModelInstance *M, double *z) { z[0] = R(2); }
static void model_event(ModelInstance *M) {
    if (R(2) <= 0 && R(4) < 0) {
        R(2) = 0.0;
        R(4) = -R(1) * R(4);
        M->v.valuesOfContinuousStatesChanged = 1;
    }
}
static fmi2Status model_check(ModelInstance *M) { return fmi2OK; }
""",
)

LATCHED_LEVEL = FmuSpec(
    model_name="LatchedLevel",
    description="a discrete Real input that acts only through an event: y = the level latched at the "
                "last event, x' = y (FMI: a discrete input changes only in event mode)",
    variables=[
        V("level", 0, causality="input", variability="discrete", start=0.0),
        V("latched", 1, variability="discrete", initial="calculated"),
        V("y", 2, causality="output", variability="discrete", initial="calculated"),
        V("x", 3, causality="output", initial="exact", start=0.0),
        V("der_x", 4, initial="calculated", derivative_of="x"),
    ],
    states=["x"],
    dependencies={"y": ["level"], "x": ["x"], "der_x": ["level"]},
    c_code=r"""
#define R(vr) (M->v.r[vr])
static void model_defaults(ModelInstance *M) { R(0) = 0.0; R(3) = 0.0; }
static void model_initialize(ModelInstance *M) { R(1) = R(0); }
static void model_outputs(ModelInstance *M) { R(2) = R(1); }
static void model_derivatives(ModelInstance *M) { R(4) = R(1); }
static void model_event_indicators(ModelInstance *M, double *z) {}
static void model_event(ModelInstance *M) { R(1) = R(0); }
static fmi2Status model_check(ModelInstance *M) { return fmi2OK; }
""",
)

ALL = {"msd": MASS_SPRING_DAMPER, "lag": LAG_WITH_FEEDTHROUGH, "failing": FAILING, "ticker": TICKER,
       "ball": BOUNCING_BALL, "latched": LATCHED_LEVEL}


def build_all(folder: Path) -> dict[str, Path]:
    """Build every model into ``folder`` (both interfaces in one binary)."""
    return {key: build_fmu(spec, folder / f"{spec.model_name}.fmu") for key, spec in ALL.items()}

ARRAY_GAIN = FmuSpec(
    model_name="ArrayGain",
    description="FMI 3.0 arrays: y = k u with u, y Float64[2]; state x' = -x + u[0]",
    variables=[
        V("k", 0, causality="parameter", variability="fixed", initial="exact", start=3.0),
        V("u", 1, causality="input", start=[0.0, 0.0], size=2, unit="N"),
        V("y", 3, causality="output", initial="calculated", size=2, unit="N"),
        V("x", 5, causality="output", initial="exact", start=0.0),
        V("der_x", 6, initial="calculated", derivative_of="x"),
        V("count", 0, type="Integer", causality="output", variability="discrete", initial="calculated"),
        V("on", 0, type="Boolean", causality="input", variability="discrete", start=True),
    ],
    states=["x"],
    dependencies={"y": ["u", "on"], "x": ["x"], "count": []},
    c_code=r"""
#define R(vr) (M->v.r[vr])
static void model_defaults(ModelInstance *M) { R(0) = 3.0; R(1) = R(2) = 0.0; R(5) = 0.0; M->v.b[0] = 1; }
static void model_initialize(ModelInstance *M) { M->v.i[0] = 7; }
static void model_outputs(ModelInstance *M) { double g = M->v.b[0] ? R(0) : 0.0; R(3) = g * R(1); R(4) = g * R(2); }
static void model_derivatives(ModelInstance *M) { R(6) = -R(5) + R(1); }
static void model_event_indicators(ModelInstance *M, double *z) {}
static void model_event(ModelInstance *M) {}
static fmi2Status model_check(ModelInstance *M) { return fmi2OK; }
""",
)


def build_fmi3(folder: Path) -> dict[str, Path]:
    """FMI 3.0 builds: the array model, the mass-spring-damper, the bouncing ball, the latched level."""
    return {"array3": build_fmu(ARRAY_GAIN, folder / "ArrayGain3.fmu", fmi_version=3),
            "msd3": build_fmu(MASS_SPRING_DAMPER, folder / "MassSpringDamper3.fmu", fmi_version=3),
            "ball3": build_fmu(BOUNCING_BALL, folder / "BouncingBall3.fmu", fmi_version=3),
            "latched3": build_fmu(LATCHED_LEVEL, folder / "LatchedLevel3.fmu", fmi_version=3)}


class GuardedRamp(SymbolicBlock):
    """x' = rate, y = x, and the condition x <= limit as a guard (like the controller's
    singularity check): a run stops where x passes the limit."""

    parameters = (Parameter("rate", 1.0, unit="1/s"), Parameter("limit", 1.0))

    def output_ports(self) -> tuple[Port, ...]:
        return (Port("y", 1),)

    def states(self) -> tuple[State, ...]:
        return (State("x", 1, (0.0,)),)

    def equations(self) -> Equations:
        t, x, rate, limit = sp.symbols("t x rate limit", real=True)
        return Equations(time=t, states=[x], inputs={}, parameters={"rate": rate, "limit": limit},
                         outputs={"y": [x]}, derivatives=[rate], guards=[(limit - x, "x passed its limit")])
