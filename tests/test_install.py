"""The install is reproducible: ./dev and the image take the releases of constraints.txt."""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

from hsgnav.provenance import NUMERIC_PACKAGES

ROOT = Path(__file__).resolve().parent.parent
PIN = re.compile(r"^([A-Za-z0-9_.-]+)==(\S+)$")


def pins() -> dict[str, str]:
    out = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            match = PIN.match(line)
            assert match, f"constraints.txt: not NAME==VERSION: {line!r}"
            out[match[1]] = match[2]
    return out


MINILM_EXTRA = {"sentence-transformers", "transformers", "tokenizers"}


def test_the_installed_releases_are_the_pinned_ones():
    for name, version in pins().items():
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            assert name in MINILM_EXTRA, f"{name} is pinned but not installed"
            continue        # a .venv without the minilm extra (./dev test installs it)
        assert installed == version, name


def test_every_package_that_moves_the_numbers_is_pinned_somewhere():
    pyproject = (ROOT / "pyproject.toml").read_text()
    pinned_in_pyproject = set(re.findall(r'"([A-Za-z0-9_.-]+)==', pyproject))
    torch_on_the_dev_command_line = {"torch"}        # ./dev's TORCH_PIN
    free = set(NUMERIC_PACKAGES) - set(pins()) - pinned_in_pyproject \
        - torch_on_the_dev_command_line
    assert free == set(), free
    assert "-c constraints.txt" in (ROOT / "dev").read_text()
    assert "-c constraints.txt" in (ROOT / "Dockerfile").read_text()
