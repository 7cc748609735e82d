# The imitation-only control for vacuum_curriculum_small.yaml: the same 1-robot env, curriculum,
# network, optimiser and cloning settings, but every episode is a grassfire+return imitation
# episode and there are no PPO episodes, so no PPO update ever runs. Run it for as many episodes
# as its PPO twin had expert episodes (seed 11: 125, seed 12: 109, from their metrics.csv):
#   swarm-clean train --config experiments/vacuum_imitation_only_small.yaml --episodes 125 --out DIR
#   swarm-clean train --config experiments/vacuum_imitation_only_small.yaml --seed 12 --episodes 109 --out DIR
name: vacuum_imitation_only_small
description: 1 robot vacuum, levels 0-2, grassfire+return imitation only (the control of vacuum_curriculum_small)
robots: 1
steps: 200
episodes: 125
update: every:256
observation: local
reward: {return_bonus: 10.0, base_nudge: 1.0, base_nudge_low_battery: 2.0, linger: -0.25, depletion: -10.0}
battery: {}
lidar: {beams: 36, range: 2.0, noise: 0.01}
patch_radius: 5
curriculum: {levels: [0, 1, 2], maps_per_level: 8, held_out: 4, threshold: 0.75, eval_every: 10,
             min_clean: 0.8, deterministic: true}
imitation: {expert: grassfire+return, episodes: 250, mix: 0.0, epochs: 2, memory: 8192}
ppo: {policy: multi_encoder, batch_size: 256, n_epochs: 4, learning_rate: 0.0001, ent_coef: 0.001}
checkpoint_every: 50
seed: 11
