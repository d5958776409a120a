"""Fixtures of the Python package's tests: the shared measured files and the gonio CLI."""

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHARED = pathlib.Path(os.environ.get("GONIO_SHARED_DATA", ROOT.parent / "shared" / "data"))


def _need(path):
    """`path`, or a visible skip (a failure under GONIO_REQUIRE_SHARED_DATA=1)."""
    if path.exists():
        return path
    if os.environ.get("GONIO_REQUIRE_SHARED_DATA") == "1":
        pytest.fail(f"{path} is missing and GONIO_REQUIRE_SHARED_DATA=1")
    pytest.skip(f"{path} is missing (shared/ beside the checkout)")


@pytest.fixture
def shared():
    return _need(SHARED)


@pytest.fixture
def rgl(shared):
    return _need(shared / "rgl" / "paper_white_rgb.bsdf")


@pytest.fixture
def zemax(shared):
    return _need(shared / "zemax" / "brown-vinyl-is-sa.bsdf")


@pytest.fixture(scope="session")
def cli():
    """Run the gonio CLI ($GONIO_BIN, else target/{release,debug}/gonio, else cargo run)."""
    exe = os.environ.get("GONIO_BIN")
    if not exe:
        for p in (ROOT / "target" / "release" / "gonio", ROOT / "target" / "debug" / "gonio"):
            if p.exists():
                exe = str(p)
                break
    base = [exe] if exe else [shutil.which("cargo") or "cargo", "run", "-q", "--release", "--"]

    def run(*args, **kw):
        r = subprocess.run(base + [str(a) for a in args], cwd=ROOT, capture_output=True, text=True, **kw)
        assert r.returncode == 0, r.stderr
        return r

    return run
