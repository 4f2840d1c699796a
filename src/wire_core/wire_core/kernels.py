"""Load (or, the first time after a change, compile) every numba kernel before a loop starts.

numba compiles a kernel at its first call and caches the machine code next to the module; a node
that first met a kernel mid-run would stall its loop for as long as that takes (seconds on a cold
cache), long enough for the bridge's watchdog to take the controller for dead. Each node calls
``load_kernels`` while it starts, before its peers can be waiting on it; ``make setup`` runs
``python -m wire_core.kernels`` to fill the cache once, for every process after it.
"""

import sys

import numpy as np

from . import node_ticks
from .controller import Controller
from .dsp import Dsp, DspConfig
from .laws import Measurement, build_law
from .plant import PlantParameters, WirePlant, simulate_plants
from .reference import Reference

_WARM_UP_LAW = {"law": "pd", "sample_period": 2e-4,
                "coefficients": {"kp": 1.0, "kd": 0.01, "derivative_time_constant": 1e-3}}


def _plant_kernels() -> None:
    plant = WirePlant(PlantParameters.identified())
    for command, delay in ((0.8, 1e-5), (0.8, 0.0), (-0.8, 1e-5)):
        plant.step(command, delay=delay)
    plant.wire_force()
    node_ticks.warm_up_plant(plant)


def _bridge_kernels() -> None:
    dsp = Dsp(DspConfig(), 2e-4)
    dsp.sample(0.0, 0.0)
    dsp.write(0.5)
    node_ticks.warm_up_bridge(dsp)


def _controller_kernels() -> None:
    law = build_law(_WARM_UP_LAW)
    law.update(Measurement(0.0, 0.0), 0.0)
    law.track(0.0)
    law.reset(Measurement(0.0, 0.0), 0.0, 0.0)
    controller = Controller(law, Reference())
    controller.sample(0.0, Measurement(0.0, 0.0))
    node_ticks.warm_up_controller(controller)


ROLE_KERNELS = {"plant": _plant_kernels, "bridge": _bridge_kernels, "controller": _controller_kernels}


def load_kernels(roles=tuple(ROLE_KERNELS)) -> None:
    """Run each kernel the nodes of ``roles`` call once on scratch objects, with the argument types
    of real runs: a composed graph loads them all, a node in its own process its own."""
    for role in roles:
        ROLE_KERNELS[role]()


def load_offline_kernels() -> None:
    """The compiled closed loop too (offline runs, sweeps, tuning), its float32 law (wire-sim dsp), and
    the batch of plants over the cores (simulate_plants)."""
    from . import closed_loop
    setup = closed_loop.LoopSetup.of(build_law(_WARM_UP_LAW), Reference())
    closed_loop.run(setup, PlantParameters.identified(), 2)
    closed_loop.run_many(setup, [PlantParameters.identified()], 2)
    closed_loop.run(closed_loop.LoopSetup.of(build_law(_WARM_UP_LAW), Reference(), precision="float"),
                    PlantParameters.identified(), 2)
    DspConfig().readings(np.zeros(2), np.zeros(2))     # Recording.from_trace's readings
    simulate_plants([PlantParameters.identified()], np.zeros(2))


if __name__ == "__main__":   # make setup: fill the cache once, so that no process compiles;
    # "graph" and "offline" in two processes at once (numba writes a cache file whole, by a rename)
    parts = sys.argv[1:] or ["graph", "offline"]
    if "graph" in parts:
        load_kernels()
    if "offline" in parts:
        load_offline_kernels()
