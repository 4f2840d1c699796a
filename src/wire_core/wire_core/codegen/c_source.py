"""C99 code of a law for a DSP or a microcontroller (``wire-sim export``, docs/codegen.md).

Every law is one LawForm (laws.base), so one generator serves them all: the form's matrices as
const tables, and three functions over a state struct the caller owns (no allocation, no globals):

    NAME_init(&s)                        the law at rest, x = 0
    NAME_reset(&s, r, y_m, y, u_c)       activation from the last command u_c, bumpless (law_reset)
    u = NAME_step(&s, r, y_m, y, u_a)    one sample: the command, clipped to +-limit

``step`` first finishes the last sample's state update with the command the actuator applied,
u_a (x+ = A x + B w + F u_a + G u, or held under conditional integration: ``law_advance``), then
computes u = C x + D w - eta sat((S x + T w) / phi) (``law_output``). The C does the numba
kernels' operations in their order, so that in double it gives the law's commands to the bit.
The identification law adds its excitation r_k from one period kept as a table
(``excitation.ExcitationTable``), as ``excitation.ExcitedLaw`` does.
"""

from dataclasses import dataclass
from pathlib import Path
import re

import numpy as np

from ..laws import ControlLaw
from ..laws.base import LawForm
from ..validation import PRECISIONS, REALIZATIONS, ConfigError, one_of

GENERATOR = "wire-sim export (wire_core.codegen)"
WRAP = 96   # characters per line of a table


@dataclass(frozen=True)
class StateField:
    """One member of the generated state struct: a name, its C type, a length (0: a scalar)."""

    name: str
    kind: str       # "real", "unsigned long" or "int"
    length: int
    doc: str


@dataclass(frozen=True)
class GeneratedCode:
    """The C of one law: ``NAME.h`` and ``NAME.c``, the state struct's members (for a caller
    that mirrors it, as ``sil`` does through ctypes) and the law's sample period (s, the header's
    NAME_SAMPLE_PERIOD)."""

    name: str
    precision: str
    header: str
    source: str
    state: tuple
    sample_period: float

    def files(self) -> dict:
        """{file name: text}."""
        return {f"{self.name}.h": self.header, f"{self.name}.c": self.source}


@dataclass(frozen=True)
class Cost:
    """The floating-point operations of one ``step`` in steady state (an update pending), counted
    from the generated code; ``zero_multiplies`` of the multiplies are by a coefficient that is 0
    (the dense tables keep the kernels' order; a sparse variant could skip them)."""

    multiplies: int
    adds: int
    compares: int
    divides: int
    zero_multiplies: int


def c_name(name: str) -> str:
    """A C identifier for a law's name (its file stem) that is no reserved one: each run of other
    characters becomes one _, none at either end (a leading _ is the C library's, a double one C++'s);
    a leading digit gets law_, and a name of no ASCII letter or digit is ``law``."""
    identifier = re.sub(r"[\W_]+", "_", name, flags=re.ASCII).strip("_")
    return "law" if not identifier else f"law_{identifier}" if identifier[0].isdigit() else identifier


def source_line(law: ControlLaw, shown: str | None) -> str:
    """How the header names the law's coefficient file (``law.source``): ``shown`` (default its
    file name: the same bytes from any checkout) and the sha256 of its bytes."""
    if law.source is None:
        return "no file (a law built in memory)"
    path, digest = law.source
    return f"{shown or Path(path).name} (sha256 {digest})"


def literal(value, precision: str) -> str:
    """The shortest decimal that reads back as the value in the precision (C parses it correctly
    rounded, so the table holds exactly the kernels' numbers)."""
    if precision == "float":
        return f"{str(np.float32(value))}f"
    return repr(float(value))


def table(name: str, values, precision: str, real: str) -> str:
    """``static const real NAME[..] = {...};`` of a vector or a matrix (an empty one as one 0)."""
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        array = np.zeros((1,) * array.ndim)

    def row(items) -> str:
        words, lines, line = [literal(v, precision) for v in items], [], ""
        for word in words:
            if line and len(line) + len(word) + 2 > WRAP:
                lines.append(line + ",")
                line = word
            else:
                line = f"{line}, {word}" if line else word
        lines.append(line)
        return "\n    ".join(lines)
    dimensions = "".join(f"[{size}]" for size in array.shape)
    if array.ndim == 1:
        body = f"{{\n    {row(array)}\n}}"
    else:
        body = "{\n" + ",\n".join(f"    {{{row(line)}}}" for line in array) + "\n}"
    return f"static const {real} {name}{dimensions} = {body};"


