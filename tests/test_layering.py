"""The floors of the design card: what each package may import."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize(
    "package,forbidden",
    [
        ("firmware_protocol", ["serial", "can", "zenoh", "mcap", "cv2", "drivers", "sim_backend", "robotd"]),
        ("drivers", ["zenoh", "robotd", "sim_backend"]),
        ("robotd.model", ["serial", "can", "zenoh", "mcap", "drivers", "sim_backend", "firmware_protocol"]),
    ],
)
def test_package_does_not_import_a_higher_floor(package, forbidden):
    code = (
        f"import sys, pkgutil, importlib, {package}\n"
        f"assert {package}.__name__\n"
        f"for m in pkgutil.walk_packages({package}.__path__, '{package}.'):\n"
        "    importlib.import_module(m.name)\n"
        "print(' '.join(sorted({n.split('.')[0] for n in sys.modules})))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert not set(forbidden) & set(out), f"{package} pulls in {sorted(set(forbidden) & set(out))}"
