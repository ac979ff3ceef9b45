"""Physics sanity of the plant (GUIDE section 3), with expected values from first principles."""

import math

from fw_offboard.config import Airframe, Environment
from sim_plant.dynamics import PlantInputs, PlantState, advance

AF, ENV = Airframe(), Environment()
M, G, RHO, S, MU = 3.0, 9.81, 1.22, 2.0, 0.02
AR = 3.0**2 / 2.0


def fly(state, inputs, seconds, dt=0.005):
    out, events = [state], []
    for _ in range(round(seconds / dt)):
        r = advance(out[-1], inputs, AF, ENV, dt)
        out.append(r.state)
        events.extend(r.events)
    return out, events


def test_at_rest_with_no_thrust_nothing_moves():
    states, events = fly(PlantState(), PlantInputs(0.0, 0.0), 10.0)
    assert states[-1] == PlantState() and not events


def test_thrust_below_static_friction_does_not_move():
    t = 0.9 * MU * M * G  # less than mu m g
    states, _ = fly(PlantState(), PlantInputs(t, 0.0), 5.0)
    assert states[-1].x_m == 0.0 and states[-1].u_mps == 0.0


def test_coast_down_decelerates_at_drag_plus_friction():
    v0 = 4.0
    s0 = PlantState(0.0, 0.0, v0, 0.0, 0.0, 0.0, True)
    dt = 1e-3
    r = advance(s0, PlantInputs(0.0, 0.0), AF, ENV, dt)
    decel = (v0 - r.state.u_mps) / dt
    cl = 0.23  # alpha = pitch = 0
    lift = 0.5 * RHO * S * v0**2 * cl
    drag = 0.5 * RHO * S * v0**2 * (0.043 + cl**2 / (math.pi * 0.9 * AR))
    expected = (drag + MU * (M * G - lift)) / M
    assert math.isclose(decel, expected, rel_tol=2e-3)


def test_friction_stops_the_roll_and_never_reverses_it():
    s0 = PlantState(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, True)
    states, events = fly(s0, PlantInputs(0.0, 0.0), 20.0)
    speeds = [s.u_mps for s in states]
    assert min(speeds) == 0.0 and speeds[-1] == 0.0
    xs = [s.x_m for s in states]
    assert all(b >= a for a, b in zip(xs, xs[1:], strict=False))
    assert [e.kind for e in events] == ["stopped"]


def _energy(s):
    ct, st = math.cos(s.pitch_rad), math.sin(s.pitch_rad)
    vx, vh = s.u_mps * ct + s.w_mps * st, s.u_mps * st - s.w_mps * ct
    return 0.5 * M * (vx * vx + vh * vh) + M * G * s.alt_m


def test_zero_thrust_glide_makes_no_energy():
    s = PlantState(0.0, 50.0, 6.0, 0.5, 0.0, 0.0, False)
    dt, energies = 0.005, []
    for _ in range(2000):
        tau = -3.3 * (s.pitch_rad + 0.05) - 2.0 * s.q_radps  # hold a glide pitch
        s = advance(s, PlantInputs(0.0, tau), AF, ENV, dt).state
        energies.append(_energy(s))
        if s.on_ground:
            break
    rises = [b - a for a, b in zip(energies, energies[1:], strict=False)]
    assert max(rises) <= 1e-9 * energies[0]
    assert energies[-1] < energies[0]


def test_touchdown_is_located_and_the_sink_rate_measured():
    s0 = PlantState(0.0, 0.05, 5.0, 0.0, -0.1, 0.0, False)
    s, t0 = s0, 0.0
    while True:  # the plant's own physics step
        r = advance(s, PlantInputs(0.0, 0.0), AF, ENV, 0.005)
        if r.events:
            break
        s, t0 = r.state, t0 + 0.005
    (event,) = [e for e in r.events if e.kind == "touchdown"]
    # the same descent in tiny steps: the last airborne state gives time and sink at contact
    s, t, dt = s0, 0.0, 1e-5
    while True:
        n = advance(s, PlantInputs(0.0, 0.0), AF, ENV, dt).state
        if n.on_ground:
            break
        s, t = n, t + dt
    sink = -(s.u_mps * math.sin(s.pitch_rad) - s.w_mps * math.cos(s.pitch_rad))
    assert abs(t0 + event.dt_s - t) < 2 * dt
    assert math.isclose(event.sink_mps, sink, rel_tol=1e-3)
    assert r.state.alt_m == 0.0 and r.state.on_ground


def test_nose_gear_holds_pitch_at_zero():
    s = PlantState(0.0, 0.0, 2.0, 0.0, 0.0, 0.0, True)
    states, _ = fly(s, PlantInputs(2.0, -5.0), 2.0)
    assert all(x.pitch_rad == 0.0 and x.q_radps == 0.0 for x in states)


def test_liftoff_when_lift_exceeds_weight():
    # at 0.12 rad and 6 m/s lift (~32 N) exceeds the weight (29.4 N)
    s = PlantState(0.0, 0.0, 5.0 * math.cos(0.12), 5.0 * math.sin(0.12), 0.12, 0.0, True)
    states, events = fly(s, PlantInputs(15.0, 0.0), 3.0)
    kinds = [e.kind for e in events]
    assert kinds[0] == "liftoff"
    assert states[-1].alt_m > 0.1 and not states[-1].on_ground


def test_no_chatter_while_rolling():
    s = PlantState(0.0, 0.0, 3.0, 0.0, 0.0, 0.0, True)
    _, events = fly(s, PlantInputs(8.0, 0.0), 2.0)
    assert not [e for e in events if e.kind in ("liftoff", "touchdown")]


def test_the_flow_angle_is_atan2_to_within_an_ulp_in_front_and_exactly_behind():
    import random

    from fw_offboard.airframe import flow_angle_of

    rng = random.Random(7)
    for _ in range(20_000):
        x = rng.choice((rng.uniform(1e-6, 1.0), rng.uniform(1.0, 60.0)))
        y = rng.uniform(-30.0, 30.0)
        want = math.atan2(y, x)
        assert abs(flow_angle_of(y, x) - want) <= 2.0 * math.ulp(want)
        # a flow from behind (or straight across): atan2 itself, every quadrant's sign kept
        assert flow_angle_of(y, -x) == math.atan2(y, -x)
    assert flow_angle_of(1.0, 0.0) == math.atan2(1.0, 0.0)
    assert flow_angle_of(-0.0, -1.0) == math.atan2(-0.0, -1.0)
