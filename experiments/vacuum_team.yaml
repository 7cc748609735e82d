# The robot vacuum for a team of 3 (issue 11): one charging base each (a shared base would be
# blocked by the first robot home, which stays docked), otherwise as vacuum_curriculum.yaml.
# NOT TRAINED YET at this size (see experiments/vacuum_curriculum.yaml). A reduced-scale version,
# vacuum_team_small.yaml (levels 0-2, 120 episodes of 200 steps, 2 seeds), was trained: its results
# are in experiments/README.md, "Robot vacuum", "The 3-robot team, trained at reduced scale".
name: vacuum_team
description: 3 robot vacuums, one base each, levels 0-4 unlocked at 70 % held-out success, multi-encoder PPO
robots: 3
steps: 600
episodes: 3000
update: every:256
observation: local
reward: {return_bonus: 10.0, base_nudge: 1.0, base_nudge_low_battery: 2.0, linger: -0.25, depletion: -10.0}
battery: {}
lidar: {beams: 36, range: 2.0, noise: 0.01}
patch_radius: 5
curriculum: {levels: [0, 1, 2, 3, 4], maps_per_level: 8, held_out: 2, threshold: 0.7, eval_every: 50,
             min_clean: 0.8}
ppo: {policy: multi_encoder, batch_size: 256, n_epochs: 4}
seed: 12
