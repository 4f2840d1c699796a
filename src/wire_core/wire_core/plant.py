"""Nonlinear 2-mass model of the wire-driven linear DC motor actuator (paper section 2, eqs. 1-2).

State x = [y_m, v_m, y_p, v_p]: motor position and velocity, wire (load) position and velocity,
in m and m/s. The model is hybrid: the friction mode is 0 (motor stuck) or +1/-1 (slipping in
that direction); the load friction mode is the same for the load mass, or FREE when the load has
no friction (F_cL = 0, the default); the wire mode is 0 (slack), +1 (taut, pulling the load
forward) or -1 (taut, pushing it back). Inside one mode the right-hand side is smooth; mode
changes are located events.
"""

import math
from dataclasses import dataclass, fields, replace as dataclass_replace

import numpy as np
from .jit import njit, prange

from .faults import PlantFaults
from .validation import ConfigError, positive, whole_number, within

PAPER_NUMERATOR = (5608.0, 7852444.0)  # eq. (2)
PAPER_DENOMINATOR = (1.0, 364.0, 320733.0, 43960000.0, 0.0)  # s (s^3 + 364 s^2 + ...), eq. (2)

EVENT_TIME_TOLERANCE = 1e-12  # s, width of the bracket an event time is located to
MAX_EVENTS_PER_SUBSTEP = 1000  # more means Zeno-like mode switching: raise instead of hanging
FREE = 2  # load friction mode without load friction (F_cL = 0): L dv_p/dt = F_w, no load events
MODES = 36  # (friction, load, wire) combinations: see mode_index
AUGMENTED = 6  # z = (y_m, v_m, y_p, v_p, F_motor, 1)

# The range of every plant parameter (SI units): one set for the core, the graph's parameter
# descriptors and the sweep's --vary bounds.
RANGES = {"motor_mass": (1e-3, 100.0), "load_mass": (1e-4, 10.0), "motor_damping": (0.0, 1e4),
          "wire_stiffness": (1.0, 1e7), "wire_damping": (0.0, 1e3), "force_constant": (1e-3, 1e3),
          "max_force": (1e-3, 1e3), "coulomb_friction": (0.0, 100.0), "load_coulomb_friction": (0.0, 10.0),
          "backlash": (0.0, 0.01), "load_pulley_radius": (1e-4, 1.0)}