def generate(law: ControlLaw, precision: str = "double", realization: str = "designed", limit: float = 1.0,
             name: str | None = None, shown_source: str | None = None) -> GeneratedCode:
    """The C of ``law`` (its ``generated_parts``: a LawForm, and an excitation table for an
    identification law) in ``precision`` (double, or float: the DSP's 32 bits), the state in the
    given ``realization`` (laws.base.realize: the law is ``law.realized`` first), the command
    clipped to +-``limit``. ``name``: the C prefix and file stem (default the coefficient file's
    stem, else the law's name); ``shown_source``: how the header names the file (``source_line``)."""
    one_of("precision", precision, PRECISIONS)
    realized = law.realized(one_of("realization", realization, REALIZATIONS)) if realization != "designed" else law
    form, excitation = realized.generated_parts()
    if precision == "float":
        overflowing(law, form, excitation)
    prefix = c_name(name or (Path(law.source[0]).stem if law.source else law.name))
    fields = state_fields(form, excitation)
    header = header_text(prefix, law, form, excitation, fields, precision, realization, limit,
                         source_line(law, shown_source))
    return GeneratedCode(prefix, precision, header, source_text(prefix, form, excitation, precision), fields,
                         law.sample_period)


def overflowing(law: ControlLaw, form: LawForm, excitation) -> None:
    """ConfigError if a number of the law's code rounds beyond float32's range (it would be inf in
    the DSP's arithmetic: ``inff``, which is no C literal)."""
    numbers = {"A": form.stored_A, "B": form.B, "C": form.C, "D": form.D, "F": form.F, "G": form.G, "S": form.S,
               "T": form.T, "eta": form.eta, "phi": form.phi, "RESET_MAP": form.reset_map,
               "RESET_DIRECTION": form.reset_direction,
               "excitation": excitation.period if excitation is not None else 0.0}
    for name, values in numbers.items():
        values = np.asarray(values, dtype=float).ravel()
        with np.errstate(over="ignore"):
            beyond = np.isinf(values.astype(np.float32)) & np.isfinite(values)
        if beyond.any():
            raise ConfigError(f"{law.source[0] if law.source else law.name}: its {name} holds "
                              f"{values[beyond][0]:.3g}, beyond float32's range "
                              f"({float(np.finfo(np.float32).max):.3g}): the law has no float code")


def state_fields(form: LawForm, excitation) -> tuple:
    fields = [StateField("x", "real", max(form.order, 1), "x_k of the last step (updated at the next one)"),
              StateField("w", "real", 3, "w_k = (r, y_m, y) of the last step"),
              StateField("u", "real", 0, "u_k, the LawForm's output before the limit")]
    if excitation is not None:
        fields += [StateField("excitation", "real", 0, "r_k, the excitation added to u_k"),
                   StateField("command", "real", 0, "u_k + r_k, the command before the limit"),
                   StateField("sample", "unsigned long", 0, "steps since init (up to the excitation's end)"),
                   StateField("phase", "unsigned long", 0, "index into the excitation's period")]
    fields.append(StateField("pending", "int", 0, "1 when x awaits its update with u_a"))
    return tuple(fields)


