"""Shared fixtures: the CLI binary the documents are compared with, and the preset arm."""

import json
import os
import pathlib
import subprocess

import pytest

import kinfault

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Runs the `kinfault` binary (KINFAULT_BIN, else target/release/kinfault, which
    scripts/test builds) with `--json` and returns the parsed document."""
    binary = pathlib.Path(os.environ.get("KINFAULT_BIN", ROOT / "target" / "release" / "kinfault"))
    if not binary.exists():
        pytest.fail(f"{binary} is missing: build it with `cargo build --release` (scripts/test does) or set KINFAULT_BIN")

    def run(*args):
        done = subprocess.run([str(binary), *map(str, args), "--json", "--quiet"], capture_output=True, text=True, cwd=ROOT)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    return run


@pytest.fixture(scope="session")
def arm():
    return kinfault.Model.preset("ssrms-5m")


def without_timings(doc):
    """`doc` without its wall times, the fields named `…seconds` (the only fields two runs of one
    analysis may differ in)."""
    if isinstance(doc, dict):
        return {k: without_timings(v) for k, v in doc.items() if not k.endswith("seconds")}
    if isinstance(doc, list):
        return [without_timings(v) for v in doc]
    return doc
