# The imitation-only control for vacuum_team_small.yaml, as vacuum_imitation_only_small.yaml is for
# the 1-robot run: the same 3-robot env, curriculum, networks, optimisers and cloning settings, but
# every episode is a grassfire+return imitation episode and no PPO update ever runs. Run it for as
# many episodes as its PPO twin had expert episodes (seed 11: 69, seed 12: 64; only seed 11 was run):
#   swarm-clean train --config experiments/vacuum_team_imitation_only_small.yaml --episodes 69 --out DIR
#   swarm-clean train --config experiments/vacuum_team_imitation_only_small.yaml --seed 12 --episodes 64 --out DIR
name: vacuum_team_imitation_only_small
description: 3 robot vacuums, one base each, levels 0-2, grassfire+return imitation only (the control of vacuum_team_small)
robots: 3
steps: 200
episodes: 69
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