def header_text(prefix, law, form, excitation, fields, precision, realization, limit, source) -> str:
    macro, real = prefix.upper(), f"{prefix}_real"
    output = "C x + D w" + (" - eta sat((S x + T w) / phi)" if form.eta else "")
    equations = [" *   w  = (r, y_m, y): the reference (rad), the motor position (m), the output angle (rad)",
                 f" *   u  = {output:<45s} the law's output (1 = 17 N)" + ("; sat clips to [-1, 1]" if form.eta else ""),
                 f" *   x+ = {'A x + B w + F u_a + G u':<45s} u_a: the command the actuator applied"]
    if form.hold_when_saturated:
        equations.append(" *   conditional integration: x+ = x whenever u_a != u")
    if form.delta_operator:
        equations.append(" *   delta-operator form: the table holds A - I, x+ = x + ((A - I) x + B w + F u_a + G u)")
    if excitation is not None:
        equations.append(f" *   plus the excitation r_k of the k-th step since init: 0 for {excitation.delay} steps, "
                         f"then a {len(excitation.period)}-sample")
        equations.append(f" *   period {excitation.periods} times, then 0 (u = u_law + r_k; the law's state sees "
                         "u_a - r_k)")
    equations.append(f" *   the command returned: u clipped to +-{macro}_LIMIT")
    members = []
    for field in fields:
        kind = real if field.kind == "real" else field.kind
        size = f"[{field.length}]" if field.length else ""
        members.append(f"    {kind} {field.name}{size};".ljust(40) + f"/* {field.doc} */")
    indent = " " * (len(prefix) + 12)
    return "\n".join([
        f"/* {prefix}.h: the control law {prefix} in C99, {precision}. Generated by {GENERATOR}; do not edit.",
        " *",
        f" * Source: {source}",
        f" * A law of kind {law.name}, sample period {law.sample_period:g} s, order {form.order}, realization "
        f"{realization}.",
        " *",
        *equations,
        " *",
        f" * Use: {prefix}_init(&s) once (the law at rest); at every sample,",
        f" *   u = {prefix}_step(&s, r, y_m, y, u_a), u_a the command the actuator applied since the last",
        " *   sample (the last value returned, unless something after the law changed it);",
        f" *   {prefix}_reset(&s, r, y_m, y, u_c) to take over a running loop from the command u_c: the",
        " *   next step's command for the same r, y_m, y is u_c (bumpless) where the law can reach it.",
        " * The state is the caller's struct: no allocation, no globals, one struct per instance.",
        " */",
        f"#ifndef {macro}_H",
        f"#define {macro}_H",
        "",
        f"#define {macro}_ORDER {form.order}",
        f"#define {macro}_SAMPLE_PERIOD {literal(law.sample_period, precision)}   /* s */",
        f"#define {macro}_LIMIT {literal(limit, precision)}   /* |command| <= limit */",
        "",
        f"typedef {precision} {real};",
        "",
        "#ifdef __cplusplus",
        'extern "C" {   /* C++ firmware links the C functions */',
        "#endif",
        "",
        "typedef struct {",
        *members,
        f"}} {prefix}_state;",
        "",
        f"void {prefix}_init({prefix}_state *state);",
        f"void {prefix}_reset({prefix}_state *state, {real} reference, {real} motor_position,",
        f"{indent}{real} output_angle, {real} command);",
        f"{real} {prefix}_step({prefix}_state *state, {real} reference, {real} motor_position,",
        f"{' ' * (len(prefix) + len(real) + 7)}{real} output_angle, {real} applied);",
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        "",
        f"#endif /* {macro}_H */",
        ""])


