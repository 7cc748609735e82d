# A reduced-scale vacuum_curriculum.yaml that fits this session's CPU budget (~60 core-minutes in
# all on a shared 2-core machine): levels 0-2 only, 250 episodes of at most 200 steps (a full
# charge lasts about 170 steps of driving, so a robot that does not come home depletes first),
# and a PRIMAL-style warm start: the first 60 episodes, then 30 % of the rest, are driven by
# grassfire+return (it cleans, then docks) and cloned by the actor; PPO learns in the others at a
# low learning rate and entropy bonus so it refines the clone instead of washing it out.
# Held-out success (4 rooms, checked every 10 episodes, greedy actions) unlocks at 75 %.
name: vacuum_curriculum_small
description: 1 robot vacuum, levels 0-2, grassfire+return imitation then PPO, multi-encoder (reduced scale)
robots: 1
steps: 200
episodes: 250
update: every:256
observation: local
reward: {return_bonus: 10.0, base_nudge: 1.0, base_nudge_low_battery: 2.0, linger: -0.25, depletion: -10.0}
battery: {}
lidar: {beams: 36, range: 2.0, noise: 0.01}
patch_radius: 5
curriculum: {levels: [0, 1, 2], maps_per_level: 8, held_out: 4, threshold: 0.75, eval_every: 10,
             min_clean: 0.8, deterministic: true}
imitation: {expert: grassfire+return, episodes: 60, mix: 0.3, epochs: 2, memory: 8192}
ppo: {policy: multi_encoder, batch_size: 256, n_epochs: 4, learning_rate: 0.0001, ent_coef: 0.001}
checkpoint_every: 50
seed: 11
