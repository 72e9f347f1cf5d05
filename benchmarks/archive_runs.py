"""Keep finished ``hsgnav eval`` runs in the repository, small enough to commit.

    python benchmarks/archive_runs.py RUN_DIR [RUN_DIR ...] --out benchmarks/results/SET
        [--commit HASH] [--this-environment]

An evaluation's output lives under ``runs/``, which git ignores and a fresh checkout does
not have, so a later session could not pair its runs with an earlier one's episode by
episode. This copies what the tables are made from, in the layout ``hsgnav eval`` writes,
so ``python -m hsgnav.eval_report OUT`` and ``benchmarks/eval_stats.py OUT/NAME`` work on
the copy as on the original:

- ``OUT/NAME/run.json`` as it is (``--commit`` fills in ``commit`` for a run made before
  ``run.json`` recorded it, and says so in ``commit_source``; ``--this-environment`` fills
  in ``environment`` likewise with this interpreter's, for a run made before run.json
  recorded it, from the same ``.venv`` on the same machine, and says so in
  ``environment_source``);
- ``OUT/NAME/episodes.jsonl`` without the per-step trajectories (about four fifths of the
  size; the pictures are drawn from them), each line with ``path`` in their place where
  the episode had one: the distinct 1 m cells walked and the share walked again
  (:func:`hsgnav.metrics.path_coverage`, for ``eval_stats.py``);
- for a run made before each episode's planner summary went into ``episodes.jsonl``
  (``planner``, session 16), ``OUT/logs/NAME/w0/planner.log``: the planner's one summary
  line per episode (decisions, the graph agents' choices, ``as greedy-semantic``) from
  every worker's log, in the order ``eval_stats.py`` reads them, so the last line of an
  episode still counts.

A run that has not finished (no ``episodes.jsonl``) is refused, and nothing is written
for any run of the call. With ``--partial``, a run stopped midway (a long set run in slices
across sessions) is archived with the episodes it finished: those of its
``episodes.partial.jsonl`` (a half-written last line dropped) and those of its
``episodes.jsonl`` the partial file lacks; where a partial file was read, its
``run.json`` says ``"archived_partial": true`` (a run stopped in its first invocation has
the ``"provisional"`` run.json ``hsgnav eval`` writes at a run's start, without counters).
Copied back as ``runs/.../NAME/episodes.jsonl``, ``hsgnav eval --resume`` at the same
commit keeps them.

Several directories of one name are parts of one run, split over checkouts to run side by
side (``--episode-id`` picking each part's episodes): they are merged into ``OUT/NAME``,
their episodes in the order given. Their ``run.json`` must agree on what decides an
episode (:data:`SAME_RUN`) and no episode may be in two parts; wall times and service
counters are summed, and ``merged_parts`` says how many there were. ``episode_commits`` is
counted from the archived lines' own commits (where every line names one).
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.metrics import path_coverage  # noqa: E402

SUMMARY_LINE = re.compile(r" services\.planner\.service: episode \S+: \d+ steps; decisions ")
DROPPED = ("trajectory_xy_m",)
SAME_RUN = ("agent", "commit", "detector", "max_steps", "settings", "environment")
SUMMED = ("wall_s", "episodes_wall_s", "episode_commits", "service_counters")


class ArchiveError(ValueError):
    """A run directory that cannot be archived (unfinished, or not a run)."""


def check_run_dir(run_dir: Path, partial: bool = False) -> None:
    if not (run_dir / "run.json").is_file():
        raise ArchiveError(f"{run_dir}: no run.json (not an hsgnav eval run directory)")
    if partial and any((run_dir / f).is_file()
                       for f in ("episodes.jsonl", "episodes.partial.jsonl")):
        return
    if not (run_dir / "episodes.jsonl").is_file():
        raise ArchiveError(f"{run_dir}: no episodes.jsonl (the run has not finished; "
                           "finish it with hsgnav eval --resume)")


def finished_lines(run_dir: Path) -> str:
    """A stopped run's finished episodes: those of its ``episodes.jsonl`` (an earlier
    invocation's) that its partial file lacks, then the partial file (which, resumed,
    starts with what it kept) without a half-written last line."""
    done = run_dir / "episodes.jsonl"
    earlier = done.read_text(encoding="utf-8").splitlines() if done.is_file() else []
    partial = run_dir / "episodes.partial.jsonl"
    lines = partial.read_text(encoding="utf-8").splitlines() if partial.is_file() else []
    if lines:
        try:
            json.loads(lines[-1])
        except json.JSONDecodeError:
            lines = lines[:-1]          # the line being written when the run stopped
    ids = {_episode_id(line) for line in lines}
    kept = [line for line in earlier if _episode_id(line) not in ids]
    return "".join(line + "\n" for line in [*kept, *lines])


def _episode_id(line: str) -> str | None:
    try:
        return json.loads(line)["episode"]["episode_id"]
    except (ValueError, KeyError, TypeError):
        return None


def archived_episodes(text: str) -> str:
    out = []
    for i, line in enumerate(text.splitlines()):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ArchiveError(f"episodes.jsonl line {i + 1}: not JSON ({exc})") from exc
        trajectory = (row.get("metrics") or {}).get("trajectory_xy_m")
        if trajectory:          # what the tables read of it, before it is dropped
            row["path"] = path_coverage(trajectory)
        for key in DROPPED:
            (row.get("metrics") or {}).pop(key, None)
        out.append(json.dumps(row, sort_keys=True) + "\n")
    return "".join(out)


def summary_lines(run_dir: Path) -> str:
    lines = []
    for log in sorted((run_dir.parent / "logs" / run_dir.name).glob("w*/planner.log")):
        lines += [line for line in log.read_text(encoding="utf-8", errors="replace")
                  .splitlines() if SUMMARY_LINE.search(line)]
    return "".join(line + "\n" for line in lines)


def _summed(a, b):
    """Two run.json values added: numbers, and dicts of them key by key."""
    if isinstance(a, dict) and isinstance(b, dict):
        return {k: _summed(a[k], b[k]) if k in a and k in b else a.get(k, b.get(k))
                for k in {**a, **b}}
    return a + b


def merged_meta(metas: list[dict], names: list[Path]) -> dict:
    """One run.json for a run's parts (:data:`SAME_RUN` must agree, :data:`SUMMED` add up)."""
    meta = dict(metas[0])
    for other, d in zip(metas[1:], names[1:], strict=True):
        for key in SAME_RUN:
            if other.get(key) != meta.get(key):
                raise ArchiveError(f"{d}: run.json's {key} {other.get(key)!r} is not "
                                   f"{names[0]}'s {meta.get(key)!r} (not parts of one run)")
        for key in SUMMED:
            if key in meta and key in other:
                meta[key] = _summed(meta[key], other[key])
    meta["merged_parts"] = len(metas)
    return meta


