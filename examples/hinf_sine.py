"""The paper's H-infinity law on the ED7220C tracking a sinusoid (Fig. 5).

Run: python examples/hinf_sine.py [OUT_DIR]
"""

import sys
from pathlib import Path

from armlaws.lab.experiment import Experiment, run
from armlaws.viz.plots import save_response

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
result = run(Experiment(law="hinf", reference="sine", amplitude=1.0, frequency=0.1, duration=20.0))
for joint, m in result.metrics["joints"].items():
    print(f"{joint}: RMS error {m['rms_error_rad']:.3f} rad, max |tau| {m['max_abs_torque_Nm']:.2f} N m")
save_response(result.trajectory, out / "hinf_sine.png", "H-infinity sine")