@dataclass(frozen=True)
class PlantParameters:
    """Parameters of the 2-mass model (paper Table 1) plus the nonlinearities of section 2.2."""

    motor_mass: float          # M [kg]
    load_mass: float           # L [kg]
    motor_damping: float       # k_a [N s/m]
    wire_stiffness: float      # k_j [N/m]
    wire_damping: float        # d_j [N s/m]
    force_constant: float = 17.0      # k_f [N per unit command]
    max_force: float = 17.0           # F_max [N], actuator saturation
    coulomb_friction: float = 6.0     # F_c [N], on the motor (static level = Coulomb level)
    load_coulomb_friction: float = 0.1  # F_cL [N], on the load (pulley bearing); 0: none (docs/plant-model.md)
    backlash: float = 0.3e-3          # b [m], total dead-zone width of the wire
    load_pulley_radius: float = 5e-3  # r [m]; k_t = 1 / r

    def __post_init__(self):
        self.validated()

    @classmethod
    def identified(cls, numerator=PAPER_NUMERATOR, denominator=PAPER_DENOMINATOR,
                   force_constant=17.0, **overrides) -> "PlantParameters":
        """Invert eq. (1) for the coefficients of eq. (2) in closed form; k_f is the free scale.

        numerator = (b1, b0), denominator = (1, a2, a1, a0, 0). Raises ValueError when the
        coefficients belong to no 2-mass system with positive masses.
        """
        num, den = np.asarray(numerator, dtype=float), np.asarray(denominator, dtype=float)
        if num.shape != (2,) or den.shape != (5,) or den[4] != 0.0:
            raise ConfigError("identification: need numerator (b1, b0) and denominator "
                             f"(1, a2, a1, a0, 0) (got {tuple(num)}, {tuple(den)})")
        b1, b0 = (float(c) for c in num / den[0])
        a2, a1, a0 = (float(c) for c in den[1:4] / den[0])
        if not all(math.isfinite(c) and c > 0.0 for c in (b1, b0, a2, a1, a0, force_constant)):
            raise ConfigError("identification: coefficients and force_constant must be finite "
                             f"and > 0 (got b1={b1}, b0={b0}, a2={a2}, a1={a1}, a0={a0}, "
                             f"force_constant={force_constant})")
        k_f = force_constant
        k_a = k_f * a0 / b0                    # a0 / b0 = k_a / k_f
        stiffness_per_damping = b0 / b1        # k_j / d_j
        damping_pq = b1 / k_f                  # d_j p q, with p = 1/M, q = 1/L
        damping_sum = (a1 - k_a * b1 / k_f) / stiffness_per_damping   # d_j (p + q)
        p = (a2 - damping_sum) / k_a           # a2 = d_j (p + q) + k_a p
        if p <= 0.0:
            raise ConfigError("identification: no physical 2-mass system: motor mass "
                             f"M = 1/({p:.4g} 1/kg) is not positive")
        motor_mass = 1.0 / p
        load_mass = damping_sum / damping_pq - motor_mass    # (p + q) / (p q) = M + L
        if load_mass <= 0.0:
            raise ConfigError("identification: no physical 2-mass system: load mass "
                             f"L = {load_mass:.4g} kg is not positive")
        wire_damping = damping_pq * motor_mass * load_mass
        values = dict(motor_mass=motor_mass, load_mass=load_mass, motor_damping=k_a,
                      wire_stiffness=stiffness_per_damping * wire_damping,
                      wire_damping=wire_damping, force_constant=k_f)
        values.update(overrides)
        return cls(**values)

    @classmethod
    def with_fields(cls, values: dict) -> "PlantParameters":
        """Eq. (2)'s plant (``identified``, Table 1) with the fields ``values`` gives; its other keys
        are ignored (a recorded run's plant parameters hold the node's others too)."""
        return cls.identified().replace(**{f.name: values[f.name] for f in fields(cls) if f.name in values})

    def validated(self) -> "PlantParameters":
        """Return self, or raise ConfigError("<field>: must be in [low, high] (got <value>)") (RANGES)."""
        for field in fields(self):
            within(field.name, getattr(self, field.name), *RANGES[field.name])
        return self

    def replace(self, **changes) -> "PlantParameters":
        """A copy with some fields changed (validated)."""
        return dataclass_replace(self, **changes)

    @property
    def vector(self) -> tuple:
        """The parameters the compiled kernels take: M, L, k_a, k_j, d_j, k_f, F_max, F_c, F_cL, b."""
        return tuple(float(v) for v in (self.motor_mass, self.load_mass, self.motor_damping,
                                         self.wire_stiffness, self.wire_damping, self.force_constant,
                                         self.max_force, self.coulomb_friction,
                                         self.load_coulomb_friction, self.backlash))

    @property
    def k_t(self) -> float:
        """Wire position to output angle [rad/m] (Table 1)."""
        return 1.0 / self.load_pulley_radius

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of eq. (1), u -> y_p, highest power first."""
        M, L = self.motor_mass, self.load_mass
        k_a, k_j, d_j = self.motor_damping, self.wire_stiffness, self.wire_damping
        k_f = self.force_constant
        num = np.array([k_f * d_j, k_f * k_j]) / (L * M)
        den = np.array([1.0, d_j / M + d_j / L + k_a / M, k_j / M + k_j / L + k_a * d_j / (L * M),
                        k_a * k_j / (L * M), 0.0])
        return num, den

    def linear_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of eq. (1): no backlash, friction or saturation; x as the plant, y = y_p."""
        M, L = self.motor_mass, self.load_mass
        k_a, k_j, d_j = self.motor_damping, self.wire_stiffness, self.wire_damping
        A = np.array([[0.0, 1.0, 0.0, 0.0],
                      [-k_j / M, -(k_a + d_j) / M, k_j / M, d_j / M],
                      [0.0, 0.0, 0.0, 1.0],
                      [k_j / L, d_j / L, -k_j / L, -d_j / L]])
        B = np.array([[0.0], [self.force_constant / M], [0.0], [0.0]])
        C = np.array([[0.0, 0.0, 1.0, 0.0]])
        D = np.zeros((1, 1))
        return A, B, C, D


