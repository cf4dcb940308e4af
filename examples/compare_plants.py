"""Run a scenario on both plants, print their largest difference and save the xy figure.

.venv/bin/python examples/compare_plants.py report-sim1 out/compare.png
"""

import sys

import quadfield
from quadfield.analysis import deviation
from quadfield.viz.figures import save

name = sys.argv[1] if len(sys.argv) > 1 else "report-sim1"
figure = sys.argv[2] if len(sys.argv) > 2 else "out/compare.png"

scenario = quadfield.load_scenario(name)
model = quadfield.simulate(scenario, plant="model")
chain = quadfield.simulate(scenario, plant="chain")
print(
    f"{name}: model vs chain, largest position difference {deviation(model, chain)['position_m']:.2e} m"
)
print({k: model.metrics[k] for k in ("status", "final_position_error_m", "min_clearance_m")})
save(quadfield.plot_xy([model, chain]), figure)
print(f"wrote {figure}")
