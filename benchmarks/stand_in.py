"""Whether an archived run may stand in for a run at another commit: none of its code changed.

    python benchmarks/stand_in.py RUN_DIR [RUN_DIR ...] [--against REV]

A run may be reused in a table of a later commit only if none of the code it ran has
changed since (DEVELOPERS.md; issue 23, point 5: "show it: the per-episode commit and an
empty diff of its files"). For each run this prints its agent, the commits its episodes
ran at (``run.json``'s ``episode_commits``) and the files of its code that differ between
each of them and ``REV`` (default: the working tree), and exits 1 if any run has such a file
or a commit that cannot be checked (``+dirty``: its tree is not known).

The code of a run (:func:`code_files`), at the granularity of files:

- the planner modules its agent's factory imports (``services/planner/registry.py``),
  followed through their imports (:func:`import_closure`), and the planner's shell
  (:data:`PLANNER_SHELL`), but not the other agents' modules;
- every file of each other service the agent runs (``AgentSpec.services``: sim, mapper,
  vlm_gateway, hsg), data files included;
- every file of ``hsgnav/`` (the runner, the contracts, the scenes, the runtime).

This is conservative where a file holds more than one agent's code (``hsgnav/``, a shared
planner module): any change there counts, whether or not it changes what the run did.
The package versions are not checked here; ``run.json``'s ``environment`` has them.
"""

from __future__ import annotations

import argparse
import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

PLANNER_SHELL = ("services/planner/__init__.py", "services/planner/__main__.py",
                 "services/planner/service.py", "services/planner/config.py",
                 "services/planner/registry.py", "services/planner/agent.py",
                 "services/planner/map_state.py")
PACKAGES = ("services", "hsgnav")


def _module_file(module: str) -> str | None:
    """The repository file of ``module`` (a package's ``__init__.py``), or None."""
    path = ROOT / Path(*module.split("."))
    for candidate in (path.with_suffix(".py"), path / "__init__.py"):
        if candidate.is_file():
            return candidate.relative_to(ROOT).as_posix()
    return None


def _imports(tree: ast.AST, package: str) -> set[str]:
    """The repository modules an AST imports (at any depth, relative imports resolved)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            out.add(base)
            out.update(f"{base}.{alias.name}" for alias in node.names)
    return {m for m in out if m.split(".")[0] in PACKAGES and _module_file(m)}


def import_closure(modules: set[str], stop: set[str] = frozenset()) -> set[str]:
    """The files of ``modules`` and of every repository module they import, transitively
    (imports inside functions included); modules in ``stop`` are neither listed nor
    followed."""
    seen: set[str] = set()
    todo = [m for m in modules if m not in stop]
    files = set()
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        seen.add(module)
        path = _module_file(module)
        if path is None:
            continue
        files.add(path)
        package = module if path.endswith("__init__.py") else module.rpartition(".")[0]
        tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
        todo += [m for m in _imports(tree, package) if m not in seen and m not in stop]
    return files


def factory_imports(agent: str) -> set[str]:
    """The modules the registry's factory of ``agent`` imports."""
    from services.planner.registry import agent_spec

    name = agent_spec(agent).make.__name__
    tree = ast.parse((ROOT / "services/planner/registry.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return _imports(node, "services.planner")
    raise ValueError(f"{agent}: no factory {name} in services/planner/registry.py")


def code_files(agent: str) -> list[str]:
    """The repository files a run of ``agent`` is made of (module docstring)."""
    from services.planner.registry import agent_spec

    shell = {p[:-3].replace("/", ".").removesuffix(".__init__") for p in PLANNER_SHELL}
    files = set(PLANNER_SHELL) | import_closure(factory_imports(agent), stop=shell)
    files = {f for f in files if not f.startswith("hsgnav/")}
    for service in agent_spec(agent).services:
        if service != "planner":
            files |= _files_under(f"services/{service}")
    files |= _files_under("hsgnav")
    return sorted(files)


def _files_under(folder: str) -> set[str]:
    """Every file under ``folder`` but the bytecode caches."""
    return {p.relative_to(ROOT).as_posix() for p in (ROOT / folder).rglob("*")
            if p.is_file() and "__pycache__" not in p.parts}


def changed(commit: str, files: list[str], against: str | None = None,
            root: Path = ROOT) -> list[str]:
    """The ``files`` that differ between ``commit`` and ``against`` (None: the working
    tree) in the git repository at ``root``, by ``git diff --name-only``."""
    revs = [commit] if against is None else [commit, against]
    out = subprocess.run(["git", "diff", "--name-only", *revs, "--", *files], cwd=root,
                         check=True, capture_output=True, text=True).stdout
    return out.split()


def check(run_dir: Path, against: str | None) -> tuple[bool, list[str]]:
    """(may it stand in, the lines saying why) for one archived run."""
    info = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    agent = info["agent"]
    commits = info.get("episode_commits") or {info.get("commit", "?"): None}
    files = code_files(agent)
    lines = [f"{run_dir}: agent {agent}, {len(files)} files of code, episodes at "
             + ", ".join(f"{c} ({n})" if n else c for c, n in commits.items())]
    ok = True
    for commit in commits:
        if commit.endswith("+dirty") or commit == "?":
            ok = False
            lines.append(f"  {commit}: its tree is not known; it cannot stand in")
            continue
        diff = changed(commit, files, against)
        ok &= not diff
        where = against or "the working tree"
        lines.append(f"  {commit} .. {where}: " + (", ".join(diff) + " changed" if diff
                                                 else "none of its files changed"))
    return ok, lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR")
    parser.add_argument("--against", help="a commit (default: the working tree)")
    args = parser.parse_args(argv)
    all_ok = True
    for run_dir in args.runs:
        if not (run_dir / "run.json").is_file():
            print(f"{run_dir}: no run.json", file=sys.stderr)
            return 2
        ok, lines = check(run_dir, args.against)
        all_ok &= ok
        print("\n".join(lines))
        print(f"  -> {'may stand in' if ok else 'must be rerun'}")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