@dataclass
class PlantState:
    """Continuous state of the plant and the friction mode it is in."""

    motor_position: float = 0.0   # y_m [m]
    motor_velocity: float = 0.0   # v_m [m/s]
    load_position: float = 0.0    # y_p [m]
    load_velocity: float = 0.0    # v_p [m/s]
    motor_stuck: bool = True      # friction mode: stuck (v_m = 0 held by static friction)
    load_stuck: bool = True       # load friction mode: stuck (v_p = 0 held by F_cL > 0)

    def as_array(self) -> np.ndarray:
        return np.array([self.motor_position, self.motor_velocity, self.load_position,
                         self.load_velocity])


# Parameter vector of the compiled kernels (PlantParameters.vector), in this order.
M, L, K_A, K_J, D_J, K_F, F_MAX, F_C, F_CL, B = range(10)


@njit(cache=True)
def actuator_force(command, p):
    """F_motor = clip(k_f u, -F_max, F_max)."""
    return min(max(p[K_F] * command, -p[F_MAX]), p[F_MAX])


@njit(cache=True)
def dead_zone(delta, backlash):
    """Wire stretch beyond the backlash gap: 0 inside |delta| <= b/2."""
    half = 0.5 * backlash
    if delta > half:
        return delta - half
    if delta < -half:
        return delta + half
    return 0.0


@njit(cache=True)
def wire_force_in_mode(x, wire, p):
    """F_w of wire mode `wire`: 0 when slack, k_j (delta -+ b/2) + d_j (v_m - v_p) when taut."""
    if wire == 0:
        return 0.0
    stretch = x[0] - x[2] - wire * 0.5 * p[B]
    return p[K_J] * stretch + p[D_J] * (x[1] - x[3])


@njit(cache=True)
def wire_state(x, p):
    """(wire mode, F_w) of state x. Mode +1 if delta > b/2 and the taut force is > 0, -1 if
    delta < -b/2 and it is < 0, else 0 (inside the gap, or the damper would push on a wire that
    can only pull); F_w is the force in that mode (0 when slack), with the tension-only clamp.

    Without backlash (b = 0) the loop is taut in both directions: always +1, F_w = k_j delta +
    d_j (v_m - v_p), the linear wire of eq. (1).
    """
    if p[B] == 0.0:
        return 1, wire_force_in_mode(x, 1, p)
    delta, half = x[0] - x[2], 0.5 * p[B]
    if delta > half:
        pulling = wire_force_in_mode(x, 1, p)
        if pulling > 0.0:
            return 1, pulling
    elif delta < -half:
        pushing = wire_force_in_mode(x, -1, p)
        if pushing < 0.0:
            return -1, pushing
    return 0, 0.0


@njit(cache=True)
def wire_force(x, p):
    """F_w with backlash and the tension-only clamp."""
    return wire_state(x, p)[1]


@njit(cache=True)
def friction_mode(x, force, f_w, p):
    """Friction mode at x (F_w = f_w there): sign(v_m) while moving; at v_m = 0 stuck (0) while
    |F_motor - F_w| <= F_c, else slipping in the direction of the net force."""
    if x[1] != 0.0:
        return 1 if x[1] > 0.0 else -1
    net = force - f_w
    if abs(net) <= p[F_C]:
        return 0
    return 1 if net > 0.0 else -1


