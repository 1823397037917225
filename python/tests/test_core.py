"""safed.core, the C++ audit path from Python: a shipped bundle loaded and evaluated (the
Jacobian against finite differences), and bad input raising safed.Error with the CLI's message.
The audit itself (certify, verify, plan check against the CLI, to the bit) is in
test_audit_own_robot.py."""

import os
import subprocess
import unittest

import numpy as np

import safed

try:
    from safed import core
except ImportError:
    core = None

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SAFED_BIN = os.environ.get("SAFED_BIN", os.path.join(REPO, "build", "src", "cli", "safed"))
if os.environ.get("SAFED_REQUIRE_ALL") == "1" and core is None:
    raise RuntimeError("SAFED_REQUIRE_ALL=1 needs the compiled module _safed_core on PYTHONPATH")


def cli_error(*args):
    """The message `safed ARGS` prints after 'safed: error: ' (exit 2)."""
    r = subprocess.run([SAFED_BIN] + list(args), capture_output=True, text=True)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    line = [l for l in r.stderr.splitlines() if l.startswith("safed: error: ")][0]
    return line[len("safed: error: "):]


@unittest.skipIf(core is None, "no _safed_core (build the C++ tree)")
class CoreBundle(unittest.TestCase):
    def setUp(self):
        self.b = core.Bundle(os.path.join(REPO, "models", "crazyflie"))

    def test_info_names_the_components(self):
        info = self.b.info
        self.assertEqual(info["system"]["name"], "crazyflie")
        self.assertEqual((info["nx"], info["nu"]), (6, 3))
        self.assertEqual(info["dynamics"], "thrust_vector")
        self.assertFalse(info["control_affine"])
        self.assertEqual(info["controller"], "flat_gain")
        self.assertEqual(len(info["model_sha256"]), 64)
        self.assertEqual(set(info["files"]), {"dynamics.safetensors", "gain.safetensors",
                                              "metric.safetensors", "w.safetensors"})

    def test_jacobian_matches_finite_differences(self):
        rng = np.random.default_rng(4)
        for _ in range(10):
            x = rng.uniform([-2, -2, 0.3, -1, -1, -1], [2, 2, 2, 1, 1, 1])
            u = rng.uniform([-0.35, -0.35, -3], [0.35, 0.35, 3])
            h = 1e-6
            fd = np.column_stack([(self.b.dynamics(x + h * e, u) - self.b.dynamics(x - h * e, u)) / (2 * h)
                                  for e in np.eye(6)])
            self.assertLess(np.max(np.abs(fd - self.b.dfdx(x))), 1e-7)
            self.assertEqual(self.b.w(x, u).shape, (6,))
            self.assertEqual(self.b.dual_metric(x).shape, (6, 6))

    def test_matches_the_thrust_vector_formula(self):
        tensors, _ = safed.safetensors.load_file(os.path.join(REPO, "models", "crazyflie", "dynamics.safetensors"))
        a_v, c = np.asarray(tensors["A_v"]), np.asarray(tensors["c"]).reshape(3)
        x, u = np.array([0.1, -0.2, 1.0, 0.3, -0.1, 0.05]), np.array([0.1, -0.05, 0.4])
        g = 9.81
        t = (g + u[2]) * np.array([np.cos(u[0]) * np.sin(u[1]), -np.sin(u[0]), np.cos(u[0]) * np.cos(u[1])])
        expected = np.concatenate([x[3:], t - [0, 0, g] + a_v @ x + c])
        np.testing.assert_allclose(self.b.dynamics(x, u), expected, rtol=0, atol=1e-12)

    def test_bad_input_is_safed_error_with_the_clis_message(self):
        missing = os.path.join(REPO, "models", "no_such_bundle")
        with self.assertRaises(safed.Error) as e:
            core.Bundle(missing)
        self.assertIsInstance(e.exception, ValueError)
        self.assertEqual(str(e.exception), cli_error("model", "inspect", missing))
        with self.assertRaises(safed.Error) as e:
            self.b.dynamics(np.zeros(5), np.zeros(3))
        self.assertIn("x has 5 entries, the model 6", str(e.exception))
        with self.assertRaises(safed.Error):
            core.check_plan("/nonexistent/plan.json", "m", "s")


if __name__ == "__main__":
    unittest.main()
