"""Shared by the examples: the repository's paths and the C reference client, built once."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
RIG = REPO / "hil" / "rsm.toml"
C_SOURCE = REPO / "examples" / "c-client" / "amb_client.c"


def lift_off_scenario(path: Path, duration_s: float) -> Path:
    """A scenario that starts the rotor at rest on its touchdown bearings at 5 Hz: the
    controller must lift it off."""
    path.write_text(
        f'[scenario]\nname = "lift-off"\nduration_s = {duration_s}\n'
        "[speed]\nstart_hz = 5.0\n[initial]\nlevitated = false\n"
    )
    return path


@pytest.fixture(scope="session")
def c_client(tmp_path_factory) -> str:
    """The C client: ``$AMB_HIL_C_CLIENT``, else the one `cargo test` built (target/tmp)
    when newer than its source, else compiled here with ``cc -std=c99``."""
    given = os.environ.get("AMB_HIL_C_CLIENT")
    if given:
        return given
    built = REPO / "target" / "tmp" / "c-client" / "amb_client"
    if built.exists() and built.stat().st_mtime >= C_SOURCE.stat().st_mtime:
        return str(built)
    cc = os.environ.get("CC") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler to build examples/c-client")
    out = tmp_path_factory.mktemp("c-client") / "amb_client"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(out), str(C_SOURCE), "-lm"],
                   check=True)
    return str(out)
