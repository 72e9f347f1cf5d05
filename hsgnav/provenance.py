"""Where an evaluation's numbers came from: the commit of the code that ran
(:func:`code_version`) and the versions of the packages and the CPU that can move them
(:func:`environment`). ``run.json`` records both, and :mod:`hsgnav.eval_report` says when
two runs' differ."""

from __future__ import annotations

import contextlib
import importlib.metadata
import platform
import subprocess
from pathlib import Path


def code_version() -> str | None:
    """The commit of the code that runs, ``+dirty`` when the checkout has uncommitted
    changes to tracked files; None outside a git checkout. ``run.json`` records it, so a
    table can say which code made it."""
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=True)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


# The installed packages whose versions can move an evaluation's numbers: geometry (FMM,
# scipy), clustering (scikit-learn), rendering (pybullet), image coding (OpenCV), the tour
# (elkai), the wire (msgspec, Zenoh) and the MiniLM prior. pyproject.toml bounds most of
# them from below only; ./dev pins them through constraints.txt (tests/test_install.py).
NUMERIC_PACKAGES = ("numpy", "scipy", "scikit-fmm", "scikit-learn", "networkx", "elkai",
                    "pybullet", "opencv-python-headless", "msgspec", "eclipse-zenoh",
                    "sentence-transformers", "transformers", "torch")


def environment() -> dict[str, str]:
    """Python's version and the version of each installed :data:`NUMERIC_PACKAGES`;
    ``run.json`` records it beside the commit, since the same commit on another release of
    a dependency need not give the same episodes."""
    versions = {"python": platform.python_version()}
    for name in NUMERIC_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    versions.update(_machine())
    return versions


def _machine() -> dict[str, str]:
    """The CPU model and the BLAS kernels numpy, scipy and OpenCV picked for it: OpenBLAS
    chooses its kernels per CPU at run time, so one wheel can round differently on two
    machines. OpenCV's wheel bundles its own OpenBLAS (the mapper's and the sim's), so it
    is loaded here too: what is listed must not depend on what the caller had imported."""
    out = {}
    with contextlib.suppress(OSError), open("/proc/cpuinfo", encoding="utf-8") as f:
        model = next((line.split(":", 1)[1].strip() for line in f
                      if line.startswith("model name")), "")
        if model:
            out["cpu"] = model
    try:
        import numpy  # noqa: F401 - loads the BLAS libraries threadpoolctl lists
        import scipy.linalg  # noqa: F401
        import threadpoolctl  # a scikit-learn dependency
        with contextlib.suppress(ImportError):
            import cv2  # noqa: F401

        libs = threadpoolctl.threadpool_info()
    except Exception:  # noqa: BLE001 - optional diagnostics only
        return out
    blas = sorted({f"{lib.get('internal_api')} {lib.get('version')} "
                   f"{lib.get('architecture', '')}".strip()
                   for lib in libs if lib.get("user_api") == "blas"})
    if blas:
        out["blas"] = "; ".join(blas)
    return out