@njit(cache=True)
def load_friction_mode(x, f_w, p):
    """Load friction mode at x (F_w = f_w there): FREE without load friction (F_cL = 0); else
    sign(v_p) while moving, and at v_p = 0 stuck (0) while |F_w| <= F_cL, else slipping in the
    direction of F_w."""
    if p[F_CL] == 0.0:
        return FREE
    if x[3] != 0.0:
        return 1 if x[3] > 0.0 else -1
    if abs(f_w) <= p[F_CL]:
        return 0
    return 1 if f_w > 0.0 else -1


@njit(cache=True)
def leaves_mode(x, friction, load, wire, force, p):
    """Event guards: the wire mode changed, a stuck motor (load) broke away, or v_m (v_p)
    crossed zero. A FREE load has no guard."""
    mode, f_w = wire_state(x, p)
    if mode != wire:
        return True
    if friction == 0:
        if abs(force - f_w) > p[F_C]:
            return True
    elif friction * x[1] < 0.0:
        return True
    if load == FREE:
        return False
    if load == 0:
        return abs(f_w) > p[F_CL]
    return load * x[3] < 0.0


@njit(cache=True)
def mode_index(friction, load, wire):
    """0..MODES-1 for (friction in -1..1, load in -1..1 or FREE, wire in -1..1)."""
    return (wire + 1) * 12 + (friction + 1) * 4 + (load + 1)


@njit(cache=True)
def mode_generator(friction, load, wire, p):
    """Z of the mode's affine flow on z = (y_m, v_m, y_p, v_p, F_motor, 1): dz/dt = Z z.

    M dv_m/dt = F_motor - k_a v_m - F_w - F_c sign(v_m) while slipping, 0 while stuck;
    L dv_p/dt = F_w - F_cL sign(v_p) while slipping, 0 while stuck, F_w when FREE;
    F_w = k_j (y_m - y_p - wire b/2) + d_j (v_m - v_p) while taut (wire = +-1), 0 when slack.
    """
    z = np.zeros((AUGMENTED, AUGMENTED))
    z[0, 1] = 1.0
    z[2, 3] = 1.0
    wire_row = np.zeros(AUGMENTED)   # F_w as a row acting on z
    if wire != 0:
        wire_row[0], wire_row[2] = p[K_J], -p[K_J]
        wire_row[1], wire_row[3] = p[D_J], -p[D_J]
        wire_row[5] = -p[K_J] * wire * 0.5 * p[B]
    if friction != 0:
        z[1, :] = -wire_row / p[M]
        z[1, 1] -= p[K_A] / p[M]
        z[1, 4] += 1.0 / p[M]
        z[1, 5] -= p[F_C] * friction / p[M]
    if load != 0:
        z[3, :] = wire_row / p[L]
        if load != FREE:
            z[3, 5] -= p[F_CL] * load / p[L]
    return z


@njit(cache=True)
def _square_step(delta, out):
    """out = 2 delta + delta delta: (Phi - I) of twice the duration, from Phi - I (6 x 6)."""
    for i in range(AUGMENTED):
        for j in range(AUGMENTED):
            value = 2.0 * delta[i, j]
            for k in range(AUGMENTED):
                value += delta[i, k] * delta[k, j]
            out[i, j] = value


@njit(cache=True)
def transition(generator, duration):
    """Phi - I for Phi = exp(Z duration) (scaling and squaring of a Taylor series, kept as
    Phi - I so that the squarings Phi^2 - I = 2 (Phi - I) + (Phi - I)^2 lose no accuracy)."""
    norm = 0.0
    for i in range(AUGMENTED):
        row = 0.0
        for j in range(AUGMENTED):
            row += abs(generator[i, j] * duration)
        norm = max(norm, row)
    squarings = 0
    while norm > 0.5:
        norm *= 0.5
        squarings += 1
    scaled = generator * (duration / 2.0 ** squarings)
    term, result, product = scaled.copy(), scaled.copy(), np.empty((AUGMENTED, AUGMENTED))
    for order in range(2, 20):
        largest_term = largest = 0.0
        for i in range(AUGMENTED):
            for j in range(AUGMENTED):
                value = 0.0
                for k in range(AUGMENTED):
                    value += term[i, k] * scaled[k, j]
                product[i, j] = value / order
        for i in range(AUGMENTED):
            for j in range(AUGMENTED):
                term[i, j] = product[i, j]
                result[i, j] += product[i, j]
                largest_term = max(largest_term, abs(product[i, j]))
                largest = max(largest, abs(result[i, j]))
        if largest_term <= 1e-18 * largest:
            break
    for _ in range(squarings):
        _square_step(result, product)
        result, product = product, result
    return result


