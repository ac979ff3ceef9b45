"""The one plant host: sub-stepping, hold, records, and the tail as a contact."""

import pytest

from fw_offboard.config import Airframe, Config, ConfigError, Environment, load_config
from sim_plant.dynamics import PlantInputs, PlantState
from sim_plant.plant import Plant

AF, ENV = Airframe(), Environment()
TAIL = AF.tail_strike_pitch_rad


def _drive(plant: Plant, inputs: PlantInputs, seconds: float) -> float:
    """Step ``seconds`` of sim time; return the largest pitch seen."""
    top = plant.state.pitch_rad
    for _ in range(round(seconds / plant.dt_s)):
        plant.step(inputs)
        top = max(top, plant.state.pitch_rad)
    return top


def _tail_strikes(plant: Plant) -> list:
    return [c for c in plant.drain_contacts() if c.kind == "tail_strike"]


@pytest.mark.parametrize("dt", [0.001, 0.005, 0.02])
def test_full_nose_up_tau_on_the_runway_stops_at_the_tail(dt):
    plant = Plant(AF, ENV, dt, PlantState(u_mps=1.0))
    top = _drive(plant, PlantInputs(2.0, 20.0), 10.0)  # slow roll, full nose-up tau
    assert plant.state.on_ground
    assert top <= TAIL
    assert plant.state.pitch_rad == TAIL and plant.state.q_radps == 0.0
    strikes = _tail_strikes(plant)
    assert len(strikes) == 1 and strikes[0].pitch_rad == TAIL
    assert any("tail strike" in e.text for e in plant.drain_events())


def test_each_new_contact_with_the_tail_is_one_event():
    plant = Plant(AF, ENV, 0.005, PlantState(u_mps=1.0))
    for _ in range(3):
        _drive(plant, PlantInputs(2.0, 20.0), 2.0)  # on to the tail and held there
        _drive(plant, PlantInputs(2.0, -20.0), 1.0)  # nose down, off the tail
        assert plant.state.pitch_rad < TAIL
    assert len(_tail_strikes(plant)) == 3


def test_elevator_full_up_on_the_runway_stops_at_the_tail():
    af = Airframe()
    plant = Plant(af, ENV, 0.004, PlantState(u_mps=4.0))
    top = _drive(plant, PlantInputs(3.0, elevator_rad=-af.elevator_limit_rad), 5.0)
    assert top <= TAIL


def test_a_held_plant_does_not_move_but_its_clock_runs():
    s0 = PlantState(alt_m=50.0, u_mps=5.16, on_ground=False)
    plant = Plant(AF, ENV, 0.005, s0, held=True)
    _drive(plant, PlantInputs(15.0, 5.0), 1.0)
    assert plant.state == s0 and plant.time_us == 1_000_000 and plant.thrust_n == 0.0
    plant.release()
    plant.step(PlantInputs(15.0, 0.0))
    assert plant.state != s0 and plant.thrust_n == 15.0


def test_run_takes_whole_physics_steps_and_records_the_period_start():
    plant = Plant(AF, ENV, 0.005, PlantState())
    rec = plant.record(PlantInputs(20.0, 0.0))
    assert rec.timestamp == 0 and rec.thrust_n == AF.thrust_max_n  # the applied, limited thrust
    plant.run(PlantInputs(10.0, 0.0), 4)
    assert plant.time_us == 20_000 and plant.state.x_m > 0.0


def test_a_physics_step_that_does_not_divide_the_control_period_is_a_config_error():
    with pytest.raises(ConfigError, match="sim.physics_dt_s: must divide sim.control_dt_s"):
        load_config(sets=["sim.physics_dt_s=0.015"])
    assert Config().sim.substeps == 1
    assert load_config(sets=["sim.physics_dt_s=0.005"]).sim.substeps == 4
