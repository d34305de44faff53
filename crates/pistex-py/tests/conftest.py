"""Shared fixtures: the repository's photos, the command-line tool, and the analysed textures."""

import os
import pathlib
import shutil

import numpy as np
import pytest

import pistex

ROOT = pathlib.Path(__file__).resolve().parents[3]
TESTDATA = ROOT / "testdata"
GRAVEL = TESTDATA / "gravel_skimage.png"
SAND = TESTDATA / "sand_etr.png"
ROCK = TESTDATA / "rock_nexuiz.png"

TEST_SEED = 0x5EED


def read_png(path):
    """The photo's stored values as a numpy array, decoded by Pillow (not by pistex)."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im)


@pytest.fixture(scope="session")
def gravel():
    # The Gaussian model (no structure layer): the tests edit it and export it as a shader.
    return pistex.analyze(GRAVEL, seed=TEST_SEED, structure="off")


@pytest.fixture(scope="session")
def cli():
    """The `pistex` binary: $PISTEX_CLI, else target/{debug,release}/pistex. Missing, the tests
    that need it skip, except with PISTEX_REQUIRE_TOOLS=1 (CI), where they fail."""
    candidates = [os.environ.get("PISTEX_CLI")]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    candidates += [str(target / p / "pistex") for p in ("debug", "release")]
    candidates.append(shutil.which("pistex"))
    for c in candidates:
        if c and pathlib.Path(c).is_file():
            return c
    if os.environ.get("PISTEX_REQUIRE_TOOLS") == "1":
        pytest.fail("the pistex binary is required (PISTEX_REQUIRE_TOOLS=1); set PISTEX_CLI")
    pytest.skip("no pistex binary; build it with `cargo build -p pistex-cli` or set PISTEX_CLI")
