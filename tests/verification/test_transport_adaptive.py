"""The step controller driving the transport solver: CFL-limited growth from a tiny first step, output times
hit exactly, and the breakthrough at those times against the Laplace-domain solution."""
import numpy as np

from macro import analytic
from macro.timestep import AdaptiveTimeStepper, StepControl
from macro.transport_setup import column_transport

L, V, D, KF, KT = 1.0, 1.0, 0.01, 1.0, 2.0


def test_adaptive_run_hits_outputs_and_matches_reference():
    outputs = [0.5, 1.0, 1.5, 2.0, 2.5]
    _, tr = column_transport(200, L, V, D, "p1_galerkin", k_f=KF, k_t=KT)
    stepper = AdaptiveTimeStepper(StepControl(dt_initial=1e-4, cfl_max=1.0, growth=1.3), 0.0, 3.0, outputs)
    seen, values, dts = [], [], []
    while not stepper.done:
        dt = stepper.propose(cfl_rate=tr.cfl_rate())
        tr.step(dt)
        dts.append(dt)
        if stepper.accept(dt):
            seen.append(stepper.t)
            values.append(tr.outlet_concentration())
    assert seen == outputs + [3.0] and tr.t == stepper.t  # exact hits, the solver's clock agrees
    assert max(dts) <= 1.0 / tr.cfl_rate() * (1 + 1e-12)  # CFL 1: dt <= h / |v_p| = 0.005 s
    assert len(dts) < 3.0 / 0.005 + 60  # growth reaches the CFL limit quickly (~40 steps of ramp)
    ref, _ = analytic.mim_column(L, seen, L, V, D, KF, KT)
    # second-order scheme at h = 0.005, Courant 1: 1.6e-4 max error seen in the fixed-step benchmark
    assert np.max(np.abs(np.array(values) - ref)) < 1e-3
    assert abs(tr.balance_error(0.0)) <= 1e-12 * tr.cumulative_inflow
