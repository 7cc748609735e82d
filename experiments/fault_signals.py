"""SIGINT and SIGTERM at many moments of ``swarm-clean train``, then the printed advice followed: the same run?

    python experiments/fault_signals.py                  # 10 moments for each of the three runs
    python experiments/fault_signals.py --moments 4 --runs one

Three small runs, 2 robots, ``update: episode`` with a long update (many epochs on few samples,
so the update is most of an episode's time), no checkpoint due before the end (a stop keeps the
finished episodes by itself): ``one`` (1 physics arena), ``workers`` (``n_envs: 2``: two worker
processes) and ``tiles`` (``backend: tiles``, 8 arenas in one batch). For each, a run never
stopped gives the reference (its metrics.csv and final weights) and the times its episodes ended.
Then, at each of ``--moments`` moments, a fresh ``swarm-clean train`` (the console script, as a
user starts it) gets SIGINT or SIGTERM (in turn): the first two thirds of the moments spread over
the first 10 seconds of the process (imports, the run's set-up, the first episodes; on a machine
where the whole reference run takes less than 13.3 s, its first three quarters, so that every
such stop lands while the run still runs), the rest over
the update of the second round (from when the first round's metrics rows appear, past the
round's simulation, to the end of its update as the reference timed it; ``in_second_round`` says
where it landed). The message (``interrupted ...``) must be the last line printed (``printed_after``
holds what came after it otherwise), true (episodes 1-N saved: the newest checkpoint is N and N is
the number of finished episodes; nothing saved: no run folder) and must print a command; that
command is run as printed, and the run it finishes is compared with the reference. The figures go
to ``results/fault_signals.json``.
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # experiments/: fault_kills' comparisons of two runs
from fault_kills import comparable_rows, final_weights  # noqa: E402
SCRIPT = Path(sys.executable).with_name("swarm-clean")  # the console script of this environment
FIRST_SECONDS = 10.0
# n_envs, rounds, the rest of the config: every update is one minibatch size x 300 epochs (~1 s a robot)
RUNS = {
    "one": (1, 3, ["ppo: {n_epochs: 300, batch_size: 40}"]),
    "workers": (2, 2, ["ppo: {n_epochs: 300, batch_size: 80}"]),
    "tiles": (8, 2, ["backend: tiles", "ppo: {n_epochs: 300, batch_size: 320}"]),
}
ADVICE = re.compile(r"(?:continue with|start it with|start it again with|run it again with) "
                    r"(swarm-clean train .*?)(?: \(it begins.*)?$")


def _config(name: str, folder: Path) -> Path:
    path = folder / f"{name}.yaml"
    n_envs, rounds, rest = RUNS[name]
    path.write_text("\n".join([f"name: fault_signals_{name}", "robots: 2", "steps: 40", "update: episode",
                               "checkpoint_every: 1000", "seed: 4", f"n_envs: {n_envs}",
                               f"episodes: {n_envs * rounds}", *rest, ""]))
    return path


def _as_from_a_terminal() -> None:
    """In the child before it starts: SIGINT acts as it does for a command typed in a terminal. A
    process started in the background of a non-interactive shell (``cmd &``, as a CI job may run the
    tests) inherits SIGINT ignored, and Python keeps an inherited ignore."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen([str(SCRIPT), *command[1:]], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_as_from_a_terminal)


def _rows(path: Path) -> int:
    """Finished episodes in a metrics.csv being written (whole lines past the header, one per robot)."""
    try:
        return max(len(path.read_text().splitlines()) - 1, 0) // 2
    except OSError:
        return 0


def _reference(command: list[str], out: Path) -> dict:
    """Runs ``command`` to the end, noting when each round's metrics rows appeared (s from the start)."""
    started = time.perf_counter()
    child = _start(command)
    ends = {}
    while child.poll() is None:
        done = _rows(out / "metrics.csv")
        if done and done not in ends:
            ends[done] = time.perf_counter() - started
        time.sleep(0.01)
    if child.returncode != 0:
        raise SystemExit(f"the uninterrupted run failed: {child.stderr.read()}")
    summary = json.loads((out / "summary.json").read_text())
    return {"length_s": time.perf_counter() - started, "round_ends_s": ends, "time_s": summary["time_s"]}


def _check_message(line: str, out: Path) -> str | None:
    """Why the last line printed is not true of ``out``, or None."""
    saved = re.match(r"interrupted: episodes 1-(\d+) are saved in ", line)
    checkpoints = sorted((out / "checkpoints").glob("episode_*")) if (out / "checkpoints").is_dir() else []
    if saved:
        newest = int(checkpoints[-1].name[8:]) if checkpoints else None
        if newest != int(saved.group(1)) or _rows(out / "metrics.csv") != newest:
            return f"says {saved.group(1)} saved; newest checkpoint {newest}, {_rows(out / 'metrics.csv')} finished"
    elif "nothing was saved" in line:
        if out.exists() and any(out.iterdir()):
            return f"says nothing was saved, but {out} holds {sorted(p.name for p in out.iterdir())}"
    elif "holds the run's config and no episode" in line:
        if checkpoints or not (out / "config.yaml").is_file():
            return f"says config and no episode; checkpoints {[c.name for c in checkpoints]}"
    return None