def source_text(prefix: str, form: LawForm, excitation, precision: str) -> str:
    macro, real = prefix.upper(), f"{prefix}_real"
    n = macro + "_ORDER"
    zero, one = literal(0.0, precision), literal(1.0, precision)

    def tables(*items):
        return [table(name, values, precision, real) for name, values in items]
    arrays = tables(("A", form.stored_A.reshape(form.order, form.order)), ("B", form.B), ("C", form.C), ("D", form.D),
                    ("F", form.F), ("G", form.G), ("S", form.S), ("T", form.T),
                    ("RESET_MAP", form.reset_map), ("RESET_DIRECTION", form.reset_direction))
    arrays += [f"static const {real} ETA = {literal(form.eta, precision)};",
               f"static const {real} PHI = {literal(form.phi, precision)};"]
    excitation_code, applied, command = [], "applied", "state->u"
    if excitation is not None:
        end = excitation.delay + len(excitation.period) * excitation.periods
        arrays += [f"#define EXCITATION_DELAY {excitation.delay}UL",
                   f"#define EXCITATION_PERIOD {len(excitation.period)}UL",
                   f"#define EXCITATION_END {end}UL",
                   table("EXCITATION", excitation.period, precision, real)]
        excitation_code = [
            f"static {real} excitation(const {prefix}_state *state)",
            "{   /* r_k of the k-th step since init */",
            "    return state->sample >= EXCITATION_DELAY && state->sample < EXCITATION_END",
            f"           ? EXCITATION[state->phase] : {zero};",
            "}",
            "",
            f"static void count_step({prefix}_state *state)",
            "{",
            "    if (state->sample >= EXCITATION_END)",
            "        return;",
            "    if (state->sample >= EXCITATION_DELAY && ++state->phase == EXCITATION_PERIOD)",
            "        state->phase = 0;",
            "    state->sample++;",
            "}",
            ""]
        applied, command = "applied - state->excitation", "state->command = state->u + state->excitation"
    sliding = []
    if form.eta:
        sliding = [
            "    {   /* the sliding-mode term - eta sat((S x + T w) / phi) */",
            f"        {real} s = T[0] * w[0] + T[1] * w[1] + T[2] * w[2];",
            f"        for (i = 0; i < {n}; i++)",
            "            s += S[i] * x[i];",
            "        s = s / PHI;",
            f"        s = -{one} > s ? -{one} : s;",
            f"        s = {one} < s ? {one} : s;",
            "        u -= ETA * s;",
            "    }"]
    hold = [
        "    if (!(applied <= u && applied >= u))   /* applied != u, NaN too, without -Wfloat-equal's == */",
        "        return;   /* conditional integration: the state holds while the command saturates */"] \
        if form.hold_when_saturated else []
    update = "x[i] + value" if form.delta_operator else "value"
    init_excitation = [f"    state->excitation = {zero};", "    state->sample = 0;", "    state->phase = 0;"] \
        if excitation is not None else []
    reset_excitation = ["    command -= excitation(state);   /* the law answers u_c - r_k: with r_k, u_c */"] \
        if excitation is not None else []
    step_excitation = ["    state->excitation = excitation(state);", "    count_step(state);"] \
        if excitation is not None else []
    return "\n".join([
        f"/* {prefix}.c: generated by {GENERATOR}; do not edit. The law's equations: {prefix}.h. */",
        f'#include "{prefix}.h"',
        "",
        "/* The LawForm (wire_core.laws.base)" + (": A holds A - I (delta-operator form)" if form.delta_operator else "")
        + ". */",
        *arrays,
        "",
        *excitation_code,
        f"static {real} magnitude({real} value)",
        "{",
        f"    return value < {zero} ? -value : value;",
        "}",
        "",
        f"static {real} output(const {real} x[], const {real} w[])",
        "{   /* u = C x + D w - eta sat((S x + T w) / phi): law_output */",
        f"    {real} u = D[0] * w[0] + D[1] * w[1] + D[2] * w[2];",
        "    int i;",
        f"    for (i = 0; i < {n}; i++)",
        "        u += C[i] * x[i];",
        *sliding,
        "    return u;",
        "}",
        "",
        f"static void advance({prefix}_state *state, {real} applied)",
        "{   /* x+ = A x + B w + F u_a + G u: law_advance */",
        f"    const {real} *x = state->x, *w = state->w;",
        f"    const {real} u = state->u;",
        f"    {real} next[{max(form.order, 1)}];",
        "    int i, j;",
        *hold,
        f"    for (i = 0; i < {n}; i++) {{",
        f"        {real} value = B[i][0] * w[0] + B[i][1] * w[1] + B[i][2] * w[2] + F[i] * applied + G[i] * u;",
        f"        for (j = 0; j < {n}; j++)",
        "            value += A[i][j] * x[j];",
        f"        next[i] = {update};",
        "    }",
        f"    for (i = 0; i < {n}; i++)",
        "        state->x[i] = next[i];",
        "}",
        "",
        f"void {prefix}_init({prefix}_state *state)",
        "{",
        "    int i;",
        f"    for (i = 0; i < {max(form.order, 1)}; i++)",
        f"        state->x[i] = {zero};",
        "    for (i = 0; i < 3; i++)",
        f"        state->w[i] = {zero};",
        f"    state->u = {zero};",
        *init_excitation,
        "    state->pending = 0;",
        "}",
        "",
        f"void {prefix}_reset({prefix}_state *state, {real} reference, {real} motor_position,",
        f"{' ' * (len(prefix) + 12)}{real} output_angle, {real} command)",
        "{   /* x = RESET_MAP w + delta RESET_DIRECTION, the smallest |delta| with u(x, w) = command: law_reset */",
        f"    const {real} w[3] = {{reference, motor_position, output_angle}};",
        f"    {real} *x = state->x;",
        f"    const {real} sides[2] = {{-{one}, {one}}};   /* sat = -1, then +1 */",
        f"    {real} linear, layer, slope = {zero}, slope_layer = {zero}, best = {zero}, gain, delta;",
        "    int i, found = 0;",
        *reset_excitation,
        f"    for (i = 0; i < {n}; i++)",
        "        x[i] = RESET_MAP[i][0] * w[0] + RESET_MAP[i][1] * w[1] + RESET_MAP[i][2] * w[2];",
        "    linear = D[0] * w[0] + D[1] * w[1] + D[2] * w[2];",
        "    layer = T[0] * w[0] + T[1] * w[1] + T[2] * w[2];",
        f"    for (i = 0; i < {n}; i++) {{",
        "        linear += C[i] * x[i];",
        "        layer += S[i] * x[i];",
        "        slope += C[i] * RESET_DIRECTION[i];",
        "        slope_layer += S[i] * RESET_DIRECTION[i];",
        "    }",
        "    gain = slope - ETA * slope_layer / PHI;   /* inside the boundary layer */",
        f"    if (!(gain <= {zero} && gain >= {zero})) {{   /* gain != 0 */",
        "        delta = (command - linear + ETA * layer / PHI) / gain;",
        f"        if (magnitude((layer + delta * slope_layer) / PHI) <= {one}) {{",
        "            best = delta;",
        "            found = 1;",
        "        }",
        "    }",
        f"    if (!(slope <= {zero} && slope >= {zero}) && !(ETA <= {zero} && ETA >= {zero}))   /* both != 0 */",
        "        for (i = 0; i < 2; i++) {",
        "            delta = (command - linear + ETA * sides[i]) / slope;",
        f"            if (sides[i] * ((layer + delta * slope_layer) / PHI) >= {one}"
        " && (!found || magnitude(delta) < magnitude(best))) {",
        "                best = delta;",
        "                found = 1;",
        "            }",
        "        }",
        f"    for (i = 0; i < {n}; i++)",
        "        x[i] += best * RESET_DIRECTION[i];",
        "    state->pending = 0;",
        "}",
        "",
        f"{real} {prefix}_step({prefix}_state *state, {real} reference, {real} motor_position,",
        f"{' ' * (len(prefix) + len(real) + 7)}{real} output_angle, {real} applied)",
        "{",
        f"    {real} command;",
        "    if (state->pending)",
        f"        advance(state, {applied});",
        "    state->w[0] = reference;",
        "    state->w[1] = motor_position;",
        "    state->w[2] = output_angle;",
        "    state->u = output(state->x, state->w);",
        "    state->pending = 1;",
        *step_excitation,
        f"    command = {command};",
        f"    command = -{macro}_LIMIT > command ? -{macro}_LIMIT : command;",
        f"    return {macro}_LIMIT < command ? {macro}_LIMIT : command;",
        "}",
        ""])


def cost(form: LawForm, excitation=None) -> Cost:
    """The operations of one step (an update pending), as ``source_text`` writes them."""
    n = form.order
    multiplies, adds = n * (n + 5) + n + 3, n * (n + 4) + n + 2     # advance; output's C x + D w
    compares = 1 + 2                                              # pending; the limit
    coefficients = [form.stored_A, form.B, form.F, form.G, form.C, form.D]
    divides = 0
    if form.eta:
        multiplies, adds, compares, divides = multiplies + n + 3 + 1, adds + n + 2 + 1, compares + 2, 1
        coefficients += [form.S, form.T]
    if form.hold_when_saturated:
        compares += 1
    if form.delta_operator:
        adds += n
    if excitation is not None:
        adds, compares = adds + 2, compares + 5                  # u + r, u_a - r; the table's counters
    zeros = sum(int(np.count_nonzero(np.asarray(c) == 0.0)) for c in coefficients)
    return Cost(multiplies, adds, compares, divides, zeros)
