"""What a trained PPO team learned, apart from its epsilon: its own policy pi along played episodes.

Every PPO robot acts from the mixture (1 - eps) * pi + eps * uniform it trained as (eps of its last
trained episode). The script plays a trained team as the evaluations do (sampled actions from the
mixture, unseen seeds 5000, 5001, ...) and, at every robot-step, reads pi itself (eps set to 0):
its mean probability of FORWARD, its mean entropy, and the share of states in which pi's most
likely action is a turn. A pi that drives FORWARD in every state (entropy ~0, no greedy turn) does
not use its sensors: all its turning comes from epsilon (experiments/reports/runs5_8_until_clean.md).

    python experiments/policy_shape.py experiments/results/full/run5_1robot_until_clean/seed_5 \\
        experiments/results/full/run2_1robot_1000x600/seed_2 --steps 1000 --episodes 3

Prints one markdown row per run and writes them as JSON with ``--json F``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from edge_coverage import played_runs_main  # noqa: E402  (the same command line)
from run_all import EVAL_SEED  # noqa: E402  (the suite's unseen evaluation seeds, 5000, 5001, ...)


def own_policy(policy, observation: dict) -> np.ndarray:
    """pi, the action probabilities of ``policy`` (a PPOPolicy) for ``observation`` without its epsilon."""
    import torch

    from swarm_clean.learn.trained import flatten_observation, one_thread

    network = policy.model.policy
    epsilon, network.epsilon = network.epsilon, 0.0
    try:
        with torch.no_grad(), one_thread():
            features = torch.as_tensor(flatten_observation(observation)[None])
            return network.get_distribution(features).distribution.probs[0].numpy().astype(float)
    finally:
        network.epsilon = epsilon


class _Reading:
    """A team member that records pi for every observation it acts on, then acts as the member does."""

    def __init__(self, policy, record: list):
        self.policy, self.record = policy, record

    def __getattr__(self, name):  # action_mode, observation, epsilon, target ...: the member's own
        return getattr(self.policy, name)

    def reset(self, robot_id, env_spec):
        self.policy.reset(robot_id, env_spec)

    def act(self, observation: dict) -> int:
        self.record.append(own_policy(self.policy, observation))
        return self.policy.act(observation)


def shape(run_dir: str, episodes: int, steps: int, seed: int = EVAL_SEED) -> dict:
    """pi's mean P(FORWARD), mean entropy (nats) and greedy-turn share over every robot-step played."""
    from swarm_clean.analysis import evaluate
    from swarm_clean.runs.folder import RunDir
    from swarm_clean.sim.motion import FORWARD

    spec = f"ppo:{run_dir}"
    settings, team = evaluate.load_fitted_team(spec, evaluate.resolve_settings(spec, max_steps=steps))
    read: list[np.ndarray] = []
    reading = [_Reading(policy, read) for policy in team]
    played = []
    for k in range(episodes):
        env = settings.make_env(seed=seed + k)
        played.append(evaluate.run_episode(env, reading, seed=seed + k).steps)
        env.close()
    pi = np.array(read)
    entropy = -(pi * np.log(np.clip(pi, 1e-12, 1.0))).sum(axis=1)
    checkpoint = RunDir(run_dir).latest_checkpoint()
    return {"run": run_dir, "checkpoint": checkpoint.name if checkpoint else None, "epsilon": team[0].epsilon,
            "episodes": episodes, "max_steps": steps, "seeds": [seed + k for k in range(episodes)],
            "steps_played": played, "forward": float(pi[:, FORWARD].mean()), "entropy": float(entropy.mean()),
            "greedy_turn": float((pi.argmax(axis=1) != FORWARD).mean())}


def markdown(results: list[dict]) -> str:
    lines = ["| run | checkpoint | ε | steps played (mean) | π: P(FORWARD) | π: entropy (nats; uniform 1.10) | "
             "states where π's likeliest action is a turn |", "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['run']} | {r['checkpoint']} | {r['epsilon']:.2f} | {np.mean(r['steps_played']):.0f} | "
                     f"{r['forward']:.3f} | {r['entropy']:.3f} | {r['greedy_turn']:.1%} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    return played_runs_main(argv, __doc__.splitlines()[0], shape, markdown, default_steps=1000)


if __name__ == "__main__":
    sys.exit(main())