@njit(cache=True)
def transition_table(p, duration):
    """Phi - I of every reachable mode for one interval length: (MODES, 6, 6), indexed by
    mode_index (the load is FREE exactly when F_cL = 0; other entries stay zero)."""
    table = np.zeros((MODES, AUGMENTED, AUGMENTED))
    first_load, last_load = (FREE, FREE) if p[F_CL] == 0.0 else (-1, 1)
    for wire in (-1, 0, 1):
        for friction in (-1, 0, 1):
            for load in range(first_load, last_load + 1):
                table[mode_index(friction, load, wire)] = transition(mode_generator(friction, load, wire, p), duration)
    return table


@njit(cache=True)
def _row(delta, i, x, force):
    """Row i of (Phi - I) z, z = (x, F_motor, 1)."""
    return (delta[i, 0] * x[0] + delta[i, 1] * x[1] + delta[i, 2] * x[2] + delta[i, 3] * x[3]
            + delta[i, 4] * force + delta[i, 5])


@njit(cache=True)
def propagate(delta, x, force):
    """x + (Phi - I) z for z = (x, F_motor, 1): the exact flow of one mode; a row of zeros in
    Phi - I (a stuck velocity) leaves that coordinate exactly unchanged."""
    return (x[0] + _row(delta, 0, x, force), x[1] + _row(delta, 1, x, force),
            x[2] + _row(delta, 2, x, force), x[3] + _row(delta, 3, x, force))


@njit(cache=True)
def _table_row(table, mode, i, x, force):
    """Row i of (Phi - I) z from table[mode], read in place."""
    return (table[mode, i, 0] * x[0] + table[mode, i, 1] * x[1] + table[mode, i, 2] * x[2]
            + table[mode, i, 3] * x[3] + table[mode, i, 4] * force + table[mode, i, 5])


@njit(cache=True)
def locate_event(x, friction, load, wire, force, h, p):
    """Bisect [0, h] for the first event: (time just past it, state there). The trial times are
    dyadic fractions of h, so the transitions of h/2, h/4, ... come from one chain of squarings."""
    generator = mode_generator(friction, load, wire, p)
    levels = 1
    while h / 2.0 ** levels > EVENT_TIME_TOLERANCE:
        levels += 1
    deltas = np.empty((levels + 1, AUGMENTED, AUGMENTED))
    deltas[levels] = transition(generator, h / 2.0 ** levels)
    for level in range(levels - 1, 0, -1):
        _square_step(deltas[level + 1], deltas[level])
    inside, width, x_inside = 0.0, h, x
    for level in range(1, levels + 1):
        width = 0.5 * width
        x_middle = propagate(deltas[level], x_inside, force)
        if not leaves_mode(x_middle, friction, load, wire, force, p):
            inside, x_inside = inside + width, x_middle
    return inside + width, propagate(deltas[levels], x_inside, force)


@njit(cache=True)
def flow(x, force, duration, table, p, max_events):
    """Integrate the hybrid model over `duration` at constant actuator force; returns (x, ok),
    ok False after more than max_events mode changes (Zeno-like switching). ``table`` is
    ``transition_table(p, duration)``: inside a mode the flow is exact."""
    wire, f_w = wire_state(x, p)
    friction = friction_mode(x, force, f_w, p)
    load = load_friction_mode(x, f_w, p)
    mode = mode_index(friction, load, wire)
    x_end = (x[0] + _table_row(table, mode, 0, x, force), x[1] + _table_row(table, mode, 1, x, force),
             x[2] + _table_row(table, mode, 2, x, force), x[3] + _table_row(table, mode, 3, x, force))
    if not leaves_mode(x_end, friction, load, wire, force, p):
        return x_end, True
    return flow_through_events(x, force, duration, p, max_events)


