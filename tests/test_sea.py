"""Current, waves and the sea disturbance from Python: TOML, seeds, drift with the current."""

from __future__ import annotations

import numpy as np
import pytest

import usvdyn


def sea(seed: int = 0) -> usvdyn.SeaDisturbance:
    return usvdyn.SeaDisturbance(
        current=usvdyn.Current(velocity=(0.1, -0.05)),
        waves=usvdyn.Waves(seed=seed),
        random=usvdyn.GaussMarkovDisturbance(seed=seed),
        wind=usvdyn.Wind(seed=seed),
    )


def test_sea_round_trips_through_toml() -> None:
    for d in (sea(), usvdyn.SeaDisturbance(), usvdyn.SeaDisturbance(waves=usvdyn.Waves(spectrum="pierson_moskowitz"))):
        s = usvdyn.Scenario.paper(disturbance=d)
        assert usvdyn.Scenario.from_toml_str(s.to_toml()) == s


def test_sea_runs_are_reproducible_and_seeded() -> None:
    a = usvdyn.simulate(usvdyn.Scenario.paper(duration=3.0, disturbance=sea(1)))
    b = usvdyn.simulate(usvdyn.Scenario.paper(duration=3.0, disturbance=sea(1)))
    c = usvdyn.simulate(usvdyn.Scenario.paper(duration=3.0, disturbance=sea(2)))
    assert np.array_equal(a.eta, b.eta)
    assert not np.array_equal(a.eta, c.eta)


def test_the_blf_law_still_tracks_in_a_moderate_sea() -> None:
    run = usvdyn.simulate(usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004(), disturbance=sea()))
    assert [e.signal for e in run.violations] == ["z1[2]"]
    assert run.metrics().rms_z1_second_half[1] < 0.05


def test_zero_thrust_vessel_drifts_with_the_current() -> None:
    # |tau| <= 1e-9 on every axis: effectively no thrust.
    s = usvdyn.Scenario(
        vessel=usvdyn.Vessel.skjetne2004(),
        saturation=usvdyn.Saturation((1e-9, 1e-9, 1e-9)),
        controller=usvdyn.PidController(),
        initial=usvdyn.Initial((0.0, 0.0, 0.3), (0.0, 0.0, 0.0)),
        disturbance=usvdyn.SeaDisturbance(current=usvdyn.Current(velocity=(0.2, 0.1))),
        duration=300.0,
        record_every=1000,
    )
    run = usvdyn.simulate(s)
    psi = run.eta[-1, 2]
    c, sn = np.cos(psi), np.sin(psi)
    earth_u = c * run.nu[-1, 0] - sn * run.nu[-1, 1]
    earth_v = sn * run.nu[-1, 0] + c * run.nu[-1, 1]
    assert earth_u == pytest.approx(0.2, abs=2e-3)
    assert earth_v == pytest.approx(0.1, abs=2e-3)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: usvdyn.Scenario.paper(disturbance=usvdyn.SeaDisturbance(waves=usvdyn.Waves(tp=0.0))), "waves.tp"),
        (lambda: usvdyn.Waves(components=0), "components"),
        (lambda: usvdyn.Scenario.paper(disturbance=usvdyn.SeaDisturbance(wind=usvdyn.Wind(rho_a=0.0))), "wind.rho_a"),
        (lambda: usvdyn.Current(velocity=(float("nan"), 0.0)), "disturbance.current.velocity[0]"),
        (lambda: usvdyn.SeaDisturbance(waves=usvdyn.Current()), "disturbance.waves"),  # type: ignore[arg-type]
    ],
)
def test_bad_sea_parameters_name_the_field(make: object, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        make()  # type: ignore[operator]


def test_wind_alone_pushes_a_drifting_vessel_downwind() -> None:
    # No thrust (|tau| <= 1e-9), steady wind towards +y: the vessel drifts towards +y.
    s = usvdyn.Scenario(
        vessel=usvdyn.Vessel.skjetne2004(),
        saturation=usvdyn.Saturation((1e-9, 1e-9, 1e-9)),
        controller=usvdyn.PidController(),
        initial=usvdyn.Initial((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        disturbance=usvdyn.SeaDisturbance(wind=usvdyn.Wind(mean=5.0, direction=np.pi / 2, gust_sigma=0.0)),
        duration=20.0,
        record_every=100,
    )
    run = usvdyn.simulate(s)
    assert run.eta[-1, 1] > 0.05 and abs(run.eta[-1, 0]) < run.eta[-1, 1]