def _case(command: list[str], out: Path, signum: int, moment: float, after_rows: int | None, reference: Path) -> dict:
    """One stop at ``moment`` s (from the start, or from when ``after_rows`` episodes' rows appeared), then the advice."""
    started = time.perf_counter()
    child = _start(command)
    anchor = started
    if after_rows is not None:
        while child.poll() is None and _rows(out / "metrics.csv") < after_rows:
            time.sleep(0.005)
        anchor = time.perf_counter()
    while child.poll() is None and time.perf_counter() - anchor < moment:
        time.sleep(0.002)
    at = time.perf_counter() - started
    if child.poll() is None:
        child.send_signal(signum)
    _, err = child.communicate()
    lines = err.strip().splitlines()
    said = [i for i, line in enumerate(lines) if re.match(r"(swarm-clean[\w -]*: )?interrupted", line)]
    last = lines[said[-1]] if said else lines[-1] if lines else ""
    case = {"signal": signal.Signals(signum).name, "at_s": round(at, 3), "rc": child.returncode, "message": last,
            "finished_episodes": _rows(out / "metrics.csv")}
    if said and said[-1] != len(lines) - 1:  # printed after the message: not one line
        case["printed_after"] = lines[said[-1] + 1:][-3:]
    if after_rows is not None:  # in the second round (its simulation or its update) when only the first is done
        case["after_round_s"] = round(moment, 3)
        case["in_second_round"] = case["finished_episodes"] == after_rows
    if child.returncode == 0:
        case["advice"] = None  # it had finished before the signal
    else:
        case["untrue"] = _check_message(last, out)
        advice = ADVICE.search(last)
        case["advice"] = advice.group(1) if advice else None
        if advice is None:
            case["identical"] = False
            return case
        followed = _start(shlex.split(advice.group(1)))
        _, err = followed.communicate()
        case["advice_rc"] = followed.returncode
        if followed.returncode != 0:
            case["advice_error"] = err.strip().splitlines()[-1:]
            case["identical"] = False
            return case
    case["identical"] = (comparable_rows(out / "metrics.csv") == comparable_rows(reference / "metrics.csv")
                         and final_weights(out) == final_weights(reference))
    return case


def run_cases(name: str, moments: int, folder: Path, seed: int) -> dict:
    """The reference of run ``name`` and ``moments`` stopped and resumed runs; a dict for the JSON."""
    import numpy as np

    rng = np.random.default_rng(seed)
    config = _config(name, folder)
    command = ["swarm-clean", "train", "--config", str(config), "--out", "", "--quiet"]
    reference = folder / f"{name}_reference"
    timed = _reference([*command[:5], str(reference), *command[6:]], reference)
    n_envs, rounds = RUNS[name][:2]
    per_round = {k: timed["time_s"].get(k, 0.0) / rounds for k in ("simulation", "acting", "updates")}
    # The second round as the reference timed it, from its first round's rows to its own (the first
    # round is slower: torch's first update), split as the run's CPU time was between playing and updating.
    ends = timed["round_ends_s"]
    second = min(t for n, t in ends.items() if n >= 2 * n_envs) - min(t for n, t in ends.items() if n >= n_envs)
    playing = (per_round["simulation"] + per_round["acting"]) / sum(per_round.values())
    in_update = (second * playing, second * (1 - playing))
    early = moments if moments < 2 else max(-(-2 * moments // 3), 1) if moments > 2 else 1
    # The early stops' window: 10 s, or less where the whole run is shorter (an idle machine ran "one" in 4.5 s).
    first_seconds = min(FIRST_SECONDS, 0.75 * timed["length_s"])
    cases = []
    for k in range(moments):
        signum = signal.SIGINT if k % 2 == 0 else signal.SIGTERM
        out = folder / f"{name}_{k}"
        run_command = [*command[:5], str(out), *command[6:]]
        if k < early:  # spread over the first 10 s: evenly, each moment jittered within its slot
            moment, after = float((k + rng.uniform(0.1, 0.9)) * first_seconds / early), None
        else:  # inside the second round's update, as the reference timed it (its last 15 % left as a margin)
            f = 0.85 * (k - early + rng.uniform(0.1, 0.9)) / (moments - early)
            moment, after = float(in_update[0] + f * in_update[1]), n_envs
        cases.append(_case(run_command, out, signum, moment, after, reference))
        print(f"{name} {k}: {cases[-1]['signal']} at {cases[-1]['at_s']} s -> {cases[-1]['message'][:90]!r} "
              f"identical {cases[-1]['identical']}", flush=True)
    return {"reference_s": round(timed["length_s"], 2), "first_seconds": round(first_seconds, 2),
            "round_ends_s": {str(k): round(v, 2) for k, v in timed["round_ends_s"].items()},
            "per_round_s": {k: round(v, 3) for k, v in per_round.items()},
            "second_round_update_s": [round(in_update[0], 3), round(sum(in_update), 3)], "cases": cases,
            "all_identical": all(c["identical"] for c in cases),
            "all_messages_true": all(c.get("untrue") is None for c in cases),
            "all_one_line": all("printed_after" not in c for c in cases)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moments", type=int, default=10, help="stops for each run (default 10: 30 in all)")
    parser.add_argument("--runs", nargs="+", choices=tuple(RUNS), default=list(RUNS))
    parser.add_argument("--seed", type=int, default=0, help="the moments' jitter")
    parser.add_argument("--out", default=str(HERE / "results" / "fault_signals.json"))
    args = parser.parse_args(argv)
    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for k, name in enumerate(args.runs):
            results[name] = run_cases(name, args.moments, Path(folder), args.seed + k)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    ok = all(r["all_identical"] and r["all_messages_true"] and r["all_one_line"] for r in results.values())
    Path(args.out).write_text(json.dumps({"moments_per_run": args.moments, "runs": results, "all_ok": ok,
                                          "cpu_s": round(usage.ru_utime + usage.ru_stime, 1)}, indent=2) + "\n")
    print(f"{sum(len(r['cases']) for r in results.values())} stops: every message one line and true, and every run "
          f"identical to its reference: {ok}; wrote {args.out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