@njit(cache=True)
def flow_through_events(x, force, duration, p, max_events):
    """``flow`` of an interval known to leave its mode: the first event is located to
    EVENT_TIME_TOLERANCE (``locate_event``), the state taken just past it, the mode decided
    again (at a velocity zero crossing with v_m or v_p set to 0), and the rest of the interval
    follows, event after event."""
    elapsed, events = 0.0, 0
    while elapsed < duration:
        h = duration - elapsed
        wire, f_w = wire_state(x, p)
        friction = friction_mode(x, force, f_w, p)
        load = load_friction_mode(x, f_w, p)
        if events > 0:
            x_end = propagate(transition(mode_generator(friction, load, wire, p), h), x, force)
            if not leaves_mode(x_end, friction, load, wire, force, p):
                return x_end, True
        events += 1
        if events > max_events:
            return x, False
        passed, x = locate_event(x, friction, load, wire, force, h, p)
        if friction * x[1] < 0.0:
            x = (x[0], 0.0, x[2], x[3])
        if load != FREE and load * x[3] < 0.0:
            x = (x[0], x[1], x[2], 0.0)
        elapsed += passed
    return x, True


def tick_intervals(tick: float, substeps: int, delay: float) -> tuple[float, float, float]:
    """(h, early, late): the sub-step h = tick/substeps and the two pieces of the sub-step that
    contains the command switch at `delay` (early + late = h; (h, h) when no sub-step is split)."""
    h = tick / substeps
    start = math.floor(delay / h) * h
    if start < delay < start + h:
        return h, delay - start, h - (delay - start)
    return h, h, h


@njit(cache=True)
def plant_tick(x, force, previous_force, delay, tick, substeps, p, tables, max_events):
    """One tick as `substeps` intervals of h = tick/substeps (the guards are checked at their
    ends): previous_force for the first `delay` s, then force; the interval containing the
    switch is split there. tables: the transition tables of (h, early, late) of
    ``tick_intervals``. Returns (x, ok) as ``flow``."""
    h = tick / substeps
    ok = True
    for j in range(substeps):
        start = j * h
        if start < delay < start + h:
            x, fine = flow(x, previous_force, delay - start, tables[1], p, max_events)
            ok = ok and fine
            x, fine = flow(x, force, h - (delay - start), tables[2], p, max_events)
        else:
            x, fine = flow(x, previous_force if start + h <= delay else force, h, tables[0], p,
                           max_events)
        ok = ok and fine
    return x, ok


@njit(cache=True)
def tick_tables(p, h, early, late):
    """The transition tables plant_tick takes, stacked: (3, MODES, 6, 6)."""
    tables = np.empty((3, MODES, AUGMENTED, AUGMENTED))
    tables[0] = transition_table(p, h)
    tables[1] = transition_table(p, early) if early != h else tables[0]
    tables[2] = transition_table(p, late) if late != h else tables[0]
    return tables


@njit(cache=True, parallel=True)
def _simulate_plants(vectors, commands, delays, tick, substeps, h, early, late, max_events, out):
    ok = np.ones(vectors.shape[0], dtype=np.bool_)
    for i in prange(vectors.shape[0]):
        v = vectors[i]
        p = (v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9])
        tables = tick_tables(p, h, early, late)
        x = (0.0, 0.0, 0.0, 0.0)
        previous = 0.0
        for k in range(commands.shape[0]):
            force = actuator_force(commands[k], p)
            x, fine = plant_tick(x, force, previous, delays[k], tick, substeps, p, tables, max_events)
            if not fine:
                ok[i] = False
                break
            previous = force
            out[i, k, 0], out[i, k, 1], out[i, k, 2], out[i, k, 3] = x
    return ok


