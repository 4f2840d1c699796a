"""Plant model tests, each against a reference independent of the plant's own integrator."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.signal import ss2tf

from wire_core import plant as plant_module
from wire_core.plant import (PAPER_DENOMINATOR, PAPER_NUMERATOR, RANGES, PlantParameters, PlantState,
                             WirePlant)

TICK = 200e-6
PARAMS = PlantParameters.identified(load_coulomb_friction=0.0)  # the paper's model; load friction tested apart
LINEAR = PARAMS.replace(backlash=0.0, coulomb_friction=0.0)
LOAD_FRICTION = 0.3  # N, F_cL of the load-friction tests


# --- identification ------------------------------------------------------------------------

def test_identified_parameters_reproduce_eq2():
    paper_num = np.array([5608.0, 7852444.0])
    paper_den = np.array([1.0, 364.0, 320733.0, 43960000.0, 0.0])
    num, den = LINEAR.transfer_function()
    np.testing.assert_allclose(num, paper_num, rtol=1e-9)
    np.testing.assert_allclose(den, paper_den, rtol=1e-9, atol=0.0)
    # the state-space realization gives the same polynomials (scipy's own conversion)
    ss_num, ss_den = ss2tf(*LINEAR.linear_state_space())
    np.testing.assert_allclose(ss_num[0, -2:], paper_num, rtol=1e-9)
    np.testing.assert_allclose(ss_num[0, :-2], 0.0, atol=1e-6)
    np.testing.assert_allclose(ss_den[:-1], paper_den[:-1], rtol=1e-9)
    assert abs(ss_den[-1]) < 1e-12 * paper_den[-2]   # the integrator: zero to the rounding of its neighbour


def test_identified_values_are_physical():
    assert PARAMS.motor_mass == pytest.approx(0.6048, rel=1e-3)
    assert PARAMS.load_mass == pytest.approx(0.02161, rel=1e-3)
    assert PARAMS.motor_damping == pytest.approx(95.17, rel=1e-3)
    assert PARAMS.wire_stiffness == pytest.approx(6038, rel=1e-3)
    assert PARAMS.wire_damping == pytest.approx(4.312, rel=1e-3)
    resonance = math.sqrt(PARAMS.wire_stiffness * (1 / PARAMS.motor_mass + 1 / PARAMS.load_mass))
    assert resonance == pytest.approx(537.9, rel=1e-3)
    assert PARAMS.k_t == 200.0
    assert PARAMS.force_constant == PARAMS.max_force == 17.0


def test_eq17_numerator_has_no_physical_solution():
    with pytest.raises(ValueError, match="load mass"):
        PlantParameters.identified(numerator=(5608.0, 785244.0))


def test_identification_overrides_and_scale():
    p = PlantParameters.identified(backlash=0.0, coulomb_friction=1.0, load_coulomb_friction=0.0)
    assert (p.backlash, p.coulomb_friction) == (0.0, 1.0)
    # k_f only scales the physical parameters: the transfer function is unchanged
    doubled = PlantParameters.identified(force_constant=34.0)
    assert doubled.motor_mass == pytest.approx(2 * PARAMS.motor_mass, rel=1e-12)
    np.testing.assert_allclose(doubled.transfer_function()[0], PAPER_NUMERATOR, rtol=1e-9)
    np.testing.assert_allclose(doubled.transfer_function()[1], PAPER_DENOMINATOR, rtol=1e-9)


# --- linear response against the exact matrix exponential ------------------------------------

def test_linear_step_response_matches_matrix_exponential():
    u, ticks = 0.2, 1000
    A, B, _, _ = LINEAR.linear_state_space()
    augmented = np.zeros((5, 5))
    augmented[:4, :4], augmented[:4, 4] = A, B[:, 0] * u
    transition = expm(augmented * TICK)
    exact = np.zeros((ticks + 1, 5))
    exact[0, 4] = 1.0
    for k in range(ticks):
        exact[k + 1] = transition @ exact[k]

    plant = WirePlant(LINEAR, tick=TICK)
    simulated = np.array([plant.state.as_array()]
                         + [plant.step(u).as_array() for _ in range(ticks)])

    span = np.ptp(exact[:, :4], axis=0)
    assert np.all(np.abs(simulated - exact[:, :4]) <= 1e-6 * span)
    assert plant.time == ticks * TICK and plant.ticks == ticks
    assert plant.output_angle() == PARAMS.k_t * plant.state.load_position


# --- hybrid response against solve_ivp with its own event handling ------------------------

def reference_hybrid(p, edges, levels, t_end):
    """The hybrid model integrated by DOP853 with terminal events, mode logic written from the spec.

    The command is levels[i] from edges[i] on. Returns (state as a function of time, set of the
    (friction, wire) modes entered, set of the load friction modes entered). Without load friction
    (F_cL = 0) the load is free (mode None): L dv_p/dt = F_w, no load events.
    """
    M, L, k_a, k_j, d_j, F_c, half = (p.motor_mass, p.load_mass, p.motor_damping, p.wire_stiffness,
                                      p.wire_damping, p.coulomb_friction, p.backlash / 2)
    F_cL = p.load_coulomb_friction

    def taut_force(y, sign):       # wire force while taut on side `sign`
        return k_j * (y[0] - y[2] - sign * half) + d_j * (y[1] - y[3])

    def wire_force(y, wire):
        return 0.0 if wire == 0 else taut_force(y, wire)

    def tension_guard(y):          # > 0 exactly where the wire pulls
        return min(y[0] - y[2] - half, taut_force(y, 1))

    def compression_guard(y):      # < 0 exactly where the wire pushes
        return max(y[0] - y[2] + half, taut_force(y, -1))

    def guards(friction, load, wire, force):
        """Terminal events of the mode, each with the mode change it causes."""
        found = {0: [(tension_guard, +1, ("wire", 1)), (compression_guard, -1, ("wire", -1))],
                 1: [(tension_guard, -1, ("wire", 0))],
                 -1: [(compression_guard, +1, ("wire", 0))]}[wire]
        if friction == 0:
            found.append((lambda y: abs(force - wire_force(y, wire)) - F_c, +1, ("break", None)))
        else:
            found.append((lambda y: y[1], -friction, ("stop", None)))
        if load == 0:
            found.append((lambda y: abs(wire_force(y, wire)) - F_cL, +1, ("load break", None)))
        elif load is not None:
            found.append((lambda y: y[3], -load, ("load stop", None)))
        return found

    def decide_friction(y, wire, force):
        net = force - wire_force(y, wire)
        return 0 if abs(net) <= F_c else int(np.sign(net))

    def decide_load(y, wire):
        if F_cL == 0.0:
            return None
        f_w = wire_force(y, wire)
        return 0 if abs(f_w) <= F_cL else int(np.sign(f_w))

    segments, modes, load_modes = [], set(), set()
    y, t, wire, friction = np.zeros(4), 0.0, 0, 0
    load = decide_load(y, wire)
    for i, level in enumerate(levels):
        force = float(np.clip(p.force_constant * level, -p.max_force, p.max_force))
        t_stop = edges[i + 1] if i + 1 < len(edges) else t_end
        if friction == 0:
            friction = decide_friction(y, wire, force)
        while t < t_stop:
            events = guards(friction, load, wire, force)
            functions = []
            for guard, direction, _ in events:
                function = (lambda g: lambda _t, yy: g(yy))(guard)
                function.terminal, function.direction = True, direction
                functions.append(function)

            def rhs(_t, yy, friction=friction, load=load, wire=wire, force=force):
                f_w = wire_force(yy, wire)
                a_m = 0.0 if friction == 0 else (force - k_a * yy[1] - f_w - F_c * friction) / M
                a_p = f_w / L if load is None else 0.0 if load == 0 else (f_w - F_cL * load) / L
                return [yy[1], a_m, yy[3], a_p]

            sol = solve_ivp(rhs, (t, t_stop), y, method="DOP853", rtol=1e-10, atol=1e-12,
                            events=functions, dense_output=True)
            fired = [k for k, times in enumerate(sol.t_events) if len(times)]
            segments.append((t, sol.t[-1], sol.sol))
            t, y = sol.t[-1], sol.y[:, -1].copy()
            if not fired:
                break
            kind, new_wire = events[fired[0]][2]
            if kind == "wire":
                wire = new_wire
                if friction == 0:
                    friction = decide_friction(y, wire, force)
                if load == 0:
                    load = decide_load(y, wire)
            elif kind == "break":
                friction = int(np.sign(force - wire_force(y, wire)))
            elif kind == "stop":
                y[1] = 0.0
                friction = decide_friction(y, wire, force)
            elif kind == "load break":
                load = int(np.sign(wire_force(y, wire)))
            else:
                y[3] = 0.0
                load = decide_load(y, wire)
            modes.add((friction, wire))
            load_modes.add(load)

    starts = np.array([s[0] for s in segments])

    def state_at(time):
        return segments[max(np.searchsorted(starts, time, side="right") - 1, 0)][2](time)
    return state_at, modes, load_modes


LEVELS = (0.6, -0.6, 0.6, -0.3, 0.6, -0.6)  # 0.1 s each; -0.3 (5.1 N) lets the motor stick


def square_wave_against_reference(params, delay):
    """The LEVELS square command on the plant and on the solve_ivp reference: (simulated states,
    reference states, (friction, wire) modes and load modes the reference entered)."""
    ticks_per_level, ticks = 500, 3000
    # the plant starts with command 0, held for `delay` into every tick that changes the command
    edges = [0.0] + [k * ticks_per_level * TICK + delay for k in range(len(LEVELS))]
    reference, modes, load_modes = reference_hybrid(params, edges, (0.0,) + LEVELS, ticks * TICK)
    plant = WirePlant(params, tick=TICK)
    simulated = []
    for k in range(ticks):
        simulated.append(plant.step(LEVELS[k // ticks_per_level], delay=delay).as_array())
    expected = np.array([reference((k + 1) * TICK) for k in range(ticks)])
    return np.array(simulated), expected, modes, load_modes


@pytest.mark.parametrize("delay", [0.0, 15e-6])
def test_hybrid_response_matches_solve_ivp(delay):
    simulated, expected, modes, load_modes = square_wave_against_reference(PARAMS, delay)
    assert {0, 1, -1} <= {friction for friction, _ in modes}  # stuck, slipping both ways
    assert {0, 1, -1} <= {wire for _, wire in modes}          # slack, tension, compression
    assert load_modes <= {None}                               # no load friction: always free
    span = np.ptp(expected, axis=0)
    assert np.all(np.abs(simulated - expected) <= 1e-6 * span)


@pytest.mark.parametrize("delay", [0.0, 15e-6])
def test_hybrid_response_with_load_friction_matches_solve_ivp(delay):
    params = PARAMS.replace(load_coulomb_friction=LOAD_FRICTION)
    simulated, expected, modes, load_modes = square_wave_against_reference(params, delay)
    assert {0, 1, -1} <= {friction for friction, _ in modes}  # motor stuck, slipping both ways
    assert {0, 1, -1} <= {wire for _, wire in modes}          # slack, tension, compression
    assert {0, 1, -1} <= load_modes                           # load stuck, slipping both ways
    span = np.ptp(expected, axis=0)
    assert np.all(np.abs(simulated - expected) <= 1e-6 * span)


def test_delay_holds_previous_command():
    # a stuck motor, wire slack: only the force applied after the delay moves it
    fast = PARAMS.replace(coulomb_friction=0.0, motor_damping=0.0)
    plant = WirePlant(fast, tick=TICK)
    plant.step(0.5, previous_command=0.0, delay=40e-6)  # inside the second RK4 sub-step
    acceleration = 0.5 * fast.force_constant / fast.motor_mass
    assert plant.state.motor_velocity == pytest.approx(acceleration * 160e-6, rel=1e-12)
    assert plant.state.motor_position == pytest.approx(0.5 * acceleration * 160e-6 ** 2, rel=1e-12)


# --- physics ---------------------------------------------------------------------------------

def test_static_friction_holds_below_coulomb_level():
    plant = WirePlant(PARAMS, tick=TICK)
    for _ in range(500):
        state = plant.step(5.9 / PARAMS.force_constant)
        assert state.motor_velocity == 0.0 and state.motor_position == 0.0 and state.motor_stuck
    assert plant.wire_force() == 0.0


def test_break_away_above_coulomb_level_accelerates_analytically():
    no_damping = PARAMS.replace(motor_damping=0.0)
    plant = WirePlant(no_damping, tick=TICK)
    for k in range(1, 51):
        state = plant.step(6.1 / PARAMS.force_constant)
        t = k * TICK
        assert not state.motor_stuck
        assert state.motor_velocity == pytest.approx((6.1 - 6.0) / PARAMS.motor_mass * t, rel=1e-9)
    assert plant.wire_force() == 0.0  # still inside the gap: the load did not move
    assert plant.state.load_position == 0.0

    plant = WirePlant(PARAMS, tick=TICK)   # with motor damping: v = F/k_a (1 - exp(-k_a t / M))
    for k in range(1, 51):
        state = plant.step(6.1 / PARAMS.force_constant)
    rate = PARAMS.motor_damping / PARAMS.motor_mass
    exact = 0.1 / PARAMS.motor_damping * (1 - math.exp(-rate * 50 * TICK))
    assert state.motor_velocity == pytest.approx(exact, rel=1e-9)


def test_sliding_motor_stops_and_stays_stuck():
    # slack wire: M dv/dt = -k_a v - F_c until v = 0, then stuck for good
    v0 = 0.01
    plant = WirePlant(PARAMS, tick=TICK, state=PlantState(motor_velocity=v0, motor_stuck=False))
    states = [plant.step(0.0) for _ in range(500)]
    M, k_a, F_c = PARAMS.motor_mass, PARAMS.motor_damping, PARAMS.coulomb_friction
    stop_time = M / k_a * math.log((v0 + F_c / k_a) / (F_c / k_a))
    stop_position = M / k_a * v0 - F_c / k_a * stop_time
    first_stuck = next(k for k, s in enumerate(states) if s.motor_stuck)
    assert first_stuck == math.ceil(stop_time / TICK) - 1
    assert all(s.motor_stuck and s.motor_velocity == 0.0 for s in states[first_stuck:])
    assert all(s.motor_position == pytest.approx(stop_position, rel=1e-9)
               for s in states[first_stuck:])


def test_no_chattering_at_rest_with_small_forces():
    rng = np.random.default_rng(1)
    plant = WirePlant(PARAMS, tick=TICK, state=PlantState(load_position=0.1e-3))
    for command in rng.uniform(-5.9, 5.9, 1000) / PARAMS.force_constant:
        state = plant.step(command, delay=rng.uniform(0, TICK))
        assert state.motor_velocity == 0.0 and state.motor_position == 0.0 and state.motor_stuck
    assert plant.state.load_position == 0.1e-3 and plant.state.load_velocity == 0.0


def test_load_coasts_inside_the_gap():
    plant = WirePlant(PARAMS, tick=TICK, state=PlantState(load_velocity=0.01))
    for _ in range(70):  # 14 ms < (b/2) / (0.01 m/s) = 15 ms
        state = plant.step(0.0)
        assert plant.wire_force() == 0.0
        assert state.load_velocity == 0.01 and state.motor_velocity == 0.0
    assert plant.state.load_position == pytest.approx(0.01 * 70 * TICK, rel=1e-12)
    for _ in range(10):
        plant.step(0.0)
    assert plant.state.load_velocity < 0.01   # the wire caught the load at delta = -b/2


def test_energy_never_increases_without_command():
    stretch = 2e-3  # wire force k_j (2 - 0.15) mm = 11 N breaks the motor free
    plant = WirePlant(PARAMS, tick=TICK, state=PlantState(motor_position=stretch))
    energies = [plant.energy()]
    stuck = []
    for _ in range(500):
        stuck.append(plant.step(0.0).motor_stuck)
        energies.append(plant.energy())
    energies = np.array(energies)
    assert energies[0] == pytest.approx(0.5 * PARAMS.wire_stiffness * (stretch - 0.15e-3) ** 2)
    assert np.all(np.diff(energies) <= 0.0)
    assert energies[-1] < 1e-3 * energies[0]
    assert not all(stuck) and any(stuck)


# --- load friction (pulley bearing) ------------------------------------------------------------

LOADED = PARAMS.replace(load_coulomb_friction=LOAD_FRICTION)


def taut_load_state(wire_force):
    """Motor at 0, load at rest behind it: the wire pulls the load forward with `wire_force`."""
    return PlantState(load_position=-(0.5 * PARAMS.backlash + wire_force / PARAMS.wire_stiffness))


def test_stuck_load_holds_below_load_friction():
    # 0.25 N < F_cL pulls the load; the motor is held by its own friction under random commands
    rng = np.random.default_rng(2)
    start = taut_load_state(0.25)
    plant = WirePlant(LOADED, tick=TICK, state=start)
    assert plant.state.load_stuck and plant.wire_force() == pytest.approx(0.25, rel=1e-12)
    for command in rng.uniform(-5.7, 5.7, 500) / PARAMS.force_constant:
        state = plant.step(command, delay=rng.uniform(0, TICK))
        assert state.load_position == start.load_position and state.load_velocity == 0.0
        assert state.load_stuck and state.motor_stuck and state.motor_position == 0.0


def test_load_breaks_away_above_load_friction_and_sticks_again():
    # 0.35 N > F_cL: the load slips forward against the wire spring, the motor stays stuck:
    # L e'' + d_j e' + k_j e = 0 about y_eq = -(b/2 + F_cL/k_j), from rest at
    # e0 = (F_cL - F_w0)/k_j.
    # v_p returns to 0 at pi/w_d, where |F_w| < F_cL: the load sticks there for good.
    start = taut_load_state(0.35)
    plant = WirePlant(LOADED, tick=TICK, state=start)
    assert not plant.state.load_stuck
    states = [plant.step(0.0) for _ in range(100)]
    L, k_j, d_j = PARAMS.load_mass, PARAMS.wire_stiffness, PARAMS.wire_damping
    omega, zeta = math.sqrt(k_j / L), d_j / (2 * math.sqrt(k_j * L))
    omega_d = omega * math.sqrt(1 - zeta ** 2)
    equilibrium = -(0.5 * PARAMS.backlash + LOAD_FRICTION / k_j)
    e0 = start.load_position - equilibrium
    stop_time = math.pi / omega_d
    stop_position = equilibrium - e0 * math.exp(-zeta * omega * stop_time)
    first_stuck = next(k for k, s in enumerate(states) if s.load_stuck)
    assert first_stuck == math.ceil(stop_time / TICK) - 1
    for k, state in enumerate(states[:first_stuck]):
        t, decay = (k + 1) * TICK, math.exp(-zeta * omega * (k + 1) * TICK)
        position = equilibrium + e0 * decay * (math.cos(omega_d * t)
                                               + zeta * omega / omega_d * math.sin(omega_d * t))
        velocity = -e0 * omega ** 2 / omega_d * decay * math.sin(omega_d * t)
        assert state.load_velocity > 0.0 and not state.load_stuck
        assert abs(state.load_position - position) <= 1e-8 * abs(e0)
        assert abs(state.load_velocity - velocity) <= 1e-8 * abs(e0) * omega
    assert abs(states[first_stuck].load_position - stop_position) <= 1e-8 * abs(e0)
    assert all(s.load_stuck and s.load_velocity == 0.0 and s.load_position ==
               states[first_stuck].load_position for s in states[first_stuck:])
    assert all(s.motor_stuck and s.motor_position == 0.0 for s in states)
    assert 0.0 < plant.wire_force() < LOAD_FRICTION


def test_load_sliding_in_the_gap_stops_at_the_analytic_point():
    # slack wire: L dv_p/dt = -F_cL, stop after v0 L / F_cL at v0^2 L / (2 F_cL), then stuck
    v0, L = 0.04, PARAMS.load_mass
    plant = WirePlant(LOADED, tick=TICK, state=PlantState(load_velocity=v0))
    states = [plant.step(0.0) for _ in range(100)]
    deceleration = LOAD_FRICTION / L
    stop_time, stop_position = v0 / deceleration, v0 ** 2 * L / (2 * LOAD_FRICTION)
    assert stop_position < 0.5 * PARAMS.backlash   # the load stops inside the gap
    first_stuck = next(k for k, s in enumerate(states) if s.load_stuck)
    assert first_stuck == math.ceil(stop_time / TICK) - 1
    for k, state in enumerate(states[:first_stuck]):
        t = (k + 1) * TICK
        assert state.load_velocity == pytest.approx(v0 - deceleration * t, rel=1e-12)
        assert state.load_position == pytest.approx(v0 * t - 0.5 * deceleration * t ** 2, rel=1e-12)
    assert all(s.load_stuck and s.load_velocity == 0.0 for s in states[first_stuck:])
    assert all(s.load_position == pytest.approx(stop_position, rel=1e-9) and
               s.load_position == states[first_stuck].load_position for s in states[first_stuck:])
    assert all(s.motor_stuck and s.motor_position == 0.0 for s in states)
    assert plant.wire_force() == 0.0


def test_load_friction_stops_the_floating_load():
    # zero command after a 2 mm stretch: energy never increases. Without load friction the load
    # still bounces in the gap after 1 s; with it, both masses are exactly at rest, wire slack.
    def run(params):
        plant = WirePlant(params, tick=TICK, state=PlantState(motor_position=2e-3))
        energies, states = [plant.energy()], []
        for _ in range(5000):
            states.append(plant.step(0.0))
            energies.append(plant.energy())
        return np.array(energies), states, plant

    floating_energies, floating, _ = run(PARAMS)
    assert np.all(np.diff(floating_energies) <= 0.0)
    assert floating[-1].load_velocity != 0.0 and not floating[-1].load_stuck

    energies, states, plant = run(LOADED)
    assert np.all(np.diff(energies) <= 0.0)
    assert any(not s.load_stuck for s in states) and any(not s.motor_stuck for s in states)
    rest = next(k for k, s in enumerate(states) if all(r.load_stuck and r.motor_stuck
                                                        for r in states[k:]))
    assert rest < 500
    assert all(np.array_equal(s.as_array(), states[rest].as_array()) for s in states[rest:])
    assert energies[-1] == 0.0 and plant.wire_force() == 0.0


def test_load_friction_state_flags_and_determinism():
    assert not WirePlant(PARAMS, tick=TICK).state.load_stuck   # no load friction: always free
    assert WirePlant(LOADED, tick=TICK).state.load_stuck

    def run():
        plant = WirePlant(LOADED, tick=TICK)
        return [plant.step(0.6 if k < 200 else -0.2, delay=7e-6).as_array() for k in range(400)]
    assert np.array_equal(run(), run())


def test_endless_mode_switching_raises(monkeypatch):
    """The event budget per sub-step is enforced: with none allowed, the first event raises."""
    monkeypatch.setattr(plant_module, "MAX_EVENTS_PER_SUBSTEP", 0)
    plant = WirePlant(PARAMS, tick=TICK)
    with pytest.raises(RuntimeError, match="Zeno"):
        for _ in range(100):   # the motor breaks away at once; the wire takes up its slack soon
            plant.step(0.6)
    assert 0 < plant.ticks < 100


def test_deterministic():
    def run():
        plant = WirePlant(PARAMS, tick=TICK)
        return [plant.step(0.6 if k < 200 else -0.2, delay=7e-6).as_array() for k in range(400)]
    assert np.array_equal(run(), run())


# --- bad values ------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, reason", [
    ("motor_mass", -1.0, "motor_mass: must be in [0.001, 100] (got -1.0)"),
    ("load_mass", 0.0, "load_mass: must be in [0.0001, 10] (got 0.0)"),
    ("wire_stiffness", 0.0, "wire_stiffness: must be in [1, 1e+07]"),
    ("wire_damping", float("nan"), "wire_damping: must be finite (got nan)"),
    ("coulomb_friction", -0.1, "coulomb_friction: must be in [0, 100] (got -0.1)"),
    ("coulomb_friction", 1e9, "coulomb_friction: must be in [0, 100] (got 1000000000.0)"),
    ("load_coulomb_friction", float("nan"), "load_coulomb_friction: must be finite"),
    ("backlash", float("inf"), "backlash: must be finite"),
])
def test_bad_parameters_raise(field, value, reason):
    with pytest.raises(ValueError) as error:
        PARAMS.replace(**{field: value})
    assert str(error.value).startswith(reason)


@pytest.mark.parametrize("field", sorted(RANGES))
def test_every_parameter_is_held_to_its_range(field):
    """Both ends of RANGES are accepted; a step beyond either end is refused, naming the field."""
    low, high = RANGES[field]
    assert getattr(PARAMS.replace(**{field: low}), field) == low
    assert getattr(PARAMS.replace(**{field: high}), field) == high
    for outside in (low - max(abs(low), 1e-3) * 0.01 - 1e-12, high * 1.01):
        with pytest.raises(ValueError, match=f"^{field}: must be in "):
            PARAMS.replace(**{field: outside})


@pytest.mark.parametrize("tick", [0.0, -200e-6, float("nan")])
def test_bad_tick_raises(tick):
    with pytest.raises(ValueError, match="^tick:"):
        WirePlant(PARAMS, tick=tick)


def test_bad_step_arguments_raise():
    plant = WirePlant(PARAMS, tick=TICK)
    with pytest.raises(ValueError, match="^delay:"):
        plant.step(0.1, delay=2 * TICK)
    with pytest.raises(ValueError, match="^command:"):
        plant.step(float("nan"))


def test_batch_of_plants_equals_each_plant_stepped_alone():
    """simulate_plants (compiled, over the cores) == WirePlant.step per plant, to the bit."""
    plants = [PARAMS, LOADED, PARAMS.replace(backlash=1e-3, coulomb_friction=9.0), LINEAR]
    commands = np.array([LEVELS[k // 250] for k in range(1500)])
    batch = plant_module.simulate_plants(plants, commands, delay=15e-6)
    for i, params in enumerate(plants):
        plant = WirePlant(params, tick=TICK)
        alone = np.array([plant.step(u, delay=15e-6).as_array() for u in commands])
        assert np.array_equal(batch[i], alone)