def run_meta(run_dir: Path) -> dict:
    try:
        meta = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ArchiveError(f"{run_dir}/run.json: not JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise ArchiveError(f"{run_dir}/run.json: not an object")
    return meta


def episodes_of(run_dir: Path, partial: bool) -> str:
    return archived_episodes(finished_lines(run_dir) if partial else
                             (run_dir / "episodes.jsonl").read_text(encoding="utf-8"))


def archive(run_dirs: list[Path], out: Path, commit: str | None = None,
            this_environment: bool = False, partial: bool = False) -> list[Path]:
    """Copy each run to ``out/<its directory name>`` (directories of one name merged);
    returns the new run directories."""
    for d in run_dirs:
        check_run_dir(d, partial)
    parts: dict[str, list[Path]] = {}
    for d in run_dirs:
        parts.setdefault(d.name, []).append(d)
    made = []
    for name, dirs in parts.items():
        metas = [run_meta(d) for d in dirs]
        meta = merged_meta(metas, dirs) if len(dirs) > 1 else metas[0]
        episodes, seen = "", {}
        for d in dirs:
            text = episodes_of(d, partial)
            for i, line in enumerate(text.splitlines()):
                try:
                    ep = json.loads(line)["episode"]["episode_id"]
                except (KeyError, TypeError) as exc:
                    raise ArchiveError(f"{d}: episodes line {i + 1} names no episode "
                                       f"(episode.episode_id)") from exc
                if ep in seen:
                    raise ArchiveError(f"{d}: episode {ep} is also in {seen[ep]}")
                seen[ep] = d
            episodes += text
        if commit and not meta.get("commit"):
            meta["commit"] = commit
            meta["commit_source"] = "given to archive_runs.py (run.json had none)"
        if this_environment and not meta.get("environment"):
            from hsgnav.provenance import environment

            meta["environment"] = environment()
            meta["environment_source"] = ("archive_runs.py's interpreter, said to be the "
                                          "run's (run.json had none)")
        commits = [json.loads(line).get("commit") for line in episodes.splitlines()]
        if commits and all(commits):     # the lines' own, not a stale invocation's count
            meta["episode_commits"] = dict(collections.Counter(commits))
        if partial and any((d / "episodes.partial.jsonl").is_file() for d in dirs):
            meta["archived_partial"] = True   # lines of a stopped invocation among them
            meta["episodes_archived"] = len(episodes.splitlines())
        made.append((name, meta, episodes, dirs))
    written = []
    for name, meta, episodes, dirs in made:       # nothing is written if any run failed
        target = out / name
        target.mkdir(parents=True, exist_ok=True)
        (target / "run.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n",
                                         encoding="utf-8")
        (target / "episodes.jsonl").write_text(episodes, encoding="utf-8")
        typed = all("planner" in json.loads(line) for line in episodes.splitlines())
        log = "" if typed else "".join(summary_lines(d) for d in dirs)
        if log:
            log_dir = out / "logs" / name / "w0"
            log_dir.mkdir(parents=True, exist_ok=True)
            (log_dir / "planner.log").write_text(log, encoding="utf-8")
        written.append(target)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--commit", help="the code's commit, for runs whose run.json has none")
    parser.add_argument("--this-environment", action="store_true",
                        help="record this interpreter's package versions for runs whose "
                        "run.json has none (only from the .venv and machine that made them)")
    parser.add_argument("--partial", action="store_true",
                        help="archive runs stopped midway with the episodes they finished")
    args = parser.parse_args(argv)
    try:
        made = archive(args.run_dirs, args.out, args.commit, args.this_environment,
                       args.partial)
    except ArchiveError as exc:
        print(f"archive_runs: {exc}", file=sys.stderr)
        return 2
    for d in made:
        size = sum(f.stat().st_size for f in d.iterdir())
        print(f"{d}: {size / 1000:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