def simulate_vectors(vectors, commands, tick: float = 200e-6, delay=0.0, substeps: int = 1):
    """``simulate_plants`` of parameter vectors (rows of PlantParameters.vector, not validated):
    (states, ok), ok[i] False where plant i met Zeno-like switching (its states stop there)."""
    commands = np.ascontiguousarray(commands, dtype=float)
    delays = np.ascontiguousarray(np.broadcast_to(np.asarray(delay, dtype=float), commands.shape))
    switching = np.unique(delays[delays != 0.0])
    if len(switching) > 1:
        raise ConfigError(f"delay: the ticks' delays must be 0 or one same value (got {switching[:3]})")
    vectors = np.ascontiguousarray(vectors, dtype=float).reshape(-1, B + 1)   # M .. B: PlantParameters.vector
    out = np.zeros((len(vectors), len(commands), 4))
    intervals = tick_intervals(tick, substeps, float(switching[0]) if len(switching) else 0.0)
    ok = _simulate_plants(vectors, commands, delays, float(tick), substeps, *intervals, MAX_EVENTS_PER_SUBSTEP, out)
    return out, ok


def simulate_plants(params: list[PlantParameters], commands, tick: float = 200e-6, delay=0.0,
                    substeps: int = 1) -> np.ndarray:
    """A batch of plants from rest under one command sequence (one value per tick, switching
    ``delay`` into each tick: one value, or one per tick, each 0 or one same delay, as a DSP
    sampling every few ticks holds its output), spread over the cores: the state after each
    tick, shape (len(params), len(commands), 4), as WirePlant.step would give it for each plant."""
    out, ok = simulate_vectors([p.validated().vector for p in params], commands, tick, delay, substeps)
    if not ok.all():
        raise RuntimeError("plant: Zeno-like switching (too many mode changes in one interval)")
    return out


@njit(cache=True)
def plant_step(io, force, previous_force, delay, tick, substeps, p, tables, max_events):
    """One tick of ``WirePlant.step`` on its state ``io`` = (x, command) in place: x advanced by
    ``plant_tick`` (previous_force for ``delay`` s, then force). False on Zeno-like switching (io
    then unchanged)."""
    x, ok = plant_tick((io[0], io[1], io[2], io[3]), force, previous_force, delay, tick, substeps, p, tables,
                       max_events)
    if ok:
        io[0], io[1], io[2], io[3] = x
    return ok


