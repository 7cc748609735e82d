"""swarm-clean demo: the main job on embedded defaults, a few minutes on 2 cores.

1. one episode of 2 robots on the reference 10 x 10 floor, driven by the grassfire planner,
   with a stats table;
2. two independent PPO learners trained on a 6 x 6 floor, every free tile dirty, on the batched
   tile backend: DEMO_ENVS arenas at once, 76 800 steps per robot in about half a minute;
3. the trained team evaluated in the MuJoCo physics (the judge) against a random team on the
   same unseen seeds, with the check that learning shows: the trained team's mean tiles cleaned
   exceeds random's by more than both standard deviations and by at least MIN_GAP tiles
   (``evaluation.json``, key "learning"); then the same team on tiles, for the transfer gap;
4. a video of one physics evaluation episode of the trained team, and pictures of its floor.
Everything goes to one folder, printed at the start and the end.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from swarm_clean.interfaces.commands._args import SEED_MAX, integer, number
from swarm_clean.maps.arena import ArenaSpec

DEMO_ROBOTS = 2
GRASSFIRE_STEPS = 150
TRAIN_ARENA = ArenaSpec(rows=6, cols=6, dirt="all", obstacles="reference")  # obstacles (2, 2), (3, 3)
DEMO_STEPS = 40  # env steps per training/evaluation episode (one motion primitive of every robot each)
DEMO_ENVS = 32  # arenas per round, one batch on the tile backend (learn.batched)
DEMO_EPISODES = 60 * DEMO_ENVS  # training episodes: 60 rounds
DEMO_UPDATE = "episode"  # one PPO update per round, on its 32 arenas' episodes (1280 transitions per robot)
DEMO_LEARNING_RATE = 1e-3  # the reference's 3e-4 learns too late in this budget (after ~100 episodes, gap ~5-7)
DEMO_EVAL_EPISODES = 10
DEMO_EVAL_SEED = 1000  # evaluation seeds seed + 1000, ...; training episodes use hashed seeds (TrainConfig.episode_seed)
MIN_GAP = 3.0  # tiles by which the trained team must beat random (and by more than both spreads)


def learning_check(evaluations: dict, trained: str, baseline: str = "random") -> dict:
    """Team tiles cleaned (mean, std) of ``trained`` and ``baseline``, their gap, and whether it shows learning."""
    tiles = {spec: evaluations[spec].summary()["team"]["tiles_cleaned"] for spec in (trained, baseline)}
    gap = tiles[trained]["mean"] - tiles[baseline]["mean"]
    shown = gap > max(tiles[trained]["std"], tiles[baseline]["std"]) and gap >= MIN_GAP
    return {"trained": tiles[trained], "random": tiles[baseline], "gap": gap, "shown": bool(shown),
            "criterion": f"trained mean - random mean > both std and >= {MIN_GAP:g} tiles",
            "seeds": [episode.seed for episode in evaluations[trained].episodes]}


def _stats_table(stats: dict) -> str:
    rows = [f"{'robot':>5} {'cleaned':>8} {'collisions':>10} {'reward':>8}"]
    for i, (cleaned, collisions, reward) in enumerate(zip(stats["cleaned_per_robot"], stats["collisions_per_robot"],
                                                          stats["reward_per_robot"])):
        rows.append(f"{i:>5} {cleaned:>8} {collisions:>10} {reward:>8.1f}")
    rows.append(f"dirty tiles left {stats['dirty_remaining']} of {stats['dirty_initial']}, "
                f"coverage {stats['coverage']:.0%}, {stats['steps']} steps")
    return "\n".join(rows)


def run(args) -> int:
    from swarm_clean.analysis import render
    from swarm_clean.analysis.evaluate import compare, format_table, plot_progress, results_json, run_episode
    from swarm_clean.analysis.registry import load_team
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train
    from swarm_clean.task.environment import make_env

    out = Path(args.out).resolve()
    if out.exists() and any(out.iterdir()) and not args.force:
        raise ValueError(f"{out} is not empty; pass --force to overwrite it or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    print(f"swarm-clean demo: results go to {out}")
    started = time.time()
    print(f"\n[1/4] one episode of {DEMO_ROBOTS} robots with the grassfire planner on the reference floor "
          f"(10 x 10, 32 dirty tiles, at most {GRASSFIRE_STEPS} steps)")
    env = make_env(ArenaSpec(), DEMO_ROBOTS, max_steps=GRASSFIRE_STEPS, seed=args.seed)
    run_episode(env, load_team("grassfire", DEMO_ROBOTS), seed=args.seed)
    print(_stats_table(env.task.stats()))

    arena = TRAIN_ARENA
    episodes = max(2, int(round(DEMO_EPISODES * args.scale)))
    n_envs = min(DEMO_ENVS, episodes)
    print(f"\n[2/4] training {DEMO_ROBOTS} independent PPO learners on 6 x 6 (every free tile dirty) on the tile "
          f"backend: {episodes} episodes x {DEMO_STEPS} steps, {n_envs} arenas at once, one update per round of "
          f"{n_envs} episodes")
    # The reference's epsilon-greedy schedule (0.9 decaying per episode) would keep this short run
    # mostly random, so it is off here; the reference configs in experiments/ keep it.
    config = dataclasses.replace(TrainConfig(), name="demo", robots=DEMO_ROBOTS, arena=arena, steps=DEMO_STEPS,
                                 episodes=episodes, update=DEMO_UPDATE, epsilon=None, seed=args.seed,
                                 checkpoint_every=max(1, episodes // 4), n_envs=n_envs, backend="tiles",
                                 ppo=PPOConfig(learning_rate=DEMO_LEARNING_RATE))
    run_dir = out / "train"
    summary = train(config, run_dir, progress=True)
    team = summary["team"]
    print(f"trained in {summary['wall_time_s']:.0f} s ({summary['steps_per_second']:.0f} env steps/s); "
          f"last {summary['last_episodes_averaged']} episode(s): team reward {team['mean_reward']:.1f}, "
          f"tiles cleaned {team['mean_tiles_cleaned']:.1f}")

    print(f"\n[3/4] evaluating the trained team against random on {DEMO_EVAL_EPISODES} unseen seeds in the physics")
    specs = [f"ppo:{run_dir}", "random"]
    evaluations = compare(specs, episodes=DEMO_EVAL_EPISODES, seed=args.seed + DEMO_EVAL_SEED, arena=arena,
                          n_robots=DEMO_ROBOTS, max_steps=DEMO_STEPS, backend="physics")
    print(format_table(evaluations))
    learning = learning_check(evaluations, specs[0])
    learning["training"] = {"episodes": episodes, "steps": DEMO_STEPS, "seed": args.seed, "backend": "tiles",
                            "arenas": n_envs, "wall_time_s": summary["wall_time_s"]}
    on_tiles = compare(specs[:1], episodes=DEMO_EVAL_EPISODES, seed=args.seed + DEMO_EVAL_SEED, arena=arena,
                       n_robots=DEMO_ROBOTS, max_steps=DEMO_STEPS, backend="tiles")
    tiles_mean = on_tiles[specs[0]].summary()["team"]["tiles_cleaned"]["mean"]
    learning["transfer"] = {"tiles": tiles_mean, "physics": learning["trained"]["mean"],
                            "gap": learning["trained"]["mean"] - tiles_mean}
    (out / "evaluation.json").write_text(json.dumps({"policies": results_json(evaluations), "learning": learning,
                                                     "tiles": results_json(on_tiles)}, indent=2) + "\n")
    plot_progress(evaluations, out / "evaluation_progress.png")
    trained, random = learning["trained"], learning["random"]
    print(f"learning {'shown' if learning['shown'] else 'NOT shown'}: trained {trained['mean']:.1f} ± "
          f"{trained['std']:.1f} tiles against random {random['mean']:.1f} ± {random['std']:.1f}, "
          f"gap {learning['gap']:.1f} ({learning['criterion']})")
    print(f"the same team on tiles: {tiles_mean:.1f} tiles; physics minus tiles {learning['transfer']['gap']:+.1f}")
    if args.no_video:
        print(f"\ndone in {time.time() - started:.0f} s; everything is in {out}")
        return 0

    print("\n[4/4] rendering one evaluation episode of the trained team")
    env = make_env(arena, DEMO_ROBOTS, max_steps=DEMO_STEPS, seed=args.seed + DEMO_EVAL_SEED)
    recording = render.record(env, load_team(f"ppo:{run_dir}", DEMO_ROBOTS), out / "episode.mp4",
                              seed=args.seed + DEMO_EVAL_SEED, size=(640, 480), progress=True)  # = evaluation episode 1
    pictures = render.save_episode_pictures(env, out)
    print(f"video: {recording.path} ({recording.frames} frames)")
    for name, path in pictures.items():
        print(f"{name}: {path}")
    print(f"\ndone in {time.time() - started:.0f} s; everything is in {out}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("demo", help="the main job: a short train/evaluate/render tour (a few minutes)")
    parser.add_argument("--out", default="swarm_clean_demo", help="results folder (default ./swarm_clean_demo)")
    parser.add_argument("--seed", type=integer(0, SEED_MAX - 2 * DEMO_EVAL_SEED), default=0)
    parser.add_argument("--scale", type=number(0, 100, above=True), default=1.0,
                        help="scale the training episodes (default 1.0, at most 100)")
    parser.add_argument("--force", action="store_true", help="write into a non-empty --out")
    parser.add_argument("--no-video", action="store_true", help="skip step 4 (the video and the floor pictures)")
    parser.set_defaults(run=run)
