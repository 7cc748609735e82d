# A reduced-scale vacuum_team.yaml in the spirit of vacuum_curriculum_small.yaml, sized so that two
# seeds and their held-out evaluation fit this session's time on a shared 2-core machine (about 8
# CPU minutes a seed): 3 robots, one charging base each, independent learners (one multi-encoder
# network and optimiser per robot), levels 0-2, 120 episodes of at most 200 steps, and the same
# PRIMAL-style warm start: the first 40 episodes, then 30 % of the rest, are driven by
# grassfire+return for every robot (each cleans, then docks on its own base) and cloned by each
# robot's actor; PPO learns in the others at a low learning rate and entropy bonus. Held-out success
# (every robot returned, >= 80 % of the dirt clean; 4 rooms, checked every 10 episodes, greedy
# actions) unlocks the next level at 75 %.
name: vacuum_team_small
description: 3 robot vacuums, one base each, levels 0-2, grassfire+return imitation then PPO, multi-encoder (reduced scale)
robots: 3
steps: 200
episodes: 120
update: every:256
observation: local
reward: {return_bonus: 10.0, base_nudge: 1.0, base_nudge_low_battery: 2.0, linger: -0.25, depletion: -10.0}
battery: {}
lidar: {beams: 36, range: 2.0, noise: 0.01}
patch_radius: 5
curriculum: {levels: [0, 1, 2], maps_per_level: 8, held_out: 4, threshold: 0.75, eval_every: 10,
             min_clean: 0.8, deterministic: true}
imitation: {expert: grassfire+return, episodes: 40, mix: 0.3, epochs: 2, memory: 8192}
ppo: {policy: multi_encoder, batch_size: 256, n_epochs: 4, learning_rate: 0.0001, ent_coef: 0.001}
checkpoint_every: 50
seed: 11