class WirePlant:
    """Nonlinear plant on a fixed tick (continuous update kept apart from the discrete tick).

    Its discrete state lives in two arrays that compiled code shares (``wire_core.node_ticks``):
    ``io`` = (motor position, motor velocity, load position, load velocity, command applied) and
    ``counts`` = (ticks,)."""

    def __init__(self, params: PlantParameters, tick: float = 200e-6, substeps: int = 1,
                 state: PlantState | None = None, faults: PlantFaults | None = None):
        positive("tick", tick)
        whole_number("substeps", substeps, 1)
        self.io = np.zeros(5)
        self.counts = np.zeros(1, dtype=np.int64)
        self.tick = float(tick)
        self.substeps = substeps
        self._faults = faults or PlantFaults()
        self.params = params
        state = PlantState() if state is None else state
        x = tuple(state.as_array())
        if not all(math.isfinite(v) for v in x):
            raise ConfigError(f"state: must be finite (got {state})")
        self.io[:4] = x
        self._state = None

    @property
    def ticks(self) -> int:
        return int(self.counts[0])

    @property
    def command(self) -> float:
        """The command applied over the last tick (normalized, [-1, 1])."""
        return float(self.io[4])

    @property
    def params(self) -> PlantParameters:
        return self._params

    @params.setter
    def params(self, params: PlantParameters) -> None:
        self._params = params.validated()
        self._use(params)
        self._faulted = False

    @property
    def faults(self) -> PlantFaults:
        return self._faults

    @faults.setter
    def faults(self, faults: PlantFaults) -> None:
        """New faults take effect from the next tick."""
        self._faults = faults
        self._use(self._params)
        self._faulted = False

    def _use(self, params: PlantParameters) -> None:
        """The parameters the kernels integrate with (the plant's, or those of an acting fault)."""
        self._vector = params.vector
        self.vector = np.array(params.vector)
        self._tables_by_delay = {}
        self._state = None
        held = self.tables(0.0)
        self.table_pair = np.stack([held, held])         # the tables of a tick holding its command, and of
        self.pair_delays = np.array([0.0, math.nan])     # the last tick that switched it (at that delay)

    def tables(self, delay: float) -> np.ndarray:
        """The transition tables of a tick with its command switch at `delay`, made once."""
        tables = self._tables_by_delay.get(delay)
        if tables is None:
            tables = tick_tables(self._vector, *tick_intervals(self.tick, self.substeps, delay))
            self._tables_by_delay[delay] = tables
        if delay != 0.0 and delay != self.pair_delays[1]:
            self.table_pair[1], self.pair_delays[1] = tables, delay
        return tables

    @property
    def time(self) -> float:
        """Simulated time [s], ticks * tick."""
        return self.ticks * self.tick

    @property
    def _x(self) -> tuple:
        return tuple(self.io[:4].tolist())

    @property
    def state(self) -> PlantState:
        """The state now, with the friction modes (stuck or sliding) the last force leaves it in
        (made once per tick, whoever stepped it: ``step`` or a node's compiled tick)."""
        ticks = self.ticks
        if self._state is None or self._state[0] != ticks:
            x, force = self._x, self.motor_force()
            f_w = wire_force(x, self._vector)
            self._state = (ticks, PlantState(*x, friction_mode(x, force, f_w, self._vector) == 0,
                                             load_friction_mode(x, f_w, self._vector) == 0))
        return self._state[1]

    @property
    def integrates_faults(self) -> bool:
        """Whether a fault may change the parameters at some tick (then only ``step`` runs it)."""
        return self._faults.active

    def step(self, command: float, previous_command: float | None = None,
             delay: float = 0.0) -> PlantState:
        """Advance one tick. The actuator holds previous_command for the first `delay` seconds of
        the tick (the DSP's ADC + compute + DAC conversion time) and applies `command` for the
        rest. previous_command=None means the last command applied."""
        previous = self.command if previous_command is None else previous_command
        if not (math.isfinite(command) and math.isfinite(previous)):
            raise ConfigError(f"command: must be finite (got {command}, previous {previous})")
        if not 0.0 <= delay <= self.tick:
            raise ConfigError(f"delay: must be in [0, tick={self.tick}] (got {delay})")
        faulted = self.faults.on_at(self.time)
        if faulted != self._faulted:
            self._use(self.faults.applied(self._params) if faulted else self._params)
            self._faulted = faulted
        p = self._vector
        if not plant_step(self.io, actuator_force(command, p), actuator_force(previous, p), delay, self.tick,
                          self.substeps, p, self.tables(delay), MAX_EVENTS_PER_SUBSTEP):
            self.zeno()
        self.io[4] = command
        self.counts[0] += 1
        return self.state

    def zeno(self):
        raise RuntimeError(f"plant: more than {MAX_EVENTS_PER_SUBSTEP} mode changes in one "
                           f"{self.tick / self.substeps:g} s sub-step near x = {self._x} (Zeno-like switching)")

    def motor_force(self) -> float:
        """Actuator force now applied [N]: F_motor of the last command."""
        return actuator_force(self.io[4], self._vector)

    def wire_force(self) -> float:
        """F_w at the current state [N]."""
        return wire_force(self._x, self._vector)

    def output_angle(self) -> float:
        """y = k_t y_p [rad]."""
        return self.params.k_t * self.state.load_position

    def energy(self) -> float:
        """Kinetic energy of both masses plus wire potential 0.5 k_j dz(delta)^2 [J]."""
        s, p = self.state, self.params
        stretch = dead_zone(s.motor_position - s.load_position, p.backlash)
        return 0.5 * (p.motor_mass * s.motor_velocity ** 2 + p.load_mass * s.load_velocity ** 2
                      + p.wire_stiffness * stretch ** 2)
